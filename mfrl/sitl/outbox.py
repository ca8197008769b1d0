"""What ``mfrl sitl``'s vehicle sends (a part of :class:`~mfrl.sitl.vehicle.SitlVehicle`).

Heartbeat (armed in ``base_mode``, the mode in ``custom_mode`` as the autopilot encodes it),
``SYS_STATUS`` (pre-arm health bit, battery), ``EXTENDED_SYS_STATE.landed_state``,
``LOCAL_POSITION_NED`` (once the autopilot reports a position), ``GLOBAL_POSITION_INT``,
``ATTITUDE``, ``DISTANCE_SENSOR`` (the nine rangefinders), the estimator report (ArduPilot
``EKF_STATUS_REPORT``, PX4 ``ESTIMATOR_STATUS``), at their intervals; ``HOME_POSITION`` and
``AUTOPILOT_VERSION`` on request; ``PARAM_VALUE`` in the autopilot's integer encoding.
"""

from __future__ import annotations

import math
from typing import Any

from mfrl.mavlink.frames import rotation_of
from mfrl.mavlink.params import BYTEWISE, C_CAST, encode_param, param_message
from mfrl.mavlink.protocol import mavlink
from mfrl.sitl.profiles import HOME_AMSL, HOME_LAT, HOME_LON
from mfrl.vehicle import N_RANGEFINDERS

__all__ = ["DEFAULT_INTERVALS", "EARTH_RADIUS", "Outbox"]

EARTH_RADIUS = 6_378_137.0
#: Default message intervals (s, simulated), by message name.
DEFAULT_INTERVALS = {
    "SYS_STATUS": 1.0,
    "EXTENDED_SYS_STATE": 1.0,
    "LOCAL_POSITION_NED": 0.25,
    "GLOBAL_POSITION_INT": 0.5,
    "ATTITUDE": 0.25,
    "DISTANCE_SENSOR": 0.25,
    "EKF_STATUS_REPORT": 1.0,
    "ESTIMATOR_STATUS": 1.0,
}
#: The sensors it has (all healthy): gyro, accelerometer, compass, barometer, GPS, rangefinder.
SENSORS = (
    mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | mavlink.MAV_SYS_STATUS_SENSOR_3D_MAG
    | mavlink.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
    | mavlink.MAV_SYS_STATUS_SENSOR_GPS
    | mavlink.MAV_SYS_STATUS_SENSOR_LASER_POSITION
)
#: Estimator flags of a converged estimator (EKF_STATUS_FLAGS; ESTIMATOR_STATUS_FLAGS has the
#: same bits 0-9), and of PX4's while it boots (attitude only, constant position).
EKF_GOOD = (
    mavlink.EKF_ATTITUDE
    | mavlink.EKF_VELOCITY_HORIZ
    | mavlink.EKF_VELOCITY_VERT
    | mavlink.EKF_POS_HORIZ_REL
    | mavlink.EKF_POS_HORIZ_ABS
    | mavlink.EKF_POS_VERT_ABS
    | mavlink.EKF_PRED_POS_HORIZ_REL
    | mavlink.EKF_PRED_POS_HORIZ_ABS
)
ESTIMATOR_GOOD = (
    mavlink.ESTIMATOR_ATTITUDE
    | mavlink.ESTIMATOR_VELOCITY_HORIZ
    | mavlink.ESTIMATOR_VELOCITY_VERT
    | mavlink.ESTIMATOR_POS_HORIZ_REL
    | mavlink.ESTIMATOR_POS_HORIZ_ABS
    | mavlink.ESTIMATOR_POS_VERT_ABS
    | mavlink.ESTIMATOR_PRED_POS_HORIZ_REL
    | mavlink.ESTIMATOR_PRED_POS_HORIZ_ABS
)
ESTIMATOR_BOOTING = mavlink.ESTIMATOR_ATTITUDE | mavlink.ESTIMATOR_CONST_POS_MODE
#: AUTOPILOT_VERSION capability bit of each integer parameter encoding.
PARAM_CAPABILITY = {
    BYTEWISE: mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE,
    C_CAST: mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST,
}


