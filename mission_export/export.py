"""Write a whole export folder at once: every UAV's files, the manifest and the routes.

The folder is built under a temporary name next to ``out`` and renamed into place only when every
file is written, so ``out`` is never half-written. A non-empty ``out`` is refused unless
``force``; with ``force`` the new folder is swapped in with one atomic ``renameat2(...,
RENAME_EXCHANGE)`` where the OS has it (Linux), else with two renames (a moment in which ``out``
does not exist), and the old folder is then deleted.

Folder layout::

    fleet.json              manifest (mission_export.manifest)
    plan.json               the FleetPlan exported (gcsplan.planning.plan_io), which
                            ``gcsplan simulate`` checks the flight against
    routes.geojson          trajectories, waypoints, zones, obstacles (mission_export.geojson)
    uav<N>.plan             QGroundControl plan (mission_export.qgc_plan)
    uav<N>.waypoints        Mission Planner QGC WPL 110 (mission_export.wpl)
    uav<N>_setpoints.csv    offboard setpoints (mission_export.setpoints)
"""

from __future__ import annotations

import ctypes
import math
import os
import secrets
import shutil
import tempfile
from collections.abc import Mapping
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from gcsplan.errors import ExportError
from gcsplan.planning.model import FleetPlan
from gcsplan.planning.plan_io import save_plan

from .geojson import routes_document, write_routes
from .manifest import manifest_document, write_manifest
from .mission import UavMission
from .qgc_plan import write_qgc_plan
from .sampling import SamplingParams, fleet_missions, is_idle, setpoints_for_uav
from .setpoints import write_setpoints
from .wpl import write_wpl

__all__ = [
    "PLAN_FILE",
    "ExportParams",
    "ExportResult",
    "check_plan",
    "export_fleet",
    "uav_file_names",
]

#: The plan written into every export folder (what ``gcsplan simulate OUT`` reads).
PLAN_FILE = "plan.json"

#: Relative slack on limits when re-checking a plan's trajectories.
_LIMIT_SLACK = 1e-3


@dataclass(frozen=True)
class ExportParams:
    """Options of an export: ``sampling`` (mission items), setpoint ``rate`` (Hz), the sample step
    of trajectories in ``routes.geojson`` (s), and MAVLink system ids per UAV id (default: id)."""

    sampling: SamplingParams = field(default_factory=SamplingParams)
    rate: float = 20.0
    routes_dt: float = 0.5
    sysids: Mapping[int, int] = field(default_factory=dict)


@dataclass(frozen=True)
class ExportResult:
    """What was written: the folder, its files (relative names, sorted), the missions, and the
    ids of idle UAVs (nothing to fly, no files)."""

    out: Path
    files: tuple[str, ...]
    missions: tuple[UavMission, ...]
    idle: tuple[int, ...] = ()

    @property
    def warnings(self) -> tuple[str, ...]:
        """Every mission's warnings."""
        return tuple(w for m in self.missions for w in m.warnings)


def uav_file_names(uav: int) -> dict[str, str]:
    """The file names of one UAV in an export folder."""
    return {
        "plan": f"uav{uav}.plan",
        "waypoints": f"uav{uav}.waypoints",
        "setpoints": f"uav{uav}_setpoints.csv",
    }


def check_plan(plan: FleetPlan) -> None:
    """Refuse (ExportError) a plan that cannot be flown as exported.

    A plan without UAVs (or only idle ones, see :func:`~mission_export.sampling.is_idle`;
    idle UAVs are left out of the export), a UAV with a route but no trajectory, a limit the
    plan itself reports broken (``max_speed``, ``max_acceleration``,
    ``metrics["limit_violations"]``), or a trajectory that breaks the cruise speed, the
    acceleration limit or (for a son inside its zone) the challenging-zone speed when sampled
    every 0.05 s.
    """
    s = plan.scenario
    if not plan.uavs:
        raise ExportError("the plan has no UAVs")
    violations = plan.metrics.get("limit_violations") if plan.metrics else None
    if violations:
        raise ExportError(f"the plan reports broken limits: {violations}")
    ids = [u.id for u in plan.uavs]
    if len(set(ids)) != len(ids):
        raise ExportError(f"the plan has duplicate UAV ids {sorted(ids)}")
    v_lim = s.cruise_speed * (1 + _LIMIT_SLACK)
    a_lim = s.max_acceleration * (1 + _LIMIT_SLACK)
    if all(is_idle(u) for u in plan.uavs):
        raise ExportError("no UAV of the plan has anything to fly")
    for u in plan.uavs:
        if is_idle(u):
            continue
        if u.trajectory is None:
            raise ExportError(
                f"UAV {u.id}: the plan has no trajectory for it (plan trajectories first)"
            )
        if u.max_speed is not None and u.max_speed > v_lim:
            raise ExportError(
                f"UAV {u.id}: the plan reports speed {u.max_speed:.3f} m/s above the cruise limit "
                f"{s.cruise_speed:g} m/s"
            )
        if u.max_acceleration is not None and u.max_acceleration > a_lim:
            raise ExportError(
                f"UAV {u.id}: the plan reports acceleration {u.max_acceleration:.3f} m/s^2 above "
                f"the limit {s.max_acceleration:g} m/s^2"
            )
        tr = u.trajectory
        t = np.arange(tr.start_time, tr.end_time, 0.05)
        v = np.linalg.norm(tr.evaluate(t, 1), axis=1)
        a = np.linalg.norm(tr.evaluate(t, 2), axis=1)
        k = int(np.argmax(v))
        if v[k] > v_lim:
            raise ExportError(
                f"UAV {u.id}: its trajectory reaches {v[k]:.3f} m/s at {t[k]:.2f} s, above the "
                f"cruise limit {s.cruise_speed:g} m/s"
            )
        k = int(np.argmax(a))
        if a[k] > a_lim:
            raise ExportError(
                f"UAV {u.id}: its trajectory reaches {a[k]:.3f} m/s^2 at {t[k]:.2f} s, above the "
                f"limit {s.max_acceleration:g} m/s^2"
            )
        for z in plan.zones:
            if z.son != u.id or z.entry is None or z.exit is None:
                continue
            inside = (t > z.entry) & (t < z.exit)
            if np.any(inside) and float(np.max(v[inside])) > s.challenging_speed * (
                1 + _LIMIT_SLACK
            ):
                raise ExportError(
                    f"UAV {u.id}: as son of zone {z.id!r} it flies {float(np.max(v[inside])):.3f} "
                    f"m/s, above the challenging-zone limit {s.challenging_speed:g} m/s"
                )
        if not 1 <= u.id <= 255:
            raise ExportError(f"UAV {u.id}: id is not a MAVLink system id (1..255)")


