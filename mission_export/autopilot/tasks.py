"""Guidance tasks: what the vehicle is doing right now, as a desired velocity each step.

Flight modes and mission items both reduce to a few tasks (local ENU metres, seconds):

- :class:`Hover` holds a point; :class:`Goto` flies straight to a point and stops;
- :class:`FlyLeg` flies a mission leg, stopping at its end or passing through it;
- :class:`Land` (optionally flying to a point first) descends to the ground;
- :class:`ReturnToLaunch` climbs to a safe altitude, flies home and lands.

A task answers :meth:`velocity` (the desired velocity for the point mass) and :meth:`done`.
Tasks are small and stateless apart from their phase, so modes can swap them at any step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from .dynamics import DynamicsParams, Leg, PointMass, Vec3, goto_velocity, leg_velocity

__all__ = ["FlyLeg", "Goto", "Hover", "Land", "ReturnToLaunch", "Task", "stop_point"]


def stop_point(pm: PointMass) -> Vec3:
    """Where the vehicle comes to rest if it brakes now at its limits (hold point for HOLD)."""
    p = pm.params
    vx, vy, vz = pm.velocity
    h = math.hypot(vx, vy)
    k = h / (2.0 * p.max_accel * p.brake_fraction) if h > 0 else 0.0
    kz = abs(vz) / (2.0 * p.max_accel_z * p.brake_fraction)
    x, y, z = pm.position
    return (x + vx * k, y + vy * k, max(0.0, z + vz * kz))


class Task:
    """Base class: a task that never ends and asks for no motion."""

    landing = False
    """Whether the vehicle is descending to land (EXTENDED_SYS_STATE LANDING)."""
    takeoff = False
    """Whether the vehicle is climbing away from the ground (TAKEOFF)."""

    def velocity(self, pm: PointMass) -> Vec3:
        """Desired velocity, ENU m/s."""
        return (0.0, 0.0, 0.0)

    def done(self, pm: PointMass) -> bool:
        """Whether the task is complete."""
        return False


@dataclass
class Hover(Task):
    """Hold ``point`` (ENU metres) indefinitely."""

    point: Vec3

    def velocity(self, pm: PointMass) -> Vec3:
        return goto_velocity(self.point, pm.position, pm.params)


@dataclass
class Goto(Task):
    """Fly straight from ``start`` to ``target`` at ``speed`` and stop there.

    Done when within ``radius`` metres of the target and slower than ``stop_speed`` m/s.
    """

    start: Vec3
    target: Vec3
    speed: float
    radius: float = 1.0
    stop_speed: float = 0.3
    takeoff: bool = False

    def __post_init__(self) -> None:
        self._leg = Leg(self.start, self.target, self.speed, 0.0)

    def velocity(self, pm: PointMass) -> Vec3:
        return leg_velocity(self._leg, pm.position, pm.params)

    def done(self, pm: PointMass) -> bool:
        return math.dist(pm.position, self.target) <= self.radius and pm.speed <= self.stop_speed


@dataclass
class FlyLeg(Task):
    """Fly ``leg``; pass through its end if ``leg.end_speed`` > 0, else stop there.

    A pass-through leg is done once within ``radius`` of the end or past the plane through the
    end normal to the leg (the acceptance radius of a real autopilot); a stopping leg when
    within ``radius`` and slower than ``stop_speed``.
    """

    leg: Leg
    radius: float = 1.0
    stop_speed: float = 0.3

    def velocity(self, pm: PointMass) -> Vec3:
        return leg_velocity(self.leg, pm.position, pm.params)

    def done(self, pm: PointMass) -> bool:
        end = self.leg.end
        d = math.dist(pm.position, end)
        if self.leg.end_speed <= 0.0:
            return d <= self.radius and pm.speed <= self.stop_speed
        if d <= self.radius:
            return True
        u = self.leg.direction()
        q = pm.position
        ahead = (end[0] - q[0]) * u[0] + (end[1] - q[1]) * u[1] + (end[2] - q[2]) * u[2]
        return ahead <= 0.0


@dataclass
class Land(Task):
    """Descend to the ground at (``x``, ``y``), flying there first at the current altitude.

    Descends at the descent limit above ``slow_altitude`` metres and at ``land_speed`` m/s
    below it; done on the ground.
    """

    x: float
    y: float
    speed: float
    land_speed: float = 0.7
    slow_altitude: float = 5.0
    radius: float = 1.0
    _approach: Goto | None = field(default=None, repr=False)
    _started: bool = field(default=False, repr=False)

    @property
    def landing(self) -> bool:  # type: ignore[override]
        return self._approach is None and self._started

    def velocity(self, pm: PointMass) -> Vec3:
        px, py, pz = pm.position
        if not self._started:
            self._started = True
            if math.hypot(self.x - px, self.y - py) > self.radius:
                self._approach = Goto(pm.position, (self.x, self.y, pz), self.speed, self.radius)
        if self._approach is not None:
            if not self._approach.done(pm):
                return self._approach.velocity(pm)
            self._approach = None
        p: DynamicsParams = pm.params
        slow = min(self.land_speed, p.max_descent)
        room = max(0.0, pz - self.slow_altitude)
        # Fast above slow_altitude, braking so as to be at the landing speed when reaching it.
        vz = -min(
            p.max_descent, math.sqrt(slow * slow + 2.0 * p.max_accel_z * p.brake_fraction * room)
        )
        k = p.cross_track_gain
        return (k * (self.x - px), k * (self.y - py), vz)

    def done(self, pm: PointMass) -> bool:
        return self._started and self._approach is None and pm.position[2] <= 0.0


@dataclass
class ReturnToLaunch(Task):
    """Climb to ``altitude`` (if lower), fly above ``home`` at ``speed`` and land there."""

    home: Vec3
    altitude: float
    speed: float
    land_speed: float = 0.7
    radius: float = 1.0
    _phase: Task | None = field(default=None, repr=False)
    _step: int = field(default=0, repr=False)

    @property
    def landing(self) -> bool:  # type: ignore[override]
        return self._step == 3

    def _next(self, pm: PointMass) -> None:
        x, y, z = pm.position
        hx, hy, _ = self.home
        if self._step == 0:
            self._step = 1
            if z < self.altitude - self.radius:
                self._phase = Goto(pm.position, (x, y, self.altitude), self.speed, self.radius)
                return
        if self._step == 1:
            self._step = 2
            cruise = max(z, self.altitude)
            self._phase = Goto(pm.position, (hx, hy, cruise), self.speed, self.radius)
            return
        self._step = 3
        self._phase = Land(hx, hy, self.speed, self.land_speed, radius=self.radius)

    def velocity(self, pm: PointMass) -> Vec3:
        if self._phase is None:
            self._next(pm)
        while self._step < 3 and self._phase is not None and self._phase.done(pm):
            self._next(pm)
        assert self._phase is not None
        return self._phase.velocity(pm)

    def done(self, pm: PointMass) -> bool:
        return self._step == 3 and self._phase is not None and self._phase.done(pm)
