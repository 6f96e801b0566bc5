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
  system's section ``plugins.<name>``, the ``Controller``'s ``settings`` with the user's overrides).

It returns the next parameters. Values outside ``params.*`` are clamped, and counted (the rows'
``clamped``); a world in which every returned vector was out of bounds, a NaN, or an exception stops the
run with one line naming the system and the world. Each world starts from the parameters of the static
system ``start`` (staticH by default, SINS's start).

A ``policy`` system (``system=policy policy.target=module:function``) is the same loop for a plain
callable from the observation (the four inputs, then the four parameters) to the action (the next
parameters), for example a policy trained on ``sins_cli.run.env.NavigationEnv``.
"""

from __future__ import annotations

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
    """A registered system that cannot be used; the message names it."""


_LOADED: dict = {"done": False, "errors": []}


def _kind_of_controller(name: str, ctl: Controller) -> K.Kind:
    return K.Kind(name, None, ctl.summary, hashed={"sins": ("control_interval", "good_motion"),
                                                   "plugins": (name,)},
                  interval=lambda s: int(s["sins"]["control_interval"]), controller=ctl)


POLICY = K.Kind("policy", None, "a policy: a callable from observation to action (policy.target)",
                hashed={"sins": ("control_interval", "good_motion"), "policy": ("target", "start")},
                interval=lambda s: int(s["sins"]["control_interval"]))


def load_plugins() -> None:
    """Register the policy kind and every ``sins.systems`` entry point's controller (once a process)."""
    if _LOADED["done"]:
        return
    _LOADED["done"] = True
    K.add(POLICY)
    from importlib.metadata import entry_points

    for ep in sorted(entry_points(group=ENTRY_POINTS), key=lambda e: e.name):
        name = ep.name
        try:
            obj = ep.load()
        except Exception as exc:  # a user's package: any error, reported with its name
            _LOADED["errors"].append(f"system {name}: its package cannot be loaded ({type(exc).__name__}: {exc})")
            continue
        if not isinstance(obj, Controller):
            _LOADED["errors"].append(f"system {name}: {ep.value} is not a sins_cli.model.plugins.Controller")
            continue
        if name in K._KINDS:  # noqa: SLF001 - a built-in name stays the built-in kind
            _LOADED["errors"].append(f"system {name}: the name of a built-in kind")
            continue
        K.add(_kind_of_controller(name, obj))


def load_errors() -> list[str]:
    load_plugins()
    return list(_LOADED["errors"])


def plugin_systems() -> list[str]:
    """The names of the systems the installed packages register (each is also its kind)."""
    return [k.name for k in K.kinds().values() if k.controller is not None]
