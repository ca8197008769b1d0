"""What ``mfrl sitl``'s vehicle does with what it receives (a part of
:class:`~mfrl.sitl.vehicle.SitlVehicle`).

* Commands, each answered with ``COMMAND_ACK``: ``DO_SET_MODE`` (and ``SET_MODE``),
  ``COMPONENT_ARM_DISARM`` (refused before the estimator is ready, in a mode that cannot arm,
  after a crash), ``NAV_TAKEOFF``, ``NAV_LAND``, ``NAV_RETURN_TO_LAUNCH``, ``DO_CHANGE_SPEED``,
  ``SET_MESSAGE_INTERVAL``, ``REQUEST_MESSAGE``; anything else is ``UNSUPPORTED``.
* ``SET_POSITION_TARGET_LOCAL_NED``: position (0x0DF8) or velocity (0x0DC7) targets, with yaw
  if its bit is clear, in the frames the autopilot takes; ignored outside guided flight and
  while taking off; position targets outside the autopilot's fence are dropped silently.
* Parameters: read, list, set, each read as its own type (a fraction or an out-of-range value
  for an integer is refused, the old value kept).
* Heartbeats of the ground station, for the link-loss failsafe.
"""

from __future__ import annotations

import math
from typing import Any

from mfrl.mavlink.params import decode_param, encode_param, param_id, value_bytes
from mfrl.mavlink.protocol import IGNORE_POSITION, IGNORE_VELOCITY, mavlink
from mfrl.sitl.outbox import DEFAULT_INTERVALS

__all__ = ["OFFBOARD_MIN_RATE", "Inbox"]

#: Hz, offboard control: setpoints needed before guided flight.
OFFBOARD_MIN_RATE = 2.0
#: ``param2`` of a forced disarm (in flight).
FORCE_DISARM = 21196
#: Frames relative to the vehicle's position, and those rotated by its heading.
RELATIVE_FRAMES = (
    mavlink.MAV_FRAME_LOCAL_OFFSET_NED,
    mavlink.MAV_FRAME_BODY_NED,
    mavlink.MAV_FRAME_BODY_OFFSET_NED,
)
BODY_FRAMES = (mavlink.MAV_FRAME_BODY_NED, mavlink.MAV_FRAME_BODY_OFFSET_NED)


