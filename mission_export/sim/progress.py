"""Progress of a simulated flight for a person watching: one short line per UAV now and then.

Every ``interval`` simulated seconds, one line per UAV: mission time, current item and its
label, height above home and speed; and one line when a UAV has landed and disarmed, beside
its planned landing time. Everything comes from the recorded telemetry.
"""

from __future__ import annotations

import math
from typing import TextIO

from .inputs import SimInputs
from .telemetry import TelemetryRecorder

__all__ = ["FlightProgress"]


class FlightProgress:
    """Progress lines and the "done" state (landed and disarmed) of every UAV.

    Parameters
    ----------
    inputs : SimInputs
        Labels of the items, homes, planned flight times.
    recorder : TelemetryRecorder
        Where the telemetry is.
    out : text stream or None
        Where lines go (None: nowhere).
    """

    def __init__(self, inputs: SimInputs, recorder: TelemetryRecorder, out: TextIO | None) -> None:
        self.inputs = inputs
        self.recorder = recorder
        self.out = out
        self.start_utc: float | None = None
        self._beats_at_start: dict[int, int] = {}
        self._done: dict[int, float | None] = {}
        self._next_line = 0.0

    def say(self, text: str) -> None:
        if self.out is not None:
            self.out.write(text + "\n")
            self.out.flush()

    def start(self, start_utc: float) -> None:
        """The mission started at POSIX ``start_utc`` (fleet clock)."""
        self.start_utc = start_utc
        self._beats_at_start = {u: st.heartbeats for u, st in self.recorder.state.items()}
        self._next_line = 0.0
        self.say(f"mission started: {len(self.inputs.uavs)} UAVs")

    def now(self, uav: int) -> float | None:
        """Mission time of a UAV's latest position, or None."""
        st = self.recorder.state[uav]
        if self.start_utc is None or st.last_boot_ms is None:
            return None
        return self.recorder.mission_time(uav, st.last_boot_ms, self.start_utc)

    def line(self, uav: int) -> str:
        """One status line for a UAV."""
        u = self.inputs.uav(uav)
        st = self.recorder.state[uav]
        t = self.now(uav)
        if t is None or not st.samples:
            return f"{'-':>6}    {u.name:<6} no telemetry yet"
        _, _, _, alt_mm, vn, ve, vd = st.samples[-1]
        height = alt_mm / 1e3 - u.home[2]
        speed = math.sqrt(vn * vn + ve * ve + vd * vd) / 100.0
        seq = min(st.current, len(u.labels) - 1)
        label = u.labels[seq] if u.labels else ""
        item = f"item {st.current}/{max(len(u.mission) - 1, 0)}"
        state = "armed" if st.armed else "disarmed"
        return (
            f"{t:>6.0f} s  {u.name:<6} {item:<12} {label:<14.14} {height:>6.1f} m "
            f"{speed:>5.1f} m/s  {state}"
        )

    def update(self, interval: float) -> None:
        """Print due status lines and newly landed UAVs."""
        if self.start_utc is None:
            return
        times = [t for t in (self.now(u.id) for u in self.inputs.uavs) if t is not None]
        if interval > 0 and times and min(times) >= self._next_line:
            if self._next_line > 0:
                for u in self.inputs.uavs:
                    if u.id not in self._done:
                        self.say(self.line(u.id))
            self._next_line += interval
        for u in self.inputs.uavs:
            if u.id in self._done:
                continue
            st = self.recorder.state[u.id]
            after = st.heartbeats > self._beats_at_start.get(u.id, 0)
            if after and st.armed_ever and not st.armed:
                t = self.landed_at(u.id)
                self._done[u.id] = t
                planned = self.inputs.plan.uav(u.id).flight_time
                when = "?" if t is None else f"{t:.1f} s"
                self.say(
                    f"{when:>8}  {u.name:<6} landed and disarmed (planned landing {planned:.1f} s)"
                )

    def landed_at(self, uav: int, above: float = 0.1) -> float | None:
        """Mission time of the last position more than ``above`` m above home, or None."""
        st = self.recorder.state[uav]
        home_mm = self.inputs.uav(uav).home[2] * 1e3
        if self.start_utc is None:
            return None
        for boot_ms, _lat, _lon, alt_mm, *_ in reversed(st.samples):
            if alt_mm - home_mm > above * 1e3:
                return self.recorder.mission_time(uav, boot_ms, self.start_utc)
        return None

    def not_done(self) -> list[int]:
        """UAVs that have not yet landed and disarmed."""
        return [u.id for u in self.inputs.uavs if u.id not in self._done]

    def done_times(self) -> dict[int, float | None]:
        """Landing time (s from mission start) of every UAV that is done."""
        return dict(self._done)

    def finish(self, waiting: list[int]) -> None:
        """Final lines: who did not finish."""
        if waiting:
            names = ", ".join(self.inputs.uav(u).name for u in waiting)
            self.say(f"timed out waiting for {names} to land and disarm")
