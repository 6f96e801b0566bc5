"""One line per mistake: how the ``sins`` command reports errors.

A mistake a user can make prints ``error: <key or option>: <what is wrong>`` on one line
and exits 2, having written nothing; the user's code (a policy, a controller) that crashes during a
run, or a worker process that dies, is one line naming it and exit 1, the finished tasks kept; Ctrl-C
prints one line and exits 130.
"""

from __future__ import annotations

import contextlib
import errno
import functools
import os
import re
import signal
import sys

import typer
from typer.core import TyperGroup

from sins_cli.run.interrupts import deliver

INTERRUPTED = "interrupted: finished tasks are saved; run the same command again to resume"
STOP_SIGNALS = (signal.SIGTERM, signal.SIGHUP)


class Terminated(KeyboardInterrupt):
    """SIGTERM or SIGHUP, handled like Ctrl-C: the executors stop their workers, finished
    tasks stay saved; the exit code is 128 + the signal's number (143 for SIGTERM)."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def _ignore_stops() -> None:
    """A second signal (Ctrl-C twice, say) must not cut the clean-up short: it stops the pool's workers
    and saves the finished tasks, in bounded time, then the command exits."""
    for sig in (signal.SIGINT, *STOP_SIGNALS):
        signal.signal(sig, signal.SIG_IGN)


def _terminate(signum, _frame):
    _ignore_stops()
    deliver(Terminated(signum))


def _interrupt(_signum, _frame):
    _ignore_stops()
    deliver(KeyboardInterrupt())


def stop_on_signals() -> None:
    """SIGTERM and SIGHUP stop a command the way Ctrl-C does, and after the first of them (Ctrl-C
    included) the next are ignored (the ``sins`` entry point only). A SIGINT ignored by whoever started
    the command (a background job) stays ignored."""
    for sig in STOP_SIGNALS:
        signal.signal(sig, _terminate)
    if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        signal.signal(signal.SIGINT, _interrupt)


def exit_code_of(interrupt: KeyboardInterrupt) -> int:
    return 128 + interrupt.signum if isinstance(interrupt, Terminated) else 130


def user_errors() -> tuple[type, ...]:
    """The errors a user can cause (bad settings, world or case files, results directory, executor).
    Imported when a command runs, so that ``sins --help`` does not load numba."""
    from sins_cli.config import ConfigError
    from sins_cli.model.library import CaseFileError
    from sins_cli.model.plugins import PluginError
    from sins_cli.model.world import WorldFileError
    from sins_cli.run.executors import ExecutorError
    from sins_cli.run.store import StoreError

    return ConfigError, WorldFileError, CaseFileError, StoreError, ExecutorError, PluginError


def label(text) -> str:
    from sins_cli.config import label as config_label

    return config_label(text)


def one_line(message: str) -> str:
    """The message on one printable line: control characters, line and paragraph
    separators, surrogates are escaped."""
    out = []
    for ch in str(message):
        if ch == " " or ch.isprintable():
            out.append(ch)
        else:
            out.append(ch.encode("unicode_escape", "backslashreplace").decode("ascii", "replace")
                       if ord(ch) < 0xD800 or ord(ch) > 0xDFFF else f"\\u{ord(ch):04x}")
    return "".join(out).strip()


def echo_error(message: str) -> None:
    typer.echo(f"error: {one_line(message)}", err=True)


def fail(message: str, code: int = 2) -> None:
    echo_error(message)
    raise typer.Exit(code)


def quiet_broken_pipe() -> int:
    """The reader of our output went away (``sins ... | head``): stop quietly."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass
    return 1


def _kinds(exc: BaseException) -> set[str]:
    """The names of an exception's classes. Typer's usage errors are told apart by name,
    so that only Typer's public API is imported."""
    return {c.__name__ for c in type(exc).__mro__}


def usage_message(exc) -> str:
    """A command-line usage error (unknown option or command, bad or missing value) as one line."""
    kinds = _kinds(exc)
    ctx = getattr(exc, "ctx", None)
    where = f" (see {ctx.command_path} --help)" if ctx is not None else ""
    if "NoSuchOption" in kinds:
        return f"{label(exc.option_name)}: no such option{where}"
    if "BadParameter" in kinds:
        missing = "MissingParameter" in kinds
        param = exc.param_hint or (exc.param.opts[0] if exc.param is not None and exc.param.opts else None) \
            or (exc.param.human_readable_name if exc.param is not None else "argument")
        if isinstance(param, (list, tuple)):
            param = param[0]
        detail = exc.message or ("missing" if missing else "invalid value")
        if missing and not exc.message:
            detail = f"missing{where}"
        return f"{str(param).strip(chr(39))}: {detail}"
    msg = exc.format_message()
    if msg.startswith("No such command"):
        m = re.match(r"No such command '(.*)'\.?$", msg, re.S)
        return f"{label(m.group(1) if m else msg)}: no such command{where}"
    return f"usage: {msg}{where}"


