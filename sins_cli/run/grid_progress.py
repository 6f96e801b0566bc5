"""The robustness grid's progress (``sins robustness``): on a terminal, one bar of the conditions and one
of the current condition's tasks (those done before, reused from another condition or run now), each
with the time left; nothing otherwise or with quiet, where the command's log lines say as much.
"""

from __future__ import annotations

import sys


def describe(cond) -> str:
    """What running a condition does, in words (its line before it runs, and its bar)."""
    if cond.kind == "baseline":
        return "the paper's own run, sets 1-4 as the paper report reads them, which every condition is compared with"
    if cond.kind == "seed":
        return f"the whole paper under root seed {cond.name.split('-', 1)[1]}"
    if cond.kind == "peers":
        where = "the baseline's root seed" if cond.name == "peers" else f"root seed {cond.name.split('-')[-1]}"
        return f"SINS against its peers under {where}"
    return f"the whole paper under the reading {cond.name} ({', '.join(cond.overrides) or 'no override'})"


class GridProgress:
    """``start(cond, total)``, ``advance(n)`` per task, ``end()``, ``close()``; a rich Progress on a
    terminal (``console``: a rich Console, for tests), else nothing."""

    def __init__(self, conditions: int, quiet: bool, console=None):
        self.bar = None
        terminal = console.is_terminal if console is not None else sys.stderr.isatty()
        if quiet or not terminal:
            return
        from rich.console import Console
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

        self.bar = Progress(TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
                            TimeRemainingColumn(), console=console or Console(stderr=True), transient=False)
        self.bar.start()
        self.conditions = self.bar.add_task("conditions", total=conditions)
        self.tasks = self.bar.add_task("tasks", total=1, visible=False)

    def start(self, cond, total: int) -> None:
        if self.bar is not None:
            self.bar.reset(self.tasks, total=max(1, total), visible=True,
                           description=f"{cond.name}: tasks")
            self.bar.update(self.conditions, description=f"conditions ({cond.name})")

    def advance(self, n: int = 1) -> None:
        if self.bar is not None and n:
            self.bar.advance(self.tasks, n)

    def end(self) -> None:
        if self.bar is not None:
            self.bar.advance(self.conditions, 1)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.update(self.conditions, description="conditions")
            self.bar.stop()
            self.bar = None
