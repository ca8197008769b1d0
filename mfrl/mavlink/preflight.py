"""The preflight checklist of ``mfrl fly``: what the vehicle says about itself, checked and printed.

Each item is ``ok``, ``warn`` (flying is possible but a safety net is missing) or ``fail``
(``mfrl fly`` stops unless it is a dry run):

* **link**: heartbeat, MAVLink 2, signing, the vehicle's system id;
* **autopilot**: ArduPilot or PX4, multicopter, firmware version (AUTOPILOT_VERSION);
* **position estimate**: LOCAL_POSITION_NED, EKF flags (ArduPilot), pre-arm health (SYS_STATUS);
* **take-off point**: the vehicle on the ground near the grid's anchor, inside the fence;
* **battery**: SYS_STATUS remaining charge and voltage;
* **geofence**: the autopilot's own fence (``FENCE_ENABLE`` / ``GF_ACTION``) on and not tighter
  than ours (targets outside it are silently dropped);
* **speed limit**: ``WPNAV_SPEED`` / ``MPC_XY_VEL_MAX`` at least our ``max_speed``;
* **link-loss failsafe**: ``FS_GCS_ENABLE`` (and ``SYSID_MYGCS`` our system id) / ``NAV_DLL_ACT``
  set, so the vehicle acts on its own if mfrl dies;

A parameter the vehicle does not answer for (``get_param`` gives None, as on a lossy radio) makes
its item a warning naming it.
* **rangefinders**: DISTANCE_SENSOR readings in the horizontal directions the safety layer uses.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from mfrl.mavlink.autopilots import ARDUPILOT, PX4
from mfrl.mavlink.client import ON_GROUND, VehicleClient
from mfrl.mavlink.failsafes import param_name
from mfrl.mavlink.frames import beam_of_rotation
from mfrl.mavlink.protocol import enum_name, mavlink
from mfrl.mavlink.settings import FlightSettings

__all__ = ["Check", "format_checklist", "preflight"]

OK, WARN, FAIL = "ok", "warn", "fail"
#: Battery charge below which the checklist fails / warns, %.
BATTERY_FAIL, BATTERY_WARN = 30, 60
#: Vehicle seconds to wait for a SYS_STATUS that shows the pre-arm checks passing (three of its
#: 1 Hz reports: the one before the EKF was ready may be the latest).
PREARM_WAIT = 3.0
#: The vehicle types the rung flies.
MULTICOPTERS = {
    mavlink.MAV_TYPE_QUADROTOR,
    mavlink.MAV_TYPE_HEXAROTOR,
    mavlink.MAV_TYPE_OCTOROTOR,
    mavlink.MAV_TYPE_TRICOPTER,
}


@dataclass(frozen=True)
class Check:
    name: str
    status: str  # ok, warn, fail
    detail: str


def preflight(client: VehicleClient, settings: FlightSettings) -> list[Check]:
    """Run the checklist against a connected client (heartbeat received)."""
    out: list[Check] = []
    hb = client.heartbeat
    signed = "signed" if client.opt.signing_key else "unsigned"
    proto = "MAVLink 2" if client.conn.mavlink20() else "MAVLink 1"
    out.append(
        Check(
            "link",
            OK if proto == "MAVLink 2" else WARN,
            f"heartbeat from system {client.system} component {client.component} over "
            f"{client.address}, {proto}, {signed}",
        )
    )
    out.append(_autopilot(client, hb))
    out.append(_position(client))
    out.append(_takeoff_point(client, settings))
    out.append(_battery(client))
    out.extend(_params(client, settings))
    out.append(_rangefinders(client))
    return out


def _autopilot(client: VehicleClient, hb) -> Check:
    ap = client.autopilot
    name = enum_name("MAV_TYPE", hb.type)
    kind = name.lower() if name != str(hb.type) else f"MAV_TYPE {hb.type}"
    if ap is None:
        return Check("autopilot", FAIL, f"autopilot {hb.autopilot}: only ArduPilot and PX4")
    if hb.type not in MULTICOPTERS:
        return Check("autopilot", FAIL, f"{ap.name} {kind}: the rung flies multicopters only")
    ver = client.request_message(mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION, "AUTOPILOT_VERSION")
    if ver is None:
        return Check("autopilot", WARN, f"{ap.name} {kind}, version not reported")
    v = ver.flight_sw_version
    version = f"{v >> 24 & 0xFF}.{v >> 16 & 0xFF}.{v >> 8 & 0xFF}"
    status = WARN if (v >> 24) < ap.min_major_version else OK
    return Check("autopilot", status, f"{ap.name} {version} {kind}, mode {client.mode}")


def _position(client: VehicleClient) -> Check:
    lp = client.local_position()
    if lp is None:
        return Check("position estimate", FAIL, "no LOCAL_POSITION_NED")

    def prearm_passes() -> bool:
        st = client.messages.get("SYS_STATUS")
        return st is not None and bool(
            st.onboard_control_sensors_health & mavlink.MAV_SYS_STATUS_PREARM_CHECK
        )

    client.wait(prearm_passes, PREARM_WAIT, vehicle_time=True)
    sys_status = client.messages.get("SYS_STATUS")
    prearm = prearm_passes()
    ekf = client.messages.get("EKF_STATUS_REPORT")
    detail = f"local N {lp.x:.2f} E {lp.y:.2f} D {lp.z:.2f} m"
    if ekf is not None:
        need = mavlink.EKF_POS_HORIZ_ABS | mavlink.EKF_VELOCITY_HORIZ
        if ekf.flags & need != need:
            return Check("position estimate", FAIL, f"{detail}; EKF has no horizontal position")
        detail += ", EKF horizontal position and velocity"
    if sys_status is not None and not prearm:
        return Check("position estimate", WARN, f"{detail}; pre-arm checks not passing yet")
    return Check("position estimate", OK, detail + (", pre-arm checks pass" if prearm else ""))


def _takeoff_point(client: VehicleClient, s: FlightSettings) -> Check:
    lp = client.local_position()
    if lp is None:
        return Check("take-off point", FAIL, "no position")
    x, y, alt = s.anchor.to_scene(lp.x, lp.y, lp.z)
    sx, sy = s.anchor.start
    off = math.hypot(x - sx, y - sy)
    where = (
        f"scene ({x:.2f}, {y:.2f}), {off:.2f} m from the start cell centre; heading "
        f"{s.anchor.heading_deg:g} deg; fence {s.fence}"
    )
    if not s.fence.contains(x, y):
        return Check("take-off point", FAIL, f"outside the fence: {where}")
    on_ground = client.landed_state == ON_GROUND or (client.landed_state == 0 and alt < 0.3)
    if not on_ground:
        return Check("take-off point", WARN, f"in the air ({client.describe_state()}): {where}")
    return Check("take-off point", OK if off < 1.0 else WARN, where)


def _battery(client: VehicleClient) -> Check:
    st = client.messages.get("SYS_STATUS")
    if st is None:
        return Check("battery", WARN, "no SYS_STATUS")
    volts = st.voltage_battery / 1000.0
    pct = st.battery_remaining
    if pct < 0:
        return Check("battery", WARN, f"{volts:.2f} V, charge not reported")
    status = FAIL if pct < BATTERY_FAIL else (WARN if pct < BATTERY_WARN else OK)
    return Check("battery", status, f"{pct} %, {volts:.2f} V")


def _g(value: float | None, unit: str = "", missing: str = "not reported") -> str:
    """A parameter for the checklist: ``missing`` when the vehicle did not answer for it."""
    return missing if value is None else f"{value:g}{unit}"


def _params(client: VehicleClient, s: FlightSettings) -> list[Check]:
    """geofence, speed limit, link-loss failsafe. A parameter the vehicle does not answer for
    (a lossy radio) is a warning that names it, never an error."""
    ap = client.autopilot
    check = _PARAM_CHECKS.get(ap.autopilot_id) if ap is not None else None
    return [] if check is None else check(client, s)


def _ardupilot_params(client: VehicleClient, s: FlightSettings) -> list[Check]:
    get = client.get_param
    enable, radius, alt_max = get("FENCE_ENABLE"), get("FENCE_RADIUS"), get("FENCE_ALT_MAX")
    if enable is None:
        fence = Check("geofence", WARN, "FENCE_ENABLE not reported")
    elif not enable:
        fence = Check(
            "geofence",
            WARN,
            "FENCE_ENABLE = 0: the autopilot has no fence of its own (only ours)",
        )
    else:
        fence = _fence_check(
            f"FENCE_ENABLE = {enable:g}", s, {"FENCE_RADIUS": radius, "FENCE_ALT_MAX": alt_max}
        )
    speed = _speed_check("WPNAV_SPEED", get("WPNAV_SPEED"), "cm/s", 0.01, s)
    gcs_name = param_name(client, "SYSID_MYGCS")  # MAV_GCS_SYSID from ArduPilot 4.7
    fs, mygcs, fs_t = get("FS_GCS_ENABLE"), get(gcs_name), get("FS_GCS_TIMEOUT")
    if fs is None:
        failsafe = Check("link-loss failsafe", WARN, "FS_GCS_ENABLE not reported")
    elif not fs:
        failsafe = Check(
            "link-loss failsafe",
            WARN,
            "FS_GCS_ENABLE = 0: if mfrl or the link dies the vehicle holds its last target; "
            "set FS_GCS_ENABLE = 5 (land) or 1 (RTL)",
        )
    elif mygcs is None:
        failsafe = Check(
            "link-loss failsafe",
            WARN,
            f"FS_GCS_ENABLE = {fs:g}, {gcs_name} not reported: cannot tell whether the GCS "
            f"failsafe counts our heartbeats (system {s.gcs_system_id})",
        )
    elif int(mygcs) != s.gcs_system_id:
        failsafe = Check(
            "link-loss failsafe",
            WARN,
            f"{gcs_name} = {mygcs:g} but we are system {s.gcs_system_id}: the GCS failsafe "
            "does not count our heartbeats",
        )
    else:
        failsafe = Check(
            "link-loss failsafe", OK, f"FS_GCS_ENABLE = {fs:g} after {_g(fs_t, missing='?')} s"
        )
    return [fence, speed, failsafe]


def _px4_params(client: VehicleClient, s: FlightSettings) -> list[Check]:
    get = client.get_param
    action, hor, ver = get("GF_ACTION"), get("GF_MAX_HOR_DIST"), get("GF_MAX_VER_DIST")
    if action is None:
        fence = Check("geofence", WARN, "GF_ACTION not reported")
    elif action and (hor is None or ver is None or hor or ver):
        fence = _fence_check(
            f"GF_ACTION = {action:g}",
            s,
            {"GF_MAX_HOR_DIST": _zero_off(hor), "GF_MAX_VER_DIST": _zero_off(ver)},
        )
    else:
        fence = Check(
            "geofence",
            WARN,
            f"GF_ACTION = {action:g}, GF_MAX_HOR_DIST {_g(hor)}, GF_MAX_VER_DIST {_g(ver)}: no "
            "autopilot fence of its own (only ours)",
        )
    speed = _speed_check("MPC_XY_VEL_MAX", get("MPC_XY_VEL_MAX"), "m/s", 1.0, s)
    dll, dll_t = get("NAV_DLL_ACT"), get("COM_DL_LOSS_T")
    if dll is None:
        failsafe = Check("link-loss failsafe", WARN, "NAV_DLL_ACT not reported")
    elif not dll:
        failsafe = Check(
            "link-loss failsafe",
            WARN,
            "NAV_DLL_ACT = 0: data-link loss does nothing; set 3 (land) or 2 (RTL)",
        )
    else:
        failsafe = Check(
            "link-loss failsafe", OK, f"NAV_DLL_ACT = {dll:g} after {_g(dll_t, missing='?')} s"
        )
    return [fence, speed, failsafe]


#: The parameter checks of each autopilot family, by HEARTBEAT.autopilot.
_PARAM_CHECKS = {ARDUPILOT.autopilot_id: _ardupilot_params, PX4.autopilot_id: _px4_params}


def _zero_off(value: float | None) -> float | None:
    """PX4's GF_MAX_HOR_DIST / GF_MAX_VER_DIST: 0 turns that limit off (inf)."""
    return math.inf if value == 0 else value


