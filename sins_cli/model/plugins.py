"""Systems from the user's own package: adaptive controllers registered through entry points.

The contract (README, "Your own navigator"; D76). A package declares, in its ``pyproject.toml``::

    [project.entry-points."sins.systems"]
    myrule = "mypackage.rules:SYSTEM"

where ``SYSTEM`` is a ``Controller``. Every control interval (``sins.control_interval`` steps, T) its
``step`` function, a numba ``@njit`` function (a plain Python function works too, slower), is called as

    step(inputs, params, outcome, state) -> float64[4]

- ``inputs``: float64[4], the perceived situation of the interval just ended, SINS's four inputs of
  section 2.4.1 (obstacle density, absolute motion, relative motion, motion towards the goal), each in
  [0, 1], exactly as SINS perceives them;
- ``params``: float64[4], the schema parameters in use (obstacle gain, goal gain, noise gain, noise
  persistence; ``sins_cli.model.names.PARAM_NAMES``);
- ``outcome``: float64[4], the interval's outcome: virtual collisions, net speed / max_step, progress
  towards the goal / (steps x max_step), and SINS's good-outcome signal (1.0 or 0.0, ``sins.good_motion``);
- ``state``: float64[state_size], the controller's own state, kept across the worlds of a sequence (as
  SINS keeps its case library), made by ``initial_state(settings)`` (zeros by default; ``settings`` is the
  system's section ``plugins.<name>``, the ``Controller``'s ``settings`` with the user's overrides), which
  must return ``state_size`` numbers.

A registration is checked when the packages load: a name of letters, digits, ``_ + -`` that is no
built-in system's or kind's, a ``state_size`` of 0 or more, settings of plain values (bool, int, float,
str, lists and mappings of them; not numpy scalars). A package that fails a check, or cannot be imported
at all (an exception, ``sys.exit``), is left out with a warning; the others run (D102).

It returns the next parameters. Values outside ``params.*`` are clamped, and counted (the rows'
``clamped``); a world in which every returned vector was out of bounds, a NaN, or an exception stops the
run with one line naming the system and the world. Each world starts from the parameters of the static
system ``start`` (staticH by default, SINS's start).

A ``policy`` system (``system=policy policy.target=module:function``) is the same loop for a plain
callable from the observation (the four inputs, then the four parameters) to the action (the next
parameters), for example a policy trained on ``sins_cli.run.env.NavigationEnv``.
"""

from __future__ import annotations

import re
import sys
from collections.abc import Callable
from dataclasses import dataclass, field

from sins_cli.model import kinds as K

ENTRY_POINTS = "sins.systems"


@dataclass(frozen=True)
class Controller:
    """An adaptive controller a package registers (see the module docstring for the contract)."""

    step: Callable
    summary: str = "a controller from an installed package"
    state_size: int = 0
    initial_state: Callable | None = None
    settings: dict = field(default_factory=dict)
    start: str = "staticH"


class PluginError(RuntimeError):
    """A registered system that cannot be used, or a policy or controller that broke; the message names it.
    Bad input (exit 2): refused before anything is written."""

    exit_code = 2


class UserCodeCrash(PluginError):
    """A policy or controller that failed after the run had begun (an exception, ``sys.exit``, a worker
    that died running it): a crash of the user's code, exit 1; the tasks finished before it are kept."""

    exit_code = 1


# a registered system's name: it becomes a config key (``plugins.<name>``), a file name and an override's
# value, so no dot (a key path), space or bracket
_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_+-]{0,63}\Z")
_KEY = re.compile(r"[A-Za-z_][A-Za-z0-9_]{0,63}\Z")

_LOADED: dict = {"done": False, "errors": []}


def guest_error(exc: BaseException) -> str:
    """What the user's code raised (any exception, ``sys.exit`` included), as a few words on one line."""
    if isinstance(exc, SystemExit):
        return f"called sys.exit({exc.code!r})"
    detail = next((ln.strip() for ln in str(exc).splitlines() if ln.strip()), "")
    return f"raised {type(exc).__name__}{': ' + detail[:160] if detail else ''}"


def is_interrupt(exc: BaseException) -> bool:
    """Ctrl-C (or a stop signal) is the user's, not their code's: it stops the run as an interrupt."""
    return isinstance(exc, KeyboardInterrupt)


def _plain_problem(value, where: str) -> str | None:
    """Why ``value`` cannot be a config value (None if it can): plain None, bool, int, float, str, or lists
    and mappings (of names) of them; a numpy scalar is not one."""
    if value is None or type(value) in (bool, int, float, str):
        return None
    if type(value) in (list, tuple):
        for i, v in enumerate(value):
            got = _plain_problem(v, f"{where}[{i}]")
            if got:
                return got
        return None
    if type(value) is dict:
        for k, v in value.items():
            if not isinstance(k, str) or not _KEY.match(k):
                return f"{where}.{k!r}: not a name (letters, digits, _)"
            got = _plain_problem(v, f"{where}.{k}")
            if got:
                return got
        return None
    return (f"{where} is a {type(value).__module__}.{type(value).__qualname__}, not a plain value "
            f"(bool, int, float, str, or a list or mapping of them; e.g. float(x))")


