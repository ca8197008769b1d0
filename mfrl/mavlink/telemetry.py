"""What the vehicle says: the latest of each message, kept by the client's I/O thread.

:class:`Telemetry` holds the vehicle's latest ``HEARTBEAT`` (and from it the autopilot family,
armed state and mode), the latest message of every other type, the rangefinders by orientation
(``DISTANCE_SENSOR``), recent ``ATTITUDE`` messages (for the attitude a range was read at),
``COMMAND_ACK``, ``STATUSTEXT`` (logged at its severity) and ``PARAM_VALUE`` by name,
and the vehicle's clock (:mod:`mfrl.mavlink.clock`). Messages from other systems, and heartbeats
of things that are not vehicles (a GCS, a gimbal), are ignored. Read it under
:attr:`Telemetry.lock` for a consistent state.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import deque
from dataclasses import dataclass
from typing import Any

from mfrl.mavlink.autopilots import Autopilot, autopilot_for
from mfrl.mavlink.clock import VehicleClock
from mfrl.mavlink.params import param_id
from mfrl.mavlink.protocol import mavlink

__all__ = ["IN_AIR", "LANDING", "ON_GROUND", "TAKEOFF", "Range", "Telemetry"]

log = logging.getLogger("mfrl.mavlink")

#: Heartbeat types that are not a vehicle.
_NOT_VEHICLES = {
    mavlink.MAV_TYPE_GCS,
    mavlink.MAV_TYPE_ONBOARD_CONTROLLER,
    mavlink.MAV_TYPE_GIMBAL,
    mavlink.MAV_TYPE_ADSB,
}
#: EXTENDED_SYS_STATE.landed_state values.
ON_GROUND = mavlink.MAV_LANDED_STATE_ON_GROUND
IN_AIR = mavlink.MAV_LANDED_STATE_IN_AIR
TAKEOFF = mavlink.MAV_LANDED_STATE_TAKEOFF
LANDING = mavlink.MAV_LANDED_STATE_LANDING
LANDED_STATES = {
    ON_GROUND: "on the ground",
    IN_AIR: "in the air",
    TAKEOFF: "taking off",
    LANDING: "landing",
}
#: STATUSTEXT severity -> logging level.
_LEVELS = {
    mavlink.MAV_SEVERITY_EMERGENCY: logging.CRITICAL,
    mavlink.MAV_SEVERITY_ALERT: logging.CRITICAL,
    mavlink.MAV_SEVERITY_CRITICAL: logging.CRITICAL,
    mavlink.MAV_SEVERITY_ERROR: logging.ERROR,
    mavlink.MAV_SEVERITY_WARNING: logging.WARNING,
    mavlink.MAV_SEVERITY_NOTICE: logging.INFO,
    mavlink.MAV_SEVERITY_INFO: logging.INFO,
    mavlink.MAV_SEVERITY_DEBUG: logging.DEBUG,
}


@dataclass
class Range:
    """One rangefinder reading."""

    distance: float  # m
    max_distance: float  # m
    time: float  # vehicle s


class Telemetry:
    """The cache of what the vehicle sent (a part of the client)."""

    system: int
    peer: str

    def _init_telemetry(self, target_system: int, gcs_system: int) -> None:
        self._cond = threading.Condition(threading.RLock())
        self.clock = VehicleClock()
        self.system = target_system  # 0: the first vehicle heard
        self.component = 1
        self._gcs_system = gcs_system
        self.heartbeat: Any = None
        self.heartbeat_wall = 0.0
        self.heard_wall = 0.0  # the last message of any kind from the vehicle
        self.autopilot: Autopilot | None = None
        self.messages: dict[str, Any] = {}
        self.ranges: dict[int, Range] = {}
        self.attitudes: deque[Any] = deque(maxlen=64)  # recent ATTITUDE, for range readings
        self.params: dict[str, Any] = {}  # the latest PARAM_VALUE of each name
        self.capabilities: int | None = None  # AUTOPILOT_VERSION.capabilities
        self.statustexts: deque[tuple[float, int, str]] = deque(maxlen=200)
        self._acks: list[Any] = []

    def _heartbeat_heard(self) -> None:
        """A heartbeat of our vehicle arrived (the link-loss failsafe hooks in here)."""

    def _handle(self, m: Any) -> None:
        """Keep what one received message says (the I/O thread calls this)."""
        mtype = m.get_type()
        if mtype == "BAD_DATA":
            return
        src = m.get_srcSystem()
        with self._cond:
            if src == self.system and self.heartbeat is not None:
                self.heard_wall = time.monotonic()  # any message shows the link is up
            if mtype == "HEARTBEAT":
                if m.type in _NOT_VEHICLES or m.autopilot == mavlink.MAV_AUTOPILOT_INVALID:
                    return
                if self.system == 0:
                    self.system, self.component = src, m.get_srcComponent()
                if src != self.system:
                    return
                self.heartbeat = m
                self.heartbeat_wall = time.monotonic()
                self.autopilot = autopilot_for(m.autopilot)
                self._heartbeat_heard()
            elif self.system and src != self.system:
                return
            elif mtype == "COMMAND_ACK":
                if m.target_system in (0, self._gcs_system):
                    self._acks.append(m)
            elif mtype == "STATUSTEXT":
                text = m.text if isinstance(m.text, str) else m.text.decode(errors="replace")
                text = text.rstrip("\x00")
                self.statustexts.append((time.monotonic(), m.severity, text))
                log.log(_LEVELS.get(m.severity, logging.INFO), "%s: %s", self.peer, text)
            elif mtype == "PARAM_VALUE":
                self.params[param_id(m)] = m
            elif mtype == "DISTANCE_SENSOR":
                self.ranges[m.orientation] = Range(
                    m.current_distance / 100.0, m.max_distance / 100.0, m.time_boot_ms / 1000.0
                )
            else:
                self.messages[mtype] = m
                if mtype == "ATTITUDE":
                    self.attitudes.append(m)
                elif mtype == "AUTOPILOT_VERSION":
                    self.capabilities = int(m.capabilities)
            boot = getattr(m, "time_boot_ms", None)
            if boot is not None:
                self.clock.update(boot)

    @property
    def lock(self) -> threading.Condition:
        """Held by the I/O thread while it handles what arrived and while it sends a setpoint
        (with the count ``sent_setpoints``): hold it to read a consistent state."""
        return self._cond

    @property
    def armed(self) -> bool:
        hb = self.heartbeat
        return hb is not None and bool(hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)

    def in_mode(self, name: str) -> bool:
        hb, ap = self.heartbeat, self.autopilot
        return hb is not None and ap is not None and ap.is_mode(hb.custom_mode, name)

    @property
    def mode(self) -> str:
        hb, ap = self.heartbeat, self.autopilot
        if hb is None:
            return "unknown"
        return ap.mode_name(hb.custom_mode) if ap else f"mode {hb.custom_mode}"

    @property
    def landed_state(self) -> int:
        m = self.messages.get("EXTENDED_SYS_STATE")
        return int(m.landed_state) if m is not None else 0

    def describe_state(self) -> str:
        where = LANDED_STATES.get(self.landed_state, "landed state unknown")
        return f"{'armed' if self.armed else 'disarmed'}, {self.mode}, {where}"

    def local_position(self) -> Any:
        return self.messages.get("LOCAL_POSITION_NED")

    def attitude_at(self, t: float) -> Any:
        """The ATTITUDE nearest to vehicle time ``t`` (s), None if none was received."""
        with self._cond:  # a copy: the I/O thread appends while the search runs Python code
            recent = list(self.attitudes)
        if not recent:
            return None
        ms = t * 1000.0
        return min(recent, key=lambda a: abs(a.time_boot_ms - ms))

    def now(self) -> float:
        """Vehicle time, s."""
        with self._cond:
            return self.clock.now()

    def recent_statustext(self, since: float) -> list[str]:
        return [text for t, _, text in list(self.statustexts) if t >= since]
