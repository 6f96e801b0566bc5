"""The configuration's structure: one typed, documented field per key (Hydra Structured Configs).

``SinsConfig`` and its parts are the single source of each key's type, range and meaning;
the values live in ``conf/*.yaml`` (a group option or an experiment sets them), so the
fields carry no default of their own (``MISSING``) unless a key may be left out.
``checks.py`` checks a composed config against these fields; the README's configuration
reference is generated from them (``reference.py``). The root is registered in Hydra's
ConfigStore as ``sins_schema``.

Each field is written with ``key(doc, ...)``: a one-line doc (the paper's section where the
key is from the paper), and its range (``lo``/``hi`` inclusive, ``gt`` exclusive), its
``choices``, or what kind of string it is (``name``, ``path``, ``address``); a ``params``
range is ``kind="range"`` with the ``floor`` its min may not go under.
"""

from __future__ import annotations

from dataclasses import MISSING as _NO_DEFAULT
from dataclasses import dataclass, field, fields
from typing import Any, Dict, List, Optional

from omegaconf import MISSING

from sins_cli.config.fields import (CLUTTER_MAX, GRID_KEYS, MAX_ATTEMPTS, MAX_CASES, MAX_CONTROL_INTERVAL,  # noqa: F401
                                    MAX_REPLICATIONS, MAX_STEPS, MAX_WORKERS, MAX_WORLDS, MIN_DIRECTIONS, key, part)
from sins_cli.config.schema_peers import (BanditSettings, MomentumBounds, MomentumChange,  # noqa: F401
                                         MomentumSettings, MomentumStart, MomentumTable, PolicySettings)
from sins_cli.model.world import MAX_OBSTACLES  # noqa: F401 - obstacles any world may have (D42)

GROUPS = ("world", "robot", "system", "experiment", "executor", "robustness", "beyond")


@dataclass
class ParamsConfig:
    """Allowed range [min, max] of each motor-schema parameter (section 2.2); SINS's outputs are
    normalised by it."""

    obstacle_gain: List[float] = key("range of AVOID-STATIC-OBSTACLE's gain (section 2.2); 0.2 since the "
                                     "calibration: staticH's pressing robot (D19)", kind="range", floor=0)
    goal_gain: List[float] = key("range of MOVE-TO-GOAL's gain (section 2.2)", kind="range", floor=0)
    noise_gain: List[float] = key("range of NOISE's gain (section 2.2)", kind="range", floor=0)
    noise_persistence: List[float] = key("range of NOISE's persistence [steps] (section 2.2)", kind="range",
                                         floor=1)


# the four schema parameters, as the fields above (tests/test_config.py: the kernels' order, model.names)
PARAM_NAMES = tuple(f.name for f in fields(ParamsConfig))


@dataclass
class SystemSpec:
    """One navigation system: ``static`` (fixed parameters), ``random`` or ``sins`` (section 3.1), or a peer of
    SINS: ``lm`` (Learning Momentum, ``lm.*``) or ``bandit`` (a contextual bandit, ``bandit.*``)."""

    kind: str = key("the system kind: static, random, sins, lm, bandit, policy, or a kind an installed package "
                    "registers (entry points sins.systems; `sins systems` lists them)")
    obstacle_gain: Optional[float] = key("a static system's obstacle gain", None)
    goal_gain: Optional[float] = key("a static system's goal gain", None)
    noise_gain: Optional[float] = key("a static system's noise gain", None)
    noise_persistence: Optional[float] = key("a static system's noise persistence [steps]", None)
    sins: Optional[Dict[str, Any]] = key("a SINS variant's own sins.* settings, which win over the shared ones",
                                         None)
    bandit: Optional[Dict[str, Any]] = key("a bandit variant's own bandit.* settings, which win over the shared "
                                           "ones", None)
    lm: Optional[Dict[str, Any]] = key("a Learning Momentum variant's own lm.* settings (e.g. its start), which win "
                                       "over the shared ones", None)


