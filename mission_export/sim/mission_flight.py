"""Mission mode: fly the exported mission items on the simulated fleet.

The flow that works on PX4 and ArduPilot alike: upload mission and fence to every vehicle and
verify each by download (:func:`~mission_export.link.fleet_upload.upload_fleet`), arm every
vehicle, fast-forward the clock, send MAV_CMD_MISSION_START to all of them in one burst (that
instant is mission time 0), and record until every vehicle has landed and disarmed itself.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

from gcsplan.errors import LinkError

from ..link.connection import VehicleLink
from ..link.fleet_upload import FleetUploadParams, VehiclePlan, upload_fleet
from ..link.mav import mavlink
from .fleet_run import SimFleet

__all__ = ["fly_missions", "upload_all"]


def upload_all(sim: SimFleet) -> None:
    """Upload and verify every UAV's mission and fence; LinkError naming the failures."""
    plans = []
    by_name = {}
    for u in sim.inputs.uavs:
        v = sim.vehicle(u.id)
        plans.append(
            VehiclePlan(
                u.name,
                u.sysid,
                v.url,
                u.mission,
                u.fence,
                u.rally,
                skip_home_item=sim.flavour == "ardupilot",
            )
        )
        by_name[u.name] = u.id

    @contextmanager
    def opener(plan: VehiclePlan) -> Iterator[VehicleLink]:
        with sim.link(by_name[plan.name]) as link:
            yield link

    params = FleetUploadParams(transfer=sim.params.transfer, connection=sim.params.connection)
    outcomes = upload_fleet(plans, params, open_link=opener)
    for o in outcomes:
        sim.progress.say(o.line())
    failed = [o for o in outcomes if not o.ok]
    if failed:
        raise LinkError("upload failed: " + "; ".join(f"{o.name}: {o.error}" for o in failed))


def _raise_failures(what: str, errors: dict[int, Exception | None]) -> None:
    bad = {uid: e for uid, e in errors.items() if e is not None}
    if bad:
        raise LinkError(f"{what} failed: " + "; ".join(str(e) for e in bad.values()))


def fly_missions(sim: SimFleet) -> list[int]:
    """Upload, arm, start together, fly; returns the UAVs that did not land in time."""
    upload_all(sim)
    _raise_failures("arming", sim.command_all(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0))
    sim.warp()
    sim.mark_start()
    _raise_failures("mission start", sim.command_all(mavlink.MAV_CMD_MISSION_START, 0.0, 0.0))
    return sim.wait_until_landed()
