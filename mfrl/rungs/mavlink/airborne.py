"""Getting airborne and into guided flight (a part of :class:`~mfrl.rungs.mavlink.MavlinkRung`).

The first step takes off: ArduPilot: GUIDED, arm, NAV_TAKEOFF; PX4: arm, NAV_TAKEOFF (altitude
above mean sea level), a second of setpoints, OFFBOARD (what differs is the autopilot's:
:class:`~mfrl.mavlink.autopilots.Autopilot`). Arming needs ``allow_arming``. A vehicle already
in the air inside the fence is taken over where it is; one that is landing (a failsafe's LAND)
is let land first. An accepted take-off that does not climb is tried once more, then the
vehicle is disarmed (or landed) and the step fails.
"""

from __future__ import annotations

import logging
import time

import numpy as np

from mfrl.mavlink.client import IN_AIR, ON_GROUND, TAKEOFF, VehicleClient
from mfrl.mavlink.errors import CommandRefusedError, CommandTimeoutError, VehicleError
from mfrl.mavlink.prepare import home_amsl
from mfrl.mavlink.protocol import mavlink
from mfrl.mavlink.readiness import wait_ready
from mfrl.mavlink.safety import SafetyGate

__all__ = ["CLIMB_FRACTION", "CLIMB_RISE", "CLIMB_WAIT", "Airborne"]

log = logging.getLogger("mfrl.mavlink")

#: A take-off has started climbing once this far above the ground estimate at arming (m, at
#: most this fraction of the flight altitude) ...
CLIMB_RISE, CLIMB_FRACTION = 0.25, 0.25
#: ... within this many vehicle seconds of its acceptance; else it is tried once more.
CLIMB_WAIT = 8.0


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
        self._wait_altitude(client)
        self._start_guided(client)

    def _wait_altitude(self, client: VehicleClient) -> None:
        target = self.altitude - max(0.1, 0.1 * self.altitude)

        def high() -> bool:
            # above the ground, as the downward rangefinder sees it if there is one: PX4's
            # height estimate can move by half a metre in its first minutes
            self._follow_ground(client)
            up = self.anchor.ground_down - client.local_position().z
            return up >= target and client.landed_state in (0, IN_AIR, TAKEOFF)

        if not client.wait(high, self.altitude / 0.3 + 10.0, vehicle_time=True):
            lp = client.local_position()
            raise VehicleError(
                f"{client.peer} did not climb to {self.altitude:g} m after take-off "
                f"({client.describe_state()}, {self.anchor.ground_down - lp.z:.2f} m above the "
                "ground estimate, "
                f"local down {lp.z:.2f} m)"
            )

    def _start_guided(self, client: VehicleClient) -> None:
        lp = client.local_position()
        gate = SafetyGate(self.fence, self.anchor, self.settings.max_speed)
        client.start_stream(gate, (lp.x, lp.y, lp.z))
        ap = client.autopilot
        if ap is not None and ap.guided_needs_stream:
            t0 = client.now()
            client.wait(lambda: client.now() - t0 >= 1.2, 5.0)  # PX4: > 2 Hz for a second
        client.set_mode("guided")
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
