"""The named structures the control loop takes (Table 1; sections 2.2, 2.4 and 3).

Each is a one-element numpy array of a record dtype (``np.record``, aligned): numba
reads its fields by name (``cfg.max_step``), the ``.py_func`` twins read the same
names, and a call passes it as cheaply as a plain array. ``run_world``
(``sins_cli.kernels.control``) takes:

- ``SETTINGS``: the robot (section 2.2), the system (section 3) and SINS's learning
  constants and readings (section 2.4, ``docs/decisions.md``), fixed for a sequence;
- ``SCENE``: one world's rectangle, start and goal (section 3.1) [u];
- ``OUTCOME``: one world's results, written by the loop.

The obstacles travel as the tuple (obs_x, obs_y, obs_r) of float64[n] [u], and the
case library as the tuple ``LIBRARY_ARRAYS`` names (see ``sins_cli.kernels.retrieval``).
"""

import numpy as np

STATIC = 0   # the schema parameters stay fixed (static15, static50, staticH)
RANDOM = 1   # new parameters drawn uniformly from their allowed ranges each control interval
SINS = 2     # Table 1: learn, retrieve, adapt each control interval
LM = 3       # a peer: Learning Momentum's situation rule every lm.interval steps (kernels.momentum)
BANDIT = 4   # a peer: a contextual bandit's choice of a parameter vector each interval (kernels.bandit)

# the order of the library tuple run_world unpacks (``Library.arrays`` builds it)
LIBRARY_ARRAYS = ("cases", "ct", "lengths", "meta", "stats", "used", "hist", "index")
# the order of the index tuple (``library.index``) of the indexed case memory (``kernels.memory``, D91)
INDEX_ARRAYS = ("meta", "leaf_of", "members", "count", "maxlen", "lo", "hi", "order", "feat", "ranges", "columns", "near",
                "changed")
# the order of the columnar memory's tuple (``index[-3]``; ``kernels.memory_columns``, D97, D99)
COLUMN_ARRAYS = ("meta", "slot_of", "case_at", "slen", "count", "V", "todo", "least", "stamp", "scale")
# the order of the approximate memory's tuple (``index[-2]``; ``kernels.memory_tree``, D94)
NEAR_ARRAYS = ("meta", "slot_of", "key", "pts", "leaf_of", "nodes", "parent", "box", "perm", "kscr", "scr", "stack",
               "nkey", "nd", "hkey", "hval", "kcase", "kpos")
# the order of the bandit's state tuple (``kernels.bandit``), carried across a sequence's worlds
PEER_ARRAYS = ("arms", "posterior")


def record_dtype(fields: list) -> np.dtype:
    """An aligned record dtype whose elements read their fields as attributes."""
    return np.dtype((np.record, np.dtype(fields, align=True)))


