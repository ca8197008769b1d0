"""Getting airborne and into guided flight (a part of :class:`~mfrl.rungs.mavlink.MavlinkRung`).

The first step takes off: ArduPilot: GUIDED, arm, NAV_TAKEOFF; PX4: arm, NAV_TAKEOFF (altitude
above mean sea level), a second of setpoints, OFFBOARD (what differs is the autopilot's:
:class:`~mfrl.mavlink.autopilots.Autopilot`). Arming needs ``allow_arming``. A vehicle already
in the air inside the fence is taken over where it is; one that is landing (a failsafe's LAND)
is let land first. An accepted take-off that does not climb is tried once more, then the
vehicle is disarmed (or landed) and the step fails.

A take-off climbs to the altitude by the autopilot's height estimate, which need not be the
altitude above the ground the downward rangefinder sees: PX4 SIH's estimate rose 0.4 m and 1 m
while it sat spinning up on the ground, and its take-off then held 0.5 m above the floor, or on
it. Once the take-off holds its own altitude, guided flight climbs the rest: its first setpoint
above the vehicle at the fence's lowest altitude if the vehicle is lower, then to the altitude.
"""

from __future__ import annotations

import logging
import time
from collections import deque

import numpy as np

from mfrl.mavlink.client import IN_AIR, ON_GROUND, TAKEOFF, VehicleClient
from mfrl.mavlink.errors import CommandRefusedError, CommandTimeoutError, VehicleError
from mfrl.mavlink.prepare import home_amsl
from mfrl.mavlink.protocol import mavlink
from mfrl.mavlink.readiness import wait_ready
from mfrl.mavlink.safety import SafetyGate
from mfrl.rungs.mavlink.ground import GROUND_STEP

__all__ = [
    "CLIMB_FRACTION",
    "CLIMB_RISE",
    "CLIMB_WAIT",
    "HEIGHT_TOLERANCE",
    "TAKEOFF_HELD",
    "Airborne",
]

log = logging.getLogger("mfrl.mavlink")

#: A take-off has started climbing once this far above the ground estimate at arming (m, at
#: most this fraction of the flight altitude) ...
CLIMB_RISE, CLIMB_FRACTION = 0.25, 0.25
#: ... within this many vehicle seconds of its acceptance; else it is tried once more.
CLIMB_WAIT = 8.0
#: A take-off holds its own altitude (by the estimate, within the rung's height tolerance) for
#: this many vehicle seconds: it has ended, wherever the rangefinder's ground puts it.
TAKEOFF_HELD = 2.0
#: A move has arrived at its height within this (m, or the arrival distance if larger): a grid
#: move needs its cell, not an exact height (PX4 SIH's height swung +-0.2 m holding).
HEIGHT_TOLERANCE = 0.3