class Outbox:
    """Encoding and sending the vehicle's messages."""

    def send(self, msg: Any) -> None:
        self.conn.mav.send(msg)

    def _send_param(self, name: str) -> None:
        if name not in self.params:
            return
        names = list(self.params)
        ptype = self.param_types[name]
        raw = encode_param(self.params[name], ptype, self.param_encoding)
        msg = self.conn.mav.param_value_encode(
            name.encode(), 0.0, ptype, len(names), names.index(name)
        )
        self.send(param_message(msg, raw))

    def telemetry(self) -> None:
        """Send what is due at the current simulated time."""
        t = self.time
        if t >= self._next_hb:
            self._next_hb = t + 1.0
            self.send(self._heartbeat())
        for msg_id, interval in list(self.intervals.items()):
            due = self._next.get(msg_id, 0.0)
            if t < due:
                continue
            self._next[msg_id] = max(due + interval, t)
            if msg_id == mavlink.MAVLINK_MSG_ID_DISTANCE_SENSOR:
                for msg in self._distance_sensors():
                    self.send(msg)
                continue
            if msg_id == mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED and not self._positioned():
                continue
            msg = self._message(msg_id)
            if msg is not None:
                self.send(msg)

    def _heartbeat(self) -> Any:
        base = (
            mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
            | mavlink.MAV_MODE_FLAG_GUIDED_ENABLED
            | mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED
        )
        if self.armed:
            base |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        status = mavlink.MAV_STATE_ACTIVE if self.armed else mavlink.MAV_STATE_STANDBY
        if not self.armed and not self._armable():
            status = self.profile.booting_state
        if not self.armed and self.profile.offboard and self.mode == "guided":
            status = mavlink.MAV_STATE_UNINIT  # PX4: cannot arm in OFFBOARD without a stream
        if self.crashed or self._shown_mode is not None:
            status = mavlink.MAV_STATE_CRITICAL
        return self.conn.mav.heartbeat_encode(
            mavlink.MAV_TYPE_QUADROTOR,
            self.ap.autopilot_id,
            base,
            self.ap.custom_mode(self._shown_mode or self.mode),
            status,
        )

    def _boot_ms(self) -> int:
        return int(self.time * 1000.0) & 0xFFFFFFFF

    def _message(self, msg_id: int) -> Any:
        mav, q = self.conn.mav, self.quad
        ms = self._boot_ms()
        if msg_id == mavlink.MAVLINK_MSG_ID_SYS_STATUS:
            health = SENSORS
            if self._ekf_ready() and not self.crashed:
                health |= mavlink.MAV_SYS_STATUS_PREARM_CHECK
            volts = int(12600 - 1800 * (1.0 - self.battery / 100.0))  # 3S pack, mV
            return mav.sys_status_encode(
                SENSORS | mavlink.MAV_SYS_STATUS_PREARM_CHECK,
                SENSORS | mavlink.MAV_SYS_STATUS_PREARM_CHECK,
                health,
                200,
                volts,
                1500 if self.armed else 50,
                int(self.battery),
                0,
                0,
                0,
                0,
                0,
                0,
            )
        if msg_id == mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE:
            if self.taking_off:
                state = mavlink.MAV_LANDED_STATE_TAKEOFF
            elif self.landed:
                state = mavlink.MAV_LANDED_STATE_ON_GROUND
            elif self.mode == "land":
                state = mavlink.MAV_LANDED_STATE_LANDING
            else:
                state = mavlink.MAV_LANDED_STATE_IN_AIR
            return mav.extended_sys_state_encode(mavlink.MAV_VTOL_STATE_MC, state)
        if msg_id == mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED:
            n, e, d = self.ned()
            vn, ve, vd = self._velocity_ned()
            return mav.local_position_ned_encode(ms, n, e, d, vn, ve, vd)
        if msg_id == mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT:
            n, e, d = self.ned()
            vn, ve, vd = self._velocity_ned()
            lat = HOME_LAT + math.degrees(n / EARTH_RADIUS)
            lon = HOME_LON + math.degrees(e / (EARTH_RADIUS * math.cos(math.radians(HOME_LAT))))
            hdg = math.degrees(self.anchor.yaw_to_ned(float(q.euler[2]))) % 360.0
            return mav.global_position_int_encode(
                ms,
                int(lat * 1e7),
                int(lon * 1e7),
                int((HOME_AMSL - d) * 1000),
                int((self.home_down - d) * 1000),  # above home
                int(vn * 100),
                int(ve * 100),
                int(vd * 100),
                int(hdg * 100),
            )
        if msg_id == mavlink.MAVLINK_MSG_ID_ATTITUDE:
            roll, pitch, yaw = q.euler.tolist()
            p, qr, r = q.body_rates.tolist()
            return mav.attitude_encode(ms, roll, -pitch, self.anchor.yaw_to_ned(yaw), p, -qr, -r)
        if msg_id == mavlink.MAVLINK_MSG_ID_EKF_STATUS_REPORT:
            flags = EKF_GOOD if self._ekf_ready() else 0
            return mav.ekf_status_report_encode(flags, 0.1, 0.1, 0.1, 0.1, 0.0)
        if msg_id == mavlink.MAVLINK_MSG_ID_ESTIMATOR_STATUS:
            flags = ESTIMATOR_GOOD if self._ekf_ready() else ESTIMATOR_BOOTING
            return mav.estimator_status_encode(
                self._boot_ms() * 1000, flags, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.0, 0.0
            )
        if msg_id == mavlink.MAVLINK_MSG_ID_HOME_POSITION:
            n0, e0 = self.anchor.anchor_ned
            return mav.home_position_encode(
                int(HOME_LAT * 1e7),
                int(HOME_LON * 1e7),
                int((HOME_AMSL - self.home_down) * 1000),
                n0,
                e0,
                self.home_down,
                [1.0, 0.0, 0.0, 0.0],
                0.0,
                0.0,
                0.0,
            )
        if msg_id == mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            major, minor = self.profile.version
            version = (major << 24) | (minor << 16) | 255
            caps = (
                mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT
                | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
                | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
                | mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
                | PARAM_CAPABILITY[self.param_encoding]
            )
            return mav.autopilot_version_encode(
                caps, version, 0, 0, 0, list(b"mfrlsitl"), [0] * 8, [0] * 8, 0, 0, 1
            )
        return None

    def _velocity_ned(self) -> tuple[float, float, float]:
        vx, vy, vz = self.quad.velocity.tolist()
        h = math.radians(self.opt.heading_deg)
        c, s = math.cos(h), math.sin(h)
        return -vx * s + vy * c, vx * c + vy * s, -vz

    def _distance_sensors(self) -> list[Any]:
        ranges = self.quad.ranges().tolist()
        rmax = int(self.quad.params.range_max * 100)
        ms = self._boot_ms()
        out = []
        for beam in range(N_RANGEFINDERS):
            cm = min(round(ranges[beam] * 100), rmax)
            out.append(
                self.conn.mav.distance_sensor_encode(
                    ms,
                    5,  # cm, the minimum distance
                    rmax,
                    cm,
                    mavlink.MAV_DISTANCE_SENSOR_LASER,
                    beam,
                    rotation_of(beam),
                    0,
                )
            )
        return out
