# @package _global_
# Beyond the paper, unseen worlds: obstacle radii 1-3 u (calibration chose 2-5), so many more, smaller
# obstacles at the same clutter; 15% and 50%.
experiment:
  name: beyond_unseen_small
  sequences:
    c15: [{clutter: 0.15, worlds: "${worlds}"}]
    c50: [{clutter: 0.5, worlds: "${worlds}"}]
  systems: [static15, static50, staticH, random, sins]
  sins_grid: {}
  world_stream: beyond-unseen-small
  stages: []
  # the report a run writes: paper (tables, figures, claims) or peers (SINS against its peers)
  report: paper
world:
  radius_min: 1.0
  radius_max: 3.0
