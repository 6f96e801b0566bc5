# The root config. Every key can be overridden from the shell:
#   sins run experiment=set2 sins.max_cases=30 seed=7
# Each key's type, range and meaning: sins_cli/config/schema.py (README, "Configuration reference").
defaults:
  - _self_
  - world: default
  - robot: default
  - system: sins
  - experiment: paper
  - executor: local
  - robustness: default
  - beyond: default

# root seed; every world, system stream and replication is spawned from it
seed: 0
# worlds per clutter segment of a sequence (the paper: 200)
worlds: 200
# independent replications per grid point (the paper ran one)
replications: 10
# a world ends at the goal or after this many steps (the paper: 1000)
max_steps: 1000
# where the Parquet results go (relative paths are taken from the current directory)
results_dir: results
# where reports go
reports_dir: reports
# recompute tasks even when the manifest says they are done
overwrite: false
# print plain log lines instead of progress bars
quiet: false
# run even when the results would not fit the free space of results_dir's disk
force: false
# a run on a results_dir another run holds waits for it (else it stops with one line)
wait_for_lock: false

# allowed range [min, max] of each schema parameter; outputs are normalised by it
params:
  obstacle_gain: [0.2, 5.0]  # 0.2 since the calibration: staticH's pressing robot (D19)
  goal_gain: [0.1, 2.0]
  noise_gain: [0.0, 2.0]
  noise_persistence: [1.0, 15.0]

# The fixed-parameter systems, as calibrated by pipelines/calibrate.py on every static cell of
# Tables 2-3 (docs/calibration.md: the fit, the orderings and the search; D17, D19, D23).
systems:
  static15: {kind: static, obstacle_gain: 0.813, goal_gain: 0.892, noise_gain: 0.703, noise_persistence: 3}
  static50: {kind: static, obstacle_gain: 2.0, goal_gain: 1.8, noise_gain: 2.0, noise_persistence: 8}
  staticH: {kind: static, obstacle_gain: 0.2, goal_gain: 0.45, noise_gain: 0.2, noise_persistence: 8}
  random: {kind: random}
  sins: {kind: sins}
  # peers of SINS (README, "Peers")
  lm: {kind: lm}
  # Learning Momentum started each world from staticH's parameters, SINS's start: the start apart from the method
  lm_staticH: {kind: lm, lm: {start: {obstacle_gain: "${systems.staticH.obstacle_gain}",
                                      goal_gain: "${systems.staticH.goal_gain}",
                                      noise_gain: "${systems.staticH.noise_gain}",
                                      noise_persistence: "${systems.staticH.noise_persistence}"}}}
  bandit: {kind: bandit}
  # the bandit without context: what the contextual bandit gains from perceiving the situation
  bandit_nocontext: {kind: bandit, bandit: {bins: 1}}
  # a policy (a callable from observation to action, policy.target) as a system
  policy: {kind: policy}
  # SINS with the paper's future work (section 4): goal-directed selection and the indexed memory, which lets
  # the library grow past the paper's 20 cases; its max_cases chosen on calibration worlds by its protocol
  # (pipelines/tune_sins_plus.py, docs/sins-plus.md; D90-D92)
  sins_plus: {kind: sins, sins: {selection: goal, memory: indexed, max_cases: 100}}
  # SINS that forgets between worlds: its library emptied at every world's start, adaptation within a world
  # kept, at set 2's point (20 cases of 15); against SINS it isolates learning across worlds (D136)
  sins_forget: {kind: sins, sins: {library_across_worlds: false, max_cases: 20, max_size: 15}}

# SINS, section 2.4 (docs/decisions.md explains every choice)
sins:
  # maximum number of cases (the paper's max-cases)
  max_cases: 20
  # maximum associations per case, l_C (max-size)
  max_size: 15
  # steps per control interval, T (control-interval); also used by the random system
  control_interval: 4
  # explore_schemas: importance of avoiding collisions
  alpha: 0.5
  # explore_schemas: importance of moving
  beta: 1.0
  # reinforce_schemas learning rate (lambda)
  lam: 0.9
  # rho's velocity term: text = beta*(1 - v/v_max), literal = beta*v/v_max (D8)
  rho_velocity: text
  # reinforce weights: printed = lambda/(case position + 1), recency = lambda/(age + 1) (D10)
  reinforce_weights: printed
  # reinforce alignment: printed = case position p_best with E(0) as printed; next = p_best+1 with E(0) (D11)
  reinforce_align: printed
  # a good outcome: no virtual collision and net speed >= good_motion * max_step (D13; chosen by the
  # ablation on calibration worlds, docs/ablation-defaults.md)
  good_motion: 0.7
  # false freezes the library: retrieve and adapt, never learn
  learning: true
  # ablation switches: false skips explore_schemas after a bad outcome / extend_case after a good one
  explore: true
  extend: true
  # explore_schemas' random value: full = uniform over the allowed range; case = uniform between the
  # case's own min and max of that output, as the paper prints random(min C_output_k, max C_output_k) (D29)
  explore_range: full
  # uses of a case before a poor match can create a new case (the literal formula: 1, D30)
  create_min_uses: 1
  # once the library is full: none = never create again; least_used = a poor match replaces the least
  # used case (D31)
  replacement: none
  # create_case's test: previous = the best SM against mean + std of the case's previous matches (D12);
  # updated = of its matches with this one in them, as Table 1's order reads (retrieval updates them first; D135)
  create_against: previous
  # what create_case puts in a new case: one = one association, C(0) = E(0) (D12); history = "the sequence of
  # associations in the current environmental representation" copied, oldest first (D141; memory=flat only)
  create_copies: one
  # true: one case library lives across a sequence's worlds (D14); false: every world starts from the first
  # library (empty, or initial_cases) and adapts within the world only (the learner that forgets, system sins_forget)
  library_across_worlds: true
  # false: the environment history is emptied at each world's start (D7, D14); true: it goes on from the
  # previous world's last associations
  history_across_worlds: false
  # start from a saved library (Parquet), or null for an empty one
  initial_cases: null
  # the system whose parameters SINS starts each world with
  initial_system: staticH
  # incremental (fast, identical results) or exhaustive similarity computation
  retrieval: incremental
  # save the case library at the end of each replication
  save_cases: true
  # the paper's future work (section 4). Which match adapts the schemas: similar = the most similar, as in
  # the paper; goal = among the matches the poor-match criterion accepts, the one whose next situation is
  # nearest goal_target (D90)
  selection: similar
  # the desired situation of selection=goal, one value per perceived input in [0, 1]: obstacle density,
  # absolute motion, relative motion, motion towards the goal (open space, full steps, straight at the goal; D90)
  goal_target: [0.0, 1.0, 1.0, 1.0]
  # the case memory: flat = every case scanned, as in the paper; indexed = leaves of cases pruned by a
  # lower bound of SM, the same case retrieved, for libraries of up to 1,000 cases (D91); approximate = only
  # the matches at the case positions nearest E(0), not exact (D94); columnar = the flat scan laid out
  # position by position for SIMD, the same case retrieved (D97)
  memory: flat
  # memory=approximate: the leaves of the tree of case positions a search reads at most, nearest E(0) first;
  # fewer are faster and retrieve another case more often (D94)
  memory_leaves: 32

