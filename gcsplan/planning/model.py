"""The result of planning: routes, schedule, trajectories and metrics in one FleetPlan.

A :class:`FleetPlan` is the only thing :mod:`mission_export` reads. It is
self-contained: besides the per-UAV results it carries a
:class:`ScenarioSummary` (origin, obstacles, zones, limits) so that an exporter
can write geofences and checks without the scenario files. All coordinates are
metres in the scenario's local ENU frame; all times are seconds from the common
mission start t = 0. JSON I/O lives in :mod:`gcsplan.planning.plan_io`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..geodesy import LocalFrame

__all__ = [
    "FatherRole",
    "FleetPlan",
    "ObstacleSummary",
    "ScenarioSummary",
    "Trajectory",
    "UavPlan",
    "Waypoint",
    "WaypointKind",
    "ZonePlan",
    "ZoneSummary",
]

Point3 = tuple[float, float, float]
FloatArray = NDArray[np.float64]

WaypointKind = Literal["slot", "depot", "target", "father", "corner", "entry", "exit", "vertex"]
"""What a waypoint is:

- ``slot``: the UAV's own launch/landing slot (on the ground, or above it after the climb);
- ``depot``: the scenario depot;
- ``target``: a mission target (``id`` is the target id);
- ``father``: a father point of a zone (``zone`` is the zone id);
- ``corner``: an obstacle-avoidance corner, flown through;
- ``entry`` / ``exit``: where the path crosses into / out of a challenging zone (a_h^c, b_h^c);
- ``vertex``: a point added by trajectory repair (collision or limits), flown through.
"""


@dataclass(frozen=True)
class Waypoint:
    """One timed waypoint of a UAV's route.

    ``enu`` metres; ``arrival`` and ``departure`` seconds from mission start
    (``departure - arrival`` is the hold: service time, or a father's hover);
    ``stop`` means the trajectory comes to rest here (velocity, acceleration and
    jerk zero); ``zone`` is the challenging zone this waypoint belongs to, if any.
    """

    kind: WaypointKind
    enu: Point3
    arrival: float
    departure: float
    id: str | None = None
    stop: bool = False
    zone: str | None = None

    @property
    def hold(self) -> float:
        """Seconds spent at this waypoint."""
        return self.departure - self.arrival


#: Times from which :meth:`Trajectory.evaluate` sums column by column.
_COLUMNS_FROM = 2048


def _sum_terms(terms: list[FloatArray]) -> FloatArray:
    """``sum(terms)`` added as numpy's x86-64 ``einsum`` kernel adds a row's products.

    Two lanes (even and odd terms); per block of eight terms each lane adds its four last
    first onto its sum, ``t0 + (t2 + (t4 + (t6 + lane)))``; past the blocks one term per
    lane at a time; then ``0.0 + (lane0 + lane1)`` (lanes start at 0.0, which turns a -0.0
    sum into 0.0 as einsum does). ``terms`` are fresh arrays and are overwritten.
    """
    n = len(terms)
    lanes: list[FloatArray | float] = [0.0, 0.0]
    i = 0
    while n - i >= 8:
        for lane in (0, 1):
            acc = lanes[lane]
            for k in (3, 2, 1, 0):
                term = terms[i + 2 * k + lane]
                acc = np.add(term, acc, out=term)
            lanes[lane] = acc
        i += 8
    while i < n:
        for lane in (0, 1):
            if i + lane < n:
                term = terms[i + lane]
                acc = lanes[lane]
                lanes[lane] = np.add(acc, term, out=term)
        i += 2
    total = np.add(lanes[0], lanes[1])
    return np.add(0.0, total, out=total)


_BASIS_TERMS: dict[tuple[int, int], tuple[FloatArray | None, NDArray[np.int64]]] = {}


def _basis_terms(deg: int, derivative: int) -> tuple[FloatArray | None, NDArray[np.int64]]:
    """The falling factorials ``k_p`` (None where all are 1) and the exponents
    ``max(p - derivative, 0)`` of :meth:`Trajectory.evaluate`'s basis, made once per pair."""
    got = _BASIS_TERMS.get((deg, derivative))
    if got is None:
        powers = np.arange(deg + 1)
        factor = np.ones(deg + 1)
        for j in range(derivative):
            factor = factor * (powers - j)
        expo = np.clip(powers - derivative, 0, None)
        factor.flags.writeable = expo.flags.writeable = False
        got = _BASIS_TERMS[deg, derivative] = (None if derivative == 0 else factor, expo)
    return got


@dataclass(frozen=True, eq=False)
class Trajectory:
    """A piecewise polynomial in ENU, one polynomial per segment and axis.

    Segment ``i`` spans ``[knots[i], knots[i+1]]`` with ``knots = start_time +
    cumsum([0, *segment_times])``. ``coefficients[axis, i, p]`` multiplies
    ``tau**p`` where ``tau = t - knots[i]`` is the local time in the segment,
    powers ascending; axis 0, 1, 2 = x east, y north, z up (metres about the
    scenario origin). Outside ``[start_time, end_time]`` the UAV is at rest at
    the first or last point. The arrays are not to be changed in place (evaluation keeps a
    re-arranged copy of the coefficients).
    """

    start_time: float
    segment_times: FloatArray
    coefficients: FloatArray

    def __post_init__(self) -> None:
        st = np.asarray(self.segment_times, dtype=float)
        co = np.asarray(self.coefficients, dtype=float)
        if st.ndim != 1 or co.ndim != 3 or co.shape[0] != 3 or co.shape[1] != st.shape[0]:
            raise ValueError(
                f"Trajectory: segment_times {st.shape} and coefficients {co.shape} do not match"
            )
        if np.any(st <= 0):
            raise ValueError("Trajectory: segment times must be > 0")
        object.__setattr__(self, "segment_times", st)
        object.__setattr__(self, "coefficients", co)
        object.__setattr__(self, "_knots", self.start_time + np.concatenate([[0.0], np.cumsum(st)]))

    @property
    def degree(self) -> int:
        """Polynomial degree (7 for minimum snap)."""
        return int(self.coefficients.shape[2] - 1)

    @property
    def knots(self) -> FloatArray:
        """Segment boundary times, seconds from mission start, shape ``(N+1,)``."""
        return self._knots  # type: ignore[attr-defined]

    @property
    def end_time(self) -> float:
        """Time of the last point, seconds from mission start."""
        return float(self.knots[-1])

    def evaluate(self, t: ArrayLike, derivative: int = 0) -> FloatArray:
        """Position (0), velocity (1), acceleration (2), jerk (3) or snap (4) at times ``t``.

        Vectorised over ``t`` (seconds from mission start); returns shape ``(len(t), 3)``
        (or ``(3,)`` for a scalar). Outside the time span, position is clamped and the
        derivatives are zero.

        Each value is ``sum_p c_p * k_p * tau**(p - derivative)`` (``k_p`` the derivative's
        falling factorial, the powers from numpy's ``power``), summed by one ``einsum`` for
        a few times and column by column for many (:func:`_sum_terms`: no gathered
        ``(3, T, p)`` block, no ``power`` call for the exponents 0 and 1, the terms added in
        einsum's order, so both give the same bits on x86-64).
        """
        tt = np.asarray(t, dtype=float)
        scalar = tt.ndim == 0
        if tt.ndim != 1:
            tt = np.atleast_1d(tt)
        knots = self.knots
        lo, hi = knots[0], knots[-1]
        # The segment of each time and its local time, as np.clip would give them (clip's
        # ufunc wrapper costs more than the two comparisons; a -0.0 it would turn into 0.0
        # only changes the sign of zero terms, never a sum).
        idx = np.searchsorted(knots, tt, side="right")
        idx -= 1
        np.maximum(idx, 0, out=idx)
        np.minimum(idx, self.segment_times.shape[0] - 1, out=idx)
        tc = np.minimum(np.maximum(tt, lo), hi)
        tau = tc - knots.take(idx)
        if tt.shape[0] < _COLUMNS_FROM:  # few times: one einsum costs less than many calls
            factor, expo = _basis_terms(self.degree, derivative)
            basis_t = tau[:, None] ** expo[None, :]  # (T, deg+1)
            if factor is not None:
                basis_t = factor[None, :] * basis_t
            out = np.einsum("tap,tp->ta", self._rows().take(idx, axis=0), basis_t)
        else:
            out = self._columns(idx, tau, derivative)
        if derivative > 0:
            outside = (tt < lo) | (tt > hi)
            if outside.any():
                out[outside] = 0.0
        return out[0] if scalar else out

    def __getstate__(self) -> dict[str, Any]:
        """The fields for pickling and copying, without the copy kept for evaluation."""
        state = dict(self.__dict__)
        state.pop("_segment_rows", None)
        return state

    def _rows(self) -> FloatArray:
        """The coefficients as one contiguous ``(3, deg + 1)`` block per segment, shape
        ``(N, 3, deg + 1)``, made on first use: gathering whole blocks costs a fraction of
        gathering ``coefficients[:, idx, :]``, and einsum adds each row's products in the
        same order from either layout (the products run along the last, contiguous axis)."""
        rows = self.__dict__.get("_segment_rows")
        if rows is None:
            rows = np.ascontiguousarray(self.coefficients.transpose(1, 0, 2))
            object.__setattr__(self, "_segment_rows", rows)
        return rows

    def _columns(self, idx: np.ndarray, tau: FloatArray, derivative: int) -> FloatArray:
        """The sums of :meth:`evaluate` column by column (see there), shape ``(T, 3)``."""
        deg = self.degree
        # basis[p] = k_p * tau**(p - derivative): a float where the power is 0 (k_p, 0 for
        # the terms the derivative removes), tau itself where it is 1.
        basis: list[FloatArray | float] = []
        for p in range(deg + 1):
            k = 1.0
            for j in range(derivative):
                k *= p - j
            e = p - derivative
            if e <= 0:
                basis.append(k)
                continue
            b = tau if e == 1 else np.power(tau, np.full(tau.shape, float(e)))
            basis.append(b if k == 1.0 else k * b)
        out = np.empty((tau.shape[0], 3))
        for a in range(3):
            columns = self.coefficients[a].T  # (deg + 1, n_seg)
            out[:, a] = _sum_terms([columns[p].take(idx) * basis[p] for p in range(deg + 1)])
        return out

    def sample(self, dt: float) -> tuple[FloatArray, FloatArray]:
        """Times every ``dt`` seconds over the span (last point included) and positions there."""
        n = max(2, int(np.ceil((self.end_time - self.start_time) / dt)) + 1)
        t = np.linspace(self.start_time, self.end_time, n)
        return t, self.evaluate(t)


@dataclass(frozen=True)
class FatherRole:
    """A father of a zone: which UAV, its father point, and how it serves the son.

    ``face`` names the zone face the point lies outside of (``"top"`` or
    ``"side-<k>"``, k the index of the footprint edge); ``mode`` is ``"hover"``
    for a side father that holds its point for the son's whole time in the zone,
    ``"flyover"`` for a top father that flies over the zone through its point.
    """

    uav: int
    point: Point3
    face: str
    mode: Literal["hover", "flyover"]


@dataclass(frozen=True)
class ZonePlan:
    """The cooperation at one challenging zone (paper Table 1).

    ``son`` is the UAV that flies inside; ``entry`` and ``exit`` the common times
    (s) at which son and fathers enter and leave. A zone without targets has no
    son, no fathers and no times: it is an obstacle for everyone.
    """

    id: str
    son: int | None
    fathers: tuple[FatherRole, ...]
    entry: float | None
    exit: float | None

    @property
    def father_ids(self) -> tuple[int, ...]:
        """UAV ids of the fathers, in assignment order."""
        return tuple(f.uav for f in self.fathers)


@dataclass(frozen=True)
class UavPlan:
    """Everything planned for one UAV.

    ``id`` counts from 1. ``home`` is its launch/landing slot on the ground (ENU m);
    ``path_length`` metres along the route polyline; ``flight_time`` seconds from
    mission start to landing; ``max_speed`` (m/s) and ``max_acceleration`` (m/s^2)
    are the largest values reached on the trajectory.
    """

    id: int
    waypoints: tuple[Waypoint, ...]
    path_length: float
    flight_time: float
    home: Point3
    trajectory: Trajectory | None = None
    max_speed: float | None = None
    max_acceleration: float | None = None

    @property
    def target_ids(self) -> tuple[str, ...]:
        """Targets served, in order."""
        return tuple(w.id for w in self.waypoints if w.kind == "target" and w.id is not None)


@dataclass(frozen=True)
class ObstacleSummary:
    """An obstacle prism as the exporter needs it: footprint ring(s) in ENU m, floor, ceiling.

    ``footprint`` is the exterior ring as ``((x, y), ...)``; ``holes`` the interior rings.
    """

    id: str
    kind: Literal["building", "no_fly"]
    footprint: tuple[tuple[float, float], ...]
    floor: float
    ceiling: float
    holes: tuple[tuple[tuple[float, float], ...], ...] = ()


@dataclass(frozen=True)
class ZoneSummary:
    """A challenging zone's geometry and needs, as the exporter needs them."""

    id: str
    footprint: tuple[tuple[float, float], ...]
    floor: float
    ceiling: float
    fathers_needed: int
    target_ids: tuple[str, ...]


@dataclass(frozen=True)
class ScenarioSummary:
    """The parts of the scenario an exporter or checker needs, without the scenario files."""

    name: str
    origin: Mapping[str, float]
    """``{"lat", "lon", "alt"}``: degrees, degrees, metres AMSL (the ground)."""
    ground_alt_amsl: float
    depot: Point3
    targets: Mapping[str, Point3]
    obstacles: tuple[ObstacleSummary, ...]
    zones: tuple[ZoneSummary, ...]
    cruise_speed: float
    challenging_speed: float
    max_acceleration: float
    safety_margin: float
    attribution: str | None = None

    @property
    def frame(self) -> LocalFrame:
        """The local ENU frame of every coordinate in the plan.

        Made once per origin and kept beside the fields (building one makes a pyproj
        transformer, a fraction of a millisecond): equality, repr, pickling and the JSON form
        see the fields only, and an origin mapping changed in place gets a new frame.
        """
        o = self.origin
        key = (o["lat"], o["lon"], o["alt"])
        kept = self.__dict__.get("_frame")
        if kept is None or kept[0] != key:
            kept = (key, LocalFrame(*key))
            object.__setattr__(self, "_frame", kept)
        return kept[1]

    def __getstate__(self) -> dict[str, Any]:
        """The fields for pickling and copying, without the kept frame."""
        state = dict(self.__dict__)
        state.pop("_frame", None)
        return state


@dataclass(frozen=True)
class FleetPlan:
    """The whole plan: scenario summary, one UavPlan per UAV, zone cooperation, metrics.

    ``mission_time`` is the longest flight time (s); ``min_separation`` the
    smallest distance between any two UAVs over the mission (m), sampled at
    <= 0.1 s; ``timings`` the compute seconds of each stage (``edges``,
    ``assignment``, ``timing``, ``trajectory``, ...); ``metrics`` anything else
    worth keeping (JSON-serialisable).
    """

    scenario: ScenarioSummary
    uavs: tuple[UavPlan, ...]
    zones: tuple[ZonePlan, ...]
    mission_time: float
    min_separation: float | None = None
    timings: Mapping[str, float] = field(default_factory=dict)
    metrics: Mapping[str, Any] = field(default_factory=dict)

    def uav(self, uav_id: int) -> UavPlan:
        """The UavPlan with this id (KeyError if there is none)."""
        for u in self.uavs:
            if u.id == uav_id:
                return u
        raise KeyError(uav_id)

    def zone(self, zone_id: str) -> ZonePlan:
        """The ZonePlan with this id (KeyError if there is none)."""
        for z in self.zones:
            if z.id == zone_id:
                return z
        raise KeyError(zone_id)
