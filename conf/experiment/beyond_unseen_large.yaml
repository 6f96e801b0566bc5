# @package _global_
# Beyond the paper, unseen worlds: a 100 x 100 u world with start and goal 80 u apart (calibration used
# 50 x 50 and 40 u), 15% and 50% clutter; max_steps stays 1000 (12.5 x the distance).
experiment:
  name: beyond_unseen_large
  sequences:
    c15: [{clutter: 0.15, worlds: "${worlds}"}]
    c50: [{clutter: 0.5, worlds: "${worlds}"}]
  systems: [static15, static50, staticH, random, sins]
  sins_grid: {}
  world_stream: beyond-unseen-large
  stages: []
  # the report a run writes: paper (tables, figures, claims) or peers (SINS against its peers)
  report: paper
world:
  width: 100.0
  height: 100.0
  start_goal_distance: 80.0
