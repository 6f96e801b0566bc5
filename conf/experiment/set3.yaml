# @package _global_
# Experiment set 3: effect of control-interval (max-cases 20, max-size 15), 50% clutter.
experiment:
  name: set3
  sequences:
    c50: [{clutter: 0.5, worlds: "${worlds}"}]
  systems: [static15, static50, staticH, random, sins]
  sins_grid:
    sins.max_cases: [20]
    sins.max_size: [15]
    sins.control_interval: [2, 4, 6, 8]
  # label of the world seed stream (null: the experiment's name); sweep points share it
  world_stream: null
  stages: []
  # the report a run writes: paper (tables, figures, claims) or peers (SINS against its peers)
  report: paper