@dataclass
class SinsSettings:
    """SINS, section 2.4 (docs/decisions.md explains every choice)."""

    max_cases: int = key("maximum number of cases (the paper's max-cases, section 2.4)", lo=1, hi=MAX_CASES)
    max_size: int = key("maximum associations per case, l_C (max-size, section 2.4)", lo=1, hi=MAX_CASES)
    control_interval: int = key("steps per control interval, T (control-interval, section 2.4); also used "
                                "by the random system", lo=1, hi=MAX_CONTROL_INTERVAL)
    alpha: float = key("explore_schemas: importance of avoiding collisions (alpha, section 2.4)", lo=0.0)
    beta: float = key("explore_schemas: importance of moving (beta, section 2.4)", lo=0.0)
    lam: float = key("reinforce_schemas' learning rate (lambda, section 2.4)", lo=0.0, hi=1.0)
    rho_velocity: str = key("rho's velocity term: text = beta*(1 - v/v_max), literal = beta*v/v_max (D8)",
                            choices=("text", "literal"))
    reinforce_weights: str = key("reinforce weights: printed = lambda/(case position + 1), recency = "
                                 "lambda/(age + 1) (D10)", choices=("printed", "recency"))
    reinforce_align: str = key("reinforce alignment: printed = case position p_best with E(0) as printed; "
                               "next = p_best+1 with E(0) (D11)", choices=("next", "printed"))
    good_motion: float = key("a good outcome: no virtual collision and a net speed >= good_motion * max_step "
                             "(D13; docs/ablation-defaults.md)", lo=0.0, hi=1.0)
    learning: bool = key("false freezes the case library: retrieve and adapt, never learn")
    explore: bool = key("false skips explore_schemas after a bad outcome (an ablation switch)")
    extend: bool = key("false skips extend_case after a good outcome (an ablation switch)")
    explore_range: str = key("explore_schemas' random value: full = uniform over the allowed range; case = "
                             "between the case's own min and max of that output (D29)", choices=("case", "full"))
    create_min_uses: int = key("uses of a case before a poor match can create a new case (D30)", lo=1,
                               hi=MAX_STEPS)
    replacement: str = key("once the library is full: none = never create again; least_used = a poor match "
                           "replaces the least used case (D31)", choices=("none", "least_used"))
    create_against: str = key("create_case's test compares the best SM with mean + std of the case's previous "
                              "matches (previous, D12) or of its matches with this one in them (updated: Table 1's "
                              "order, retrieval updates them first; D135)", choices=("previous", "updated"))
    create_copies: str = key("what create_case puts in a new case: one = one association, C(0) = E(0) (D12); "
                             "history = the whole environment history, oldest first (D141; memory=flat only)",
                             choices=("one", "history"))
    library_across_worlds: bool = key("true: one case library lives across a sequence's worlds (D14); false: "
                                      "each world starts from the first library (empty, or sins.initial_cases), "
                                      "adaptation within a world kept (the learner that forgets)")
    history_across_worlds: bool = key("false: the environment history is emptied at each world's start (D7, D14); "
                                      "true: it goes on from the previous world's last associations")
    initial_cases: Optional[str] = key("start from a saved case library (Parquet), or null for an empty one",
                                       kind="path")
    initial_system: str = key("the static system whose parameters SINS starts each world with", kind="name")
    retrieval: str = key("incremental (fast, identical results) or exhaustive similarity computation",
                         choices=("incremental", "exhaustive"))
    save_cases: bool = key("save the case library at the end of each replication")
    selection: str = key("similar = the most similar match adapts the schemas (2.4.2); goal = among the accepted "
                         "matches, the one predicting the situation nearest goal_target (section 4, D90)",
                         choices=("similar", "goal"))
    goal_target: List[float] = key("selection=goal's desired situation: obstacle density, absolute motion, relative "
                                   "motion, motion towards the goal (D90)", what="a list of the four inputs",
                                   item={"lo": 0.0, "hi": 1.0}, length=4)
    memory: str = key("flat = every case scanned (2.4.2); indexed = leaves of cases pruned by a lower bound of "
                      "SM, the same case retrieved (section 4, D91); approximate = only the matches at the "
                      "positions nearest E(0), not exact (D94); columnar = the flat scan laid out position by "
                      "position in float32, the matches it cannot rule out computed exactly, the same case "
                      "retrieved (D97, D99, D100)", choices=("flat", "indexed", "approximate", "columnar"))
    memory_leaves: int = key("memory=approximate: the leaves of the tree of case positions a search reads at most, "
                             "nearest E(0) first; fewer are faster and retrieve another case more often (D94)",
                             lo=1, hi=100000)


@dataclass
class RandomSettings:
    """The random system (section 3, D20)."""

    redraw_every: int = key("the random system draws new parameters every this many control intervals (1: every "
                            "interval, D20); 0: once per world, at its start", lo=0, hi=MAX_STEPS)


