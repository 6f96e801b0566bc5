"""The domain's names, each defined once: the schema parameters (section 2.2), the
association's values (section 2.4.1), and the config words for the kernels'
switches (section 3, ``docs/decisions.md``)."""

from sins_cli.kernels import codes as _L

# the four schema parameters, in the kernels' order (section 2.2)
PARAM_NAMES = ("obstacle_gain", "goal_gain", "noise_gain", "noise_persistence")
# the four inputs of an association (section 2.4.1, D7)
INPUT_NAMES = ("obstacle_density", "absolute_motion", "relative_motion", "motion_towards_goal")
# Learning Momentum's situations, in the order its rule tests them (kernels.momentum, D45)
LM_SITUATIONS = ("no_movement", "progress", "no_progress_obstacles", "no_progress_open")
# an association's eight values: the inputs, then the outputs (the parameters, normalised)
VALUE_NAMES = INPUT_NAMES + PARAM_NAMES

# config word -> kernel code (the system kinds are sins_cli.model.kinds' registry)
RHO_CHOICES = {"text": _L.RHO_TEXT, "literal": _L.RHO_LITERAL}                       # sins.rho_velocity (D8)
WEIGHT_CHOICES = {"printed": _L.WEIGHTS_PRINTED, "recency": _L.WEIGHTS_RECENCY}      # sins.reinforce_weights (D10)
ALIGN_CHOICES = {"next": _L.ALIGN_NEXT, "printed": _L.ALIGN_PRINTED}                 # sins.reinforce_align (D11)
RETRIEVAL_MODES = {"incremental": True, "exhaustive": False}                          # sins.retrieval (D15)
SELECTION_CHOICES = {"similar": _L.SELECT_SIMILAR, "goal": _L.SELECT_GOAL}          # sins.selection (D90)
MEMORY_CHOICES = {"flat": _L.MEMORY_FLAT, "indexed": _L.MEMORY_INDEXED,             # sins.memory (D91)
                  "approximate": _L.MEMORY_APPROXIMATE, "columnar": _L.MEMORY_COLUMNAR}  # (D94, D97)
# the paper's future work (section 4): its keys, and the words that are the paper's own SINS; at those the keys
# change no row and stay out of every config hash (D92)
FUTURE_WORK_KEYS = ("selection", "goal_target", "memory", "memory_leaves")
PAPER_READINGS = {"selection": "similar", "memory": "flat"}
# readings of what the paper leaves open added after its results were stored, at the reading every stored hash
# ran: a setting at this value stays out of every hash (sins.* and random.*), and a system entry that pins one
# of the sins.* ones is only in its own hash (D135-D137, D141)
LATER_READINGS = {"sins": {"create_against": "previous", "create_copies": "one", "library_across_worlds": True,
                           "history_across_worlds": False},
                  "random": {"redraw_every": 1}}
# the robot's perception as every stored hash holds it: a kind that never reads it hashes these values
# (``kinds.Kind.perceives``), so a reading of the perception reruns no static, random or LM task
UNREAD_PERCEPTION = {"sensor_range": 5.0, "density_norm": 5.0}
# sins.goal_target when a settings dict has none: open space, full steps, straight at the goal (INPUT_NAMES' order)
GOAL_TARGET = (0.0, 1.0, 1.0, 1.0)
# sins.memory_leaves when a settings dict has none (read by memory=approximate only, D94)
MEMORY_LEAVES = 32
# the sins.* and random.* keys a settings dict may leave out (one written before the key was, a test's or a
# package's own) and the value each is read as then: conf/config.yaml's, written here once
# (``simulate.sins_settings``; tests/test_no_hidden_state.py holds it to the YAML and the schema)
ABSENT_READINGS = {"sins": {"explore": True, "extend": True, "explore_range": "full", "create_min_uses": 1,
                            "replacement": "none", **LATER_READINGS["sins"], **PAPER_READINGS,
                            "goal_target": GOAL_TARGET, "memory_leaves": MEMORY_LEAVES},
                   "random": dict(LATER_READINGS["random"])}


class AttrDict(dict):
    """A dict whose keys read as attributes too (world settings for ``generate_world``)."""

    __getattr__ = dict.__getitem__
