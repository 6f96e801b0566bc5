# @package _global_
# The whole paper: experiment sets 1-4, then the report (reports/paper/).
experiment:
  name: paper
  sequences: {}
  systems: []
  sins_grid: {}
  # label of the world seed stream (null: the experiment's name); sweep points share it
  world_stream: null
  stages: [set1, set2, set3, set4, set1_twin, timing]
  # the report a run writes: paper (tables, figures, claims) or peers (SINS against its peers)
  report: paper