class OneLineGroup(TyperGroup):
    """The root command: usage errors (an unknown option or command, a bad option
    value) print one line, ``error: <option>: <what is wrong>``, and exit 2."""

    def main(self, args=None, prog_name=None, complete_var=None, standalone_mode=True, **extra):
        try:
            rv = super().main(args=args, prog_name=prog_name, complete_var=complete_var, standalone_mode=False,
                              **extra)
        except typer.Abort:
            typer.echo(INTERRUPTED, err=True)
            rv = 130
        except KeyboardInterrupt as exc:  # a signal outside any command (while parsing, say)
            typer.echo(INTERRUPTED, err=True)
            rv = exit_code_of(exc)
        except BrokenPipeError:
            rv = quiet_broken_pipe()
        except Exception as exc:
            kinds = _kinds(exc)
            if "NoArgsIsHelpError" in kinds:
                typer.echo(exc.ctx.get_help())
                rv = 2
            elif "UsageError" in kinds:
                echo_error(usage_message(exc))
                rv = 2
            elif "ClickException" in kinds:
                echo_error(exc.format_message())
                rv = exc.exit_code
            else:
                raise
        code = rv if isinstance(rv, int) and not isinstance(rv, bool) else 0
        if standalone_mode:
            sys.exit(code)
        return code


def guard(fn):
    """Turn every user-caused error into one line and exit code 2, and Ctrl-C into one line and 130."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except KeyboardInterrupt as exc:
            typer.echo(INTERRUPTED, err=True)
            raise typer.Exit(exit_code_of(exc))
        except Exception as exc:
            if isinstance(exc, user_errors()):
                # 2: bad input, refused; 1: the user's code (a policy, a controller, a worker running it) crashed
                fail(str(exc), int(getattr(exc, "exit_code", 2)))
            if not isinstance(exc, OSError):
                raise
            if exc.errno == errno.EPIPE:  # the reader of our output went away
                raise typer.Exit(quiet_broken_pipe())
            name = exc.filename if exc.filename is not None else "file"  # a file the user named
            fail(f"{name}: {exc.strerror or exc}")

    return wrapper


def overrides_of(ctx: typer.Context) -> list[str]:
    """The Hydra overrides after a command's options: each must be key=value."""
    from sins_cli.config import ConfigError

    args = list(ctx.args)
    for a in args:
        if a.startswith("-"):
            raise ConfigError(f"{label(a)}: unknown option (settings are key=value; see --help)")
        if "=" not in a:
            raise ConfigError(f"{label(a)}: not a key=value override")
    return args


def plugin_warnings(log) -> None:
    """One warning line per installed package left out (it cannot be loaded, or its registration breaks
    the contract): the run goes on without it (``model.plugins.load_plugins``)."""
    from sins_cli.model.plugins import load_errors

    for line in load_errors():
        log(f"warning: {line}")


@contextlib.contextmanager
def stdout_for_machines(machine: bool):
    """Within the block, everything written to this process's standard output (file descriptor 1: a
    plugin's or a policy's ``print``, a numba ``print``, the worker processes it starts) goes to stderr;
    yields the real stdout (a text file), where only the command's own output is written (``--format
    csv|json``: what a script parses). Without ``machine`` it yields ``sys.stdout`` and changes nothing."""
    if not machine:
        yield sys.stdout
        return
    original = sys.stdout
    try:
        original.flush()
        real = os.dup(original.fileno())
    except (OSError, ValueError, AttributeError):  # no file descriptor (a test's captured stream)
        with contextlib.redirect_stdout(sys.stderr):
            yield original
        return
    out = os.fdopen(real, "w", encoding=getattr(sys.stdout, "encoding", None) or "utf-8", closefd=True)
    os.dup2(sys.stderr.fileno(), sys.stdout.fileno())  # for good: a late flush of user code lands on stderr too
    try:
        yield out
    finally:
        with contextlib.suppress(OSError, ValueError):
            out.flush()


@contextlib.contextmanager
def planning_status(quiet: bool):
    """On a terminal, a transient status line from the first moment of a run until its first log
    line (planning composes and checks everything first, which takes seconds); it is erased before
    anything else prints, so a refused run still shows one line. Yields the function that ends it."""
    if quiet or not sys.stderr.isatty():
        yield lambda: None
        return
    from rich.console import Console

    status = Console(stderr=True).status("sins: composing the configuration and planning the run ...")
    status.start()
    try:
        yield status.stop
    finally:
        status.stop()
