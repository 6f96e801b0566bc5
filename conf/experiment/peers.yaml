# @package _global_
# SINS against its peers (README, "Peers"): Learning Momentum, a contextual bandit and the bandit without
# context, beside the static systems and random, on the worlds of experiment set 1 (both clutters) and on the
# unseen worlds of the report beyond the paper (30% clutter, a large world, small obstacles); then
# reports/peers/report.md. SINS runs at its default settings (max-cases 20, max-size 15, control-interval 4).
experiment:
  name: peers
  sequences: {}
  systems: []
  sins_grid: {}
  world_stream: null
  stages: [peers_set1, peers_unseen_c30, peers_unseen_large, peers_unseen_small]
  report: peers