SETTINGS = record_dtype([
    # the robot (section 2.2) [u]
    ("max_step", "f8"),             # the largest step [u/step]
    ("safety_margin", "f8"),        # AVOID-STATIC-OBSTACLE's infinite zone beyond the radius (D1)
    ("sphere_of_influence", "f8"),  # AVOID-STATIC-OBSTACLE's reach beyond the safety margin (D1)
    ("goal_radius", "f8"),          # the goal is reached within this distance
    ("sensor_range", "f8"),         # an obstacle is sensed when its surface is this close (D7)
    ("density_norm", "f8"),         # obstacles sensed for an Obstacle-Density of 1 (D7)
    ("collision_distance", "f8"),   # a virtual collision within radius + this (D5, D28)
    # the system (section 3)
    ("kind", "i8"),                 # STATIC, RANDOM, SINS, LM or BANDIT
    ("control_interval", "i8"),     # T [steps]
    ("max_steps", "i8"),            # a world is unsolved after this many steps
    ("tracing", "?"),               # record x, y and the four parameters at every step (a
                                    # field named "trace" would be hidden by np.record.trace)
    ("initial_params", "f8", (4,)),  # the schema parameters at a world's start (section 2.2)
    ("params_lo", "f8", (4,)),      # each parameter's allowed range: lowest ...
    ("params_hi", "f8", (4,)),      # ... and highest value
    # SINS's learning (section 2.4)
    ("learning", "?"),              # false: retrieve and adapt only, the library frozen
    ("alpha", "f8"),                # rho's weight of collisions (explore_schemas)
    ("beta", "f8"),                 # rho's weight of the velocity term (explore_schemas)
    ("lam", "f8"),                  # lambda of reinforce_schemas
    ("good_motion", "f8"),          # the good outcome's least velocity / max_step (D13)
    ("rho_velocity", "i8"),         # learning.RHO_TEXT or RHO_LITERAL (D8)
    ("reinforce_weights", "i8"),    # learning.WEIGHTS_PRINTED or WEIGHTS_RECENCY (D10)
    ("reinforce_align", "i8"),      # learning.ALIGN_NEXT or ALIGN_PRINTED (D11)
    ("incremental", "?"),           # incremental retrieval (D15); false: recompute every sum
    ("explore", "?"),               # explore_schemas after a bad outcome
    ("extend", "?"),                # extend_case after a good prediction at a case's end
    ("explore_case_range", "?"),    # explore within the case's own range of an output (D29)
    ("create_min_uses", "i8"),      # past uses a case needs before it can be a poor match (D30)
    ("replacement", "?"),           # a full library replaces its least used case (D31)
    ("create_after_update", "?"),   # create_case's test against the statistics with this match in them
    ("create_copies_history", "?"),  # create_case copies the whole environment history (D141)
    ("history_across_worlds", "?"),  # the environment history goes on from the previous world (D7, D14)
    ("random_redraw", "i8"),        # RANDOM: new parameters every k control intervals; 0: once per world (D20)
    # the paper's future work (section 4)
    ("selection", "i8"),            # selection.SELECT_SIMILAR or SELECT_GOAL (D90)
    ("goal_target", "f8", (4,)),    # the desired four inputs of SELECT_GOAL, normalised (D90)
    ("memory", "i8"),               # memory.MEMORY_FLAT, MEMORY_INDEXED (D91) or MEMORY_APPROXIMATE (D94)
    ("memory_leaves", "i8"),        # MEMORY_APPROXIMATE: the tree leaves a search reads at most (D94)
    # Learning Momentum, a peer (kernels.momentum, D45); its interval is control_interval
    ("lm_no_movement", "f8"),       # NO_MOVEMENT below this mean motion / max_step
    ("lm_progress", "f8"),          # PROGRESS above this mean motion to goal / mean motion
    ("lm_obstacles", "f8"),         # NO_PROGRESS_WITH_OBSTACLES from this mean count of affecting obstacles
    ("lm_window", "i8"),            # cycles in the ring buffers
    ("lm_change_lo", "f8", (4, 4)),  # the adjustment table: situation x parameter, lowest change ...
    ("lm_change_hi", "f8", (4, 4)),  # ... and highest
    ("lm_bound_lo", "f8", (4,)),    # each parameter's bounds under LM
    ("lm_bound_hi", "f8", (4,)),
    # the contextual bandit, a peer (kernels.bandit, D46)
    ("bandit_bins", "i8"),          # bins of each perceived input
])

SCENE = record_dtype([
    ("width", "f8"),                # the world is [0, width] x [0, height] [u]
    ("height", "f8"),
    ("start", "f8", (2,)),          # (x, y) [u]
    ("goal", "f8", (2,)),
])

OUTCOME = record_dtype([
    ("solved", "?"),                # the goal reached within max_steps
    ("steps", "i8"),
    ("distance", "f8"),             # path length [u]
    ("collisions", "i8"),           # virtual collisions, at most one per step (D5)
    ("retrievals", "i8"),           # SINS: retrieve_best_case calls
    ("created", "i8"),              # cases created (or replaced, D31)
    ("reinforced", "i8"),           # reinforce_schemas calls
    ("explored", "i8"),             # explore_schemas calls
    ("extended", "i8"),             # extend_case calls
])


def new_record(dtype: np.dtype) -> np.ndarray:
    """One zeroed record of ``dtype``, as the one-element array the kernels take."""
    return np.zeros(1, dtype)
