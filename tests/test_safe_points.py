"""Stop signals reach a stage only at its safe points (``run.interrupts``): never half-way through
``concurrent.futures`` (where an interrupt once left a pool's management thread waiting for good), and
still promptly while the stage waits for its workers."""

from __future__ import annotations

import signal
import threading
import time
from concurrent.futures import Future

import pytest

from sins_cli.cli import errors
from sins_cli.run import interrupts
from sins_cli.run.executors import wait_some


@pytest.fixture
def sins_handlers():
    """The ``sins`` command's signal handlers in this process, restored afterwards."""
    saved = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, *errors.STOP_SIGNALS)}
    signal.signal(signal.SIGINT, signal.default_int_handler)
    errors.stop_on_signals()
    yield
    for sig, handler in saved.items():
        signal.signal(sig, handler)
    interrupts._STATE.update(depth=0, pending=None)


def test_outside_a_stage_a_signal_interrupts_at_once(sins_handlers):
    with pytest.raises(KeyboardInterrupt):
        signal.raise_signal(signal.SIGINT)
        time.sleep(5)  # not reached: the handler raises at the first check after the signal


def test_inside_a_stage_a_signal_waits_for_the_next_stop_point(sins_handlers):
    reached = []
    with pytest.raises(KeyboardInterrupt):
        with interrupts.at_safe_points():
            signal.raise_signal(signal.SIGINT)
            reached.append("after the signal")  # the handler only recorded it
            interrupts.stop_point()
            reached.append("after the stop point")
    assert reached == ["after the signal"]


def test_a_signal_not_taken_is_raised_when_the_block_ends(sins_handlers):
    with pytest.raises(errors.Terminated) as got:
        with interrupts.at_safe_points():
            signal.raise_signal(signal.SIGTERM)
    assert errors.exit_code_of(got.value) == 143


def test_a_second_signal_is_ignored_while_the_first_is_pending(sins_handlers):
    with pytest.raises(KeyboardInterrupt):
        with interrupts.at_safe_points():
            signal.raise_signal(signal.SIGINT)
            signal.raise_signal(signal.SIGINT)  # ignored: the clean-up is not cut short
    assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN


def test_a_stage_waiting_for_a_future_that_never_finishes_stops_promptly(sins_handlers):
    never = Future()
    timer = threading.Timer(0.2, signal.raise_signal, args=(signal.SIGINT,))
    t0 = time.perf_counter()
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt) as got:
            with interrupts.at_safe_points():
                wait_some({never})
    finally:
        timer.cancel()
    waited = time.perf_counter() - t0
    assert waited < 0.2 + 10 * interrupts.POLL_S
    # raised by the stop point inside wait_some, not inside concurrent.futures
    assert got.traceback[-1].name == "stop_point"
    assert not never._condition._is_owned()  # noqa: SLF001  the future's lock is free for its setter


def test_wait_some_returns_what_finished():
    a, b = Future(), Future()
    b.set_result(1)
    done, rest = wait_some({a, b})
    assert done == {b} and rest == {a}
