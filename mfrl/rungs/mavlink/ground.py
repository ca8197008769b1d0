"""The mavlink rung's vertical datum: altitude above the ground, not above the estimator's origin
(a part of :class:`~mfrl.rungs.mavlink.MavlinkRung`).

The flight altitude is measured up from the ground at the take-off point
(:attr:`~mfrl.mavlink.frames.Anchor.ground_down`): the vehicle's height estimate standing there
before the take-off (kept on the client, so the evaluation rung taking the vehicle over in the
air uses it too; else ``HOME_POSITION``). An estimator's origin need not lie on the ground, and
its height estimate drifts: PX4 SIH stood 0.6 m above its origin after boot and 0.2 m more a
few minutes later, so an altitude of 1 m above the origin was 0.2-0.4 m above the floor.

With a downward rangefinder, the datum follows the ground it sees. At every reading during the
moves, when the vehicle is level and the reading valid and fresh, the ground is the position
estimate plus the tilt-corrected range less the reading the rangefinder gave standing on the
ground before the take-off. Between moves the datum moves to the median of those of the last
:data:`GROUND_WINDOW` seconds when the two differ by more than :data:`GROUND_TOLERANCE`, in
flight by at most :data:`GROUND_STEP` a move (one reading's ground is as noisy as the height
estimate: +-0.1 m on PX4 SIH, whose estimate drifted 1.5 m in a quarter of an hour).
"""

from __future__ import annotations

import logging
import math
import statistics
from collections import deque
from dataclasses import replace

from mfrl.mavlink.client import VehicleClient
from mfrl.mavlink.frames import DOWN_ROTATION

__all__ = ["GROUND_SAMPLES", "GROUND_STEP", "GROUND_TOLERANCE", "GROUND_WINDOW", "GroundDatum"]

log = logging.getLogger("mfrl.mavlink")

#: The datum moves to the ground the downward rangefinder sees when farther than this, m.
GROUND_TOLERANCE = 0.1
#: ... read only while the vehicle is tilted less than this, rad, climbs or sinks slower than
#: this, m/s, and its position estimate was sent within this of the reading, s.
MAX_TILT = math.radians(10.0)
MAX_CLIMB = 0.3
PAIR_WITHIN = 0.15
#: The datum follows the median of the grounds seen in the last GROUND_WINDOW vehicle seconds
#: (one per reading, at most GROUND_SAMPLES) ...
GROUND_WINDOW = 2.0
GROUND_SAMPLES = 40
#: ... in flight by at most this much per move, m (the setpoint already streamed, at the old
#: datum, must stay inside the fence's altitudes counted from the new one).
GROUND_STEP = 0.15


class GroundDatum:
    """Where the ground is, in the vehicle's local NED."""

    def _known_ground(self, client: VehicleClient) -> float:
        """The ground's local down: the client's (the last one flown above, or the take-off
        ground), else HOME_POSITION's."""
        if client.ground_down is not None:
            return client.ground_down
        if client.takeoff_ground is not None:
            return client.takeoff_ground
        home = client.messages.get("HOME_POSITION")
        return float(home.z) if home is not None else self.anchor.ground_down

    _grounds: deque[tuple[float, float]]  # (reading time, ground seen): the last few

    def _init_ground(self) -> None:
        self._grounds = deque(maxlen=GROUND_SAMPLES)

    def _set_ground(self, client: VehicleClient, ground: float) -> None:
        """The new datum; a setpoint streamed moves with it (so it stays at the altitude)."""
        delta = float(ground) - self.anchor.ground_down
        self.anchor = replace(self.anchor, ground_down=float(ground))
        client.ground_down = float(ground)
        client.shift_down(delta, self.anchor)

    def _adopt_ground(self, client: VehicleClient) -> None:
        """Fly above the ground the stream flies above (another rung of this link, the
        learning rung for the evaluation one, may have moved it)."""
        g = client.ground_down
        if g is not None and g != self.anchor.ground_down:
            self.anchor = replace(self.anchor, ground_down=g)

    def _ground_reading(self, client: VehicleClient) -> None:
        """Note what the downward rangefinder reads standing on the ground (before take-off)."""
        self._grounds.clear()
        r = client.ranges.get(DOWN_ROTATION)
        valid = r is not None and r.distance < r.max_distance - 0.01
        client.ground_range = r.distance if valid else None  # type: ignore[union-attr]

    def _sample_ground(self, client: VehicleClient) -> None:
        """Count the ground the latest downward reading sees (level, valid, fresh, new)."""
        mount, r, lp = (
            client.ground_range,
            client.ranges.get(DOWN_ROTATION),
            client.local_position(),
        )
        if mount is None or r is None or lp is None or r.distance >= r.max_distance - 0.01:
            return
        att = client.attitude_at(r.time)
        if att is None or r.time < client.clock.now() - 1.0:
            return
        if abs(att.roll) > MAX_TILT or abs(att.pitch) > MAX_TILT or abs(lp.vz) > MAX_CLIMB:
            return
        if abs(lp.time_boot_ms / 1000.0 - r.time) > PAIR_WITHIN:
            return  # the position of another moment (a lossy link drops either)
        seen = self._grounds
        if seen and seen[-1][0] >= r.time:
            return  # that reading is counted
        seen.append((r.time, lp.z + r.distance * math.cos(att.roll) * math.cos(att.pitch) - mount))

    def _follow_ground(self, client: VehicleClient) -> None:
        """Move the datum to the ground the downward rangefinder sees (see the module)."""
        self._sample_ground(client)
        recent = [g for t, g in self._grounds if t >= client.clock.now() - GROUND_WINDOW]
        if not recent:
            return
        ground = statistics.median(recent)
        change = ground - self.anchor.ground_down
        if abs(change) > GROUND_TOLERANCE:
            if client.streaming:  # a step at a time: the setpoint in flight stays in the fence
                ground = self.anchor.ground_down + math.copysign(
                    min(abs(change), GROUND_STEP), change
                )
            first = client.note_once("the ground moved")
            log.log(
                logging.WARNING if first else logging.INFO,
                "%s: the downward rangefinder puts the ground at local down %.2f m, not %.2f m "
                "(the height estimate drifted): flying %g m above it",
                client.peer,
                ground,
                self.anchor.ground_down,
                self.altitude,
            )
            self._set_ground(client, ground)