@dataclass
class EstimatorsConfig:
    """How the tables average the estimators (section 3.1)."""

    ratio_over: str = key("actual/optimal distance averaged over all worlds like the distance, or over the "
                          "solved ones (D32)", choices=("solved", "all"))
    barn_k: float = key("the BARN score's k: a world's time is clipped to [k, 8] x its optimal time (BARN's k was 4 "
                        "until 2024 and is 2 since; D52)", gt=0.0, hi=8.0)
    barn_collision_fails: bool = key("a world with a virtual collision scores 0 in the BARN score, as a collision "
                                     "ends a BARN trial (D52)")


@dataclass
class ClaimsConfig:
    """How the claims' verdicts are decided (sections 3.2-3.4, D56)."""

    interval: str = key("the interval that decides every claim's verdict: auto = D56's rule on the measured "
                        "false-difference rates; percentile, bca or t names one", choices=("auto", "percentile", "bca", "t"))


@dataclass
class ReportConfig:
    """How a report writes its figures (D87)."""

    formats: List[str] = key("the figures' files: png (the report shows and embeds it, always listed) and svg "
                             "beside it when listed", what="a list of formats (png, svg)", nonempty=True,
                             item={"choices": ("png", "svg")})


@dataclass
class RobustnessConfig:
    """The robustness grid (``sins robustness``): the paper's sets under other root seeds and, one at a
    time, the other readings of what the paper leaves open (``conf/robustness/``)."""

    seeds: List[int] = key("root seeds the paper's sets run under (the report's own seed among them is its "
                           "baseline)", what="a list of root seeds", item={"lo": 0})
    readings: Dict[str, List[str]] = key("open readings: name -> the overrides of that reading, each run alone "
                                         "from the defaults on the report's seed", what="a mapping of reading "
                                         "name -> list of overrides", any_keys=True,
                                         item={"what": "a list of overrides", "nonempty": True,
                                               "item": {"scalar": True}})
    conditions: Optional[List[str]] = key("the conditions to run (seed-<S> for a root seed, or a reading's "
                                          "name); null runs every one", what="a list of condition names",
                                          item={"kind": "name"})
    peers: bool = key("true also runs the peers experiments (SINS+, SINS, Learning Momentum, the bandits) under "
                      "every other root seed")


@dataclass
class BeyondSearch:
    """The static-best search of the beyond stage: random points, local refinement, a final selection, all on
    training worlds (docs/beyond.md)."""

    points: int = key("random points drawn uniformly in params.* (persistence an integer), beside the calibrated "
                      "static15 and static50", lo=0, hi=MAX_WORLDS)
    refine_rounds: int = key("rounds of local refinement around the best point so far", lo=0, hi=MAX_CASES)
    refine_points: int = key("Gaussian perturbations of the best point per refinement round", lo=1, hi=MAX_WORLDS)
    refine_sd: float = key("a perturbation's standard deviation, as a fraction of each parameter's range", gt=0.0,
                           hi=1.0)
    worlds: int = key("training worlds per clutter on which every point is evaluated", lo=1, hi=MAX_WORLDS)
    finalists: int = key("the best points re-evaluated on the selection worlds", lo=1, hi=MAX_WORLDS)
    select_worlds: int = key("fresh training worlds of the final selection (the lowest objective wins)", lo=1,
                             hi=MAX_WORLDS)
    seed: int = key("root of the search's own random stream", lo=0)
    workers: int = key("processes of the search (1 leaves the other cores free; changes no result)", lo=1,
                       hi=MAX_WORKERS)


@dataclass
class BeyondBootstrap:
    """The bootstrap of the beyond report's comparisons."""

    resamples: int = key("bootstrap resamples of every comparison", lo=1, hi=MAX_WORLDS)
    seed: int = key("root seed of the bootstrap's resampling", lo=0)


@dataclass
class BeyondConfig:
    """The beyond stage's own settings (``sins beyond``, docs/beyond.md; ``conf/beyond/``): the static-best
    search, the bootstrap and the parts to run. They change no task of any stage."""

    search: BeyondSearch = part(BeyondSearch, "the static-best search")
    bootstrap: BeyondBootstrap = part(BeyondBootstrap, "the bootstrap of the report")
    parts: List[str] = key("the parts to run (beyond_main's own runs and the report always run)",
                           what="a list of parts",
                           item={"choices": ("shortest", "static_best", "transfer", "ablations", "unseen")})


@dataclass
class TraceConfig:
    """Per-step traces (position and parameters), stored as Parquet."""

    worlds: List[int] = key("world indices whose per-step trace is stored (set1: [0, 199])",
                            what="a list of world indices", item={"lo": 0})


