"""Flight actions: mode changes, arming, take-off, landing (a part of
:class:`~mfrl.mavlink.client.VehicleClient`).

Each sends its command (:mod:`mfrl.mavlink.commands`) with a ``done`` test on what the vehicle
reports, then waits until the (1 Hz) heartbeat shows the new state: :data:`STATE_SHOWN_WITHIN`
vehicle seconds. Arming needs ``allow_arming`` (the user's consent). :meth:`Actions.land` never
raises: it runs on the way out of errors.
"""

from __future__ import annotations

import logging
import math
from typing import Any

from mfrl.mavlink.autopilots import Autopilot
from mfrl.mavlink.errors import CommandRefusedError, ConsentError, MavlinkError, VehicleError
from mfrl.mavlink.protocol import mavlink
from mfrl.mavlink.telemetry import IN_AIR, ON_GROUND, TAKEOFF

__all__ = ["STATE_SHOWN_WITHIN", "Actions"]

log = logging.getLogger("mfrl.mavlink")

#: Vehicle seconds an acknowledged mode change or arming has to show in the (1 Hz) heartbeat:
#: ten heartbeats, so a lossy link (20 % loss: three in a row lost 1 % of the time) is not a
#: refusal.
STATE_SHOWN_WITHIN = 10.0


class Actions:
    """What the rung asks the vehicle to do."""

    opt: Any

    def _init_actions(self) -> None:
        self.flew = False  # we armed it or sent it motion commands
        #: local NED down of the ground the last take-off started from, and what the downward
        #: rangefinder read there (None: unknown)
        self.takeoff_ground: float | None = None
        self.ground_down: float | None = None  # the ground the stream flies above, as now known
        self.ground_range: float | None = None

    def _need_autopilot(self) -> Autopilot:
        if self.autopilot is None:
            raise VehicleError(f"no heartbeat from a flyable autopilot at {self.address} yet")
        return self.autopilot

    def set_mode(self, name: str, *, motion: bool = True) -> None:
        ap = self._need_autopilot()
        if self.in_mode(name):
            return
        p1, p2, p3 = ap.set_mode_params(name)
        self.command(
            mavlink.MAV_CMD_DO_SET_MODE,
            p1,
            p2,
            p3,
            done=lambda: self.in_mode(name),
            motion=motion,
            what=f"the mode change to {name} ({ap.name} {ap.modes[name]})",
        )
        if self.opt.dry_run and motion:
            return
        if not self.wait(lambda: self.in_mode(name), STATE_SHOWN_WITHIN, vehicle_time=True):
            raise CommandRefusedError(
                f"{self.peer} acknowledged the mode change to {name} but reports {self.mode}"
            )

    def arm(self) -> None:
        """Arm (needs ``allow_arming``: the user's explicit consent)."""
        if not self.opt.allow_arming:
            raise ConsentError(
                f"refusing to arm {self.peer}: no consent to arm. Arming makes the motors spin "
                "and the vehicle fly; give consent with `mfrl fly --allow-real-vehicle` or "
                "`allow_arming = true` in the mavlink rung's [[rungs]] table"
            )
        if self.armed:
            return
        self.flew = True
        self.command(
            mavlink.MAV_CMD_COMPONENT_ARM_DISARM,
            1,
            done=lambda: self.armed,
            motion=True,
            what="arming",
        )
        # the acknowledgement comes before the heartbeat that shows it (1 Hz)
        if not self.wait(lambda: self.armed, STATE_SHOWN_WITHIN, vehicle_time=True):
            raise CommandRefusedError(f"{self.peer} acknowledged arming but reports disarmed")

    def takeoff(
        self,
        altitude: float,
        amsl_offset: float = 0.0,
        *,
        ground: float | None = None,
        rise: float = 0.25,
    ) -> None:
        """``NAV_TAKEOFF`` to ``altitude`` m above the take-off point (PX4: plus
        ``amsl_offset``, the home altitude above mean sea level), at the current position
        (latitude and longitude NaN: PX4 takes 0, 0 as a target on the equator). The command
        counts as done once the vehicle is ``rise`` m above ``ground`` (its NED down before the
        take-off; default: the current estimate)."""
        self.flew = True
        lp0 = self.local_position()
        ground = ground if ground is not None else (lp0.z if lp0 is not None else 0.0)
        self.takeoff_ground = ground

        def climbing() -> bool:  # the rung checks the climb itself afterwards
            lp = self.local_position()
            up = lp is not None and ground - lp.z >= rise
            return up or self.landed_state in (IN_AIR, TAKEOFF)

        self.command(
            mavlink.MAV_CMD_NAV_TAKEOFF,
            0,
            0,
            0,
            math.nan,
            math.nan,
            math.nan,
            altitude + amsl_offset,
            done=climbing,
            motion=True,
            what=f"the take-off to {altitude:g} m",
        )

    def disarm_on_ground(self) -> bool:
        """After a take-off that did not climb: disarm if on the ground, else LAND. Never
        raises; True if it is disarmed."""
        self.stop_stream()
        if not self.armed:
            return True
        try:
            if self.landed_state in (0, ON_GROUND):
                self.command(
                    mavlink.MAV_CMD_COMPONENT_ARM_DISARM,
                    0,
                    done=lambda: not self.armed,
                    motion=True,
                    what="disarming",
                )
                return self.wait(lambda: not self.armed, 3.0, vehicle_time=True)
        except MavlinkError as e:
            log.error("could not disarm %s: %s", self.peer, e)
        self.land()
        return not self.armed

    def land(self, timeout: float = 30.0) -> bool:
        """Stop streaming and land if we flew the vehicle; wait (bounded) until it is on the
        ground. Never raises: this runs on the way out of errors. True if it landed."""
        self.stop_stream()
        if not self.flew or self.opt.dry_run or self.heartbeat is None or self.link_lost:
            return False
        try:
            if not self.armed and self.landed_state in (0, ON_GROUND):
                return True
            self.set_mode("land")
            log.warning("landing %s", self.peer)
            return self.wait(
                lambda: not self.armed or self.landed_state == ON_GROUND,
                timeout,
                vehicle_time=True,
            )
        except MavlinkError as e:
            log.error("could not land %s: %s", self.peer, e)
            return False
