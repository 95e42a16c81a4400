"""Comparison of sent and read-back mission items."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from mission_export.items import MissionItem
from mission_export.link.verify import compare_items


def items(n: int, seed: int) -> list[MissionItem]:
    """Seeded waypoints with float params that do not survive float32 exactly."""
    rng = np.random.default_rng(seed)
    return [
        MissionItem(
            seq=i,
            frame=6,
            command=16,
            param1=float(rng.uniform(0, 10)),
            param2=0.1,
            param4=math.nan,
            x=int(rng.integers(-900_000_000, 900_000_000)),
            y=int(rng.integers(-1_800_000_000, 1_800_000_000)),
            z=float(rng.uniform(0, 500)),
        )
        for i in range(n)
    ]


def as_float32(it: MissionItem) -> MissionItem:
    """What the wire returns: every float rounded to float32, current set by the vehicle."""
    f = lambda v: float(np.float32(v))  # noqa: E731
    return replace(
        it,
        param1=f(it.param1),
        param2=f(it.param2),
        param3=f(it.param3),
        param4=f(it.param4),
        z=f(it.z),
        current=1,
    )


@pytest.mark.parametrize("seed", range(10))
def test_wire_rounding_and_nan_match(seed):
    """Items read back as float32, with NaN params and another 'current', compare equal."""
    sent = items(30, seed)
    assert compare_items(sent, [as_float32(it) for it in sent]) is None


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"x": 1}, "x"),
        ({"y": -1}, "y"),
        ({"command": 1}, "command"),
        ({"frame": -3}, "frame"),
        ({"autocontinue": -1}, "autocontinue"),
        ({"param1": 1e-3}, "param1"),
        ({"z": 0.011}, "z"),
    ],
)
def test_one_changed_field_is_named(change, field):
    """A single changed field of item 4 is reported with its item and field name."""
    sent = items(8, 3)
    field_name, delta = next(iter(change.items()))
    got = [as_float32(it) for it in sent]
    got[4] = replace(got[4], **{field_name: getattr(got[4], field_name) + delta})
    diff = compare_items(sent, got)
    assert diff is not None and diff.startswith(f"item 4 {field}:")


def test_nan_versus_number_differs():
    """NaN sent, 0 read back (a vehicle that drops 'no change') is a difference."""
    sent = items(2, 1)
    got = [replace(as_float32(it), param4=0.0) for it in sent]
    assert "2 items differ; first: item 0 param4" in compare_items(sent, got)


def test_altitude_within_a_centimetre():
    """Altitudes 9 mm off pass; lengths that differ are reported as counts."""
    sent = items(3, 2)
    assert compare_items(sent, [replace(as_float32(it), z=it.z + 0.009) for it in sent]) is None
    assert compare_items(sent, sent[:2]) == "3 items sent, 2 read back"


def test_skip_first_ignores_only_item_zero():
    """skip_first ignores item 0 and still checks the others."""
    sent = items(3, 4)
    got = [replace(as_float32(sent[0]), x=0, z=999.0), *[as_float32(it) for it in sent[1:]]]
    assert compare_items(sent, got) is not None
    assert compare_items(sent, got, skip_first=True) is None
    got[2] = replace(got[2], y=got[2].y + 5)
    assert compare_items(sent, got, skip_first=True).startswith("item 2 y:")


def _waypoint(seq: int, hold: float, radius: float) -> MissionItem:
    return MissionItem(
        seq=seq, frame=3, command=16, param1=hold, param2=radius, x=601700000, y=249398000, z=20.0
    )


@pytest.mark.parametrize("seed", range(5))
def test_ardupilot_storage_model_accepts_what_arducopter_keeps_and_nothing_else(seed):
    """Holds truncated to whole seconds and radii dropped match under the ArduPilot model only;
    any other change (a second less, a moved point, a changed speed) is still a mismatch."""
    from mission_export.items import MavCmd
    from mission_export.stored import ardupilot_stored

    rng = np.random.default_rng(seed)
    sent = [_waypoint(i, float(rng.uniform(0, 60)), float(rng.uniform(0.1, 2))) for i in range(8)]
    sent.append(
        MissionItem(seq=8, frame=2, command=int(MavCmd.DO_CHANGE_SPEED), param1=1, param2=4.25,
                    param3=-1)
    )
    kept = [
        replace(it, param1=float(int(it.param1)), param2=0.0) if it.command == 16 else it
        for it in sent
    ]
    assert compare_items(sent, kept) is not None  # the exact comparison sees the difference
    assert compare_items(sent, kept, stored=ardupilot_stored) is None
    k = int(rng.integers(0, 8))
    short = list(kept)
    short[k] = replace(kept[k], param1=kept[k].param1 - 1)
    assert f"item {k} param1" in compare_items(sent, short, stored=ardupilot_stored)
    moved = list(kept)
    moved[k] = replace(kept[k], x=kept[k].x + 1)
    assert f"item {k} x" in compare_items(sent, moved, stored=ardupilot_stored)
    slow = list(kept)
    slow[8] = replace(kept[8], param2=4.0)
    assert "item 8 param2" in compare_items(sent, slow, stored=ardupilot_stored)