class Airborne:
    """Take-off and the start of guided flight."""

    def _ensure_flying(self, client: VehicleClient) -> None:
        if client.streaming:  # we fly it: still in our guided flight, or someone took it
            self._adopt_ground(client)
            if not (client.armed and client.in_mode("guided")):
                self._let_go(client, "between moves")
            return
        if not self.settings.allow_arming:
            client.arm()  # raises ConsentError naming how to consent
        ap = client.autopilot
        assert ap is not None
        lp = client.local_position()
        self._set_ground(client, self._known_ground(client))
        x, y, alt = self.anchor.to_scene(lp.x, lp.y, lp.z)
        landing = client.in_mode("land")  # a failsafe's LAND is never taken over
        in_air = client.armed and client.landed_state in (IN_AIR, 0) and alt > 0.3
        if in_air and not landing and self.fence.contains(x, y, alt):
            log.warning("%s is in the air (%s): taking it over", client.peer, client.mode)
            self._start_guided(client)
            return
        # landing (after a failsafe) or in the air outside the fence: let it land first
        busy = client.armed and (landing or client.landed_state not in (0, ON_GROUND))
        if busy and not client.wait(
            lambda: client.landed_state == ON_GROUND or not client.armed, 120.0, vehicle_time=True
        ):
            raise VehicleError(f"{client.peer} is {client.describe_state()}; take over")
        if not self.fence.contains(x, y):
            raise VehicleError(
                f"{client.peer} is on the ground at scene ({x:.1f}, {y:.1f}), outside the fence "
                f"{self.fence}; carry it to the take-off point"
            )
        if not client.armed:
            if not ap.arm_in_guided and not client.in_mode("hold"):
                # PX4 arms in HOLD: it is back in OFFBOARD after a landing, where it cannot arm
                # without a stream, and cannot arm in LAND or RTL either
                client.set_mode("hold")
            wait_ready(client, self.settings.ready_timeout, self._echo)
        ground = client.local_position().z  # the ground estimate (NED down) before take-off
        client.ground_down = None  # a new take-off: the ground is where it stands
        self._set_ground(client, ground)
        self._ground_reading(client)
        if ap.arm_in_guided:
            client.set_mode("guided")
        offset = home_amsl(client) if ap.takeoff_amsl else 0.0
        rise = min(CLIMB_RISE, CLIMB_FRACTION * self.altitude)
        said_from = time.monotonic()
        for attempt in (1, 2):
            client.arm()
            try:
                client.takeoff(self.altitude, offset, ground=ground, rise=rise)
            except CommandRefusedError:
                # A slow link can let the autopilot's disarm-on-the-ground delay (ArduPilot
                # DISARM_DELAY, PX4 COM_DISARM_PRFLT) pass between arming and the take-off: arm
                # again, once (the user consented to arming), and retry.
                disarmed = client.wait(lambda: not client.armed, 2.0, vehicle_time=True)
                if attempt == 2 or not disarmed:
                    raise
                log.warning("%s disarmed before the take-off arrived: arming again", client.peer)
                continue
            if client.wait(
                lambda: ground - client.local_position().z >= rise, CLIMB_WAIT, vehicle_time=True
            ):
                break
            # accepted, but not climbing: once more, then give up safely
            lp = client.local_position()
            state = (
                f"{client.describe_state()}, {ground - lp.z:.2f} m above the ground estimate "
                f"after {CLIMB_WAIT:g} s"
            )
            if attempt == 2:
                landed = client.disarm_on_ground()
                texts = client.recent_statustext(said_from)
                said = f'; it said: "{texts[-1]}"' if texts else ""
                raise VehicleError(
                    f"{client.peer} accepted the take-off to {self.altitude:g} m twice but did "
                    f"not climb {rise:g} m ({state}){said}; "
                    + ("disarmed it" if landed else "commanded LAND")
                    + ": check its pre-arm and estimator state (mfrl fly --dry-run)"
                )
            log.warning(
                "%s accepted the take-off but is not climbing (%s): trying again",
                client.peer,
                state,
            )
        self._wait_altitude(client, ground)
        if not client.streaming:  # else guided flight climbed the rest
            self._start_guided(client)

    def _wait_altitude(self, client: VehicleClient, takeoff_ground: float) -> None:
        """Wait for the take-off to reach the altitude above the ground; if it ends lower (its
        height estimate was off), climb the rest in guided flight."""
        target = self.altitude - max(0.1, 0.1 * self.altitude)
        own = self.altitude - HEIGHT_TOLERANCE  # the take-off's own account, by the estimate
        held: deque[float] = deque(maxlen=1)  # since when it holds its own altitude
        ended = False

        def high() -> bool:
            # above the ground, as the downward rangefinder sees it if there is one: PX4's
            # height estimate can move by half a metre in its first minutes
            nonlocal ended
            self._follow_ground(client)
            lp = client.local_position()
            flying = client.landed_state in (0, IN_AIR, TAKEOFF)
            if self.anchor.ground_down - lp.z >= target and flying:
                return True
            if takeoff_ground - lp.z < own or not flying:
                held.clear()
            elif not held:
                held.append(client.clock.now())
            ended = bool(held) and client.clock.now() - held[0] >= TAKEOFF_HELD
            return ended

        reached = client.wait(high, self.altitude / 0.3 + 10.0, vehicle_time=True)
        if reached and ended and client.armed:
            lp = client.local_position()
            log.warning(
                "%s: the take-off ended %.2f m above the ground the downward rangefinder sees "
                "(%.2f m by its height estimate): climbing to %g m in guided flight",
                client.peer,
                self.anchor.ground_down - lp.z,
                takeoff_ground - lp.z,
                self.altitude,
            )
            self._start_guided(client, climb=True)
            reached = self._climb(client, target)
            if not reached:
                client.stop_stream()
        if not reached:
            lp = client.local_position()
            raise VehicleError(
                f"{client.peer} did not climb to {self.altitude:g} m after take-off "
                f"({client.describe_state()}, {self.anchor.ground_down - lp.z:.2f} m above the "
                "ground estimate, "
                f"local down {lp.z:.2f} m)"
            )

    def _climb(self, client: VehicleClient, target: float) -> bool:
        """Climb in guided flight to the altitude over where the vehicle is; False if it does
        not get ``target`` m above the ground within the time a move may take."""
        lp = client.local_position()
        carrot = client.fly_to((lp.x, lp.y, self.anchor.ground_down - self.altitude), self.speed)

        def high() -> bool:
            self._sample_ground(client)  # the datum follows between moves (a step at a time)
            up = self.anchor.ground_down - client.local_position().z
            return client.armed and client.in_mode("guided") and up >= target

        timeout = carrot.duration + self.settings.move_timeout
        return client.wait(high, timeout, vehicle_time=True)

    def _start_guided(self, client: VehicleClient, *, climb: bool = False) -> None:
        """Stream setpoints holding the vehicle's position, then guided mode. With ``climb``,
        one lower than the fence's lowest altitude (and a datum's step) is held that high above
        it instead: a setpoint inside the fence when the datum next moves."""
        lp = client.local_position()
        gate = SafetyGate(self.fence, self.anchor, self.settings.max_speed)
        down = lp.z
        if climb:
            g, f = self.anchor.ground_down, self.fence
            low, high = f.alt_min + GROUND_STEP, max(f.alt_max - GROUND_STEP, f.alt_min)
            down = max(min(down, g - min(low, self.altitude)), g - high)
        client.start_stream(gate, (lp.x, lp.y, down))
        ap = client.autopilot
        needs_stream = ap is not None and ap.guided_needs_stream
        for attempt in (1, 2, 3):
            if needs_stream:  # PX4: > 2 Hz for a second (a lossy link or a busy host: more)
                t0 = client.now()
                client.wait(lambda t0=t0: client.now() - t0 >= 1.2, 5.0)
            try:
                client.set_mode("guided")
                break
            except CommandRefusedError:
                if attempt == 3 or not needs_stream:
                    raise
                log.warning("%s wants more of our setpoints before guided mode", client.peer)
        try:
            client.command(
                mavlink.MAV_CMD_DO_CHANGE_SPEED,
                1,
                self.settings.max_speed,
                -1,
                what=f"the speed limit of {self.settings.max_speed:g} m/s",
            )
        except (CommandRefusedError, CommandTimeoutError) as e:
            log.warning("%s (our setpoints keep to it anyway)", e)
        x, y, _ = self.anchor.to_scene(lp.x, lp.y, lp.z)
        self._observed = np.array([x, y])