@dataclass
class WorldConfig:
    """Random worlds, section 3.1 (calibrated: docs/calibration.md)."""

    clutter: float = key("clutter of single runs (0.15 and 0.5 in the paper, section 3.1)", lo=0.0,
                         hi=CLUTTER_MAX)
    clutter_definition: str = key("how clutter becomes covered area: occupied_over_free (c/(1+c)) or "
                                  "occupied_over_total (D16)", choices=("occupied_over_free", "occupied_over_total"))
    width: float = key("world width [u] (section 3.1)", gt=0.0)
    height: float = key("world height [u] (section 3.1)", gt=0.0)
    start_goal_distance: float = key("Euclidean start-goal distance [u] (the paper's numbers imply about 40)",
                                     gt=0.0)
    border: float = key("start and goal keep at least this distance from the world's edge [u]", lo=0.0)
    start_goal_clearance: float = key("obstacle surfaces keep at least this distance from start and goal [u]",
                                      lo=0.0)
    radius_min: float = key("smallest obstacle radius [u] (section 3.1)", gt=0.0)
    radius_max: float = key("largest obstacle radius [u] (section 3.1)", gt=0.0)
    allow_overlap: bool = key("may obstacles overlap (MissionLab's builder allows it)")
    max_attempts: int = key("failed placements before the generator gives up and records the clutter reached",
                            lo=1, hi=MAX_ATTEMPTS)
    shortest_path: bool = key("add the columns shortest_distance (the true shortest collision-free path, "
                              "sins_cli/kernels/shortest.py) and actual_shortest_ratio; false leaves them NaN")
    shortest_max_obstacles: int = key("with shortest_path, a world of more obstacles is refused before the run (the "
                                      "shortest path's time grows as n^3, its worst-case memory as n^2; D42)",
                                      lo=0, hi=MAX_OBSTACLES)
    file: Optional[str] = key("a world file (sins-world JSON) to use instead of random worlds", kind="path")
    suite: Optional[str] = key("a world suite run as one sequence instead of random worlds: a directory of world "
                               "files, a glob, or a text file listing them", kind="path")
    suite_order: str = key("name: a suite's files in name order; shuffle: a new seeded order per replication",
                           choices=("name", "shuffle"))


@dataclass
class RobotConfig:
    """The robot and its motor schemas, section 2.2 (calibrated: docs/calibration.md)."""

    max_step: float = key("maximum step per time step [u] (section 2.2)", gt=0.0)
    safety_margin: float = key("virtual collision and 'infinite' repulsion within radius + safety_margin [u] "
                               "(section 2.2)", lo=0.0)
    collision_distance: Optional[float] = key("a virtual collision is counted within radius + this [u]; null = "
                                              "the safety margin (D28)", lo=0.0)
    sphere_of_influence: float = key("AVOID-STATIC-OBSTACLE's sphere of influence beyond the margin [u] "
                                     "(section 2.2)", gt=0.0)
    goal_radius: float = key("the goal is reached within this distance [u]", gt=0.0)
    sensor_range: float = key("obstacles whose surface is within this range are sensed (Obstacle-Density, "
                              "section 2.4) [u]", lo=0.0)
    density_norm: float = key("obstacles sensed at once that count as density 1 (section 2.4)", gt=0.0)


@dataclass
class SystemChoice:
    """The ``system=`` choice of single runs; its parameters are under ``systems.<name>``."""

    name: str = key("the system of single runs (static15, static50, staticH, random, sins, lm, bandit, ...)",
                    kind="name")


@dataclass
class Segment:
    """A run of worlds of one clutter within a sequence."""

    clutter: float = key("requested clutter of these worlds (section 3.1)", lo=0.0, hi=CLUTTER_MAX)
    worlds: int = key("how many worlds", lo=1, hi=MAX_WORLDS)


@dataclass
class ExperimentConfig:
    """An experiment (``conf/experiment/*.yaml``): sequences of worlds, systems and a SINS grid (section 3)."""

    name: str = key("the experiment's name (its results directory)", kind="name")
    sequences: Dict[str, List[Segment]] = key("world sequences: label -> list of segments {clutter, worlds}",
                                              what="a mapping of sequence label -> segments",
                                              item={"what": "a list of {clutter, worlds} segments",
                                                    "nonempty": True})
    systems: List[str] = key("systems run on every sequence; 'selected' is the system= choice",
                             what="a list of system names", item={"kind": "name"})
    sins_grid: Dict[str, List[Any]] = key("SINS grid: key -> list of values, crossed; empty runs the sins "
                                          "settings as they are", what="a mapping of key -> list of values",
                                          any_keys=True, item={"what": "a list of values", "nonempty": True,
                                                               "item": {"scalar": True}})
    world_stream: Optional[str] = key("label of the world seed stream (null: the experiment's name)", kind="path")
    stages: List[str] = key("other experiments run in order (used by experiment=paper)",
                            what="a list of experiment names", item={"kind": "name"})
    report: str = key("the report a run of this experiment writes: paper (the paper's tables, figures and claims) or "
                      "peers (SINS against its peers)", "paper", choices=("paper", "peers"))


