# The robustness grid (`sins robustness`, docs/robustness.md): experiment sets 1-4 at the report's
# replications under other root seeds, and under each open reading alone, from the defaults on the
# report's seed. Add a reading with one line: `name: [key=value, ...]`.
# root seeds (the report's own, `seed`, is the baseline; each other one is a condition seed-<S>)
seeds: [0, 1, 2, 3]
readings:
  # D29: explore's random value between the case's own min and max, as printed
  explore_range_case: [sins.explore_range=case]
  # D13: a good outcome's net speed, around the chosen 0.7 (the grid brackets it)
  good_motion_0.2: [sins.good_motion=0.2]
  good_motion_0.35: [sins.good_motion=0.35]
  good_motion_0.5: [sins.good_motion=0.5]
  good_motion_0.85: [sins.good_motion=0.85]
  good_motion_1.0: [sins.good_motion=1.0]
  # D8: rho's velocity term as printed, beta * v / v_max
  rho_velocity_literal: [sins.rho_velocity=literal]
  # D31: a full library replaces its least used case
  replacement_least_used: [sins.replacement=least_used]
  # D11: reinforce aligns C(p_best + 1) with E(0)
  reinforce_align_next: [sins.reinforce_align=next]
  # D10: reinforce weights by age in the environment history
  reinforce_weights_recency: [sins.reinforce_weights=recency]
  # D30: three uses before a poor match creates a case
  create_min_uses_3: [sins.create_min_uses=3]
  # D16: clutter read as the covered share of the whole world
  clutter_over_total: [world.clutter_definition=occupied_over_total]
  # D16: obstacles may not overlap
  no_overlap: [world.allow_overlap=false]
  # D32: actual/optimal averaged over the solved worlds only (changes no row)
  ratio_over_solved: [estimators.ratio_over=solved]
  # D28: a virtual collision counted up to the sphere of influence's edge (margin 0.1 + sphere 4.0)
  collision_at_sphere_edge: [robot.collision_distance=4.1]
  # D7: the range within which SINS senses obstacles (Obstacle-Density), around the chosen 5 u; only SINS
  # reads it, so no static or random task reruns
  sensor_range_4: [robot.sensor_range=4.0]
  sensor_range_6: [robot.sensor_range=6.0]
  # D7: the number of obstacles sensed at once that counts as density 1, around the chosen 5
  density_norm_4: [robot.density_norm=4.0]
  density_norm_6: [robot.density_norm=6.0]
  # D137: the environment history goes on from the previous world instead of starting empty at each
  history_across_worlds: [sins.history_across_worlds=true]
  # D138: the random system draws once per world, or every 5 control intervals, instead of every interval
  random_redraw_per_world: [random.redraw_every=0]
  random_redraw_every_5: [random.redraw_every=5]
  # D135: create_case's test against the case's statistics with this match in them (Table 1's order)
  create_against_updated: [sins.create_against=updated]
  # D141: create_case copies the whole environment history into the new case (the text's "sequence of
  # associations in the current environmental representation")
  create_copies_history: [sins.create_copies=history]
# the conditions to run: null runs every seed and reading; e.g. [seed-1, explore_range_case]
conditions: null
# the peers experiments (experiment=peers: SINS+, SINS, LM, the bandits) under every other root seed too
# (docs/robustness.md, D93); the readings do not apply to them
peers: true