class Inbox:
    """Handling the messages the vehicle receives."""

    def handle(self, m: Any) -> None:
        mtype = m.get_type()
        target = getattr(m, "target_system", None)
        if target not in (None, 0, self.opt.system_id):
            return
        if mtype == "HEARTBEAT":
            if self.profile.counts_gcs_heartbeat(m.get_srcSystem(), self.params):
                self._gcs_last = self.time
        elif mtype == "COMMAND_LONG":
            params = (m.param1, m.param2, m.param3, m.param4, m.param5, m.param6, m.param7)
            result = self.command(m.command, params)
            self.event("command", command=m.command, result=result, confirmation=m.confirmation)
            self.send(
                self.conn.mav.command_ack_encode(
                    m.command, result, 0, 0, m.get_srcSystem(), m.get_srcComponent()
                )
            )
        elif mtype == "SET_MODE":
            self._mode_request(m.custom_mode)
        elif mtype == "SET_POSITION_TARGET_LOCAL_NED":
            self._setpoint(m)
        elif mtype == "PARAM_REQUEST_READ":
            self._send_param(param_id(m))
        elif mtype == "PARAM_REQUEST_LIST":
            for name in self.params:
                self._send_param(name)
        elif mtype == "PARAM_SET":
            pid = param_id(m)
            if pid in self.params:
                self._set_param(pid, value_bytes(m))
                self._send_param(pid)

    def _set_param(self, name: str, raw: bytes) -> None:
        """PARAM_SET: the value read as the parameter's own type, as the autopilots do (a
        fraction or an out-of-range value for an integer is refused, the old value kept)."""
        ptype = self.param_types[name]
        value = decode_param(raw, ptype, self.param_encoding)
        try:
            encode_param(value, ptype, self.param_encoding)
        except ValueError as e:
            self.statustext(4, f"Param {name}: {e}"[:50])
            return
        self.params[name] = value
        self.event("param_set", name=name, value=value)

    def _mode_request(self, custom_mode: int) -> bool:
        for name in self.ap.modes:
            if self.ap.custom_mode(name) == custom_mode:
                if name == "guided" and self.profile.offboard and not self._offboard_ready():
                    self.statustext(4, "Switching to Offboard rejected: no setpoints")
                    return False
                if name == "takeoff":
                    return False
                self._set_mode(name)
                return True
        return False

    def _offboard_ready(self) -> bool:
        recent = [t for t in self._sp_times if self.time - t <= 1.0]
        return len(recent) > OFFBOARD_MIN_RATE and self.time - max(recent, default=-1e9) < 0.5

    def command(self, cmd: int, p: tuple[float, ...]) -> int:
        """Execute a COMMAND_LONG; its MAV_RESULT."""
        ok, failed = mavlink.MAV_RESULT_ACCEPTED, mavlink.MAV_RESULT_FAILED
        if cmd == mavlink.MAV_CMD_DO_SET_MODE:
            custom = self.ap.mode_of(int(p[1]), int(p[2]))
            return ok if self._mode_request(custom) else mavlink.MAV_RESULT_DENIED
        if cmd == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            if p[0] == 1:
                return ok if self._try_arm() else failed
            if self.landed or p[1] == FORCE_DISARM:
                self._disarm("commanded")
                return ok
            self.statustext(3, "Disarm: vehicle is flying")
            return failed
        if cmd == mavlink.MAV_CMD_NAV_TAKEOFF:
            return ok if self._takeoff(p[6], p[4], p[5]) else failed
        if cmd == mavlink.MAV_CMD_NAV_LAND:
            self._set_mode("land")
            return ok
        if cmd == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            self._set_mode("rtl")
            return ok
        if cmd == mavlink.MAV_CMD_DO_CHANGE_SPEED:
            if p[1] > 0:
                self.ctrl.max_speed_xy = min(float(p[1]), 5.0)
            return ok
        if cmd == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
            msg_id, interval = int(p[0]), p[1]
            if msg_id == mavlink.MAVLINK_MSG_ID_HEARTBEAT:
                return ok
            if interval < 0:
                self.intervals.pop(msg_id, None)
            elif interval == 0:
                name = mavlink.mavlink_map[msg_id].msgname if msg_id in mavlink.mavlink_map else ""
                if name in DEFAULT_INTERVALS:
                    self.intervals[msg_id] = DEFAULT_INTERVALS[name]
            else:
                self.intervals[msg_id] = interval / 1e6
            self._next.pop(msg_id, None)
            return ok
        if cmd in (mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES):
            msg_id = (
                int(p[0])
                if cmd == mavlink.MAV_CMD_REQUEST_MESSAGE
                else mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION
            )
            msg = self._message(msg_id)
            if msg is None:
                return mavlink.MAV_RESULT_UNSUPPORTED
            self.send(msg)
            return ok
        return mavlink.MAV_RESULT_UNSUPPORTED

    def _setpoint(self, m: Any) -> None:
        self.setpoints_received += 1
        frame, mask = m.coordinate_frame, m.type_mask
        self.event(
            "setpoint",
            frame=frame,
            mask=mask,
            x=round(m.x, 4),
            y=round(m.y, 4),
            z=round(m.z, 4),
            vx=round(m.vx, 4),
            vy=round(m.vy, 4),
            vz=round(m.vz, 4),
            t=m.time_boot_ms,
        )
        if frame not in self.profile.frames:
            return
        if self.profile.offboard:
            self._sp_times = [t for t in self._sp_times if self.time - t <= 2.0] + [self.time]
        if self.mode != "guided" or not self.armed or self.taking_off or self.landed:
            return
        n0, e0, d0 = self.ned() if frame in RELATIVE_FRAMES else (0.0, 0.0, 0.0)
        yaw_ned = self.anchor.yaw_to_ned(float(self.quad.euler[2]))
        use_pos = (mask & IGNORE_POSITION) != IGNORE_POSITION
        use_vel = (mask & IGNORE_VELOCITY) != IGNORE_VELOCITY
        ignore_yaw = mask & mavlink.POSITION_TARGET_TYPEMASK_YAW_IGNORE
        yaw = None if ignore_yaw else self.anchor.yaw_to_scene(m.yaw)
        if use_pos:
            dn, de, dd = m.x, m.y, m.z
            if frame in BODY_FRAMES:  # body frame offsets: rotate by the heading
                c, s = math.cos(yaw_ned), math.sin(yaw_ned)
                dn, de = dn * c - de * s, dn * s + de * c
            n, e, d = n0 + dn, e0 + de, d0 + dd
            if not self._inside_fence(n, e, d):
                self.event("fence_reject", n=n, e=e, d=d)
                return
            x, y, alt = self.anchor.to_scene(n, e, d - self.height_bias())  # the true height
            self.ctrl.set_position(x, y, alt + self.z_rest, yaw)
            self._hold = (x, y, alt + self.z_rest)
        elif use_vel:
            vn, ve = m.vx, m.vy
            if frame in BODY_FRAMES:
                c, s = math.cos(yaw_ned), math.sin(yaw_ned)
                vn, ve = vn * c - ve * s, vn * s + ve * c
            vx, vy = self.anchor.velocity_to_scene(vn, ve)
            self.ctrl.set_velocity(vx, vy, -m.vz, yaw)
            self._vel_until = self.time + self.profile.velocity_timeout

    def _inside_fence(self, n: float, e: float, d: float) -> bool:
        return self.profile.inside_fence(self.params, n, e, d)