def contract_problem(ctl: Controller) -> str | None:
    """Why a registered ``Controller`` breaks the contract where it can be told without calling it (None if
    it does not): a step to call, a state size of 0 or more, settings that can enter the config."""
    if not callable(ctl.step):
        return f"its step is a {type(ctl.step).__name__}, not a function"
    if ctl.initial_state is not None and not callable(ctl.initial_state):
        return f"its initial_state is a {type(ctl.initial_state).__name__}, not a function"
    if isinstance(ctl.state_size, bool) or not isinstance(ctl.state_size, int) or ctl.state_size < 0:
        return f"its state_size must be a whole number of 0 or more, got {ctl.state_size!r}"
    if not isinstance(ctl.summary, str) or not isinstance(ctl.start, str):
        return "its summary and start must be strings"
    if type(ctl.settings) is not dict:
        return f"its settings must be a dict, got {type(ctl.settings).__name__}"
    for key, value in ctl.settings.items():
        if not isinstance(key, str) or not _KEY.match(key):
            return f"its setting {key!r} is not a name (letters, digits, _)"
        got = _plain_problem(value, key)
        if got:
            return f"its setting {got}"
    return None


# the names the config layer's files define (the ``conf/system`` options, every ``systems`` entry of the root
# config and of the experiment files): ``config.compose`` adds its function here when it is imported, so this
# layer never reads a config file itself
RESERVED_NAMES: list[Callable[[], set]] = []


def _taken_names() -> set[str]:
    """The names of the built-in systems and kinds a package's system must not take: the kinds and whatever
    ``RESERVED_NAMES`` gives."""
    taken = set(K._KINDS)  # noqa: SLF001
    for names in RESERVED_NAMES:
        try:
            taken |= {str(n) for n in names()}
        except Exception:  # noqa: BLE001 - an unreadable file: the composition says what is wrong
            continue
    return taken


def _kind_of_controller(name: str, ctl: Controller) -> K.Kind:
    return K.Kind(name, None, ctl.summary, hashed={"sins": ("control_interval", "good_motion"),
                                                   "plugins": (name,)},
                  interval=lambda s: int(s["sins"]["control_interval"]), controller=ctl)


POLICY = K.Kind("policy", None, "a policy: a callable from observation to action (policy.target)",
                hashed={"sins": ("control_interval", "good_motion"), "policy": ("target", "start")},
                interval=lambda s: int(s["sins"]["control_interval"]))


def _load_entry_point(ep):
    """The entry point's object; its package's import runs with its printing sent to stderr (a package's
    words are never a command's output) and whatever it does (raise, ``sys.exit``) caught."""
    import contextlib

    with contextlib.redirect_stdout(sys.stderr):
        return ep.load()


def load_plugins() -> None:
    """Register the policy kind and every ``sins.systems`` entry point's controller (once a process). A
    package that cannot be loaded, or whose registration breaks the contract, is left out, its reason kept
    as one line (``load_errors``: the warnings of ``sins run`` and ``sins systems``, and the error of a run
    of that system); the other packages and every built-in system are unaffected."""
    if _LOADED["done"]:
        return
    _LOADED["done"] = True
    K.add(POLICY)
    from importlib.metadata import entry_points

    eps = sorted(entry_points(group=ENTRY_POINTS), key=lambda e: e.name)
    taken = _taken_names() if eps else set()
    errors = _LOADED["errors"]
    for ep in eps:
        name = ep.name
        package = getattr(ep.dist, "name", None)
        of = f" (package {package})" if package else ""
        if not _NAME.match(name):
            errors.append(f"system {name}{of}: left out, its name must be letters, digits, _ + - (starting with "
                          f"a letter, no dot or space)")
            continue
        if name in taken:
            errors.append(f"system {name}{of}: left out, {name} is the name of a built-in system or kind; "
                          f"register it under another name")
            continue
        try:
            obj = _load_entry_point(ep)
        except BaseException as exc:  # a user's package: anything at all, reported with its name
            if is_interrupt(exc):
                raise
            errors.append(f"system {name}{of}: left out, its package cannot be loaded ({guest_error(exc)})")
            continue
        if not isinstance(obj, Controller):
            errors.append(f"system {name}{of}: left out, {ep.value} is not a sins_cli.model.plugins.Controller")
            continue
        problem = contract_problem(obj)
        if problem:
            errors.append(f"system {name}{of}: left out, {problem}")
            continue
        K.add(_kind_of_controller(name, obj))


def load_errors() -> list[str]:
    load_plugins()
    return list(_LOADED["errors"])


def left_out(name) -> str | None:
    """Why the installed system ``name`` was left out when the packages loaded (its warning line), or None:
    a run of it is refused with that line, not as an unknown system."""
    prefix = f"system {name}:"
    return next((e for e in load_errors() if e.startswith(prefix) or e.startswith(f"system {name} (")), None)


def plugin_systems() -> list[str]:
    """The names of the systems the installed packages register (each is also its kind)."""
    return [k.name for k in K.kinds().values() if k.controller is not None]
