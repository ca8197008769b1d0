"""The safety layer of the mavlink rung (a part of :class:`~mfrl.rungs.mavlink.MavlinkRung`).

As in the MuJoCo rung, the rangefinder (``DISTANCE_SENSOR``) whose beam points along the move is
read at every reading; when it sees something closer than what is left of the move plus
``safety_distance`` (floor returns of a tilted beam, and returns more than :data:`CORRIDOR` of a
cell beside the path, ignored) the move is stopped. The cell it saw is remembered, so
repositioning flights plan around it. A vehicle without horizontal rangefinders (PX4 SIH) flies
with the map and the fence only, said once per link.
"""

from __future__ import annotations

import logging
from collections.abc import Callable

import numpy as np

from mfrl.core import ACTIONS
from mfrl.mavlink.client import VehicleClient
from mfrl.mavlink.frames import beam_world_direction, rotation_of
from mfrl.mavlink.prepare import RATES
from mfrl.rungs.moves import beam_toward, obstacle_ahead

__all__ = ["CORRIDOR", "SafetyLayer"]

log = logging.getLogger("mfrl.mavlink")

#: Half width of the path a move sweeps, as a fraction of the cell size: the safety layer
#: ignores returns beside it (beams at up to 22.5 degrees off the move's axis see them).
CORRIDOR = 0.4


class SafetyLayer:
    """Rangefinder checks along a move."""

    def _guard(
        self, client: VehicleClient, action: int, target: np.ndarray
    ) -> Callable[[], bool] | None:
        """A test that the flight toward ``target`` keeps ``safety_distance`` clear ahead, or
        None when the layer is off or no rangefinder looks that way."""
        if self.safety_distance <= 0:
            return None
        if not any(rotation_of(b) in client.ranges for b in range(8)):
            # no horizontal rangefinder at all (PX4 SIH, many frames): said once per link
            if client.note_once("no horizontal rangefinders"):
                log.warning(
                    "%s reports no horizontal rangefinder: the clearance check uses the map "
                    "and the fence only",
                    client.peer,
                )
            return None
        ux, uy = (float(v) for v in ACTIONS[action])
        tx, ty = float(target[0]), float(target[1])
        safety, band = self.safety_distance, self.scene.band
        corridor = CORRIDOR * self.grid.cell_size
        since = client.clock.now()

        def unsafe() -> bool:
            att, lp = client.messages.get("ATTITUDE"), client.local_position()
            if att is None or lp is None:
                return False
            anchor = self.anchor  # its ground may move between moves
            yaw = anchor.yaw_to_scene(att.yaw)
            beam = beam_toward(action, yaw)
            r = client.ranges.get(rotation_of(beam))
            if r is None:
                if client.note_once(f"blind beam {beam}"):
                    log.warning(
                        "no rangefinder along beam %d (%d deg from the nose): moves that way are "
                        "checked against the map and the fence only",
                        beam,
                        beam * 45,
                    )
                return False
            if r.time < since or r.distance >= r.max_distance - 0.01:
                return False
            att = client.attitude_at(r.time)  # the attitude when the beam was read
            dx, dy, dz = beam_world_direction(beam, att.roll, att.pitch, yaw)
            px, py, _ = anchor.to_scene(lp.x, lp.y, lp.z)
            height = anchor.ground_down - lp.z  # above the ground (floor returns)
            seen = obstacle_ahead(
                r.distance, (dx, dy, dz), height, (px, py), (tx, ty), (ux, uy), safety, band
            )
            if not seen or abs(r.distance * (dx * uy - dy * ux)) > corridor:
                return False  # far enough, or beside the path (a beam off the move's axis)
            # remember the cell it saw, so repositioning flights plan around it
            reach = 1.0 + 0.05 / max(r.distance, 0.05)
            hit = self.grid.cell_of((px + reach * r.distance * dx, py + reach * r.distance * dy))
            if hit != self.grid.cell_of((px, py)):
                self._seen_blocked.add(hit)
            return True

        return unsafe

    def _unsafe_now(self, client: VehicleClient, guard: Callable[[], bool]) -> bool:
        """Wait (briefly) for a rangefinder reading taken after the move began; is it unsafe?"""
        since = client.clock.now()
        fresh = client.wait(
            lambda: any(r.time >= since for r in client.ranges.values()),
            max(0.5, 3.0 / RATES["DISTANCE_SENSOR"]),
            vehicle_time=True,
        )
        return fresh and guard()

    def _ranges(self, client: VehicleClient) -> list[float | None]:
        out: list[float | None] = []
        for beam in range(9):
            r = client.ranges.get(rotation_of(beam))
            out.append(None if r is None else min(r.distance, r.max_distance))
        return out
