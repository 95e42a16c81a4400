"""The knots a UAV's trajectory passes, and the trajectory through them.

A :class:`Knot` is a waypoint of the plan (or a vertex added by the repairs)
with what the solver needs to know about it: whether the UAV rests there,
whether its times are synchronisation times (never moved), the speed limit of
the leg that starts there, and, for cruise knots and pinned vertices, a
prescribed velocity. :func:`solve_knots` turns a knot sequence into a
:class:`~gcsplan.planning.model.Trajectory`: one minimum-snap motion segment per
leg, and a constant segment for every hold.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass, fields
from operator import attrgetter
from typing import Literal, NamedTuple, TypeVar

import numpy as np
from numpy.typing import NDArray

from ..errors import PlanningError
from .minsnap import solve_min_snap
from .model import Trajectory, Waypoint, WaypointKind

__all__ = [
    "Knot",
    "KnotColumns",
    "assemble",
    "check_times",
    "describe",
    "knot_arrays",
    "knot_columns",
    "make_knot",
    "make_waypoint",
    "solve_knots",
]

FloatArray = NDArray[np.float64]
Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class Knot:
    """A point the trajectory passes at a fixed time.

    ``waypoint`` carries position (ENU m) and times (s); ``rest`` stops there
    (v = a = j = 0); ``sync`` times must never move; ``leg_limit`` (m/s) and
    ``leg_zone`` describe the leg that starts here (``leg_zone`` is the zone id
    when it is the son's leg inside its zone); ``velocity`` is prescribed (m/s,
    ENU) at ramp knots and pinned vertices, with ``acceleration`` (m/s^2, zero
    when None) and zero jerk; ``origin`` says who made the knot: the plan, the
    collision repair or the limit repair (``"ramp"``: the phase changes of a
    speed profile).
    """

    waypoint: Waypoint
    rest: bool
    sync: bool
    leg_limit: float
    leg_zone: str | None = None
    velocity: Vec3 | None = None
    origin: Literal["plan", "collision", "ramp"] = "plan"
    acceleration: Vec3 | None = None


_WAYPOINT_FIELDS = ("kind", "enu", "arrival", "departure", "id", "stop", "zone")
_KNOT_FIELDS = (
    "waypoint", "rest", "sync", "leg_limit", "leg_zone", "velocity", "origin", "acceleration"
)
_DIRECT = all(
    tuple(f.name for f in fields(cls)) == names
    and not hasattr(cls, "__post_init__")
    and "__slots__" not in vars(cls)
    for cls, names in ((Waypoint, _WAYPOINT_FIELDS), (Knot, _KNOT_FIELDS))
)
"""Whether :func:`make_waypoint` and :func:`make_knot` may fill an instance's fields directly."""

_new = object.__new__
_T = TypeVar("_T")


def _filled(cls: type[_T], names: tuple[str, ...], values: tuple[object, ...]) -> _T:
    """An instance of ``cls`` whose ``__dict__`` gets ``names`` = ``values`` (no __init__)."""
    obj = _new(cls)
    obj.__dict__.update(zip(names, values, strict=True))
    return obj


def make_waypoint(
    kind: WaypointKind,
    enu: Vec3,
    arrival: float,
    departure: float,
    id: str | None,
    stop: bool,
    zone: str | None,
) -> Waypoint:
    """``Waypoint(kind, enu, arrival, departure, id, stop, zone)``, built for the hot loops.

    A frozen dataclass sets every field through ``object.__setattr__``; the limit repair
    makes hundreds of knots per route, so this stores the fields in the new instance's
    ``__dict__`` instead. The result is the same object (equal, same hash, same repr);
    where the class has other fields, a ``__post_init__`` or slots, it is the
    constructor itself.
    """
    if not _DIRECT:
        return Waypoint(kind, enu, arrival, departure, id, stop, zone)
    return _filled(Waypoint, _WAYPOINT_FIELDS, (kind, enu, arrival, departure, id, stop, zone))


def make_knot(
    waypoint: Waypoint,
    rest: bool,
    sync: bool,
    leg_limit: float,
    leg_zone: str | None,
    velocity: Vec3 | None,
    origin: Literal["plan", "collision", "ramp"],
    acceleration: Vec3 | None,
) -> Knot:
    """``Knot(...)`` with every field given, built like :func:`make_waypoint`."""
    if not _DIRECT:
        return Knot(waypoint, rest, sync, leg_limit, leg_zone, velocity, origin, acceleration)
    values = (waypoint, rest, sync, leg_limit, leg_zone, velocity, origin, acceleration)
    return _filled(Knot, _KNOT_FIELDS, values)


def knot_arrays(knots: Sequence[Knot]) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Positions (K, 3) m, arrival (K,) s and departure (K,) s of the knots (built with
    ``np.fromiter``, without temporary lists of tuples: this runs once per interval solve)."""
    ws = [k.waypoint for k in knots]
    n = len(ws)
    p = np.fromiter(itertools.chain.from_iterable(w.enu for w in ws), float, 3 * n)
    arr = np.fromiter((w.arrival for w in ws), float, n)
    dep = np.fromiter((w.departure for w in ws), float, n)
    return p.reshape(n, 3), arr, dep


class KnotColumns(NamedTuple):
    """What the solve and the checks read of every knot, as arrays: ``rest`` (K,), ``moving``
    (K,) (a prescribed velocity and not at rest), ``velocity`` and ``acceleration`` (K, 3)
    (m/s, m/s^2; zero where None) and the legs' speed ``limits`` (K-1,) m/s."""

    rest: NDArray[np.bool_]
    moving: NDArray[np.bool_]
    velocity: FloatArray
    acceleration: FloatArray
    limits: FloatArray


