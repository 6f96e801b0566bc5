# @package _global_
# Beyond the paper: SINS (default settings: max-cases 20, max-size 15, control-interval 4) and the
# fixed systems on the test worlds (seed stream "beyond-test") at 15% and 50% clutter.
# The static-best run (pipelines/beyond.py) reuses this file with experiment.name=beyond_best,
# experiment.systems=[static15,static50] and the searched parameters in systems.static15/50;
# transfer and ablation runs reuse it with experiment.systems=[sins] (same worlds).
experiment:
  name: beyond_main
  sequences:
    c15: [{clutter: 0.15, worlds: "${worlds}"}]
    c50: [{clutter: 0.5, worlds: "${worlds}"}]
  systems: [static15, static50, staticH, random, sins]
  sins_grid: {}
  world_stream: beyond-test
  stages: []
  # the report a run writes: paper (tables, figures, claims) or peers (SINS against its peers)
  report: paper
