# @package _global_
# Experiment set 1 (section 3.2): SINS (max-cases 10, max-size 10, control-interval 4)
# against static15, static50, staticH and random, on 200 worlds each of 15% and 50% clutter.
experiment:
  name: set1
  sequences:
    c15: [{clutter: 0.15, worlds: "${worlds}"}]
    c50: [{clutter: 0.5, worlds: "${worlds}"}]
  systems: [static15, static50, staticH, random, sins]
  sins_grid: {sins.max_cases: [10], sins.max_size: [10], sins.control_interval: [4]}
  # label of the world seed stream (null: the experiment's name); sweep points share it
  world_stream: null
  stages: []
  # the report a run writes: paper (tables, figures, claims) or peers (SINS against its peers)
  report: paper
trace:
  worlds: [0, 199]
