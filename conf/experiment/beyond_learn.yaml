# @package _global_
# Beyond the paper, transfer: SINS (default settings) learns a case library per replication on training
# worlds (seed stream "beyond-training"); results/cases/experiment=beyond_learn/ keeps them.
experiment:
  name: beyond_learn
  sequences:
    c15: [{clutter: 0.15, worlds: "${worlds}"}]
    c50: [{clutter: 0.5, worlds: "${worlds}"}]
  systems: [sins]
  sins_grid: {}
  world_stream: beyond-training
  stages: []
  # the report a run writes: paper (tables, figures, claims) or peers (SINS against its peers)
  report: paper
