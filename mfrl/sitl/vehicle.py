"""``mfrl sitl``'s vehicle: the MuJoCo quadrotor with a MAVLink side, in simulated time.

:class:`SitlVehicle` is the vehicle's state and its serving loop; what it does in flight is
:mod:`mfrl.sitl.flight`, what it receives :mod:`mfrl.sitl.inbox`, what it sends
:mod:`mfrl.sitl.outbox`, and how the autopilot it imitates differs :mod:`mfrl.sitl.profiles`.

Time is simulated: ``speedup`` simulated seconds pass per wall second, and every period (message
rates, timeouts, the latency) is in simulated time. Over TCP it passes at most as fast as the
client reads: while what the vehicle sent waits unread (a loaded machine, a learner busy with its
model), simulated time waits too, up to :data:`STALL_LIMIT` wall seconds at a time, so a
speed-up never buries the client's answers under telemetry it has not read yet.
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
from mfrl.mavlink.autopilots import Autopilot
from mfrl.mavlink.frames import Anchor
from mfrl.mavlink.links import bound_address, open_link
from mfrl.mavlink.params import decode_param, encode_param
from mfrl.mavlink.protocol import mavlink
from mfrl.rungs.mujoco import RANGE_NOISE
from mfrl.sitl.flight import Flight
from mfrl.sitl.inbox import Inbox
from mfrl.sitl.lossy import LossyLink
from mfrl.sitl.outbox import DEFAULT_INTERVALS, Outbox
from mfrl.sitl.profiles import PROFILES, SitlProfile
from mfrl.vehicle import FlightController, Quadrotor
from mfrl.world.compose import VEHICLE_PREFIX, compose
from mfrl.world.scene import Scene
from mfrl.world.wind import WindField, WindParams

__all__ = ["STALL_LIMIT", "SitlOptions", "SitlVehicle"]

#: Wall seconds simulated time waits for a TCP client that reads slower than the vehicle
#: talks, before it runs on and the link drops what does not fit (a saturated radio).
STALL_LIMIT = 2.0
#: The estimator reports; each autopilot sends its own.
ESTIMATOR_REPORTS = ("EKF_STATUS_REPORT", "ESTIMATOR_STATUS")


@dataclass
class SitlOptions:
    """How ``mfrl sitl`` runs (the command's options)."""

    connect: str = "udpout:127.0.0.1:14550"
    autopilot: str = "ardupilot"  # or "px4" (a key of PROFILES)
    speedup: float = 1.0
    loss: float = 0.0
    latency_ms: float = 0.0  # simulated
    heading_deg: float = 0.0
    level: int | None = None  # default: the scene's highest
    wind: WindParams | None = None
    range_noise: float = RANGE_NOISE  # the MuJoCo rung's
    seed: int = 0
    params: dict[str, float] = field(default_factory=dict)
    system_id: int = 1
    event_log: Path | None = None
    signing_key: bytes | None = None  # MAVLink 2 signing (unsigned packets are then dropped)
    boot_time: float | None = None  # s until ready to fly; None: the profile's
    wander: float | None = None  # m of hover wander; None: the profile's
    height_drift: float | None = None  # m/s the height estimate rises; None: the profile's
    takeoff_rise: float | None = None  # m it rises as a take-off starts; None: the profile's


class SitlVehicle(Flight, Inbox, Outbox):
    """The simulated vehicle and its MAVLink side; see the module docstring."""

    def __init__(self, scene: Scene, options: SitlOptions | None = None):
        self.opt = o = options or SitlOptions()
        if o.autopilot not in PROFILES:
            known = " or ".join(PROFILES)
            raise ValueError(f"autopilot must be {known}, got {o.autopilot!r}")
        if not o.speedup > 0:
            raise ValueError(f"speedup must be > 0, got {o.speedup}")
        self.profile: SitlProfile = PROFILES[o.autopilot]
        self.ap: Autopilot = self.profile.autopilot
        self.params: dict[str, float] = dict(self.profile.params)
        types = self.profile.param_types
        self.param_types = {k: types.get(k, mavlink.MAV_PARAM_TYPE_REAL32) for k in self.params}
        #: How this autopilot packs integer parameters into PARAM_VALUE's float.
        self.param_encoding = self.profile.param_encoding
        for k, v in o.params.items():
            k = self.profile.param_aliases.get(k, k)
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
        self.mode = self.profile.initial_mode
        self._user_mode = self.mode  # the pilot's last mode it returns to when disarmed (PX4)
        self._shown_mode: str | None = None  # a failsafe's mode the heartbeat shows instead
        self.landed = True
        self.taking_off = False
        self._idle_since = 0.0  # armed on the ground without a take-off since
        self._low_since: float | None = None
        self._hold = (start[0], start[1], self.z_rest)
        self._target_alt = 0.0
        self._vel_until = 0.0
        self._sp_times: list[float] = []  # offboard: arrival times of recent setpoints
        self._gcs_last: float | None = None
        self._gcs_failsafe = False
        self.battery = 100.0
        reports = set(ESTIMATOR_REPORTS) - {self.ap.estimator_message}  # only its own
        self.intervals = {
            getattr(mavlink, f"MAVLINK_MSG_ID_{n}"): v
            for n, v in DEFAULT_INTERVALS.items()
            if n not in reports
        }
        p = self.profile
        self.boot_time = float(p.boot_time if o.boot_time is None else o.boot_time)
        self.wander = float(p.wander if o.wander is None else o.wander)
        self.height_drift = float(p.height_drift if o.height_drift is None else o.height_drift)
        self.takeoff_rise = float(p.takeoff_rise if o.takeoff_rise is None else o.takeoff_rise)
        self._takeoff_bias = 0.0  # the estimate's rise of this flight's take-off, m
        self.home_down = self.height_bias()  # local down of home (reset on arming)
        if self.boot_time < 0 or self.wander < 0 or self.takeoff_rise < 0:
            raise ValueError("boot_time, wander and takeoff_rise must be >= 0")
        self._rng = random.Random(o.seed)
        self._offset = [0.0, 0.0, 0.0]  # the wander's current offset of the held position, m
        self._prearm_said = -math.inf
        self._stuck_takeoff = False  # a take-off accepted that does not climb (PX4)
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

    def statustext(self, severity: int, text: str) -> None:
        self.send(self.conn.mav.statustext_encode(severity, text.encode()[:50]))
