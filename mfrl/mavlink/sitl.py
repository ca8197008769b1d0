"""``mfrl sitl``: a MAVLink multicopter backed by the MuJoCo rung's physics and flight controller.

The vehicle is the MuJoCo quadrotor (:class:`~mfrl.vehicle.Quadrotor`) in the scene (obstacles of
levels ``<= level``), flown by our :class:`~mfrl.vehicle.FlightController`, optionally in the
MuJoCo-wind rung's wind field. It boots on the ground at the scene's start cell centre, which is
its local NED origin (``heading_deg``: compass bearing of the scene's +y axis). It speaks the
subset of MAVLink 2 the mavlink rung uses, the way ArduPilot Copter 4.7 does in GUIDED mode
(``autopilot="ardupilot"``) or PX4 in OFFBOARD (``autopilot="px4"``); the differences are the
ones below:

* heartbeat (autopilot 3 / 12, armed in ``base_mode & 128``, the mode in ``custom_mode``),
  ``SYS_STATUS`` (pre-arm health bit, battery), ``EXTENDED_SYS_STATE.landed_state``,
  ``LOCAL_POSITION_NED``, ``GLOBAL_POSITION_INT``, ``ATTITUDE``, ``DISTANCE_SENSOR`` (the nine
  rangefinders), ``EKF_STATUS_REPORT`` (ArduPilot; ready two seconds after boot), at default
  rates or those set with ``MAV_CMD_SET_MESSAGE_INTERVAL``; ``HOME_POSITION`` and
  ``AUTOPILOT_VERSION`` on ``MAV_CMD_REQUEST_MESSAGE``; parameters (read, list, set), each
  with the autopilot's type for it, integers packed as the autopilot packs them (ArduPilot:
  C-cast, PX4: bytewise; announced in ``AUTOPILOT_VERSION.capabilities``).
* Commands, each answered with ``COMMAND_ACK``: ``DO_SET_MODE`` (and ``SET_MODE``),
  ``COMPONENT_ARM_DISARM`` (refused before the EKF is ready, in a mode that cannot arm, after a
  crash), ``NAV_TAKEOFF`` (ArduPilot: GUIDED, armed, relative altitude; PX4: armed, altitude
  above mean sea level), ``NAV_LAND``, ``NAV_RETURN_TO_LAUNCH``, ``DO_CHANGE_SPEED``,
  ``SET_MESSAGE_INTERVAL``, ``REQUEST_MESSAGE``; anything else is ``UNSUPPORTED``.
* ``SET_POSITION_TARGET_LOCAL_NED``: position (0x0DF8) or velocity (0x0DC7) targets, with yaw if
  its bit is clear. ArduPilot ignores them outside GUIDED and while taking off, silently drops
  targets outside its fence (``FENCE_ENABLE``, ``FENCE_RADIUS``, ``FENCE_ALT_MAX``) and stops a
  velocity target after 3 s. PX4 takes only frames LOCAL_NED (1) and BODY_NED (8), enters
  OFFBOARD only after setpoints streamed at more than 2 Hz for a second and leaves it for HOLD
  when they stop for ``COM_OF_LOSS_T``.
* Armed on the ground without taking off for 10 s: disarms. LAND descends at 0.5 m/s and disarms
  on the ground. Contact with anything but a gentle landing is a crash: disarmed, reported in a
  STATUSTEXT, no arming again. The GCS failsafe (``FS_GCS_ENABLE`` / ``NAV_DLL_ACT``, off by
  default as on the autopilots) counts heartbeats from system ``SYSID_MYGCS`` (255) only.

Time is simulated: ``speedup`` simulated seconds pass per wall second, and every period (message
rates, timeouts, the latency) is in simulated time. Over TCP it passes at most as fast as the
client reads: while what the vehicle sent waits unread (a loaded machine, a learner busy with its
model), simulated time waits too, up to :data:`STALL_LIMIT` wall seconds at a time, so a
speed-up never buries the client's answers under telemetry it has not read yet.

``loss`` and ``latency`` degrade the link both ways (:mod:`mfrl.mavlink.lossy`);
:meth:`SitlVehicle.toggle_cut` (``SIGUSR1`` for ``mfrl sitl``) cuts it or restores it. An event
log (JSON lines: wall time, simulated time, what happened) records what the vehicle received and
did, and at the end the link's packet counts (``link``: sent, dropped out, received, dropped
in).
"""

from __future__ import annotations

import contextlib
import json
import math
import random
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

