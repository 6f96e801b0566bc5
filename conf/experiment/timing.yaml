# @package _global_
# The timing run (decision D65; claim C10 reads it): every system of set 1 on the first 40 worlds
# of 5 replications of set 1's world stream, both clutters, in one process per clutter, each world
# run 5 times by each system (world by world, system by system, the order rotated per repeat),
# the CPU time of each world's control loop recorded. One task per sequence (sins_cli/run/timing.py);
# the replications and repeats are fixed there, whatever `replications` says.
experiment:
  name: timing
  sequences:
    c15: [{clutter: 0.15, worlds: 40}]
    c50: [{clutter: 0.5, worlds: 40}]
  systems: [static15, static50, staticH, random, sins]
  sins_grid: {sins.max_cases: [10], sins.max_size: [10], sins.control_interval: [4]}
  # the worlds are set 1's (its stream, sequences and replications): a world's outcome equals set 1's row
  world_stream: set1
  stages: []
  # the report a run writes: paper (tables, figures, claims) or peers (SINS against its peers)
  report: paper
