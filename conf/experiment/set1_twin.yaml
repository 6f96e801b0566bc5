# @package _global_
# SINS's twin on set 1's worlds: SINS again at set 1's point (max-cases 10, max-size 10, control-interval 4)
# on its own random stream. A control only, never shown as a system: SINS against it differs by chance
# alone, so the share of its comparisons that report a difference is a measured false-difference rate (D56).
experiment:
  name: set1_twin
  sequences:
    c15: [{clutter: 0.15, worlds: "${worlds}"}]
    c50: [{clutter: 0.5, worlds: "${worlds}"}]
  systems: [sins_twin]
  sins_grid: {sins.max_cases: [10], sins.max_size: [10], sins.control_interval: [4]}
  # set 1's worlds: the same world seed stream
  world_stream: set1
  stages: []
  # the report a run writes: paper (tables, figures, claims) or peers (SINS against its peers)
  report: paper
systems:
  sins_twin: {kind: sins}
