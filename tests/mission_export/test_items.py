"""MissionItem's field tuple: the dataclass's own field order, and MAVSDK's raw item order."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from mavsdk.plugins.mission_raw.mission_raw import MissionItem as RawItem

from mission_export.items import MavCmd, MavFrame, MissionItem


def random_item(rng: np.random.Generator) -> MissionItem:
    return MissionItem(
        seq=int(rng.integers(0, 1000)),
        frame=int(rng.choice([MavFrame.MISSION, MavFrame.GLOBAL_RELATIVE_ALT_INT])),
        command=int(rng.choice([MavCmd.NAV_WAYPOINT, MavCmd.DO_CHANGE_SPEED, MavCmd.NAV_LAND])),
        current=int(rng.integers(0, 2)),
        autocontinue=int(rng.integers(0, 2)),
        param1=float(rng.uniform(-10, 10)),
        param2=float(rng.uniform(-10, 10)),
        param3=float(rng.uniform(-10, 10)),
        param4=float(rng.uniform(-10, 10)),
        x=int(rng.integers(-900_000_000, 900_000_000)),
        y=int(rng.integers(-1_800_000_000, 1_800_000_000)),
        z=float(rng.uniform(-50, 500)),
        mission_type=int(rng.integers(0, 3)),
    )


@pytest.mark.parametrize("seed", range(5))
def test_fields_follow_the_dataclass_and_build_mavsdk_raw_items(seed: int) -> None:
    """fields() lists the dataclass fields in order, and MAVSDK's raw MissionItem built from it
    positionally has every field, by name, equal to ours."""
    rng = np.random.default_rng(seed)
    names = [f.name for f in dataclasses.fields(MissionItem)]
    for _ in range(20):
        item = random_item(rng)
        assert item.fields() == dataclasses.astuple(item)
        raw = RawItem(*item.fields())
        for name in names:
            want = getattr(item, name)
            got = getattr(raw, name)
            if isinstance(want, float):  # MAVSDK keeps params and z as float32
                assert got == pytest.approx(want, rel=1e-6, abs=1e-6), name
            else:
                assert got == want, name
