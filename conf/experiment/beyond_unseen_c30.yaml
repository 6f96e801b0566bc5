# @package _global_
# Beyond the paper, unseen worlds: 30% clutter (calibration used only 15% and 50%), default geometry.
experiment:
  name: beyond_unseen_c30
  sequences:
    c30: [{clutter: 0.3, worlds: "${worlds}"}]
  systems: [static15, static50, staticH, random, sins]
  sins_grid: {}
  world_stream: beyond-unseen-c30
  stages: []
  # the report a run writes: paper (tables, figures, claims) or peers (SINS against its peers)
  report: paper
