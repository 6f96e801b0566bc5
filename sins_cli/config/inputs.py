"""The input files a config names, loaded and checked in the parent process before any task:
the world file (``world.file``, section 3.1's worlds given by hand) and the initial case
library (``sins.initial_cases``, section 2.4)."""

from __future__ import annotations

import hashlib

from omegaconf import OmegaConf

from sins_cli.config.checks import check_obstacle_count
from sins_cli.config.errors import ConfigError

_INPUT_CACHE: dict[tuple, object] = {}


def file_digest(path: str, key: str) -> str:
    """sha256 of a file's bytes; ConfigError('<key>: ...') when it is no regular file or cannot be read
    (a device or a FIFO is refused, never read)."""
    from sins_cli.model.files import InputFileError, read_regular

    try:
        data = read_regular(path)
    except InputFileError as exc:
        raise ConfigError(f"{key}: {path!r}: {exc}") from None
    return hashlib.sha256(data).hexdigest()


def check_inputs(cfg, explicit: set[str] | frozenset = frozenset()) -> None:
    """Load and check ``world.file`` and ``sins.initial_cases`` (in this process, before any task).

    A world file brings its own size: ``world.width`` / ``world.height`` are set from it
    unless given explicitly, in which case they must agree.
    """
    wf = cfg.world.file
    if wf is not None:
        world = load_world_checked(wf)
        check_obstacle_count(int(world.obs_x.shape[0]), OmegaConf.to_container(cfg.world), "world.file",
                             f"the world file {wf!r} has")
        for dim in ("width", "height"):
            have, want = float(getattr(world, dim)), float(cfg.world[dim])
            if have != want:
                if f"world.{dim}" in explicit:
                    raise ConfigError(f"world.{dim}: the world file {wf!r} has {dim} {have}, not {want}")
                OmegaConf.update(cfg, f"world.{dim}", have, force_add=False)
    suite = cfg.world.get("suite")
    if suite is not None:
        if wf is not None:
            raise ConfigError("world.suite: cannot be used together with world.file (put the file in the suite)")
        for entry in load_suite_checked(suite):
            check_obstacle_count(len(entry["world"]["obstacles"]), OmegaConf.to_container(cfg.world), "world.suite",
                                 f"the suite's world {entry['name']!r} has")
    ic = cfg.sins.initial_cases
    if ic is not None:
        load_library_checked(ic, int(cfg.sins.max_cases), int(cfg.sins.max_size))


def load_world_checked(path: str):
    """load_world for ``world.file``: ConfigError on any problem; cached by content. The file must be
    a regular file within the size limit, checked before it is read (D42)."""
    from sins_cli.model.world import WorldFileError, read_world_bytes, world_from_bytes

    try:
        raw = read_world_bytes(path)
        key = ("world", hashlib.sha256(raw).hexdigest())
        if key not in _INPUT_CACHE:
            _INPUT_CACHE[key] = world_from_bytes(raw, path)
    except WorldFileError as exc:
        raise ConfigError(f"world.file: {exc}") from None
    return _INPUT_CACHE[key]


def load_suite_checked(spec: str) -> list[dict]:
    """load_suite for ``world.suite``: ConfigError naming the suite or its bad file; cached by content.
    Every file's size is checked before it is read, and each is read once."""
    from sins_cli.model.suites import SuiteError, load_suite, read_suite

    try:
        files = read_suite(spec)
        key = ("suite", spec, tuple((str(p), hashlib.sha256(raw).hexdigest()) for p, raw in files))
        if key not in _INPUT_CACHE:
            _INPUT_CACHE[key] = load_suite(spec, files)
    except SuiteError as exc:
        raise ConfigError(f"world.suite: {exc}") from None
    return _INPUT_CACHE[key]


def load_library_checked(path: str, max_cases: int, max_size: int):
    """load_library for ``sins.initial_cases``: ConfigError on any problem."""
    from sins_cli.model.library import CaseFileError, check_library_footer, load_library

    try:
        check_library_footer(path, max_cases, max_size)  # before the file is read in full (D42)
    except CaseFileError as exc:
        raise ConfigError(f"sins.initial_cases: {exc}") from None
    key = ("cases", file_digest(path, "sins.initial_cases"), max_cases, max_size)
    if key not in _INPUT_CACHE:
        try:
            _INPUT_CACHE[key] = load_library(path, max_cases, max_size)
        except CaseFileError as exc:
            raise ConfigError(f"sins.initial_cases: {exc}") from None
    if len(_INPUT_CACHE) > 64:
        _INPUT_CACHE.clear()
    return _INPUT_CACHE.get(key)
