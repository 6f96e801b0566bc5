# @package _global_
# SINS against its peers on the worlds of experiment set 1 (its seed stream): 15% and 50% clutter.
experiment:
  name: peers_set1
  sequences:
    c15: [{clutter: 0.15, worlds: "${worlds}"}]
    c50: [{clutter: 0.5, worlds: "${worlds}"}]
  # sins_twin: SINS again on its own random stream, the null control of the paired test (not a peer); sins_plus:
  # SINS with the paper's future work (docs/sins-plus.md)
  systems: [static15, static50, staticH, random, sins, lm, lm_staticH, bandit, bandit_nocontext, sins_twin, sins_plus, sins_plus_twin]
  sins_grid: {}
  world_stream: set1
  stages: []
  report: peers
systems:
  sins_twin: {kind: sins}
  # SINS+ again on its own random stream: the null control of its paired tests
  sins_plus_twin: ${systems.sins_plus}
