"""sins: a reproducible re-implementation of SINS (Ram & Santamaria, 1993).

Layers, from the bottom up (see README.md):

- ``rng``          the explicit random stream used inside numba kernels
- ``navigation``   motor schemas and the step kernel (section 2.2)
- ``perception``   the four input sensors and the environment history (2.4.1)
- ``learning``     case library, SM, retrieval, adaptation, learning rules (2.4.2-2.4.4)
- ``systems``      the Table 1 loop for the static, random and SINS systems
- ``world``        random worlds (section 3.1) and their file format
- ``simulate``     a sequence of worlds for one system, one row per world
"""

import os as _os
from pathlib import Path as _Path

__version__ = "0.1.0"

# the Gymnasium environment's id (``sins_cli.run.env``, D108)
ENV_ID = "sins/Navigation-v0"


def register_envs() -> None:
    """Register ``sins/Navigation-v0`` (``NavigationEnv``, and ``NavigationVectorEnv`` for ``gymnasium.make_vec``)
    with Gymnasium by name: the environment's module is imported only when one is made. Done on ``import sins_cli``
    when Gymnasium is already imported (Gymnasium 1.x has no plugin entry points, so ``gymnasium.make`` needs the
    package imported once, as ``gymnasium.register_envs(sins_cli)`` does), and on importing ``sins_cli.run.env``;
    again is a no-op. The command line never imports Gymnasium for it."""
    import gymnasium as gym

    if ENV_ID not in gym.registry:
        gym.register(id=ENV_ID, entry_point="sins_cli.run.env:NavigationEnv",
                     vector_entry_point="sins_cli.run.env:NavigationVectorEnv")



def _source_key(root=None) -> str:
    """A digest of every source file's path, size and modification time. numba's cache checks only the file of the
    function it loads, not the kernels that function calls from other files, so a cache kept across a change of
    any kernel could run the old code: each state of the sources gets a cache directory of its own."""
    import hashlib

    root = _Path(__file__).resolve().parent if root is None else _Path(root)
    h = hashlib.sha256()
    todo = [root]
    while todo:
        with _os.scandir(todo.pop()) as entries:
            for e in sorted(entries, key=lambda e: e.name):
                if e.is_dir(follow_symlinks=False) and e.name != "__pycache__":
                    todo.append(_Path(e.path))
                elif e.name.endswith(".py"):
                    st = e.stat()
                    h.update(f"{_os.path.relpath(e.path, root)}\0{st.st_size}\0{st.st_mtime_ns}\n".encode())
    return h.hexdigest()[:16]


# Compiled kernels are cached inside the project (git-ignored), one directory per state of the sources, so that a
# second run skips compilation; set NUMBA_CACHE_DIR yourself to put them elsewhere.
if "NUMBA_CACHE_DIR" not in _os.environ:
    _os.environ["NUMBA_CACHE_DIR"] = str(_Path(__file__).resolve().parent.parent / ".numba_cache" / _source_key())

import sys as _sys  # noqa: E402

if "gymnasium" in _sys.modules:  # `import gymnasium as gym; import sins_cli`: gym.make("sins/Navigation-v0") works
    register_envs()
