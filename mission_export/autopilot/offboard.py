"""Offboard control on the simulated vehicle: follow streamed SET_POSITION_TARGET_LOCAL_NED.

Behaviour after PX4's offboard mode (docs.px4.io, "Offboard Mode"):

- setpoints are taken at any time and remembered; OFFBOARD (and arming in it) is refused unless
  they are arriving: the stream must have run for ``engage_after`` seconds (PX4 enables
  offboard after more than a second of "proof of life") with no gap longer than
  ``1 / min_rate`` (2 Hz);
- in OFFBOARD the vehicle tracks the setpoint's position, velocity and acceleration (below);
- no setpoint for ``loss_timeout`` seconds (PX4 ``COM_OF_LOSS_T``, 1 s) while following them is
  the offboard-loss failsafe: a STATUSTEXT, a ``"offboard_lost"`` event and a switch to the
  ``loss_action`` mode (PX4 ``COM_OBL_RC_ACT``; HOLD: brake to a stop and hover there).

ArduPilot flavour: its "offboard" is GUIDED (same custom mode). Setpoints that arrive in GUIDED
while armed and off the ground are followed (on the ground ArduCopter spins its motors idle
and waits for MAV_CMD_NAV_TAKEOFF; a setpoint during the takeoff climb replaces the takeoff's
target; following setpoints down to the ground ends the following until the next takeoff),
and a lost stream stops the vehicle and hovers, still in GUIDED (ArduCopter's guided
timeout), with the same STATUSTEXT.

Only MAV_FRAME_LOCAL_NED is accepted (metres NED about home, converted with
:func:`gcsplan.geodesy.ned_to_enu`); an axis whose type_mask bit is set (or whose value is NaN)
is ignored; FORCE_SET is refused. Yaw is stored (``yaw``) but the point mass has no attitude.

Tracking law, each physics step, local ENU. The last setpoint ``(p_s, v_s, a_s)`` is carried
forward from its arrival by ``tau = min(t - t_rx, extrapolate)``
(``p_s + v_s tau + a_s tau**2 / 2``, ``v_s + a_s tau``), then::

    v_ref = v_s + sat(Kp (p_s - p))      position loop, saturated on a braking curve
    a_cmd = a_s + Kv (v_ref - v)         velocity loop with acceleration feed-forward
    desired velocity = v + a_cmd dt      the point mass then applies its limits

Linearised, the position error obeys ``e'' + Kv e' + Kp Kv e = 0``: second order with
``omega_n = sqrt(Kp Kv)`` and ``zeta = sqrt(Kv / Kp) / 2``, critically damped by default
(``Kp`` 1/s, ``Kv`` 4/s; PX4's ``MPC_XY_P`` is 0.95).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from gcsplan.errors import ParameterError, check_option
from gcsplan.geodesy import ned_to_enu

from ..link.mav import mavlink
from .commands import FORCE_MAGIC, CommandRequest, Outcome
from .dynamics import PointMass, Vec3
from .flavours import FlightMode
from .tasks import Hover, Task, stop_point

if TYPE_CHECKING:
    from .vehicle import Vehicle

__all__ = ["LOSS_ACTIONS", "OffboardController", "OffboardParams", "SetpointTask"]

M = mavlink
#: Failsafe modes a lost stream may switch to.
LOSS_ACTIONS = {"hold": FlightMode.HOLD, "land": FlightMode.LAND, "rtl": FlightMode.RTL}
_FORCE_SET = 1 << 9
_MASK_BITS = ((0, 1, 2), (3, 4, 5), (6, 7, 8))  # position, velocity, acceleration ignore bits


@dataclass(frozen=True)
class OffboardParams:
    """How the simulated vehicle takes offboard setpoints.

    Parameters
    ----------
    loss_timeout : float
        Seconds without a setpoint after which the failsafe acts (PX4 COM_OF_LOSS_T).
    loss_action : str
        ``"hold"`` (default), ``"land"`` or ``"rtl"``: the mode a lost stream switches to.
    min_rate : float
        Hz; a gap longer than ``1 / min_rate`` breaks the stream for engaging OFFBOARD.
    engage_after : float
        Seconds of unbroken stream needed before OFFBOARD engages.
    position_gain : float
        Kp, 1/s: position error to velocity correction.
    velocity_gain : float
        Kv, 1/s: velocity error to acceleration (at most ``0.5 / dt``).
    extrapolate : float
        Longest time (s) the last setpoint is carried forward along its velocity and
        acceleration; after that the vehicle closes on the last carried-forward point.
    """

    loss_timeout: float = 1.0
    loss_action: str = "hold"
    min_rate: float = 2.0
    engage_after: float = 1.0
    position_gain: float = 1.0
    velocity_gain: float = 4.0
    extrapolate: float = 0.5

    def __post_init__(self) -> None:
        for name in ("loss_timeout", "min_rate", "position_gain", "velocity_gain"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ParameterError(f"offboard {name}: expected a number > 0, got {value!r}")
        for name in ("engage_after", "extrapolate"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
                raise ParameterError(f"offboard {name}: expected seconds >= 0, got {value!r}")
        check_option("offboard loss_action", self.loss_action, LOSS_ACTIONS)


@dataclass(frozen=True)
class _Setpoint:
    """One received setpoint, local ENU; NaN marks an ignored axis."""

    t: float
    pos: tuple[float, float, float]
    vel: tuple[float, float, float]
    acc: tuple[float, float, float]
    yaw: float


class SetpointTask(Task):
    """Fly the controller's current setpoint (the task of OFFBOARD, or of GUIDED on ArduPilot)."""

    def __init__(self, controller: OffboardController) -> None:
        self.controller = controller

    def velocity(self, pm: PointMass) -> Vec3:
        return self.controller.desired_velocity(pm)


