# @package _global_
# One system (system=NAME) on one sequence of `worlds` worlds at world.clutter.
#   sins run experiment=single system=static50 world.clutter=0.5 worlds=200
replications: 1
experiment:
  name: single
  # world sequences: label -> list of segments {clutter, worlds}
  sequences:
    main: [{clutter: "${world.clutter}", worlds: "${worlds}"}]
  # systems run on every sequence; "selected" is the system= choice
  systems: [selected]
  # SINS grid: key -> list of values, crossed; empty runs the sins settings as they are
  sins_grid: {}
  # stages: other experiments run in order (used by experiment=paper)
  # label of the world seed stream (null: the experiment's name); sweep points share it
  world_stream: null
  stages: []
  # the report a run writes: paper (tables, figures, claims) or peers (SINS against its peers)
  report: paper
