"""The registry of system kinds: every list of kinds, and every choice made by a system's kind, reads it.

A kind (``static``, ``random``, ``sins``, the peers ``lm`` and ``bandit``, ``policy``, and any kind a
user's package registers, see ``sins_cli.model.plugins``) is one ``Kind``:

- ``name``: the config word (``systems.<name>.kind``);
- ``code``: the control loop's code (``kernels.records``), or None for a kind whose loop is driven from
  Python one control interval at a time (``policy`` and the users' controllers: ``model.adaptive``);
- ``hashed``: the settings sections that can change its rows, each whole (None) or by its keys; every
  other kind's section stays out of its config hash, so a new kind's section changes no stored hash;
- ``spec_keys``: the keys a ``systems.<name>`` entry of this kind may have besides ``kind``;
- ``fill``: writes its fields of the kernel's ``SETTINGS`` record (its start, its interval, its
  constants), and ``interval``: its control interval [steps] (the rows' ``control_interval``);
- ``state``: its state carried across a sequence's worlds (SINS's case library is the ``Library``
  every kind receives; the bandit's posteriors; a controller's state array), or None;
- ``case_library``: its rows report the library's size (``max_cases``, ``max_size``).
- ``paper``: one of the paper's three (section 3); their ``systems`` entries are in every hash, as
  they always were (SINS starts from a static system; the bandit's arms are static systems).
- ``perceives``: its rows read the robot's perception (``robot.sensor_range``, ``robot.density_norm``);
  a kind that does not (static, random, Learning Momentum) hashes them at fixed values, so a reading of
  the perception reruns none of its tasks.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

from sins_cli.kernels import records as R
from sins_cli.model.names import PARAM_NAMES

# the settings sections that belong to kinds (each kind's hash keeps only those it names)
KIND_SECTIONS = ("sins", "lm", "bandit", "policy", "plugins", "random")


@dataclass(frozen=True)
class Kind:
    name: str
    code: int | None
    summary: str
    hashed: dict = field(default_factory=dict)
    spec_keys: tuple = ()
    fill: Callable | None = None
    interval: Callable | None = None
    state: Callable | None = None
    case_library: bool = False
    paper: bool = False
    # a kind run from Python (code None): the user's controller (``model.plugins.Controller``), or None
    controller: object = None
    # not a kind a system can have: the timing run's tasks (``run.timing``), which run every system
    internal: bool = False
    # its rows read what the robot perceives (``robot.sensor_range``, ``robot.density_norm``: SINS's inputs, the
    # bandit's contexts, a policy's observation); a kind that never does hashes them at fixed values
    perceives: bool = True

    def hashed_settings(self, data: dict, settings: dict) -> None:
        """Drop from ``data`` (a task's hashed settings) every kind section this kind does not use."""
        for section in KIND_SECTIONS:
            if section not in self.hashed:
                data.pop(section, None)
            elif self.hashed[section] is not None and section in settings:
                data[section] = _select(settings[section], self.hashed[section])


def _select(section: dict, keys: tuple) -> dict:
    out = {}
    for k in keys:
        head, _, rest = k.partition(".")
        if rest:
            out.setdefault(head, {}).update(_select(section[head], (rest,)))
        else:
            out[k] = section[k]
    return out


def _start(values: dict) -> list[float]:
    return [float(values.get(n, 0.0) or 0.0) for n in PARAM_NAMES]


def _fill_static(settings: dict, cfg) -> None:
    cfg.initial_params[:] = _start(settings["system"])


def _fill_sins(settings: dict, cfg) -> None:
    cfg.initial_params[:] = _start(settings["systems"][settings["sins"]["initial_system"]])


def _fill_lm(settings: dict, cfg) -> None:
    from sins_cli.model.simulate import momentum_settings

    cfg.initial_params[:] = _start(settings["lm"]["start"])
    momentum_settings(settings, cfg)


def _fill_bandit(settings: dict, cfg) -> None:
    cfg.initial_params[:] = _start(settings["system"])
    cfg.bandit_bins = settings["bandit"]["bins"]


def _sins_interval(settings: dict) -> int:
    return int(settings["sins"]["control_interval"])


def _bandit_state(settings: dict):
    from sins_cli.model.simulate import new_bandit

    return new_bandit(settings)


_BUILT_IN = (
    Kind("static", R.STATIC, "fixed schema parameters (static15, static50, staticH)", spec_keys=PARAM_NAMES,
         fill=_fill_static, interval=lambda s: 0, paper=True, perceives=False),
    Kind("random", R.RANDOM, "new parameters drawn uniformly each control interval",
         hashed={"sins": ("control_interval",), "random": None}, fill=_fill_static, interval=_sins_interval,
         paper=True, perceives=False),
    Kind("sins", R.SINS, "SINS: case-based reasoning and reinforcement learning (section 2.4)",
         hashed={"sins": None}, spec_keys=("sins",), fill=_fill_sins, interval=_sins_interval, case_library=True,
         paper=True),
    Kind("lm", R.LM, "a peer: Learning Momentum (D45)", hashed={"lm": None}, spec_keys=("lm",), fill=_fill_lm,
         interval=lambda s: int(s["lm"]["interval"]), perceives=False),
    Kind("bandit", R.BANDIT, "a peer: a contextual bandit (D46)",
         hashed={"sins": ("control_interval", "good_motion"), "bandit": None}, spec_keys=("bandit",),
         fill=_fill_bandit, interval=_sins_interval, state=_bandit_state),
    Kind("timing", None, "the timing run: every system of its experiment, timed by CPU clock (run.timing)",
         interval=lambda s: 0, internal=True),
)

_KINDS: dict[str, Kind] = {k.name: k for k in _BUILT_IN}


def add(kind: Kind) -> None:
    """Register a kind (``model.plugins`` does, for the policy kind and the users' packages)."""
    if kind.name in _KINDS and _KINDS[kind.name] is not kind:
        raise ValueError(f"a system kind named {kind.name!r} is already registered")
    _KINDS[kind.name] = kind


def kinds() -> dict[str, Kind]:
    """Every registered kind by name, the built-in ones first (the users' packages loaded once)."""
    from sins_cli.model.plugins import load_plugins

    load_plugins()
    return dict(_KINDS)


def kind_of(name: str) -> Kind:
    got = kinds().get(name)
    if got is None:
        raise KeyError(name)
    return got


def names() -> tuple[str, ...]:
    """The kinds a system can have (``systems.<name>.kind``)."""
    return tuple(name for name, k in kinds().items() if not k.internal)


def listed() -> str:
    """The kinds as a sentence's list: ``static, random, sins, lm or bandit``."""
    n = list(names())
    return n[0] if len(n) == 1 else f"{', '.join(n[:-1])} or {n[-1]}"
