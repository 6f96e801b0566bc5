# @package _global_
# Experiment set 2: effect of max-cases x max-size (control-interval 4), 15% and 50% clutter.
experiment:
  name: set2
  sequences:
    c15: [{clutter: 0.15, worlds: "${worlds}"}]
    c50: [{clutter: 0.5, worlds: "${worlds}"}]
  # sins_frozen: SINS that never learns (one point); sins_forget: SINS whose library starts empty at every
  # world (one point, D136), the reference of the learning test (C6, D140)
  systems: [static15, static50, staticH, random, sins, sins_frozen, sins_forget]
  sins_grid:
    sins.max_cases: [10, 20, 30, 40]
    sins.max_size: [5, 10, 15, 20]
    sins.control_interval: [4]
  # label of the world seed stream (null: the experiment's name); sweep points share it
  world_stream: null
  stages: []
  # the report a run writes: paper (tables, figures, claims) or peers (SINS against its peers)
  report: paper
# the frozen learner: SINS's code path with sins.learning=false (an empty library stays empty, so it
# keeps staticH's starting parameters), at one grid point; its own settings are not swept by sins_grid
systems:
  sins_frozen: {kind: sins, sins: {learning: false, max_cases: 20, max_size: 15}}
