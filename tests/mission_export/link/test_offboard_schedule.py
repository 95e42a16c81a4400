"""The stream scheduler on a virtual clock: exact deadlines, no drift, no bursts, pacing."""

from __future__ import annotations

import itertools
import math
import time

import numpy as np
import pytest

from gcsplan.errors import ParameterError
from mission_export.clock import ScaledClock, VirtualClock
from mission_export.link.offboard_schedule import StreamScheduler


def test_ticks_at_absolute_deadlines_without_drift() -> None:
    """20 000 ticks at 50 Hz: every tick runs exactly at origin + k/50 (no accumulated
    error: the deadline comes from the index, not from adding up periods)."""
    clock = VirtualClock(start=123.456)
    seen: list[tuple[int, float]] = []
    sched = StreamScheduler(clock, 50.0, lambda k: seen.append((k, clock.monotonic())))
    sched.origin = 123.456
    sched.run_ticks(20_000)
    ks = np.array([k for k, _ in seen])
    ts = np.array([t for _, t in seen])
    assert np.array_equal(ks, np.arange(20_000))
    assert np.max(np.abs(ts - (123.456 + ks / 50.0))) < 1e-9
    assert sched.skipped == 0 and sched.ticks == 20_000


def test_a_late_tick_is_sent_once_for_the_current_index() -> None:
    """A tick that stalls 3.5 periods: the next tick is the index due then (the missed ones
    are counted, never sent in a burst)."""
    clock = VirtualClock()
    seen: list[int] = []

    def tick(k: int) -> None:
        seen.append(k)
        if k == 10:
            clock.advance(3.5 / 20.0)

    sched = StreamScheduler(clock, 20.0, tick)
    sched.run_ticks(20)
    assert seen[:11] == list(range(11))
    assert seen[11] == 13  # due at 10 + 3.5 periods
    assert sched.skipped == 2 and len(seen) == len(set(seen))
    assert all(b > a for a, b in itertools.pairwise(seen))


def test_steady_since_restarts_after_a_gap() -> None:
    """A gap longer than max_gap restarts the steady time; short jitter does not."""
    clock = VirtualClock()

    def tick(k: int) -> None:
        if k == 30:
            clock.advance(1.0)

    sched = StreamScheduler(clock, 20.0, tick, max_gap=0.25)
    sched.run_ticks(20)
    assert sched.steady_since == pytest.approx(0.0)
    sched.run_ticks(30)
    assert sched.steady_since is not None and sched.steady_since > 1.0


class HoldClock(VirtualClock):
    """A virtual clock recording the holds a scheduler puts on it."""

    def __init__(self) -> None:
        super().__init__()
        self.holds: list[tuple[float, object]] = []

    def hold(self, until: float, key: object = None) -> None:
        self.holds.append((until, key))


def test_pacing_holds_the_clock_two_ticks_ahead_and_releases_it() -> None:
    """After each tick a pace-able clock is held at the tick's deadline + lead; stop releases."""
    clock = HoldClock()
    sched = StreamScheduler(clock, 10.0, lambda k: None)
    sched.run_ticks(5)
    assert [u for u, _ in clock.holds] == pytest.approx([k / 10 + 0.2 for k in range(5)])
    assert {key for _, key in clock.holds} == {sched}
    sched.stop()
    assert clock.holds[-1] == (math.inf, sched)


def test_thread_runs_on_a_scaled_clock_and_stops() -> None:
    """In its thread at 10x, 2 real s of 20 Hz give about 400 ticks, in order, and stop()
    ends the thread (timing is bounded loosely: this is not a speed test)."""
    clock = ScaledClock(10.0)
    seen: list[int] = []
    sched = StreamScheduler(clock, 20.0, seen.append).start()
    time.sleep(0.5)
    sched.stop()
    assert not sched.running and sched.error is None
    assert 20 < len(seen) + sched.skipped <= 110
    assert seen == sorted(set(seen))


def test_errors_in_the_tick_are_kept() -> None:
    """An exception in on_tick stops the thread and is kept in .error."""

    def boom(k: int) -> None:
        raise RuntimeError("no socket")

    sched = StreamScheduler(ScaledClock(10.0), 20.0, boom).start()
    for _ in range(200):
        if not sched.running:
            break
        time.sleep(0.01)
    assert isinstance(sched.error, RuntimeError)


def test_rate_is_checked() -> None:
    """A rate that is not a positive number is refused."""
    for bad in (0.0, -1.0, math.inf, math.nan):
        with pytest.raises(ParameterError, match="stream rate"):
            StreamScheduler(VirtualClock(), bad, lambda k: None)
