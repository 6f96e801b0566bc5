"""Helpers the tests share: configs composed the way the CLI composes them, small histories and libraries."""

import numpy as np

from sins_cli.config import compose_config, settings_of

def settings_for(system: str, *extra: str) -> dict:
    return settings_of(compose_config(["experiment=single", f"system={system}", *extra]))


def make_history(E, capacity=None):
    """A circular history buffer holding E (E[0] newest), as perception keeps it."""
    E = np.asarray(E, dtype=float)
    cap = capacity or max(1, len(E))
    hist = np.zeros((cap, 8))
    meta = np.array([len(E) - 1 if len(E) else cap - 1, len(E)], dtype=np.int64)
    for i, row in enumerate(E):
        hist[(meta[0] - i) % cap] = row
    return hist, meta


def make_library(cases_list, max_cases=None, max_size=None):
    from sins_cli.model.library import new_library

    mc = max_cases or max(1, len(cases_list))
    ms = max_size or max([len(c) for c in cases_list] + [1])
    lib = new_library(mc, ms)
    for n, c in enumerate(cases_list):
        c = np.asarray(c, dtype=float)
        lib.cases[n, : len(c)] = c
        lib.lengths[n] = len(c)
    lib.meta[0] = len(cases_list)
    return lib
