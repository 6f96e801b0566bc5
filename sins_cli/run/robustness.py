"""The robustness grid's plan: its conditions and their tasks (``sins robustness``, docs/robustness.md).

A *condition* is the whole paper (the stages of ``experiment=paper``) under one change from the
report's own run (the *baseline*): another root seed (``seed-<S>``), or one open reading alone
(``robustness.readings``, ``conf/robustness/``). Each condition's stages are experiments of their own,
``<stage>__robust-<condition>``, on the baseline's world seed streams.

Planning composes the baseline once (``plan_run``) and each condition's root config once (which checks
its overrides: a mistake is one line naming the condition), then derives the condition's tasks from the
baseline's: every setting the condition's resolved config changes is changed in each task whose value
is the baseline's (a grid point's swept or pinned value stays its own), and the hash is recomputed.
``tests/test_robustness.py`` checks that this equals planning the condition with Hydra, task for task.
"""

from __future__ import annotations

import copy
import re
from dataclasses import dataclass, field

from sins_cli.config import ConfigError, compose_config, parse_override, settings_of
from sins_cli.config.schema import GRID_KEYS
from sins_cli.run.tasks import Task, task_hash

SUFFIX = "__robust-"
BASELINE = "baseline"
PEERS = "peers"  # the kind (and the name of the baseline) of the peers' conditions: experiment=peers per root seed
# settings a reading may not change: what makes the run the paper's (the sets' sizes and grids, the seed,
# which is the other axis), where it goes, and how it is decided; world files would change the tasks' inputs
FIXED_SETTINGS = ("seed", "worlds", "replications", "max_steps", "experiment", "system", "systems", "results_dir",
                  "reports_dir", "overwrite", "quiet", "force", "wait_for_lock", "executor", "robustness", "claims",
                  "trace", "world.file", "world.suite", "sins.initial_cases") + GRID_KEYS
# leaves of the resolved config that are not a task's settings, or are its own
_NOT_DERIVED = ("experiment", "system", "robustness", "claims", "executor", "results_dir", "reports_dir", "overwrite",
                "quiet", "force", "wait_for_lock")
_NAME = re.compile(r"^[A-Za-z0-9_.-]{1,64}$")


@dataclass
class Condition:
    name: str
    kind: str                 # baseline | seed | reading
    overrides: list = field(default_factory=list)

    @property
    def suffix(self) -> str:
        """What the condition's experiments add to their stage's name: nothing for the baselines; a peers
        condition on a root seed shares its seed condition's suffix (its stages have other names)."""
        if self.kind == BASELINE or self.name == PEERS:
            return ""
        return f"{SUFFIX}{self.name[len(PEERS) + 1:] if self.kind == PEERS else self.name}"

    @property
    def seed_name(self) -> str:
        """The seed condition a peers condition runs beside (``baseline`` for the peers' own)."""
        return BASELINE if self.name == PEERS else self.name[len(PEERS) + 1:]


def conditions_of(cfg) -> list[Condition]:
    """The baseline, then a condition per other root seed, then one per reading; ``robustness.conditions``
    keeps the baseline and the named ones. A name that is not a condition is one line."""
    rob = cfg.robustness
    out = [Condition(BASELINE, BASELINE)]
    for s in dict.fromkeys(int(s) for s in rob.seeds):
        if s != int(cfg.seed):
            out.append(Condition(f"seed-{s}", "seed", [f"seed={s}"]))
    for name, overrides in rob.readings.items():
        name = str(name)
        if not _NAME.match(name):
            raise ConfigError(f"robustness.readings.{name}: a reading's name is letters, digits, '_', '.' and '-' "
                              "(at most 64)")
        if name in (BASELINE, PEERS) or name.startswith(("seed-", PEERS + "-")):
            raise ConfigError(f"robustness.readings.{name}: the name is taken by a seed condition, the "
                              "baseline or the peers' conditions")
        out.append(Condition(name, "reading", [str(o) for o in overrides]))
    if rob.conditions is not None:
        known = [c.name for c in out]
        for n in rob.conditions:
            if str(n) not in known:
                raise ConfigError(f"robustness.conditions: no condition {str(n)!r} (known: {', '.join(known[1:])})")
        keep = {str(n) for n in rob.conditions}
        out = [c for c in out if c.kind == BASELINE or c.name in keep]
    if bool(rob.get("peers", False)):  # the peers under the baseline's seed and every seed condition kept
        out += [Condition(PEERS, PEERS)] + [Condition(f"{PEERS}-{c.name}", PEERS, list(c.overrides))
                                            for c in out if c.kind == "seed"]
    return out