@dataclass
class ExecutorConfig:
    """Where tasks run: ``serial``, ``local`` (a process pool) or ``dask``."""

    name: str = key("serial, local or dask", choices=("serial", "local", "dask"))
    workers: int = key("worker processes; 0 means all cores", lo=0, hi=MAX_WORKERS)
    address: Optional[str] = key("a running dask scheduler (tcp://host:8786), or null for a LocalCluster",
                                 kind="address")
    timeout: float = key("seconds a dask scheduler at executor.address has to complete dask's handshake",
                         gt=0.0, hi=3600.0)


@dataclass
class SinsConfig:
    """The whole configuration (``conf/config.yaml`` and its groups)."""

    seed: int = key("root seed; every world, system stream and replication is spawned from it", lo=0)
    worlds: int = key("worlds per clutter segment of a sequence (the paper: 200, section 3.1)", lo=1,
                      hi=MAX_WORLDS)
    replications: int = key("independent replications per grid point (single: 1; the paper ran one)", lo=1,
                            hi=MAX_REPLICATIONS)
    max_steps: int = key("a world ends at the goal or after this many steps (the paper: 1000)", lo=1,
                         hi=MAX_STEPS)
    results_dir: str = key("where the Parquet results go (relative to the current directory)", kind="path")
    reports_dir: str = key("where reports go", kind="path")
    overwrite: bool = key("recompute tasks even when the manifest says they are done")
    quiet: bool = key("print plain log lines instead of progress bars")
    force: bool = key("run even when the results would not fit the free space of results_dir's disk")
    wait_for_lock: bool = key("a run on a results_dir another run holds waits for it (else it stops with one line)")
    params: ParamsConfig = part(ParamsConfig, "allowed range [min, max] of each schema parameter (section 2.2)")
    systems: Dict[str, SystemSpec] = key("the systems by name: static15, static50, staticH (calibrated, "
                                         "docs/calibration.md), random, sins, and the peers lm and bandit",
                                         what="a mapping of system "
                                         "name -> {kind, ...}", item={"system": True})
    sins: SinsSettings = part(SinsSettings, "SINS, section 2.4")
    lm: MomentumSettings = part(MomentumSettings, "Learning Momentum, a peer of SINS (D45)")
    bandit: BanditSettings = part(BanditSettings, "a contextual bandit, a peer of SINS (D46)")
    policy: PolicySettings = part(PolicySettings, "a policy as a system (system=policy)")
    random: RandomSettings = part(RandomSettings, "the random system (D20)")
    plugins: Dict[str, Any] = key("the settings of the systems installed packages register, by system name "
                                  "(plugins.<name>.<key>; README, \"Your own navigator\")", what="a mapping")
    estimators: EstimatorsConfig = part(EstimatorsConfig, "how the tables average the estimators")
    claims: ClaimsConfig = part(ClaimsConfig, "how the claims are decided")
    report: ReportConfig = part(ReportConfig, "how a report writes its figures")
    robustness: RobustnessConfig = part(RobustnessConfig, "the robustness grid")
    beyond: BeyondConfig = part(BeyondConfig, "the beyond stage's own settings")
    trace: TraceConfig = part(TraceConfig, "per-step traces")
    world: WorldConfig = part(WorldConfig, "random worlds, section 3.1")
    robot: RobotConfig = part(RobotConfig, "the robot, section 2.2")
    system: SystemChoice = part(SystemChoice, "the system of single runs")
    experiment: ExperimentConfig = part(ExperimentConfig, "the experiment")
    executor: ExecutorConfig = part(ExecutorConfig, "the executor")


def required(f) -> bool:
    """Whether a field must be present (it has no default of its own)."""
    return f.default is MISSING or f.default_factory is not _NO_DEFAULT


def register() -> None:
    """Register the schema in Hydra's ConfigStore as ``sins_schema`` (idempotent)."""
    from hydra.core.config_store import ConfigStore

    ConfigStore.instance().store(name="sins_schema", node=SinsConfig)
