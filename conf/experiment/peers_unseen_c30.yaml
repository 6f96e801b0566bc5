# @package _global_
# SINS against its peers on the unseen worlds of 30% clutter of the report beyond the paper (its seed stream).
experiment:
  name: peers_unseen_c30
  sequences:
    c30: [{clutter: 0.3, worlds: "${worlds}"}]
  # sins_twin: SINS again on its own random stream, the null control of the paired test (not a peer); sins_plus:
  # SINS with the paper's future work (docs/sins-plus.md)
  systems: [static15, static50, staticH, random, sins, lm, lm_staticH, bandit, bandit_nocontext, sins_twin, sins_plus, sins_plus_twin]
  sins_grid: {}
  world_stream: beyond-unseen-c30
  stages: []
  report: peers
systems:
  sins_twin: {kind: sins}
  # SINS+ again on its own random stream: the null control of its paired tests
  sins_plus_twin: ${systems.sins_plus}