_REST, _LIMIT = attrgetter("rest"), attrgetter("leg_limit")
_VELOCITY, _ACCELERATION = attrgetter("velocity"), attrgetter("acceleration")
_ZERO = (0.0, 0.0, 0.0)


def knot_columns(knots: Sequence[Knot]) -> KnotColumns:
    """:class:`KnotColumns` of the knots, in one pass per attribute."""
    n = len(knots)
    rest = np.fromiter(map(_REST, knots), bool, n)
    vels = list(map(_VELOCITY, knots))
    has_v = np.fromiter((v is not None for v in vels), bool, n)
    vel = np.fromiter(itertools.chain.from_iterable([v or _ZERO for v in vels]), float, 3 * n)
    accs = [a or _ZERO for a in map(_ACCELERATION, knots)]
    acc = np.fromiter(itertools.chain.from_iterable(accs), float, 3 * n)
    limits = np.fromiter(map(_LIMIT, knots[: n - 1]), float, max(n - 1, 0))
    return KnotColumns(rest, has_v & ~rest, vel.reshape(n, 3), acc.reshape(n, 3), limits)


def describe(knot: Knot, index: int) -> str:
    """``waypoint 4 (target t3)``, ``waypoint 9 (entry of zone z1)``: for messages."""
    w = knot.waypoint
    label = w.kind if w.id is None else f"{w.kind} {w.id}"
    if w.zone is not None and w.kind in ("entry", "exit", "father"):
        label += f" of zone {w.zone}"
    return f"waypoint {index} ({label})"


def check_times(knots: Sequence[Knot], uav: int) -> tuple[FloatArray, FloatArray, FloatArray]:
    """:func:`knot_arrays` of knots in strict time order, each left after it is reached.

    Raises
    ------
    PlanningError
        Fewer than two knots, a knot reached before the previous one is left, or a
        knot left before it is reached (the message names UAV and waypoints).
    """
    if len(knots) < 2:
        raise PlanningError(f"UAV {uav}: a trajectory needs at least two waypoints")
    p, arr, dep = knot_arrays(knots)
    bad = np.flatnonzero(~(arr[1:] - dep[:-1] > 0))
    if bad.size:
        i = int(bad[0])
        raise PlanningError(
            f"UAV {uav}: {describe(knots[i + 1], i + 1)} is reached at {arr[i + 1]:.3f} s, "
            f"not after {describe(knots[i], i)} is left at {dep[i]:.3f} s"
        )
    if np.any(dep < arr):
        i = int(np.flatnonzero(dep < arr)[0])
        raise PlanningError(f"UAV {uav}: {describe(knots[i], i)} departs before it arrives")
    return p, arr, dep


def solve_knots(knots: Sequence[Knot], uav: int) -> tuple[Trajectory, FloatArray, FloatArray]:
    """The minimum-snap trajectory through the knots, with a hold segment at every hold.

    Returns ``(trajectory, coefficients (3, K-1, 8) of the motion legs, leg durations)``.

    Raises
    ------
    PlanningError
        Fewer than two knots, a knot reached before the previous one is left, or a
        knot left before it is reached (the message names UAV and waypoints).
    """
    p, arr, dep = check_times(knots, uav)
    tau = arr[1:] - dep[:-1]
    hold = dep - arr
    fixed = np.array([k.rest or k.velocity is not None for k in knots])

    deriv = np.zeros((len(knots), 3, 3))
    for i, k in enumerate(knots):
        if k.velocity is not None and not k.rest:
            deriv[i, 0] = k.velocity
            if k.acceleration is not None:
                deriv[i, 1] = k.acceleration
    coef = solve_min_snap(tau, p, fixed, deriv)
    return assemble(p, arr, hold, coef, tau), coef, tau


def assemble(
    points: FloatArray, arrival: FloatArray, hold: FloatArray, coef: FloatArray, tau: FloatArray
) -> Trajectory:
    """The trajectory of motion legs ``coef`` (3, K-1, 8) lasting ``tau`` (K-1,) s between
    knots at ``points`` (K, 3) m, with a constant segment for every ``hold`` (K,) s > 0
    (before the leg that leaves its knot); it starts at ``arrival[0]`` s."""
    has_hold = hold > 0
    n_seg = tau.size + int(np.count_nonzero(has_hold))
    holds_upto = np.cumsum(has_hold)  # holds at knots 0..i
    leg_pos = np.arange(tau.size) + holds_upto[:-1]
    all_coef = np.zeros((3, n_seg, coef.shape[2]))
    times = np.empty(n_seg)
    all_coef[:, leg_pos, :] = coef
    times[leg_pos] = tau
    held = np.flatnonzero(has_hold)
    hold_pos = held + holds_upto[held] - 1
    all_coef[:, hold_pos, 0] = points[held].T
    times[hold_pos] = hold[held]
    return Trajectory(start_time=float(arrival[0]), segment_times=times, coefficients=all_coef)
