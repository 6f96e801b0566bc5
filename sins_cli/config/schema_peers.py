"""The schema's sections of SINS's peers and of a policy (``sins_cli.config.schema`` holds the rest)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Dict, List, Optional  # noqa: F401  (the fields' types, read by Hydra)

from sins_cli.config.fields import MAX_CONTROL_INTERVAL, key, part


@dataclass
class MomentumChange:
    """One row of Learning Momentum's adjustment table: each parameter's change [lo, hi] in one situation."""

    obstacle_gain: List[float] = key("the obstacle gain's change, uniform in [lo, hi]", kind="range", floor=-5.0)
    goal_gain: List[float] = key("the goal gain's change, uniform in [lo, hi]", kind="range", floor=-5.0)
    noise_gain: List[float] = key("the noise gain's change, uniform in [lo, hi]", kind="range", floor=-5.0)
    noise_persistence: List[float] = key("the persistence's change, a random integer in [round(lo), round(hi)] "
                                         "[steps]", kind="range", floor=-15.0)


@dataclass
class MomentumTable:
    """Learning Momentum's adjustment table (MissionLab's default strategy), one row per situation (D45)."""

    no_movement: MomentumChange = part(MomentumChange, "NO_MOVEMENT: the robot hardly moves")
    progress: MomentumChange = part(MomentumChange, "PROGRESS: it moves towards the goal")
    no_progress_obstacles: MomentumChange = part(MomentumChange, "NO_PROGRESS_WITH_OBSTACLES: it moves, not "
                                                 "towards the goal, among obstacles")
    no_progress_open: MomentumChange = part(MomentumChange, "NO_PROGRESS_WITHOUT_OBSTACLES: it moves, not "
                                            "towards the goal, in the open")


@dataclass
class MomentumStart:
    """Learning Momentum's parameters at a world's start."""

    obstacle_gain: float = key("the obstacle gain at a world's start", lo=0.0)
    goal_gain: float = key("the goal gain at a world's start", lo=0.0)
    noise_gain: float = key("the noise gain at a world's start", lo=0.0)
    noise_persistence: float = key("the noise persistence at a world's start [steps]", lo=1.0)


@dataclass
class MomentumBounds:
    """Learning Momentum's bounds on each parameter after a change; each is also kept inside ``params.*``."""

    obstacle_gain: List[float] = key("the obstacle gain's bounds; its min is also at least goal gain + noise "
                                     "gain", kind="range", floor=0)
    goal_gain: List[float] = key("the goal gain's bounds", kind="range", floor=0)
    noise_gain: List[float] = key("the noise gain's bounds", kind="range", floor=0)
    noise_persistence: List[float] = key("the noise persistence's bounds [steps]", kind="range", floor=1)


@dataclass
class MomentumSettings:
    """Learning Momentum, a peer of SINS (Clark, Arkin & Ram 1992, as MissionLab 7.0 implements it; D45)."""

    interval: int = key("steps between two adaptations (MissionLab's HISTORY_INTERVAL)", lo=1,
                        hi=MAX_CONTROL_INTERVAL)
    window: int = key("steps in the ring buffers the situation is read from (WINDOW_SIZE)", lo=2,
                      hi=MAX_CONTROL_INTERVAL)
    no_movement: float = key("NO_MOVEMENT below this mean motion per step, as a fraction of max_step", lo=0.0,
                             hi=1.0)
    progress: float = key("PROGRESS above this ratio of mean motion towards the goal to mean motion", lo=-1.0,
                          hi=1.0)
    obstacles: float = key("NO_PROGRESS_WITH_OBSTACLES from this mean count of obstacles whose repulsion is "
                           "non-zero (each slot adds up the steps since the last adaptation)", lo=0.0)
    start: MomentumStart = part(MomentumStart, "the parameters at a world's start")
    bounds: MomentumBounds = part(MomentumBounds, "the bounds after each change")
    table: MomentumTable = part(MomentumTable, "the adjustment table")


@dataclass
class BanditSettings:
    """A contextual bandit, a peer of SINS: Thompson sampling over fixed parameter vectors (D46)."""

    bins: int = key("bins of each of the four perceived inputs (section 2.4.1): bins**4 contexts, plus one for a "
                    "world's start", lo=1, hi=10)
    arms: List[str] = key("static systems whose parameters are arms", what="a list of system names",
                          item={"kind": "name"})
    grid: List[float] = key("more arms: every parameter at each of these fractions of its allowed range, crossed "
                            "(2 values -> 16 arms)", what="a list of fractions", item={"lo": 0.0, "hi": 1.0})
    prior: float = key("alpha and beta of every arm's Beta prior in every context", gt=0.0, hi=1000.0)


@dataclass
class PolicySettings:
    """A policy as a system (``system=policy``): a callable from the observation (the four perceived inputs,
    then the four parameters) to the action (the next four parameters), called every control interval."""

    target: Optional[str] = key("the policy, module:function (an importable callable), or null", None)
    start: str = key("the static system whose parameters each world starts with", kind="name")