def _fence_check(head: str, s: FlightSettings, limits: dict[str, float | None]) -> Check:
    """The autopilot's fence (on) against ours. ``limits``: its horizontal radius parameter,
    then its altitude parameter, by name, in m (None: not reported; inf: that limit is off)."""
    reach = _reach(s)
    radius, alt = limits.values()
    shown = ", ".join(f"{n} {'off' if v == math.inf else _g(v, ' m')}" for n, v in limits.items())
    detail = f"{head}, {shown}; ours reaches {reach:.1f} m and {s.fence.alt_max:g} m"
    tight = (radius is not None and radius < reach) or (alt is not None and alt < s.fence.alt_max)
    missing = [name for name, v in limits.items() if v is None]
    if tight:
        detail += "; the autopilot's is tighter: it will drop our setpoints"
    if missing:
        detail += (
            f"; {' and '.join(missing)} not reported: cannot tell whether the autopilot's "
            "fence is tighter than ours"
        )
    return Check("geofence", WARN if tight or missing else OK, detail)


def _speed_check(
    name: str, value: float | None, unit: str, to_mps: float, s: FlightSettings
) -> Check:
    """The autopilot's horizontal speed limit (``value`` in ``unit``, ``to_mps`` m/s each)
    against our ``max_speed``."""
    if value is None:
        return Check("speed limit", WARN, f"{name} not reported")
    limit = value * to_mps
    detail = f"{name} = {value:g} {unit}"
    if limit < s.max_speed:
        return Check(
            "speed limit",
            WARN,
            f"{detail}, under our max_speed {s.max_speed:g} m/s: moves are slower than planned "
            "and may end at move_timeout",
        )
    return Check("speed limit", OK, f"{detail}, at least our max_speed {s.max_speed:g} m/s")


