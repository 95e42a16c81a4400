"""ScenarioSummary.frame: one LocalFrame per origin, invisible to equality, repr, pickling, JSON."""

from __future__ import annotations

import copy
import pickle

import numpy as np
import pytest

from gcsplan.geodesy import LocalFrame
from gcsplan.planning.model import FleetPlan, ScenarioSummary
from gcsplan.planning.plan_io import plan_from_dict, plan_to_dict


def _summary(lat: float = 60.1699, lon: float = 24.9384, alt: float = 10.0) -> ScenarioSummary:
    return ScenarioSummary(
        name="cache",
        origin={"lat": lat, "lon": lon, "alt": alt},
        ground_alt_amsl=alt,
        depot=(0.0, 0.0, 0.0),
        targets={},
        obstacles=(),
        zones=(),
        cruise_speed=10.0,
        challenging_speed=2.0,
        max_acceleration=4.0,
        safety_margin=3.0,
    )


def test_frame_is_made_once_and_converts_as_a_new_frame():
    """Repeated access returns the same frame, which converts as a freshly made LocalFrame."""
    s = _summary()
    f = s.frame
    assert s.frame is f
    rng = np.random.default_rng(3)
    enu = rng.uniform(-1000, 1000, (50, 3))
    fresh = LocalFrame(60.1699, 24.9384, 10.0)
    assert np.array_equal(np.asarray(f.to_geodetic(enu)), np.asarray(fresh.to_geodetic(enu)))


def test_a_changed_origin_gets_a_new_frame():
    """An origin mapping edited in place is not served the old origin's frame."""
    s = _summary()
    old = s.frame
    s.origin["lat"] = 45.0  # type: ignore[index]
    assert s.frame is not old
    assert s.frame.lat == 45.0


def test_kept_frame_is_invisible_to_equality_repr_and_copies():
    """A summary whose frame was used equals, prints and pickles like one whose was not."""
    used, unused = _summary(), _summary()
    before = repr(used)
    _ = used.frame
    assert used == unused
    assert repr(used) == before == repr(unused)
    for clone in (pickle.loads(pickle.dumps(used)), copy.deepcopy(used), copy.copy(used)):
        assert clone == unused
        assert "_frame" not in vars(clone)
        assert clone.frame.lat == pytest.approx(60.1699)


def test_json_round_trip_is_unchanged_by_the_kept_frame():
    """plan_to_dict of a plan whose frame was used is the same document, and reads back equal."""
    plan = FleetPlan(_summary(), (), (), 0.0)
    doc = plan_to_dict(plan)
    _ = plan.scenario.frame
    assert plan_to_dict(plan) == doc
    assert plan_from_dict(doc) == plan
