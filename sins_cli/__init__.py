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

# Compiled kernels are cached inside the project (git-ignored) so that a second run skips
# compilation; set NUMBA_CACHE_DIR yourself to put them elsewhere.
_os.environ.setdefault("NUMBA_CACHE_DIR", str(_Path(__file__).resolve().parent.parent / ".numba_cache"))
