"""What a simulation flies and checks against: an export folder and the plan it came from.

The export folder (``gcsplan export``) gives, per UAV, the items to upload (its QGroundControl
``.plan``: mission and geofence), its MAVLink system id, its home and the speed model the
items were timed with (``fleet.json``). The check needs what the folder does not carry — zone
footprints, father points, targets, inflated obstacles, speed limits — and takes it from the
:class:`~gcsplan.planning.model.FleetPlan`: ``PLAN.json`` given explicitly, or ``plan.json``
in the folder. The two are checked against each other (same scenario, same UAVs, same homes)
so that a folder is never judged against another plan.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gcsplan.errors import FormatError
from gcsplan.planning.model import FleetPlan
from gcsplan.planning.plan_io import load_plan

from ..items import MissionItem
from ..manifest import Manifest, read_manifest
from ..qgc_plan import read_qgc_plan

__all__ = ["PLAN_FILE", "SimInputs", "UavInput", "load_inputs"]

#: Name of the plan inside an export folder, looked for when no plan is given.
PLAN_FILE = "plan.json"
_HOME_MATCH_M = 0.5


@dataclass(frozen=True)
class UavInput:
    """One UAV of the export: identity, home, what to upload, and how it was timed.

    ``home`` is (latitude, longitude degrees, altitude m AMSL) of its slot on the ground;
    ``mission`` the upload list (with ArduPilot's home item 0 when exported for ArduPilot);
    ``fence`` the geofence items (mission_type 1); ``rally`` the rally points (mission_type
    2, usually none); ``labels`` the manifest's label per
    mission seq ("takeoff", "entry Z1", "target T3", ...); ``climb_rate`` and
    ``descent_rate`` (m/s) the vertical rates the takeoff and landing were timed with.
    """

    id: int
    sysid: int
    home: tuple[float, float, float]
    home_enu: tuple[float, float, float]
    mission: tuple[MissionItem, ...]
    fence: tuple[MissionItem, ...]
    rally: tuple[MissionItem, ...]
    labels: tuple[str, ...]
    climb_rate: float
    descent_rate: float

    @property
    def name(self) -> str:
        """How messages name this UAV (``uav3``)."""
        return f"uav{self.id}"


@dataclass(frozen=True)
class SimInputs:
    """An export folder read and matched with its plan.

    ``firmware`` is what the items were exported for (``"px4"`` / ``"ardupilot"``);
    ``acceleration`` the speed model's acceleration (m/s^2, None if it assumed instant
    speed changes).
    """

    folder: Path
    manifest: Manifest
    plan: FleetPlan
    plan_path: Path
    firmware: str
    acceleration: float | None
    uavs: tuple[UavInput, ...]

    def uav(self, uav_id: int) -> UavInput:
        """The UAV with this id (KeyError if none)."""
        for u in self.uavs:
            if u.id == uav_id:
                return u
        raise KeyError(uav_id)


def _rate(raw: object, key: str, where: str) -> float:
    block = raw.get(key) if isinstance(raw, dict) else None
    name = "climb_rate_mps" if key == "takeoff" else "descent_rate_mps"
    value = block.get(name) if isinstance(block, dict) else None
    if not isinstance(value, int | float) or isinstance(value, bool) or not value > 0:
        raise FormatError(f"{where}: {key}.{name} must be a number > 0, got {value!r}")
    return float(value)


def _plan_path(folder: Path, plan: str | os.PathLike[str] | None) -> Path:
    if plan is not None:
        return Path(plan)
    inside = folder / PLAN_FILE
    if inside.is_file():
        return inside
    raise FormatError(
        f"{folder}: no {PLAN_FILE} in the export folder; give the plan it was exported from "
        "with --plan PLAN.json (gcsplan plan DIR --json PLAN.json)"
    )


def _match(inputs_folder: Path, manifest: Manifest, plan: FleetPlan, plan_path: Path) -> None:
    """Refuse a plan that is not the one the folder was exported from."""
    doc = manifest.document
    if doc.get("scenario") != plan.scenario.name:
        raise FormatError(
            f"{plan_path}: plan of scenario {plan.scenario.name!r}, but {inputs_folder} was "
            f"exported from {doc.get('scenario')!r}"
        )
    plan_ids = sorted(u.id for u in plan.uavs)
    folder_ids = sorted(u.id for u in manifest.uavs)
    if plan_ids != folder_ids:
        raise FormatError(
            f"{plan_path}: plan UAVs {plan_ids}, but {inputs_folder} holds UAVs {folder_ids}"
        )
    zones = sorted(z.id for z in plan.zones)
    folder_zones = sorted(str(z.get("id")) for z in doc.get("zones", []))
    if zones != folder_zones:
        raise FormatError(
            f"{plan_path}: plan zones {zones}, but {inputs_folder} has zones {folder_zones}"
        )
    for u in manifest.uavs:
        gap = float(np.linalg.norm(np.subtract(u.home_enu, plan.uav(u.id).home)))
        if gap > _HOME_MATCH_M:
            raise FormatError(
                f"{plan_path}: UAV {u.id} starts {gap:.1f} m away from its home in "
                f"{manifest.path} (not the plan this folder was exported from)"
            )


def load_inputs(
    folder: str | os.PathLike[str], plan: str | os.PathLike[str] | None = None
) -> SimInputs:
    """Read an export folder and its plan.

    Parameters
    ----------
    folder : path
        An export folder (``fleet.json`` and each UAV's ``.plan``).
    plan : path, optional
        The plan JSON it was exported from; default ``folder/plan.json``.

    Raises
    ------
    FormatError
        A missing or malformed file, or a plan that does not match the folder (the message
        names the file and what differs).
    """
    out = Path(folder)
    if not out.is_dir():
        raise FormatError(f"{out}: not an export folder (gcsplan export ... --out {out})")
    manifest = read_manifest(out / "fleet.json")
    plan_path = _plan_path(out, plan)
    fleet_plan = load_plan(plan_path)
    _match(out, manifest, fleet_plan, plan_path)
    doc = manifest.document
    firmware = doc.get("firmware")
    if firmware not in ("px4", "ardupilot"):
        raise FormatError(f"{manifest.path}: firmware {firmware!r} is not 'px4' or 'ardupilot'")
    accel = (doc.get("speed_model") or {}).get("acceleration_mps2")
    if accel is not None and not (isinstance(accel, int | float) and math.isfinite(accel)):
        raise FormatError(f"{manifest.path}: speed_model.acceleration_mps2 is {accel!r}")
    uavs = []
    for k, u in enumerate(manifest.uavs):
        where = f"{manifest.path}: uavs[{k}]"
        qgc = read_qgc_plan(manifest.file(u.id, "plan"))
        if qgc.firmware != firmware:
            raise FormatError(
                f"{manifest.file(u.id, 'plan')}: exported for {qgc.firmware}, the manifest "
                f"says {firmware}"
            )
        mission = qgc.upload_items()
        labels = {seq: label for seq, _cmd, _a, _d, label in u.item_times}
        if sorted(labels) != list(range(len(mission))):
            raise FormatError(
                f"{where}: {len(labels)} item times for {len(mission)} items in "
                f"{manifest.file(u.id, 'plan').name}"
            )
        uavs.append(
            UavInput(
                id=u.id,
                sysid=u.sysid,
                home=(u.home_lat, u.home_lon, u.home_alt_amsl),
                home_enu=u.home_enu,
                mission=mission,
                fence=qgc.fence,
                rally=qgc.rally,
                labels=tuple(labels[i] for i in range(len(mission))),
                climb_rate=_rate(u.raw, "takeoff", where),
                descent_rate=_rate(u.raw, "landing", where),
            )
        )
    return SimInputs(
        folder=out,
        manifest=manifest,
        plan=fleet_plan,
        plan_path=plan_path,
        firmware=str(firmware),
        acceleration=None if accel is None else float(accel),
        uavs=tuple(uavs),
    )
