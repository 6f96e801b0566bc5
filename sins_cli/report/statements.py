"""The claims' short statements: a few words per claim, where a figure's row or a summary line has no room for
the full statement (``sins_cli.analysis.claims.CLAIMS`` holds that, and the test each claim runs)."""

from __future__ import annotations

SHORT = {
    "C1": "15%: SINS as good as static15",
    "C2": "50%: SINS as good as static50, fewer collisions",
    "C3": "SINS has the fewest collisions",
    "C4": "random: solves more than staticH, longer than SINS",
    "C5": "SINS far better than staticH",
    "C6": "10-20 cases learn in ~40 worlds; 30-40 slower",
    "C7": "max-size 5 best at 15%, 15 at 50%",
    "C8": "control-interval 4 best, 8 worst",
    "C9": "~100% solved after the switch to 50%",
    "C10": "SINS costs more time per world",
    "C11": "SINS better than random",
    "C12": "SINS as good or better in 5 of 6 estimators",
}


def short(claim_id: str) -> str:
    """A claim's short statement (its id alone for a claim without one)."""
    return SHORT.get(str(claim_id), str(claim_id))


def row_label(claim_id: str) -> str:
    """A figure's row: ``C1 15%: SINS as good as static15``."""
    s = SHORT.get(str(claim_id))
    return f"{claim_id} {s}" if s else str(claim_id)
