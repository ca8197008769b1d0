"""The scene frame and the vehicle's local NED frame, and where the rangefinders point.

The grid is anchored at the take-off point: the scene's start cell centre is the local NED point
``anchor_ned = (north, east)`` (default the EKF origin, where the autopilot booted), the scene's
``+y`` axis points along the compass bearing ``heading_deg`` (clockwise from north) and ``+x``
90 degrees clockwise from it, so with heading 0 scene x is east and y is north. Altitude is up
from the ground at the take-off point, whose local NED down is ``ground_down`` (the vehicle's
estimate standing there before the take-off; 0 until it is known): ``down = ground_down -
altitude``. The estimator's origin need not lie on the ground: PX4 SIH stood 0.6 m above its
origin after boot, and its height estimate drifts further in flight.

Rangefinders report ``DISTANCE_SENSOR.orientation`` as a ``MAV_SENSOR_ROTATION``: yaw steps of
45 degrees clockwise seen from above (0 forward, 2 right, 6 left) and 25 (pitch 270) down. The
MuJoCo vehicle's nine beams are ordered counter-clockwise from forward, then down: beam ``i < 8``
is rotation ``(8 - i) % 8``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["DOWN_ROTATION", "Anchor", "beam_of_rotation", "beam_world_direction", "rotation_of"]

#: MAV_SENSOR_ROTATION_PITCH_270: a downward rangefinder.
DOWN_ROTATION = 25


@dataclass(frozen=True)
class Anchor:
    """Maps scene ``(x, y, altitude)`` to local NED and back."""

    start: tuple[float, float]  # scene coordinates of the take-off point (start cell centre)
    heading_deg: float = 0.0  # compass bearing of the scene's +y axis
    anchor_ned: tuple[float, float] = (0.0, 0.0)  # local (north, east) of the take-off point
    ground_down: float = 0.0  # local down of the ground at the take-off point

    @property
    def _cs(self) -> tuple[float, float]:
        h = math.radians(self.heading_deg)
        return math.cos(h), math.sin(h)

    def to_ned(self, x: float, y: float, altitude: float) -> tuple[float, float, float]:
        c, s = self._cs
        dx, dy = x - self.start[0], y - self.start[1]
        north = -dx * s + dy * c + self.anchor_ned[0]
        east = dx * c + dy * s + self.anchor_ned[1]
        return north, east, self.ground_down - altitude

    def to_scene(self, north: float, east: float, down: float) -> tuple[float, float, float]:
        c, s = self._cs
        dn, de = north - self.anchor_ned[0], east - self.anchor_ned[1]
        x = -dn * s + de * c + self.start[0]
        y = dn * c + de * s + self.start[1]
        return x, y, self.ground_down - down

    def velocity_to_scene(self, vn: float, ve: float) -> tuple[float, float]:
        c, s = self._cs
        return -vn * s + ve * c, vn * c + ve * s

    def yaw_to_scene(self, yaw_ned: float) -> float:
        """NED yaw (rad, clockwise from north) to the scene yaw (rad, CCW from +x)."""
        return math.remainder(math.radians(self.heading_deg) + math.pi / 2 - yaw_ned, math.tau)

    def yaw_to_ned(self, yaw_scene: float) -> float:
        return math.remainder(math.radians(self.heading_deg) + math.pi / 2 - yaw_scene, math.tau)


def rotation_of(beam: int) -> int:
    """MAV_SENSOR_ROTATION of the MuJoCo vehicle's beam ``beam`` (0..8)."""
    return DOWN_ROTATION if beam == 8 else (8 - beam) % 8


def beam_of_rotation(rotation: int) -> int | None:
    """The beam index (0..8) of a MAV_SENSOR_ROTATION, None for orientations we do not use."""
    if rotation == DOWN_ROTATION:
        return 8
    if 0 <= rotation < 8:
        return (8 - rotation) % 8
    return None


def beam_world_direction(
    beam: int, roll: float, pitch: float, yaw_scene: float
) -> tuple[float, float, float]:
    """Unit direction (scene x, y, up) of horizontal beam ``beam`` of a vehicle with attitude
    ``roll, pitch`` (rad, ATTITUDE's FRD convention) and scene yaw ``yaw_scene``."""
    a = beam * math.pi / 4  # counter-clockwise from forward, in the body's horizontal plane
    # Body FLU direction, then roll about x (FLU roll = FRD roll), pitch about y (FLU pitch is
    # -FRD pitch), yaw about z.
    bx, by, bz = math.cos(a), math.sin(a), 0.0
    cr, sr = math.cos(roll), math.sin(roll)
    by, bz = by * cr - bz * sr, by * sr + bz * cr
    p = -pitch
    cp, sp = math.cos(p), math.sin(p)
    bx, bz = bx * cp + bz * sp, -bx * sp + bz * cp
    cy, sy = math.cos(yaw_scene), math.sin(yaw_scene)
    return bx * cy - by * sy, bx * sy + by * cy, bz
