# @package _global_
# Experiment set 4: 200 worlds of 15% then 200 of 50% in one sequence (one learner across
# the switch); max-cases {10, 20, 30, 40}, max-size 15, control-interval 4.
experiment:
  name: set4
  sequences:
    c15_c50: [{clutter: 0.15, worlds: "${worlds}"}, {clutter: 0.5, worlds: "${worlds}"}]
  systems: [static15, static50, staticH, random, sins]
  sins_grid:
    sins.max_cases: [10, 20, 30, 40]
    sins.max_size: [15]
    sins.control_interval: [4]
  # label of the world seed stream (null: the experiment's name); sweep points share it
  world_stream: null
  stages: []
  # the report a run writes: paper (tables, figures, claims) or peers (SINS against its peers)
  report: paper
