# @package _global_
# SINS against its peers on the unseen large worlds of the report beyond the paper (its seed stream): 100 x 100 u,
# start and goal 80 u apart, 15% and 50% clutter.
experiment:
  name: peers_unseen_large
  sequences:
    c15: [{clutter: 0.15, worlds: "${worlds}"}]
    c50: [{clutter: 0.5, worlds: "${worlds}"}]
  # sins_twin: SINS again on its own random stream, the null control of the paired test (not a peer); sins_plus:
  # SINS with the paper's future work (docs/sins-plus.md)
  systems: [static15, static50, staticH, random, sins, lm, lm_staticH, bandit, bandit_nocontext, sins_twin, sins_plus, sins_plus_twin]
  sins_grid: {}
  world_stream: beyond-unseen-large
  stages: []
  report: peers
world:
  width: 100.0
  height: 100.0
  start_goal_distance: 80.0
systems:
  sins_twin: {kind: sins}
  # SINS+ again on its own random stream: the null control of its paired tests
  sins_plus_twin: ${systems.sins_plus}
