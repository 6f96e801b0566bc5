"""Kinds driven from Python, one control interval at a time: a user's controller (``model.plugins``) and
a policy (``system=policy policy.target=module:function``).

Both run on the stepping kernel (``kernels.stepping``: the control loop's own per-step code), over the
same worlds from the same seed stream and with the same random stream per world as any system, and give
``simulate.run_columns``' columns (SINS's counters 0), plus ``clamped``: the control intervals of the world
whose returned parameters had to be clamped into ``params.*``.
"""

from __future__ import annotations

import contextlib
import importlib
import sys
import time

import numpy as np

from sins_cli.kernels import stepping as K
from sins_cli.kernels.records import OUTCOME
from sins_cli.kernels.seeds import system_states
from sins_cli.model.kinds import kind_of
from sins_cli.model.plugins import PluginError, UserCodeCrash, guest_error, is_interrupt
from sins_cli.model.seeding import label_key
from sins_cli.model.simulate import build_kernel, param_ranges, sequence_worlds
from sins_cli.run.env import COUNTS, HIST, RNG, SUMS, TOTALS, _columns


def start_system(settings: dict) -> str:
    kind = kind_of(settings["system"]["kind"])
    return kind.controller.start if kind.controller is not None else str(settings["policy"]["start"])


def _kernel(settings: dict) -> np.ndarray:
    """The stepping kernel's record: the start system's parameters, SINS's control interval."""
    start = start_system(settings)
    if settings["systems"].get(start, {}).get("kind") != "static":
        raise PluginError(f"system {settings['system']['name']}: its start {start!r} is not a static system")
    kernel = build_kernel({**settings, "system": {"name": start, **settings["systems"][start]}})
    kernel[0].control_interval = int(settings["sins"]["control_interval"])
    return kernel


def load_target(target: str, what: str = "policy.target"):
    """``module:function`` (or ``module.function``) -> the callable; PluginError naming ``what`` if not."""
    mod, sep, attr = str(target).partition(":")
    if not sep:
        mod, _, attr = str(target).rpartition(".")
    try:
        with contextlib.redirect_stdout(sys.stderr):  # a module's words at import are not the command's output
            fn = getattr(importlib.import_module(mod), attr)
    except BaseException as exc:  # the user's module: anything its import does (raise, sys.exit, a SyntaxError)
        if is_interrupt(exc):
            raise
        if isinstance(exc, (ImportError, AttributeError, ValueError)):
            raise PluginError(f"{what}: cannot import {target!r} ({type(exc).__name__}: {exc})") from None
        raise PluginError(f"{what}: importing {target!r} {guest_error(exc)}") from None
    if not callable(fn):
        raise PluginError(f"{what}: {target!r} is not callable")
    return fn


def decider(settings: dict):
    """(decide(inputs, params, outcome) -> next params, its name): the controller with its state, or the
    policy from the observation (inputs, then parameters) to the action."""
    name = settings["system"]["name"]
    kind = kind_of(settings["system"]["kind"])
    if kind.controller is None:
        policy = load_target(settings["policy"]["target"]) if settings["policy"].get("target") else None
        if policy is None:
            raise PluginError(f"system {name}: policy.target is not set (module:function)")
        return (lambda inputs, params, outcome: policy(np.concatenate([inputs, params]))), name
    ctl = kind.controller
    section = {**ctl.settings, **(settings.get("plugins", {}).get(name) or {})}
    state = initial_state(ctl, section, name)
    return (lambda inputs, params, outcome: ctl.step(inputs, params, outcome, state)), name


