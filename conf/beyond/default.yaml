# The beyond stage's own settings (`sins beyond`, docs/beyond.md); set them as beyond.<key>=<value>,
# e.g. beyond.search.points=64. They change no task of any stage (not in any task's config hash).
search:
  # random points drawn uniformly in params.* (persistence an integer), plus the calibrated static15 and
  # static50; gains rounded to 3 decimals so what is evaluated is what is reported
  points: 1024
  # local refinement: rounds x Gaussian perturbations (sd = refine_sd x range) of the best so far
  refine_rounds: 8
  refine_points: 32
  refine_sd: 0.1
  # training worlds per clutter for the search
  worlds: 200
  # the best `finalists` are re-evaluated on `select_worlds` fresh training worlds; lowest wins
  finalists: 16
  select_worlds: 1000
  # root of the search's own random stream
  seed: 8
  # processes for the search (1 leaves the other core free)
  workers: 1
bootstrap:
  resamples: 2000
  seed: 1993
# the parts to run (all by default)
parts: [shortest, static_best, transfer, ablations, unseen]