from mfrl.mavlink.address import parse_address
from mfrl.mavlink.frames import Anchor, rotation_of
from mfrl.mavlink.lossy import LossyLink
from mfrl.mavlink.protocol import (
    ARDUPILOT,
    BYTEWISE,
    C_CAST,
    PX4,
    Autopilot,
    bound_address,
    decode_param,
    encode_param,
    mavlink,
    open_link,
    param_message,
    value_bytes,
)
from mfrl.vehicle import N_RANGEFINDERS, FlightController, Quadrotor
from mfrl.world.compose import VEHICLE_PREFIX, compose
from mfrl.world.scene import Scene
from mfrl.world.wind import WindField, WindParams

__all__ = ["DEFAULT_PARAMS", "PARAM_TYPES", "SitlOptions", "SitlVehicle"]

#: Where the SITL vehicle is on Earth (ArduPilot's default SITL location, CMAC).
HOME_LAT, HOME_LON, HOME_AMSL = -35.363261, 149.165230, 584.0
EARTH_RADIUS = 6_378_137.0
#: Seconds after boot until the EKF reports a position (``SitlOptions.boot_time`` = 0).
EKF_READY_AFTER = 2.0
#: Cold start as the real SITLs were measured (docs/flying.md), simulated s after boot until
#: the estimator has a position and pre-arm checks pass: ArduPilot Copter SITL waits for its GPS
#: origin; PX4 SIH arms and accepts a take-off earlier (:data:`PX4_ARMABLE_AFTER` of it) but
#: does not climb before it.
BOOT_TIME = {"ardupilot": 30.0, "px4": 20.0}
PX4_ARMABLE_AFTER = 0.25
#: Hover wander holding a position (m, about two standard deviations; correlation time s).
WANDER = {"ardupilot": 0.05, "px4": 0.3}
WANDER_TAU = 1.5
#: ArduPilot repeats a failing pre-arm check this often (s) while disarmed.
PREARM_EVERY = 30.0
DISARM_DELAY = 10.0  # s armed on the ground without a take-off
LAND_SPEED = 0.5  # m/s
VELOCITY_TIMEOUT = 3.0  # ArduPilot: a velocity target stops after this
OFFBOARD_MIN_RATE = 2.0  # Hz, PX4: setpoints needed before OFFBOARD
#: Wall seconds simulated time waits for a TCP client that reads slower than the vehicle
#: talks, before it runs on and the link drops what does not fit (a saturated radio).
STALL_LIMIT = 2.0
#: Parameters, with the autopilots' defaults (failsafes and fence off).
DEFAULT_PARAMS: dict[str, dict[str, float]] = {
    "ardupilot": {
        "SYSID_THISMAV": 1,
        "SYSID_MYGCS": 255,
        "FS_GCS_ENABLE": 0,
        "FS_GCS_TIMEOUT": 5.0,
        "FENCE_ENABLE": 0,
        "FENCE_TYPE": 7,
        "FENCE_RADIUS": 300.0,
        "FENCE_ALT_MAX": 100.0,
        "FENCE_ACTION": 1,
        "RNGFND1_TYPE": 10,
        "RNGFND1_MAX_CM": 600,
        "RNGFND1_ORIENT": 25,
        "WPNAV_SPEED": 500.0,
        "WP_YAW_BEHAVIOR": 0,
        "RTL_ALT": 1500,
        "BATT_MONITOR": 4,
        "DISARM_DELAY": 10,
        "LAND_SPEED": 50,
    },
    "px4": {
        "MAV_SYS_ID": 1,
        "NAV_DLL_ACT": 0,
        "COM_DL_LOSS_T": 10,
        "COM_OF_LOSS_T": 1.0,
        "COM_OBL_RC_ACT": 0,
        "GF_ACTION": 1,
        "GF_MAX_HOR_DIST": 0.0,
        "GF_MAX_VER_DIST": 0.0,
        "MPC_XY_VEL_MAX": 12.0,
        "MIS_TAKEOFF_ALT": 2.5,
        "COM_DISARM_PRFLT": 10.0,
        "SENS_EN_SF1XX": 0,
    },
}
_I8, _I16, _I32 = (
    mavlink.MAV_PARAM_TYPE_INT8,
    mavlink.MAV_PARAM_TYPE_INT16,
    mavlink.MAV_PARAM_TYPE_INT32,
)
#: The autopilots' types of the integer parameters above (the others are REAL32).
PARAM_TYPES: dict[str, dict[str, int]] = {
    "ardupilot": {
        "SYSID_THISMAV": _I16,
        "SYSID_MYGCS": _I16,
        "FS_GCS_ENABLE": _I8,
        "FENCE_ENABLE": _I8,
        "FENCE_TYPE": _I8,
        "FENCE_ACTION": _I8,
        "RNGFND1_TYPE": _I8,
        "RNGFND1_MAX_CM": _I16,
        "RNGFND1_ORIENT": _I8,
        "WP_YAW_BEHAVIOR": _I8,
        "RTL_ALT": _I32,
        "BATT_MONITOR": _I8,
        "DISARM_DELAY": _I8,
        "LAND_SPEED": _I16,
    },
    "px4": {
        "MAV_SYS_ID": _I32,
        "NAV_DLL_ACT": _I32,
        "COM_DL_LOSS_T": _I32,
        "COM_OBL_RC_ACT": _I32,
        "GF_ACTION": _I32,
        "SENS_EN_SF1XX": _I32,
    },
}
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
_SENSORS = 1 | 2 | 4 | 8 | 32 | 256  # gyro, accel, mag, baro, GPS, laser (rangefinder)