def _exchange(a: Path, b: Path) -> bool:
    """Swap two paths atomically (Linux renameat2 RENAME_EXCHANGE); False where unsupported."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        fn = libc.renameat2
    except (OSError, AttributeError):
        return False
    at_fdcwd, rename_exchange = -100, 2
    fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    rc = fn(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), rename_exchange)
    return rc == 0


def _check_out(out: Path, force: bool) -> None:
    if out.is_symlink() or (out.exists() and not out.is_dir()):
        raise ExportError(f"{out}: exists and is not a folder")
    if out.is_dir() and any(out.iterdir()) and not force:
        raise ExportError(f"{out}: the folder is not empty (use --force to replace it)")


def _publish(tmp: Path, out: Path, force: bool) -> None:
    _check_out(out, force)
    if not out.exists():
        os.rename(tmp, out)
        return
    if not any(out.iterdir()):
        os.rename(tmp, out)  # rename(2) replaces an empty folder atomically
        return
    if _exchange(tmp, out):
        shutil.rmtree(tmp)  # tmp now holds the old folder
        return
    old = out.with_name(f".{out.name}.old-{secrets.token_hex(4)}")
    os.rename(out, old)
    os.rename(tmp, out)
    shutil.rmtree(old)


def export_fleet(
    plan: FleetPlan,
    out: str | os.PathLike[str],
    params: ExportParams | None = None,
    force: bool = False,
) -> ExportResult:
    """Export every UAV of ``plan`` into the folder ``out`` (see the module docstring).

    Raises
    ------
    ExportError
        The plan cannot be exported (:func:`check_plan`,
        :func:`mission_export.sampling.uav_mission`), or ``out`` exists and is not an empty
        folder (without ``force``).
    """
    params = params or ExportParams()
    if not (math.isfinite(params.rate) and params.rate > 0):
        raise ExportError(f"--rate: expected a number > 0 Hz, got {params.rate!r}")
    out = Path(out)
    _check_out(out, force)
    check_plan(plan)
    missions = fleet_missions(plan, params.sampling)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".tmp", dir=out.parent))
    try:
        files: dict[int, dict[str, str]] = {}
        for m in missions:
            names = uav_file_names(m.uav)
            files[m.uav] = names
            write_qgc_plan(tmp / names["plan"], m)
            write_wpl(tmp / names["waypoints"], m)
            write_setpoints(
                tmp / names["setpoints"], setpoints_for_uav(plan.uav(m.uav), params.rate)
            )
        write_routes(tmp / "routes.geojson", routes_document(plan, missions, params.routes_dt))
        save_plan(plan, tmp / PLAN_FILE)
        start = params.sampling.start_utc
        doc = manifest_document(
            plan,
            missions,
            files,
            tolerance=params.sampling.tolerance,
            setpoint_rate=params.rate,
            start_utc=None if start is None else _iso_utc(start),
            sysids=params.sysids,
            fleet_files={"routes": "routes.geojson", "plan": PLAN_FILE},
            idle=[u.id for u in plan.uavs if is_idle(u)],
        )
        write_manifest(tmp / "fleet.json", doc)
        mask = _umask()
        for f in tmp.iterdir():
            os.chmod(f, 0o644 & ~mask)  # temporary files are created 0600
        os.chmod(tmp, 0o755 & ~mask)
        written = tuple(sorted(p.name for p in tmp.iterdir()))
        _publish(tmp, out, force)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    idle = tuple(u.id for u in plan.uavs if is_idle(u))
    return ExportResult(out=out, files=written, missions=missions, idle=idle)


def _iso_utc(t: datetime) -> str:
    return t.astimezone(UTC).isoformat().replace("+00:00", "Z")


def _umask() -> int:
    """The process umask, read without changing it (Linux), else the usual 022."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    return 0o022