CHECK = "check"  # a reading whose every task is one of the baseline's: it changes no row, so it is no reading


def mark_checks(conditions: list[Condition], derived: dict) -> list[Condition]:
    """The conditions, a reading whose tasks all have a config hash of the baseline's (it changes no row, as
    ``estimators.ratio_over`` does not) as kind ``check``: shown, never counted among the readings."""
    base = {t.config_hash for _s, _e, tasks in derived.get(BASELINE, ()) for t in tasks}
    out = []
    for c in conditions:
        hashes = {t.config_hash for _s, _e, tasks in derived.get(c.name, ()) for t in tasks}
        out.append(Condition(c.name, CHECK, list(c.overrides)) if c.kind == "reading" and hashes <= base else c)
    return out


def _leaves(data, prefix=()) -> dict:
    if isinstance(data, dict):
        out = {}
        for k, v in data.items():
            out.update(_leaves(v, prefix + (str(k),)))
        return out
    return {prefix: data}


def _set(data: dict, path: tuple, value) -> None:
    for k in path[:-1]:
        data = data.setdefault(k, {})
    data[path[-1]] = copy.deepcopy(value)


def _get(data: dict, path: tuple, missing=object()):
    for k in path:
        if not isinstance(data, dict) or k not in data:
            return missing
        data = data[k]
    return data


def base_leaves(base_overrides: list[str]) -> dict:
    """The baseline's resolved config as {leaf path: value} (what ``check_reading`` compares with)."""
    base = settings_of(compose_config(list(base_overrides)))
    return _leaves({k: v for k, v in base.items() if k not in _NOT_DERIVED})


def check_reading(cond: Condition, base_overrides: list[str], base: dict | None = None) -> dict:
    """The condition's changes to the resolved config, as {leaf path: value}; one line naming the condition
    when an override is not a reading or does not compose."""
    where = "robustness.readings." + cond.name if cond.kind == "reading" else "robustness.seeds"
    for ov in cond.overrides:
        try:
            key = parse_override(ov).key_or_group
        except ConfigError as exc:
            raise ConfigError(f"{where}: {exc}") from None
        if cond.kind == "reading" and any(key == k or key.startswith(k + ".") for k in FIXED_SETTINGS):
            raise ConfigError(f"{where}: {key} cannot be a reading (it changes what the paper runs, not how a "
                              "step of it is read)")
    a = base_leaves(base_overrides) if base is None else base
    try:
        mine = settings_of(compose_config(list(base_overrides) + list(cond.overrides)))
    except ConfigError as exc:
        raise ConfigError(f"{where}: {exc}") from None
    b = _leaves({k: v for k, v in mine.items() if k not in _NOT_DERIVED})
    return {"base": a, "changes": {p: v for p, v in b.items() if a.get(p, object()) != v}}


def _settings_parts(settings: dict) -> list:
    """The settings dicts inside a task's settings: itself, and any nested one at any depth (a task that
    runs several systems, such as the timing run's, carries each system's settings)."""
    out = []

    def walk(d, top):
        if top or ("world" in d and "experiment" in d and "robot" in d):
            out.append(d)
        for v in d.values():
            if isinstance(v, dict):
                walk(v, False)

    walk(settings, True)
    return out


def derive(cond: Condition, plans: list, diff: dict) -> list:
    """The condition's (stage, tasks) from the baseline's plans and its changes (``check_reading``)."""
    out = []
    for stage, _sov, tasks in plans:
        name = f"{stage}{cond.suffix}"
        mine = []
        for t in tasks:
            settings = copy.deepcopy(t.settings)
            for part in _settings_parts(settings):  # a task's settings, and any nested per-system ones
                for path, value in diff["changes"].items():
                    if _get(part, path) == diff["base"].get(path):
                        _set(part, path, value)
                part["experiment"]["name"] = name
                if cond.suffix:
                    part["experiment"]["world_stream"] = part["experiment"].get("world_stream") or t.stream
            if settings["system"]["kind"] == "timing":  # a timing task hashes every system it times
                from sins_cli.run.timing import timing_hash

                h = timing_hash(settings["timing"]["settings"], t.segments, t.sequence, t.stream)
            else:
                h = task_hash(settings, t.segments, t.replication, t.sequence, t.stream, t.trace_worlds)
            mine.append(Task(name, t.stream, t.sequence, t.segments, t.point, t.system, t.replication, settings, h,
                             list(t.trace_worlds), t.inputs))
        out.append((stage, name, mine))
    return out
