"""Small FleetPlans built from the model (no planner), for the report tests."""

from __future__ import annotations

from collections.abc import Sequence
from types import SimpleNamespace

import numpy as np
import pytest

from gcsplan.planning.model import (
    FatherRole,
    FleetPlan,
    ObstacleSummary,
    ScenarioSummary,
    Trajectory,
    UavPlan,
    Waypoint,
    ZonePlan,
    ZoneSummary,
)

CRUISE, CHALL, ACCEL = 8.0, 2.0, 3.0


def summary(attribution: str | None = None, targets: int = 6) -> ScenarioSummary:
    """A 200 m square scene: two buildings (one with a courtyard), a no-fly zone, two zones."""
    sq = ((-5.0, -5.0), (5.0, -5.0), (5.0, 5.0), (-5.0, 5.0))
    court = tuple((x + 60.0, y + 60.0) for x, y in sq)
    return ScenarioSummary(
        name="unit",
        origin={"lat": 60.17, "lon": 24.94, "alt": 10.0},
        ground_alt_amsl=10.0,
        depot=(0.0, 0.0, 0.0),
        targets={f"t{k + 1}": (20.0 * k - 50.0, 30.0 + 5.0 * k, 15.0) for k in range(targets)},
        obstacles=(
            ObstacleSummary(
                "b1", "building", ((40, 40), (80, 40), (80, 80), (40, 80)), 0, 30, holes=(court,)
            ),
            ObstacleSummary("b2", "building", ((-80, 40), (-60, 40), (-60, 90), (-80, 90)), 0, 20),
            ObstacleSummary(
                "nf", "no_fly", ((-80, -80), (-40, -80), (-40, -40), (-80, -40)), 0, 120
            ),
        ),
        zones=(
            ZoneSummary("za", ((10, 60), (30, 60), (30, 90), (10, 90)), 0, 25, 1, ("t4",)),
            ZoneSummary("zb", ((-30, -30), (-10, -30), (-10, -10), (-30, -10)), 0, 25, 1, ()),
        ),
        cruise_speed=CRUISE,
        challenging_speed=CHALL,
        max_acceleration=ACCEL,
        safety_margin=3.0,
        attribution=attribution,
    )


def linear_trajectory(points: np.ndarray, times: np.ndarray) -> Trajectory:
    """Piecewise linear (degree 1) trajectory through ``points`` (N, 3) at ``times`` (N,)."""
    dt = np.diff(times)
    vel = np.diff(points, axis=0) / dt[:, None]
    co = np.stack([points[:-1].T, vel.T], axis=2)  # (3, N-1, 2)
    return Trajectory(float(times[0]), dt, co)


def timed_waypoints(
    points: np.ndarray, speed: float, hold: Sequence[float] | None = None
) -> tuple[Waypoint, ...]:
    """Waypoints through ``points`` flown at ``speed``, holding ``hold[i]`` s at each."""
    hold = list(hold) if hold is not None else [0.0] * len(points)
    out, t = [], 0.0
    for i, p in enumerate(points):
        if i:
            t += float(np.linalg.norm(points[i] - points[i - 1])) / speed
        kind = "slot" if i in (0, len(points) - 1) else "target"
        wid = None if kind == "slot" else f"t{i}"
        out.append(Waypoint(kind, tuple(map(float, p)), t, t + hold[i], wid))  # type: ignore[arg-type]
        t += hold[i]
    return tuple(out)


def make_plan(
    m: int,
    seed: int,
    trajectories: bool = False,
    attribution: str | None = None,
    min_separation: float | None = None,
) -> FleetPlan:
    """m UAVs on random routes at 4 m/s; UAV 1 is son of zone za, UAV 2 (if any) its father."""
    rng = np.random.default_rng(seed)
    s = summary(attribution)
    uavs = []
    for h in range(m):
        home = np.array([3.0 * h, -3.0, 0.0])
        inner = rng.uniform([-90, -90, 5], [90, 90, 40], size=(int(rng.integers(1, 5)), 3))
        pts = np.vstack([home, inner, home])
        wps = timed_waypoints(pts, 4.0)
        traj = None
        if trajectories:
            traj = linear_trajectory(pts, np.array([w.arrival for w in wps]))
        length = float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum())
        uavs.append(UavPlan(h + 1, wps, length, wps[-1].arrival, tuple(home), traj))  # type: ignore[arg-type]
    fathers = (FatherRole(2, (20.0, 55.0, 15.0), "side-0", "hover"),) if m > 1 else ()
    zones = (ZonePlan("za", 1, fathers, 2.0, 6.0), ZonePlan("zb", None, (), None, None))
    return FleetPlan(
        scenario=s,
        uavs=tuple(uavs),
        zones=zones,
        mission_time=max(u.flight_time for u in uavs),
        min_separation=min_separation,
        timings={"timing": 0.25, "edges": 0.5, "assignment": 1.25},
    )


@pytest.fixture(scope="session")
def plan_factory():
    """:func:`make_plan` for tests (fixture, since test modules cannot import conftest)."""
    return make_plan


@pytest.fixture(scope="session")
def helpers():
    """The other builders of this file, by name."""
    return SimpleNamespace(
        summary=summary, linear_trajectory=linear_trajectory, timed_waypoints=timed_waypoints
    )