# Learning Momentum, a peer of SINS: MissionLab 7.0's default strategy (sins_cli/kernels/momentum.py, D45)
lm:
  # steps between two adaptations (HISTORY_INTERVAL)
  interval: 10
  # steps in the ring buffers (WINDOW_SIZE)
  window: 5
  # NO_MOVEMENT below this mean motion per step / max_step (MissionLab's 0.02 per cycle)
  no_movement: 0.02
  # PROGRESS above this mean motion towards the goal / mean motion
  progress: 0.025
  # NO_PROGRESS_WITH_OBSTACLES from this mean count of obstacles pushing the robot
  obstacles: 1.5
  # the parameters at a world's start
  start: {obstacle_gain: 1.0, goal_gain: 1.0, noise_gain: 0.0, noise_persistence: 10}
  # bounds after each change, MissionLab's; each is also kept inside params.* (so noise_gain <= 2.0 here)
  bounds: {obstacle_gain: [0.0, 5.0], goal_gain: [0.5, 2.0], noise_gain: [0.01, 5.0], noise_persistence: [1, 15]}
  # the adjustment table: each parameter's change [lo, hi] in each situation
  table:
    no_movement: {obstacle_gain: [-0.1, 0.0], goal_gain: [-0.1, 0.0], noise_gain: [0.1, 0.5], noise_persistence: [0, 1]}
    progress: {obstacle_gain: [-0.1, 0.0], goal_gain: [0.5, 1.0], noise_gain: [-0.1, 0.0], noise_persistence: [-1, 0]}
    no_progress_obstacles: {obstacle_gain: [0.1, 0.5], goal_gain: [-0.1, 0.0], noise_gain: [0.0, 0.5],
                            noise_persistence: [0, 1]}
    no_progress_open: {obstacle_gain: [-0.1, 0.0], goal_gain: [0.0, 0.3], noise_gain: [-0.2, 0.0],
                       noise_persistence: [-1, 0]}

# A contextual bandit, a peer of SINS: Thompson sampling over parameter vectors (sins_cli/kernels/bandit.py, D46).
# Its control interval is sins.control_interval and its outcome SINS's (sins.good_motion).
bandit:
  # bins of each perceived input: 3 -> 81 contexts (plus one for a world's start)
  bins: 3
  # arms: these static systems' parameters ...
  arms: [static15, static50, staticH]
  # ... and every parameter at each of these fractions of its allowed range, crossed (16 more arms)
  grid: [0.25, 0.75]
  # Beta(prior, prior) for every arm in every context
  prior: 1.0

# the random system (section 3, D20)
random:
  # new parameters every this many control intervals (1: every interval, as D20 reads the paper); 0: once per
  # world, at its start
  redraw_every: 1

# a policy as a system (system=policy): a callable from the observation (the four perceived inputs, then
# the four parameters) to the action (the next four parameters), every control interval (README, "Your own
# navigator")
policy:
  # module:function, an importable callable
  target: null
  # the static system whose parameters each world starts with (SINS's start)
  start: staticH

# the settings of the systems installed packages register (entry points sins.systems), by system name
plugins: {}

# how the tables average the estimators (section 3.1)
estimators:
  # actual/optimal distance averaged over the solved worlds (solved) or over all worlds like the
  # distance (all); the paper's tables give distance / ratio = 40.6-40.8 in every column (D32)
  ratio_over: all
  # the BARN score of worlds with a reference path (a suite's reference_length, or the true shortest path):
  # success x OT / clip(AT, barn_k x OT, 8 x OT), OT the reference at full speed, AT the steps taken (D52)
  barn_k: 2.0
  # a virtual collision fails the world in the BARN score, as a collision ends a BARN trial
  barn_collision_fails: true

# how the claims' verdicts are decided (D56)
claims:
  # the interval that decides: auto = the rule of D56 on the measured false-difference rates of the
  # percentile bootstrap, BCa and Student's t; or name one of percentile, bca, t
  interval: auto

report:
  # the figures' files: png always (the report shows it and its HTML embeds it); add svg for a
  # vector copy beside each one (report.formats=[png,svg]), at about as much time again (D87)
  formats: [png]

# per-step traces (position and parameters) for these world indices, as Parquet
trace:
  worlds: []
