"""Point-mass multicopter: speed and acceleration limits, and simple stable guidance laws.

Everything is metres and seconds in the vehicle's local ENU frame (x east, y north, z up, origin
at home on the ground). The model is one point with velocity; each physics step the guidance law
gives a desired velocity and the point mass moves its velocity toward it by at most the
acceleration limit (horizontal and vertical separately), then clamps horizontal speed, climb and
descent rates. Position integrates with the trapezoidal rule.

Guidance along a straight leg (:func:`leg_velocity`) flies at the commanded speed, brakes on the
curve ``v = sqrt(v_end**2 + 2 a d)`` so that it reaches the leg's end at ``v_end`` (0 for a stop)
and pulls back onto the line with a cross-track term. With ``v_end`` > 0 it does not stop at a
pass-through waypoint; :func:`corner_speed` gives the speed at which a turn of a given angle fits
inside the acceptance radius. Pure Python scalars: one vehicle's step is a handful of float
operations, cheaper than small numpy arrays.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from gcsplan.errors import ParameterError

__all__ = [
    "DynamicsParams",
    "Leg",
    "PointMass",
    "Vec3",
    "corner_speed",
    "goto_velocity",
    "leg_velocity",
]

Vec3 = tuple[float, float, float]
_EPS = 1e-9


@dataclass(frozen=True)
class DynamicsParams:
    """Limits and gains of the simulated multicopter.

    Parameters
    ----------
    max_speed : float
        Horizontal speed limit, m/s.
    max_climb, max_descent : float
        Vertical speed limits, m/s (both positive).
    max_accel : float
        Horizontal acceleration limit, m/s^2.
    max_accel_z : float
        Vertical acceleration limit, m/s^2.
    brake_fraction : float
        Share of the acceleration limit the braking curves plan with (0.5..1); the rest is
        margin so that braking never saturates.
    cross_track_gain : float
        Gain pulling the vehicle back onto a leg's line, 1/s.
    dt : float
        Physics step, seconds of simulated time.
    """

    max_speed: float = 15.0
    max_climb: float = 3.0
    max_descent: float = 2.0
    max_accel: float = 3.0
    max_accel_z: float = 2.0
    brake_fraction: float = 0.95
    cross_track_gain: float = 1.0
    dt: float = 0.05

    def __post_init__(self) -> None:
        for name in ("max_speed", "max_climb", "max_descent", "max_accel", "max_accel_z", "dt"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ParameterError(f"dynamics {name}: expected a number > 0, got {value!r}")
        if not 0.5 <= self.brake_fraction <= 1.0:
            raise ParameterError(
                f"dynamics brake_fraction: expected 0.5..1, got {self.brake_fraction!r}"
            )
        if not 0.0 <= self.cross_track_gain <= 0.5 / self.dt:
            raise ParameterError(
                f"dynamics cross_track_gain: expected 0..{0.5 / self.dt:g} 1/s, "
                f"got {self.cross_track_gain!r}"
            )


@dataclass(frozen=True)
class Leg:
    """A straight segment to fly, local ENU metres.

    ``speed`` is the commanded path speed (m/s); ``end_speed`` the speed to pass ``end`` with
    (0 to stop there).
    """

    start: Vec3
    end: Vec3
    speed: float
    end_speed: float = 0.0
    _geometry: tuple[float, Vec3] = field(init=False, repr=False, compare=False)
    _limits: dict[int, tuple[float, float]] = field(
        init=False, repr=False, compare=False, default_factory=dict
    )

    def __post_init__(self) -> None:
        n = math.dist(self.start, self.end)
        u = (
            (0.0, 0.0, 0.0)
            if n < _EPS
            else tuple((e - s) / n for s, e in zip(self.start, self.end, strict=True))
        )
        object.__setattr__(self, "_geometry", (n, u))

    @property
    def length(self) -> float:
        """Length, metres."""
        return self._geometry[0]

    def direction(self) -> Vec3:
        """Unit vector from start to end ((0, 0, 0) for a zero-length leg)."""
        return self._geometry[1]

    def limits(self, p: DynamicsParams) -> tuple[float, float]:
        """Largest speed and planned braking deceleration along the leg (cached per params)."""
        key = id(p)
        got = self._limits.get(key)
        if got is None:
            got = self._limits[key] = _limits_along(self.direction(), p)
        return got


class PointMass:
    """Position and velocity of one vehicle, stepped toward a desired velocity.

    Parameters
    ----------
    params : DynamicsParams
        Limits.
    position : Vec3
        Initial position, local ENU metres (z >= 0).
    """

    def __init__(self, params: DynamicsParams, position: Vec3 = (0.0, 0.0, 0.0)) -> None:
        self.params = params
        self.position: Vec3 = (float(position[0]), float(position[1]), max(0.0, float(position[2])))
        self.velocity: Vec3 = (0.0, 0.0, 0.0)
        self.acceleration: Vec3 = (0.0, 0.0, 0.0)

    def step(self, desired: Vec3, dt: float | None = None) -> None:
        """Advance ``dt`` seconds (default the params' step) toward velocity ``desired``."""
        p = self.params
        dt = p.dt if dt is None else dt
        vx, vy, vz = self.velocity
        dvx, dvy, dvz = desired[0] - vx, desired[1] - vy, desired[2] - vz
        dh = math.hypot(dvx, dvy)
        lim = p.max_accel * dt
        if dh > lim:
            dvx, dvy = dvx * lim / dh, dvy * lim / dh
        limz = p.max_accel_z * dt
        dvz = min(max(dvz, -limz), limz)
        nx, ny, nz = vx + dvx, vy + dvy, vz + dvz
        h = math.hypot(nx, ny)
        if h > p.max_speed:
            nx, ny = nx * p.max_speed / h, ny * p.max_speed / h
        nz = min(max(nz, -p.max_descent), p.max_climb)
        x, y, z = self.position
        x += 0.5 * (vx + nx) * dt
        y += 0.5 * (vy + ny) * dt
        z += 0.5 * (vz + nz) * dt
        if z <= 0.0:
            z = 0.0
            nz = max(nz, 0.0)
        self.acceleration = ((nx - vx) / dt, (ny - vy) / dt, (nz - vz) / dt)
        self.position = (x, y, z)
        self.velocity = (nx, ny, nz)

    def stop_on_ground(self) -> None:
        """Put the vehicle at rest on the ground below its position."""
        self.position = (self.position[0], self.position[1], 0.0)
        self.velocity = (0.0, 0.0, 0.0)
        self.acceleration = (0.0, 0.0, 0.0)

    @property
    def speed(self) -> float:
        """3-D speed, m/s."""
        return math.hypot(*self.velocity)


def _limits_along(u: Vec3, p: DynamicsParams) -> tuple[float, float]:
    """Largest speed and planned braking deceleration along unit direction ``u``."""
    uh = math.hypot(u[0], u[1])
    uz = u[2]
    vmax = math.inf
    amax = math.inf
    if uh > _EPS:
        vmax = p.max_speed / uh
        amax = p.max_accel / uh
    if abs(uz) > _EPS:
        vmax = min(vmax, (p.max_climb if uz > 0 else p.max_descent) / abs(uz))
        amax = min(amax, p.max_accel_z / abs(uz))
    if not math.isfinite(vmax):
        return 0.0, p.max_accel * p.brake_fraction
    return vmax, amax * p.brake_fraction


def leg_velocity(leg: Leg, position: Vec3, p: DynamicsParams) -> Vec3:
    """Desired velocity (ENU m/s) to fly ``leg`` from ``position``.

    Along the leg: the commanded speed, capped by the braking curve to ``end_speed`` at the end
    and by the speed limits in the leg's direction. Across: ``cross_track_gain`` times the
    distance to the line, so the vehicle converges onto it without overshoot.
    """
    u = leg.direction()
    if u == (0.0, 0.0, 0.0):
        return goto_velocity(leg.end, position, p, leg.speed)
    vmax, amax = leg.limits(p)
    vcmd = min(leg.speed, vmax)
    vend = min(leg.end_speed, vcmd)
    rx, ry, rz = (leg.end[0] - position[0], leg.end[1] - position[1], leg.end[2] - position[2])
    d = rx * u[0] + ry * u[1] + rz * u[2]  # distance to go along the leg
    if d > 0:
        s = min(vcmd, math.sqrt(vend * vend + 2.0 * amax * d))
        if vend == 0.0:
            s = min(s, d / p.dt)  # land on the end point instead of stepping past it
    elif vend > 0.0:
        s = vend  # passed the end; the executor switches legs
    else:
        s = -min(vcmd, math.sqrt(2.0 * amax * -d), -d / p.dt)
    ex, ey, ez = rx - d * u[0], ry - d * u[1], rz - d * u[2]  # from position to the line
    e = math.sqrt(ex * ex + ey * ey + ez * ez)
    if e < 1e-9:
        return (s * u[0], s * u[1], s * u[2])
    # Proportional, but never faster than a braking curve on half the smaller acceleration
    # limit (the other half is the along-track's), so the vehicle joins the line without
    # crossing it.
    a_lat = 0.5 * p.brake_fraction * min(p.max_accel, p.max_accel_z)
    k = min(p.cross_track_gain, math.sqrt(a_lat / e))
    return (s * u[0] + k * ex, s * u[1] + k * ey, s * u[2] + k * ez)


def goto_velocity(target: Vec3, position: Vec3, p: DynamicsParams, speed: float = math.inf) -> Vec3:
    """Desired velocity to go straight to ``target`` and stop there, at most ``speed`` m/s."""
    rx, ry, rz = (target[0] - position[0], target[1] - position[1], target[2] - position[2])
    d = math.sqrt(rx * rx + ry * ry + rz * rz)
    if d < 1e-6:
        return (0.0, 0.0, 0.0)
    u = (rx / d, ry / d, rz / d)
    vmax, amax = _limits_along(u, p)
    s = min(speed, vmax, math.sqrt(2.0 * amax * d), d / p.dt)
    return (s * u[0], s * u[1], s * u[2])


def corner_speed(u_in: Vec3, u_out: Vec3, radius: float, p: DynamicsParams) -> float:
    """Speed at which a turn from direction ``u_in`` to ``u_out`` fits in ``radius`` metres.

    Turning by angle ``theta`` at speed ``v`` changes the velocity by ``2 v sin(theta/2)``; at
    the acceleration limit ``a`` that takes a path of about ``2 v**2 sin(theta/2) / a``, which
    must fit in the ``2 radius`` around the corner: ``v = sqrt(a radius / sin(theta/2))``.
    Returns ``inf`` for a straight continuation and 0 for a reversal.
    """
    dot = max(-1.0, min(1.0, sum(a * b for a, b in zip(u_in, u_out, strict=True))))
    half = math.sin(0.5 * math.acos(dot))
    if half < 1e-6:
        return math.inf
    if dot <= -0.999:
        return 0.0
    return math.sqrt(p.max_accel * p.brake_fraction * max(radius, 0.0) / half)