class OffboardController:
    """The offboard side of one vehicle; installs itself in the vehicle's hooks.

    Registers the SET_POSITION_TARGET_LOCAL_NED handler, the OFFBOARD mode guard and entry
    task, a guard on arming in OFFBOARD, and the loss failsafe as a step hook.
    """

    def __init__(self, vehicle: Vehicle, params: OffboardParams | None = None) -> None:
        self.v = vehicle
        self.params = params or OffboardParams()
        self.last: _Setpoint | None = None
        self.stream_since: float | None = None
        self.received = 0
        self.refused = 0
        self.yaw = math.nan
        fl = vehicle.flavour
        self.in_guided = fl.encode[FlightMode.OFFBOARD] == fl.encode[FlightMode.GUIDED]
        vehicle.handlers["SET_POSITION_TARGET_LOCAL_NED"] = self.on_setpoint
        vehicle.mode_guards[FlightMode.OFFBOARD] = lambda v: self.not_streaming()
        vehicle.mode_entry[FlightMode.OFFBOARD] = lambda v: SetpointTask(self)
        arm = vehicle.commands[M.MAV_CMD_COMPONENT_ARM_DISARM]
        vehicle.commands[M.MAV_CMD_COMPONENT_ARM_DISARM] = lambda v, c: self._arm(arm, v, c)
        vehicle.step_hooks.append(self._check_loss)

    # ----------------------------------------------------------------- receiving
    def on_setpoint(self, msg: Any) -> None:
        """Handle one SET_POSITION_TARGET_LOCAL_NED."""
        v = self.v
        why = self._unusable(msg)
        if why:
            self.refused += 1
            if self.refused == 1 or self.refused % 100 == 0:
                v.log.warning("setpoint refused (%d so far): %s", self.refused, why)
            return
        mask = int(msg.type_mask)
        ned = np.array(
            [
                [msg.x, msg.y, msg.z],
                [msg.vx, msg.vy, msg.vz],
                [msg.afx, msg.afy, msg.afz],
            ],
            dtype=float,
        )
        for row, bits in enumerate(_MASK_BITS):
            for axis, bit in enumerate(bits):
                if mask & (1 << bit):
                    ned[row, axis] = math.nan
        enu = ned_to_enu(ned)
        now = v.now()
        gap = math.inf if self.last is None else now - self.last.t
        if self.stream_since is None or gap > 1.0 / self.params.min_rate:
            self.stream_since = now
        self.last = _Setpoint(
            now,
            (float(enu[0, 0]), float(enu[0, 1]), float(enu[0, 2])),
            (float(enu[1, 0]), float(enu[1, 1]), float(enu[1, 2])),
            (float(enu[2, 0]), float(enu[2, 1]), float(enu[2, 2])),
            float(msg.yaw) if not mask & (1 << 10) else math.nan,
        )
        self.yaw = self.last.yaw
        self.received += 1
        if (
            self.in_guided
            and v.mode == FlightMode.GUIDED
            and v.armed
            and v.in_air
            and not isinstance(v.task, SetpointTask)
        ):
            v.task = SetpointTask(self)

    @staticmethod
    def _unusable(msg: Any) -> str | None:
        if int(msg.coordinate_frame) != M.MAV_FRAME_LOCAL_NED:
            frame = M.enums["MAV_FRAME"].get(int(msg.coordinate_frame))
            name = frame.name if frame is not None else str(msg.coordinate_frame)
            return f"frame {name}: only MAV_FRAME_LOCAL_NED is supported"
        mask = int(msg.type_mask)
        if mask & _FORCE_SET:
            return "force setpoints (type_mask bit 9) are not supported"
        values = [msg.x, msg.y, msg.z, msg.vx, msg.vy, msg.vz, msg.afx, msg.afy, msg.afz]
        used = [not mask & (1 << b) and math.isfinite(x) for b, x in enumerate(values)]
        if not any(used):
            return "no position, velocity or acceleration in it"
        return None

    # ----------------------------------------------------------------- engaging
    def not_streaming(self) -> str | None:
        """Why OFFBOARD cannot engage now (None if setpoints are arriving)."""
        p, now = self.params, self.v.now()
        if self.last is None or self.stream_since is None:
            return "no offboard setpoints"
        age = now - self.last.t
        if age > 1.0 / p.min_rate:
            return f"setpoints stopped {age:.1f} s ago"
        if now - self.stream_since < p.engage_after:
            # Short enough for a STATUSTEXT (50 characters) with the "mode ... denied: " head.
            return f"setpoints for {now - self.stream_since:.1f} s of {p.engage_after:g} s"
        return None

    def _arm(self, arm: Any, v: Vehicle, c: CommandRequest) -> Outcome:
        if c.param(1) >= 0.5 and v.mode == FlightMode.OFFBOARD and not v.armed:
            why = self.not_streaming()
            if why and c.int_param(2) != FORCE_MAGIC:
                return (M.MAV_RESULT_DENIED, f"arming denied: {why}")
        return arm(v, c)

    # ----------------------------------------------------------------- following
    def following(self) -> bool:
        """Whether the vehicle is flying the setpoints now."""
        v = self.v
        if v.mode == FlightMode.OFFBOARD:
            return True
        return self.in_guided and v.mode == FlightMode.GUIDED and isinstance(v.task, SetpointTask)

    def target(self, t: float) -> tuple[Vec3, Vec3, Vec3] | None:
        """The setpoint carried forward to time ``t`` (s since boot): ENU position, velocity
        and acceleration feed-forward, NaN on ignored axes; None before any setpoint."""
        s = self.last
        if s is None:
            return None
        tau = min(max(t - s.t, 0.0), self.params.extrapolate)
        vel = [0.0 if math.isnan(x) else x for x in s.vel]
        acc = [0.0 if math.isnan(x) else x for x in s.acc]
        pos = [p + vel[i] * tau + 0.5 * acc[i] * tau * tau for i, p in enumerate(s.pos)]
        if t - s.t > self.params.extrapolate:
            # Stale: close on the last carried-forward point instead of running on.
            return (pos[0], pos[1], pos[2]), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
        vf = [vel[i] + acc[i] * tau for i in range(3)]
        return (pos[0], pos[1], pos[2]), (vf[0], vf[1], vf[2]), (acc[0], acc[1], acc[2])

    def desired_velocity(self, pm: PointMass) -> Vec3:
        """The tracking law's desired velocity for the next step (module docstring)."""
        s, got = self.last, self.target(self.v._t)
        if s is None or got is None:
            return Hover(stop_point(pm)).velocity(pm)
        ps, vs, a_s = got
        p, dt = self.params, pm.params.dt
        x, vel = pm.position, pm.velocity
        err = [0.0 if math.isnan(ps[i]) else ps[i] - x[i] for i in range(3)]
        e = math.sqrt(err[0] ** 2 + err[1] ** 2 + err[2] ** 2)
        k = p.position_gain
        if e > 1e-9:
            dyn = pm.params
            brake = 0.5 * dyn.brake_fraction * min(dyn.max_accel, dyn.max_accel_z)
            k = min(k, math.sqrt(2.0 * brake * e) / e)
        kv = min(p.velocity_gain, 0.5 / dt)
        out = []
        for i in range(3):
            if not (math.isnan(s.pos[i]) and math.isnan(s.vel[i])):
                v_ref = vs[i] + k * err[i]
                a_cmd = a_s[i] + kv * (v_ref - vel[i])
            else:  # acceleration only on this axis
                a_cmd = a_s[i]
            out.append(vel[i] + a_cmd * dt)
        return (out[0], out[1], out[2])

    # ----------------------------------------------------------------- failsafe
    def _check_loss(self, v: Vehicle, t: float) -> None:
        if not (v.armed and self.following()) or self.last is None:
            return
        if self.in_guided and v.mode == FlightMode.GUIDED and not v.in_air:
            x, y, _ = v.pm.position  # touched down: it sits on the ground, setpoints wait
            v.task = Hover((x, y, 0.0))
            return
        silent = t - self.last.t
        if silent <= self.params.loss_timeout:
            return
        text = f"Offboard lost: no setpoint for {silent:.1f} s"
        v.log.warning("%s at t=%.2f s", text, t)
        v._event("offboard_lost", round(silent, 3))
        if self.in_guided and v.mode == FlightMode.GUIDED:
            v.task = Hover(stop_point(v.pm))
            v._statustext(M.MAV_SEVERITY_CRITICAL, f"{text}, stopping")
            return
        mode = LOSS_ACTIONS[self.params.loss_action]
        v._statustext(M.MAV_SEVERITY_CRITICAL, f"{text}, {mode.name}")
        reason = v.set_mode(mode)
        if reason:  # a failsafe must end somewhere: hover in place whatever the guard says
            v.log.warning("failsafe %s refused (%s): holding", mode.name, reason)
            v._switch(FlightMode.HOLD, entry=True)