@dataclass
class SitlOptions:
    """How ``mfrl sitl`` runs (the command's options)."""

    connect: str = "udpout:127.0.0.1:14550"
    autopilot: str = "ardupilot"  # or "px4"
    speedup: float = 1.0
    loss: float = 0.0
    latency_ms: float = 0.0  # simulated
    heading_deg: float = 0.0
    level: int | None = None  # default: the scene's highest
    wind: WindParams | None = None
    range_noise: float = 0.025
    seed: int = 0
    params: dict[str, float] = field(default_factory=dict)
    system_id: int = 1
    event_log: Path | None = None
    signing_key: bytes | None = None  # MAVLink 2 signing (unsigned packets are then dropped)
    boot_time: float | None = None  # s until ready to fly; None: the autopilot's (BOOT_TIME)
    wander: float | None = None  # m of hover wander; None: the autopilot's (WANDER)


class SitlVehicle:
    """The simulated vehicle and its MAVLink side; see the module docstring."""

    def __init__(self, scene: Scene, options: SitlOptions | None = None):
        self.opt = o = options or SitlOptions()
        if o.autopilot not in DEFAULT_PARAMS:
            raise ValueError(f"autopilot must be ardupilot or px4, got {o.autopilot!r}")
        if not o.speedup > 0:
            raise ValueError(f"speedup must be > 0, got {o.speedup}")
        self.ap: Autopilot = ARDUPILOT if o.autopilot == "ardupilot" else PX4
        self.params: dict[str, float] = dict(DEFAULT_PARAMS[o.autopilot])
        types = PARAM_TYPES[o.autopilot]
        self.param_types = {k: types.get(k, mavlink.MAV_PARAM_TYPE_REAL32) for k in self.params}
        #: How this autopilot packs integer parameters into PARAM_VALUE's float.
        self.param_encoding = BYTEWISE if self.ap is PX4 else C_CAST
        for k, v in o.params.items():
            if k not in self.params:
                raise ValueError(f"unknown parameter {k}; known: {', '.join(sorted(self.params))}")
            try:
                raw = encode_param(v, self.param_types[k], self.param_encoding)
            except ValueError as e:
                raise ValueError(f"parameter {k}: {e}") from None
            self.params[k] = decode_param(raw, self.param_types[k], self.param_encoding)
        self.scene = scene
        level = scene.max_level if o.level is None else o.level
        grid = scene.occupancy(scene.cell_size, level)
        start = tuple(float(v) for v in grid.centre(grid.cell_of(scene.start)))
        self.anchor = Anchor(start, o.heading_deg)  # type: ignore[arg-type]
        self.quad = Quadrotor(
            compose(scene, level), prefix=VEHICLE_PREFIX, range_noise=o.range_noise, seed=o.seed
        )
        self.ctrl = FlightController(self.quad)
        self.dt = self.ctrl.dt
        self.wind = WindField(o.wind, self.dt, o.seed) if o.wind is not None else None
        self._yaw0 = self.anchor.yaw_to_scene(0.0)  # boot facing north
        self.z_rest = self._rest_height()
        self.time = 0.0  # simulated s since boot
        self.armed = False
        self.crashed = False
        self.mode = "stabilize" if self.ap is ARDUPILOT else "hold"
        self.landed = True
        self.taking_off = False
        self._idle_since = 0.0  # armed on the ground without a take-off since
        self._low_since: float | None = None
        self._hold = (start[0], start[1], self.z_rest)
        self._target_alt = 0.0
        self._vel_until = 0.0
        self._sp_times: list[float] = []  # PX4: arrival times of recent setpoints
        self._gcs_last: float | None = None
        self._gcs_failsafe = False
        self.battery = 100.0
        self.intervals = {
            getattr(mavlink, f"MAVLINK_MSG_ID_{n}"): v for n, v in DEFAULT_INTERVALS.items()
        }
        if self.ap is not ARDUPILOT:
            self.intervals.pop(mavlink.MAVLINK_MSG_ID_EKF_STATUS_REPORT)
        else:
            self.intervals.pop(mavlink.MAVLINK_MSG_ID_ESTIMATOR_STATUS)
        self.boot_time = float(BOOT_TIME[o.autopilot] if o.boot_time is None else o.boot_time)
        self.wander = float(WANDER[o.autopilot] if o.wander is None else o.wander)
        if self.boot_time < 0 or self.wander < 0:
            raise ValueError("boot_time and wander must be >= 0")
        self._rng = random.Random(o.seed)
        self._offset = [0.0, 0.0, 0.0]  # the wander's current offset of the held position, m
        self._prearm_said = -math.inf
        self._stuck_takeoff = False  # PX4: a take-off accepted before the estimator was ready
        self._next: dict[int, float] = {}
        self._next_hb = 0.0
        address = parse_address(o.connect, any_port=True)
        self.conn = open_link(
            address, source_system=o.system_id, source_component=1, signing_key=o.signing_key
        )
        self.address = bound_address(address, self.conn)  # a port 0 made definite
        self.link = LossyLink(
            self.conn, loss=o.loss, latency=o.latency_ms / 1000.0 / o.speedup, seed=o.seed
        )
        self._log: IO[str] | None = open(o.event_log, "a") if o.event_log else None  # noqa: SIM115
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._stalled_since: float | None = None
        self._saturated = False  # logged once
        self.setpoints_received = 0

    # --- setup -------------------------------------------------------------------------------
    def _rest_height(self) -> float:
        """COM height of the vehicle resting on its feet at the start."""
        x, y = self.anchor.start
        self.quad.reset((x, y, 0.101), self._yaw0, motor_thrust=0.0)
        for _ in range(100):
            self.quad.step((0.0, 0.0, 0.0, 0.0), self.ctrl.substeps)
        z = float(self.quad.position[2])
        self.quad.reset((x, y, z), self._yaw0, motor_thrust=0.0)
        self.ctrl.reset(self.quad)
        return z

    # --- running -----------------------------------------------------------------------------
    def run(self, duration: float | None = None) -> None:
        """Serve until :meth:`stop` (or ``duration`` simulated seconds)."""
        speed = self.opt.speedup
        wall0, sim0 = time.monotonic(), self.time
        self.event("boot", autopilot=self.ap.name, connect=str(self.address), speedup=speed)
        try:
            while not self._stop.is_set():
                if duration is not None and self.time >= duration:
                    break
                for m in self.link.poll():
                    self.handle(m)
                if self._client_behind():  # let it read first
                    wall0, sim0 = time.monotonic(), self.time
                    self.link.flush()
                    self.conn.select(0.005)
                    continue
                target = sim0 + (time.monotonic() - wall0) * speed
                ticks = 0
                while self.time + self.dt <= target:
                    self.tick()
                    self.telemetry()
                    ticks += 1
                    if ticks >= 50:  # handle messages between bursts of physics
                        break
                if target - self.time > 1.0:  # cannot keep up: slow down rather than spiral
                    wall0, sim0 = time.monotonic(), self.time
                self.link.flush()
                wait = (self.time + self.dt - target) / speed
                due = self.link.next_due()
                if due is not None:
                    wait = min(wait, due - time.monotonic())
                if wait > 0:
                    self.conn.select(min(wait, 0.01))
        finally:
            self.close()

    def _client_behind(self) -> bool:
        """A TCP client has not read what was sent (for less than STALL_LIMIT wall s)."""
        if not getattr(self.conn, "backlog", 0):
            self._stalled_since = None
            return False
        now = time.monotonic()
        if self._stalled_since is None:
            self._stalled_since = now
        if now - self._stalled_since < STALL_LIMIT:
            return True
        if not self._saturated:
            self._saturated = True
            self.event("link_saturated", backlog=self.conn.backlog)
        return False

    def start(self) -> threading.Thread:
        """Serve in a background thread."""
        self._thread = threading.Thread(target=self.run, name="mfrl sitl", daemon=True)
        self._thread.start()
        return self._thread

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=5.0)

    def close(self) -> None:
        k = self.link
        self.event(
            "link",
            sent=k.sent,
            dropped_out=k.dropped_out,
            received=k.received,
            dropped_in=k.dropped_in,
        )
        with contextlib.suppress(OSError):
            self.conn.close()
        if self._log is not None and not self._log.closed:
            self._log.close()

    def toggle_cut(self) -> bool:
        """Cut the link, or restore it; True if it is cut now."""
        self.link.cut = not self.link.cut
        self.event("link_cut" if self.link.cut else "link_restored")
        return self.link.cut

    def event(self, what: str, **data: Any) -> None:
        if self._log is not None and not self._log.closed:
            rec = {"wall": time.time(), "sim": round(self.time, 3), "event": what, **data}
            self._log.write(json.dumps(rec) + "\n")
            self._log.flush()

    # --- physics -----------------------------------------------------------------------------
    @property
    def altitude(self) -> float:
        return float(self.quad.position[2]) - self.z_rest

    def ned(self) -> tuple[float, float, float]:
        x, y, z = self.quad.position.tolist()
        return self.anchor.to_ned(x, y, z - self.z_rest)

    def tick(self) -> None:
        """One control period."""
        quad, ctrl = self.quad, self.ctrl
        if self.wind is not None:
            quad.wind = self.wind.step()
        resting = not self.armed and self.landed
        if resting:
            self.time += self.dt  # at rest on the ground: no need to integrate
        else:
            self._guide()
            motors = (0.0,) * 4
            if self.armed and not self.landed_idle:
                self._wander_step()
                held = ctrl.position_setpoint
                if ctrl.mode == "position" and not self.landed and not self.taking_off:
                    ctrl._pos_sp = tuple(v + o for v, o in zip(held, self._offset, strict=True))
                motors = ctrl.update(quad)
                ctrl._pos_sp = held
            quad.step(motors, ctrl.substeps)
            self.time = self.time + self.dt
            if quad.crashed() and not self.crashed:
                self._crash()
        self._landing_detector()
        self._failsafes()
        self._prearm_text()
        if self.armed:
            self.battery = max(0.0, self.battery - self.dt * 0.02)

    @property
    def landed_idle(self) -> bool:
        """Armed on the ground, not taking off: motors at idle (no thrust)."""
        return self.landed and not self.taking_off

    def _guide(self) -> None:
        """Set the controller from the mode (runs every control period)."""
        if not self.armed or self.landed_idle:
            return
        ctrl = self.ctrl
        x, y, z = self.quad.position.tolist()
        if self.taking_off:
            hx, hy, _ = self._hold
            ctrl.set_position(hx, hy, self.z_rest + self._target_alt)
            if self.altitude >= self._target_alt - 0.1:
                self.taking_off = False
                self._hold = (hx, hy, self.z_rest + self._target_alt)
                self.event("takeoff_complete", altitude=round(self.altitude, 3))
                if self.ap is PX4:
                    self._set_mode("hold")
            return
        if self.mode == "land":  # descend at LAND_SPEED (position gain 2 /s) over the spot
            hx, hy, _ = self._hold
            ctrl.set_position(hx, hy, max(z - LAND_SPEED / 2.0, self.z_rest - 0.3))
            return
        if self.mode == "rtl":
            hx, hy = self.anchor.start
            if math.hypot(x - hx, y - hy) < 0.2:
                self._set_mode("land")
            else:
                ctrl.set_position(hx, hy, max(z, self.z_rest + 1.0))
            return
        if self.mode == "guided" and ctrl.mode == "velocity" and self.time > self._vel_until:
            self._hold = (x, y, z)  # ArduPilot: the velocity target timed out
            ctrl.set_position(x, y, z)
        if self.mode != "guided":
            hx, hy, hz = self._hold
            ctrl.set_position(hx, hy, hz)

    def _landing_detector(self) -> None:
        if self.crashed:
            self.landed = True
            return
        low = self.altitude < 0.03 and float(self.quad.velocity @ self.quad.velocity) < 0.01
        if self.taking_off:
            self.landed = self.landed and self.altitude < 0.05
            return
        if low:
            self._low_since = self.time if self._low_since is None else self._low_since
            if not self.landed and self.time - self._low_since >= 0.5:
                self.landed = True
                self._idle_since = self.time
                self.event("landed")
                if self.armed and self.mode in ("land", "rtl"):
                    self._disarm("landed")
        else:
            self._low_since = None
            if self.altitude > 0.1:
                self.landed = False
        if self.armed and self.landed_idle and self.time - self._idle_since > DISARM_DELAY:
            self._disarm("auto preflight disarming" if self.ap is PX4 else "auto-disarm")

    def _crash(self) -> None:
        self.crashed = True
        other = self.quad.crash_geom
        name = self.quad.model.geom(other).name if other >= 0 else "?"
        self.statustext(2, f"Crash: Disarming (hit {name})")
        self.event("crash", geom=name)
        self._disarm("crash")

    def _failsafes(self) -> None:
        o = self.ap is ARDUPILOT
        enable = self.params["FS_GCS_ENABLE" if o else "NAV_DLL_ACT"]
        limit = self.params["FS_GCS_TIMEOUT" if o else "COM_DL_LOSS_T"]
        if self.ap is PX4 and self.mode == "guided":
            recent = [t for t in self._sp_times if self.time - t <= self.params["COM_OF_LOSS_T"]]
            if not recent:
                # COM_OBL_RC_ACT: 3 return, 5 hold; position/altitude/stabilised (0-2) need RC,
                # so without one PX4 lands, as for 4
                act = {3: "rtl", 5: "hold"}.get(int(self.params["COM_OBL_RC_ACT"]), "land")
                self.statustext(4, f"Failsafe activated: offboard lost, {act.upper()}")
                self._set_mode(act)
        if not enable or self._gcs_last is None or not self.armed or self.landed:
            return
        lost = self.time - self._gcs_last > limit
        if lost and not self._gcs_failsafe:
            self._gcs_failsafe = True
            if o:
                action = "rtl" if enable == 1 else "land"
            else:
                action = {1: "hold", 2: "rtl"}.get(int(enable), "land")
            self.statustext(2, f"GCS Failsafe: {action.upper()}")
            self.event("gcs_failsafe", action=action)
            self._set_mode(action)
        elif not lost:
            self._gcs_failsafe = False

    # --- state changes -----------------------------------------------------------------------
    def _set_mode(self, name: str) -> None:
        if name == self.mode:
            return
        x, y, z = self.quad.position.tolist()
        self._hold = (x, y, z)
        if name in ("guided", "hold", "brake", "stabilize", "posctl") and not self.landed:
            self.ctrl.set_position(x, y, z)
        self.mode = name
        self.event("mode", mode=name)
        self.statustext(6, f"Mode {name.upper()}")

    def _arm(self) -> None:
        self.armed = True
        self._idle_since = self.time
        x, y, z = self.quad.position.tolist()
        self._hold = (x, y, z)
        self.ctrl.reset(self.quad)
        self.event("armed")
        self.statustext(6, "Arming motors")

    def _disarm(self, why: str) -> None:
        if not self.armed:
            return
        self.armed = False
        self.taking_off = False
        self._stuck_takeoff = False
        self.event("disarmed", why=why)
        self.statustext(6, f"Disarming motors ({why})")

    def statustext(self, severity: int, text: str) -> None:
        self.send(self.conn.mav.statustext_encode(severity, text.encode()[:50]))

    # --- incoming ----------------------------------------------------------------------------
    def handle(self, m: Any) -> None:
        mtype = m.get_type()
        target = getattr(m, "target_system", None)
        if target not in (None, 0, self.opt.system_id):
            return
        if mtype == "HEARTBEAT":
            gcs = self.params.get("SYSID_MYGCS", 255)
            if m.get_srcSystem() == gcs or self.ap is PX4:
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
            pid = m.param_id if isinstance(m.param_id, str) else m.param_id.decode()
            self._send_param(pid.rstrip("\x00"))
        elif mtype == "PARAM_REQUEST_LIST":
            for name in self.params:
                self._send_param(name)
        elif mtype == "PARAM_SET":
            pid = m.param_id if isinstance(m.param_id, str) else m.param_id.decode()
            pid = pid.rstrip("\x00")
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
                if name == "guided" and self.ap is PX4 and not self._offboard_ready():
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
            main, sub = int(p[1]), int(p[2])
            custom = main if self.ap is ARDUPILOT else (main << 16) | (sub << 24)
            return ok if self._mode_request(custom) else mavlink.MAV_RESULT_DENIED
        if cmd == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            if p[0] == 1:
                return ok if self._try_arm() else failed
            if self.landed or p[1] == 21196:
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

    def _ekf_ready(self) -> bool:
        return self.time >= (self.boot_time or EKF_READY_AFTER)

    def _positioned(self) -> bool:
        """A local position is reported: ArduPilot once its EKF has an origin, PX4 early."""
        return self.time >= EKF_READY_AFTER if self.ap is PX4 else self._ekf_ready()

    def _armable(self) -> bool:
        """PX4 arms before its estimator is ready (a take-off then does not climb)."""
        if self.ap is PX4:
            return self.time >= max(EKF_READY_AFTER, PX4_ARMABLE_AFTER * self.boot_time)
        return self._ekf_ready()

    def _prearm_text(self) -> None:
        """ArduPilot: say the failing pre-arm check now and then while not ready."""
        due = self.time - self._prearm_said >= PREARM_EVERY and self.time >= 1.0
        if self.ap is ARDUPILOT and not self.armed and not self._ekf_ready() and due:
            self._prearm_said = self.time
            self.statustext(4, "PreArm: EKF3 waiting for GPS config data")

    def _wander_step(self) -> None:
        """Advance the hover wander (an Ornstein-Uhlenbeck offset of the held position)."""
        if not self.wander:
            return
        a = math.exp(-self.dt / WANDER_TAU)
        sigma = 0.5 * self.wander * math.sqrt(1.0 - a * a)
        for i in range(3):
            scale = 0.3 if i == 2 else 1.0  # less in height
            self._offset[i] = a * self._offset[i] + scale * sigma * self._rng.gauss(0.0, 1.0)

    def _try_arm(self) -> bool:
        if self.armed:
            return True
        armable = ("guided", "hold", "stabilize", "brake", "posctl")
        why = None
        if self.crashed:
            why = "PreArm: vehicle crashed; restart mfrl sitl"
        elif not self._armable():
            why = "PreArm: EKF not ready (waiting for position)"
        elif self.mode not in armable:
            why = f"Arm: Mode {self.mode.upper()} not armable"
        elif not self.landed:
            why = "Arm: vehicle is not on the ground"
        if why:
            self.statustext(3, why)
            return False
        self._arm()
        return True

    def _takeoff(self, alt_param: float, lat: float = math.nan, lon: float = math.nan) -> bool:
        if not self.armed or not self.landed or self.taking_off:
            self.statustext(3, "Takeoff: not armed on the ground")
            return False
        if self.ap is ARDUPILOT:
            if self.mode != "guided":
                self.statustext(3, "Takeoff: mode is not GUIDED")
                return False
            alt = alt_param
        else:
            amsl = alt_param if math.isfinite(alt_param) else math.nan
            alt = amsl - HOME_AMSL if math.isfinite(amsl) else self.params["MIS_TAKEOFF_ALT"]
        if not (math.isfinite(alt) and alt > 0.2):
            self.statustext(3, f"Takeoff: bad altitude {alt:.1f} m")
            return False
        far = math.isfinite(lat) and math.isfinite(lon) and self._distance_to(lat, lon) > 100 * alt
        if self.ap is PX4 and (far or not self._ekf_ready()):
            # PX4 accepts it, stays "ready for takeoff" and disarms after COM_DISARM_PRFLT: a
            # target far away (0, 0 is on the equator) asks for a climb of almost nothing
            self._stuck_takeoff = True
            self.event("takeoff_stuck", altitude=alt, far=far)
            return True
        self._target_alt = float(alt)
        self.taking_off = True
        x, y, _ = self.quad.position.tolist()
        self._hold = (x, y, self.z_rest + alt)
        self.ctrl.reset(self.quad)
        if self.ap is PX4:
            self._set_mode("takeoff")
        self.event("takeoff", altitude=alt)
        return True

    def _distance_to(self, lat: float, lon: float) -> float:
        """Horizontal distance from home to a latitude and longitude (deg), m."""
        dn = math.radians(lat - HOME_LAT) * EARTH_RADIUS
        de = math.radians(lon - HOME_LON) * EARTH_RADIUS * math.cos(math.radians(HOME_LAT))
        return math.hypot(dn, de)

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
        allowed = (1, 8) if self.ap is PX4 else (1, 7, 8, 9)
        if frame not in allowed:
            return
        if self.ap is PX4:
            self._sp_times = [t for t in self._sp_times if self.time - t <= 2.0] + [self.time]
        if self.mode != "guided" or not self.armed or self.taking_off or self.landed:
            return
        n0, e0, d0 = self.ned() if frame in (7, 8, 9) else (0.0, 0.0, 0.0)
        yaw_ned = self.anchor.yaw_to_ned(float(self.quad.euler[2]))
        use_pos = (mask & 0b111) != 0b111
        use_vel = (mask & 0b111000) != 0b111000
        yaw = None if mask & 1024 else self.anchor.yaw_to_scene(m.yaw)
        if use_pos:
            dn, de, dd = m.x, m.y, m.z
            if frame in (8, 9):  # body frame offsets: rotate by the heading
                c, s = math.cos(yaw_ned), math.sin(yaw_ned)
                dn, de = dn * c - de * s, dn * s + de * c
            n, e, d = n0 + dn, e0 + de, d0 + dd
            if not self._inside_fence(n, e, d):
                self.event("fence_reject", n=n, e=e, d=d)
                return
            x, y, alt = self.anchor.to_scene(n, e, d)
            self.ctrl.set_position(x, y, alt + self.z_rest, yaw)
            self._hold = (x, y, alt + self.z_rest)
        elif use_vel:
            vn, ve = m.vx, m.vy
            if frame in (8, 9):
                c, s = math.cos(yaw_ned), math.sin(yaw_ned)
                vn, ve = vn * c - ve * s, vn * s + ve * c
            vx, vy = self.anchor.velocity_to_scene(vn, ve)
            self.ctrl.set_velocity(vx, vy, -m.vz, yaw)
            self._vel_until = self.time + VELOCITY_TIMEOUT if self.ap is ARDUPILOT else math.inf

    def _inside_fence(self, n: float, e: float, d: float) -> bool:
        if self.ap is ARDUPILOT:
            if not self.params["FENCE_ENABLE"]:
                return True
            return (
                math.hypot(n, e) <= self.params["FENCE_RADIUS"]
                and -d <= self.params["FENCE_ALT_MAX"]
            )
        hor, ver = self.params["GF_MAX_HOR_DIST"], self.params["GF_MAX_VER_DIST"]
        return (not hor or math.hypot(n, e) <= hor) and (not ver or -d <= ver)

    # --- outgoing ----------------------------------------------------------------------------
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
        base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | 8 | 16
        if self.armed:
            base |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        status = mavlink.MAV_STATE_ACTIVE if self.armed else mavlink.MAV_STATE_STANDBY
        if not self.armed and not self._armable():
            status = mavlink.MAV_STATE_BOOT if self.ap is ARDUPILOT else mavlink.MAV_STATE_STANDBY
        if self.crashed:
            status = mavlink.MAV_STATE_CRITICAL
        return self.conn.mav.heartbeat_encode(
            mavlink.MAV_TYPE_QUADROTOR,
            self.ap.autopilot_id,
            base,
            self.ap.custom_mode(self.mode),
            status,
        )

    def _boot_ms(self) -> int:
        return int(self.time * 1000.0) & 0xFFFFFFFF

    def _message(self, msg_id: int) -> Any:
        mav, q = self.conn.mav, self.quad
        ms = self._boot_ms()
        if msg_id == mavlink.MAVLINK_MSG_ID_SYS_STATUS:
            health = _SENSORS
            if self._ekf_ready() and not self.crashed:
                health |= mavlink.MAV_SYS_STATUS_PREARM_CHECK
            volts = int(12600 - 1800 * (1.0 - self.battery / 100.0))  # 3S pack, mV
            return mav.sys_status_encode(
                _SENSORS | mavlink.MAV_SYS_STATUS_PREARM_CHECK,
                _SENSORS | mavlink.MAV_SYS_STATUS_PREARM_CHECK,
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
                int(-d * 1000),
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
            flags = 1 | 2 | 4 | 8 | 16 | 32 | 256 | 512 if self._ekf_ready() else 0
            return mav.ekf_status_report_encode(flags, 0.1, 0.1, 0.1, 0.1, 0.0)
        if msg_id == mavlink.MAVLINK_MSG_ID_ESTIMATOR_STATUS:
            flags = 1 | 2 | 4 | 8 | 16 | 32 | 256 | 512 if self._ekf_ready() else 1 | 128
            return mav.estimator_status_encode(
                self._boot_ms() * 1000, flags, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.0, 0.0
            )
        if msg_id == mavlink.MAVLINK_MSG_ID_HOME_POSITION:
            n0, e0 = self.anchor.anchor_ned
            return mav.home_position_encode(
                int(HOME_LAT * 1e7),
                int(HOME_LON * 1e7),
                int(HOME_AMSL * 1000),
                n0,
                e0,
                0.0,
                [1.0, 0.0, 0.0, 0.0],
                0.0,
                0.0,
                0.0,
            )
        if msg_id == mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            major, minor = (4, 7) if self.ap is ARDUPILOT else (1, 15)
            version = (major << 24) | (minor << 16) | 255
            caps = (
                mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT
                | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
                | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
                | mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
                | (
                    mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
                    if self.param_encoding == BYTEWISE
                    else mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST
                )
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
                    5,
                    rmax,
                    cm,
                    mavlink.MAV_DISTANCE_SENSOR_LASER,
                    beam,
                    rotation_of(beam),
                    0,
                )
            )
        return out