def initial_state(ctl, section: dict, name: str) -> np.ndarray:
    """The controller's state at the start of a sequence: ``initial_state(settings)`` (zeros without one),
    float64[state_size]. A function that raises, or returns other than ``state_size`` finite numbers, is
    one line naming the system (the contract, ``model.plugins``)."""
    size = ctl.state_size
    if isinstance(size, bool) or not isinstance(size, int) or size < 0:
        raise PluginError(f"system {name}: its state_size must be a whole number of 0 or more, got {size!r}")
    if ctl.initial_state is None:
        return np.zeros(size)
    try:
        with contextlib.redirect_stdout(sys.stderr):
            got = ctl.initial_state(section)
    except BaseException as exc:  # the user's function: anything at all
        if is_interrupt(exc):
            raise
        raise PluginError(f"system {name}: its initial_state(settings) {guest_error(exc)}") from None
    try:
        state = np.array(got, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        shown = repr(got)
        raise PluginError(f"system {name}: its initial_state returned {type(got).__name__} "
                          f"{shown[:60] + ('...' if len(shown) > 60 else '')}, not {size} numbers") from None
    if state.ndim != 1 or state.shape[0] != size:
        raise PluginError(f"system {name}: its initial_state returned shape {state.shape}, but its state_size "
                          f"is {size} (the two must agree)")
    if not np.all(np.isfinite(state)):
        raise PluginError(f"system {name}: its initial_state returned a non-finite number ({state.tolist()[:8]})")
    return state


def _probe(settings: dict) -> None:
    """One call of the system's function on its own state, outside the timed worlds (a numba function
    compiles here): a function that cannot be called so is one line naming the system."""
    decide, name = decider(settings)
    lo, hi = param_ranges(settings)
    try:
        got = decide(np.zeros(4), (lo + hi) / 2, np.zeros(4))
    except BaseException as exc:  # the user's function: a wrong signature is a numba TypingError, or a TypeError
        if is_interrupt(exc):
            raise
        detail = guest_error(exc).removeprefix("raised ")
        if isinstance(exc, TypeError) or "TypingError" in type(exc).__name__:
            call = ("policy(observation[8])" if kind_of(settings["system"]["kind"]).controller is None
                    else "step(inputs, params, outcome, state)")
            raise PluginError(f"system {name}: its function cannot be called as {call} -> 4 parameters "
                              f"({detail})") from None
        raise PluginError(f"system {name}, a first call with zero inputs: its function raised {detail}") from None
    _checked(got, name, "a first call with zero inputs")


def check_first_world(task) -> None:
    """Before a stage writes anything: a Python-driven system runs its task's first world in this process,
    so a function that fails at once (a wrong signature, a NaN, an exception, every vector out of bounds)
    is one line and nothing is written."""
    inputs = task.inputs or {}
    from sins_cli.model.world import world_from_dict

    world = world_from_dict(inputs["world"]) if "world" in inputs else None
    run_adaptive_columns(task.settings, task.stream, task.sequence, task.segments, task.replication, task.point,
                         world_override=world, suite=inputs.get("suite"), first_only=True)


def _checked(value, name: str, where: str) -> np.ndarray:
    try:
        out = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise PluginError(f"system {name}, {where}: returned {type(value).__name__}, not 4 numbers") from None
    if out.shape != (4,):
        raise PluginError(f"system {name}, {where}: returned shape {out.shape}, not 4 parameters")
    if not np.all(np.isfinite(out)):
        raise PluginError(f"system {name}, {where}: returned a non-finite parameter ({out.tolist()})")
    return out


def run_adaptive_columns(settings: dict, experiment: str, sequence_label: str, segments: list, replication: int,
                         system_label: str, world_override=None, suite=None, first_only: bool = False) -> dict:
    """``run_columns``' columns of a Python-driven kind over one sequence (``first_only``: its first world
    alone, the check a plan makes before any task runs). Raises PluginError naming the system and world.
    A controller adapts at the end of every interval (the first runs with its start); a policy acts at
    the start of every interval, the first included, as on ``NavigationEnv``."""
    decide, name = decider(settings)
    _probe(settings)
    first = kind_of(settings["system"]["kind"]).controller is None
    return run_decided(settings, decide, name, _kernel(settings), experiment, sequence_label, segments,
                       replication, system_label, world_override, suite, first_only, decide_first=first)


def run_decided(settings: dict, decide, name: str, kernel: np.ndarray, experiment: str, sequence_label: str,
                segments: list, replication: int, system_label: str, world_override=None, suite=None,
                first_only: bool = False, decide_first: bool = False) -> dict:
    """The loop of every Python-driven system: ``decide(inputs, params, outcome) -> next params`` each
    control interval on the stepping kernel (``kernel``: its record, whose initial parameters each world
    starts from), over the sequence's worlds and random streams; returns ``run_columns``' columns and
    ``clamped``."""
    # the check before anything is written refuses the system (exit 2); later, its failure is a crash (exit 1)
    failure = PluginError if first_only else UserCodeCrash
    lo, hi = param_ranges(settings)
    bounds = np.array([lo, hi])
    initial = np.clip(kernel[0].initial_params, lo, hi)
    max_steps = int(kernel[0].max_steps)
    max_step = float(settings["robot"]["max_step"])  # (the good outcome, sums[6], uses sins.good_motion)
    packed, files = sequence_worlds(settings, experiment, sequence_label, segments, replication, world_override,
                                    suite)
    n = 1 if first_only else packed.which.shape[0]
    states = np.empty(packed.which.shape[0], dtype=np.int64)
    system_states(packed.world_seeds, label_key(system_label), states)
    outcomes = np.zeros(n, dtype=OUTCOME)
    time_ns = np.zeros(n, dtype=np.int64)
    clamped = np.zeros(n, dtype=np.int64)
    state = K.new_state(1)
    outcome = np.zeros(4)
    for i in range(n):
        where = f"world {i} of {experiment} {sequence_label} r{replication}"
        k = int(packed.which[i])
        a, b = int(packed.offsets[k]), int(packed.offsets[k + 1])
        obstacles = (packed.obs_x[a:b], packed.obs_y[a:b], packed.obs_r[a:b])
        scene = packed.scenes[k:k + 1]
        t0 = time.perf_counter_ns()
        state[RNG][0] = states[i]
        params = initial.copy()
        K.reset_robot(obstacles, scene, kernel, params, bounds, state, 0)
        counts, sums = state[COUNTS][0], state[SUMS][0]
        intervals = 0
        if not decide_first:
            K.run_interval(obstacles, scene, kernel, params, bounds, state, 0)
        while not counts[2] and counts[0] < max_steps:
            steps = max(sums[4], 1.0)
            outcome[:] = (sums[5], sums[2] / (steps * max_step), sums[3] / (steps * max_step), sums[6])
            try:
                got = decide(state[HIST][0, 0, :4].copy(), params.copy(), outcome.copy())
            except PluginError:
                raise
            except BaseException as exc:  # the user's function: anything (an error, sys.exit), one line naming it
                if is_interrupt(exc):
                    raise
                raise failure(f"system {name}, {where}: its function {guest_error(exc)}") from None
            try:
                got = _checked(got, name, where)
            except PluginError as exc:
                raise failure(str(exc)) from None
            intervals += 1
            if np.any((got < lo) | (got > hi)):
                clamped[i] += 1
            params = np.clip(got, lo, hi)
            K.run_interval(obstacles, scene, kernel, params, bounds, state, 0)
        if intervals and clamped[i] == intervals:
            raise failure(f"system {name}, {where}: every parameter vector it returned ({intervals}) was "
                              f"outside params.* (e.g. {got.tolist()})")
        time_ns[i] = time.perf_counter_ns() - t0
        outcomes["solved"][i], outcomes["steps"][i], outcomes["collisions"][i] = counts[2] != 0, counts[0], counts[1]
        outcomes["distance"][i] = state[TOTALS][0, 0]
    if first_only:
        return {"steps": outcomes["steps"], "clamped": clamped}
    columns = _columns(settings, packed, files, outcomes, time_ns, suite, world_override)
    columns["clamped"] = clamped
    return columns