def _reach(s: FlightSettings) -> float:
    """Farthest horizontal distance of our fence from the take-off point, m."""
    f, (sx, sy) = s.fence, s.anchor.start
    return max(math.hypot(x - sx, y - sy) for x in (f.xmin, f.xmax) for y in (f.ymin, f.ymax))


def _rangefinders(client: VehicleClient) -> Check:
    beams = sorted(b for r in client.ranges if (b := beam_of_rotation(r)) is not None)
    horizontal = [b for b in beams if b < 8]
    if not beams:
        return Check("rangefinders", WARN, "no DISTANCE_SENSOR: the safety layer is off")
    names = ", ".join(f"{b * 45} deg" for b in horizontal) or "none"
    down = "yes" if 8 in beams else "no"
    readings = ", ".join(f"{client.ranges[r].distance:.2f}" for r in sorted(client.ranges))
    status = OK if len(horizontal) == 8 else WARN
    detail = f"horizontal beams at {names} (CCW from the nose), downward {down}; m: {readings}"
    if status == WARN:
        detail += "; moves along the other directions fly without the safety layer"
    return Check("rangefinders", status, detail)


def format_checklist(checks: list[Check]) -> str:
    """The checklist as printed by ``mfrl fly``."""
    marks = {OK: "[ OK ]", WARN: "[WARN]", FAIL: "[FAIL]"}
    width = max(len(c.name) for c in checks)
    return "\n".join(f"{marks[c.status]} {c.name:<{width}}  {c.detail}" for c in checks)
