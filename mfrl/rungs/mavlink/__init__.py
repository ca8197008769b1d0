"""The top rung: a real multicopter (ArduPilot or PX4) flying grid moves over MAVLink.

The grid is anchored at the take-off point (the scene's start cell centre, local NED
``anchor_ned``) with the configured heading (:mod:`mfrl.mavlink.frames`). An action is a flight
from the centre of the vehicle's cell to the centre of the neighbouring cell at the configured
altitude: a position setpoint (``SET_POSITION_TARGET_LOCAL_NED``, type mask 0x0DF8) streamed at
``setpoint_rate`` and moving along the segment at ``min(max_speed, cell_size / dt)``, until the
vehicle has arrived (within ``arrival_tolerance`` of the target and slower than
``arrival_speed``; auto: per autopilot,
:attr:`~mfrl.mavlink.autopilots.Autopilot.arrival`) or the move's time is up
(``move_timeout`` beyond the nominal time). The observed next state is where the vehicle is
then (``LOCAL_POSITION_NED``).

* **Blocked moves** (collision reward, ``info["blocked"]``, the vehicle stays): a target outside
  the grid (``"arena"``) or the geofence (``"fence"``), a cell the scene's map blocks
  (``"map"``), and the safety layer (``"safety"``): as in the MuJoCo rung, the rangefinder
  (``DISTANCE_SENSOR``) whose beam points along the move is read at every reading; when it sees
  something closer than what is left of the move plus ``safety_distance`` (floor returns of a
  tilted beam, and returns more than :data:`CORRIDOR` of a cell beside the path, ignored) the
  vehicle flies back to its cell centre.
* **No teleporting.** ``reset(position=p)`` only notes the cell to start from; the next
  :meth:`MavlinkRung.step` flies there first (along a shortest path of free cells inside the
  fence, planned again around cells the rangefinders found blocked), so replaying a run log
  does not fly every logged state. :attr:`position` is that cell's centre until then, the
  observed position afterwards.
* **Getting airborne** (first step): ArduPilot: GUIDED, arm, NAV_TAKEOFF; PX4: arm, NAV_TAKEOFF
  (altitude above mean sea level), a second of setpoints, OFFBOARD. Arming needs
  ``allow_arming`` (the user's consent). A vehicle already in the air inside the fence is taken
  over where it is.
* **The fence must hold the route.** Before it connects, the rung checks that the start, the
  goal and a shortest path of free cells between them lie inside the fence
  (:func:`check_route`), so it never flies a budget the goal cannot be reached in.
* **Failsafes.** A lost link raises :class:`~mfrl.mavlink.errors.LinkLostError` once the vehicle
  was commanded to land (or hold) after the link came back, or after ``link_return_timeout``.
  Any other exception in a step (Ctrl-C included) lands the vehicle and is re-raised. A vehicle
  taken out of our guided flight (a pilot's mode switch, a failsafe, a crash), during a move or
  between moves, is let go: no more setpoints, never taken back, a
  :class:`~mfrl.mavlink.errors.VehicleError`. A vehicle in LAND is never taken over. The run log
  only ever holds complete samples, so ``mfrl run --resume`` continues.
* **Dry run.** Nothing that arms or moves the vehicle is sent: each move is checked as if flown
  (fence, speed limit) and printed, and the vehicle is assumed to reach the target cell.

``info`` holds ``blocked``, ``blocked_by``, ``crashed`` (always False: a crash stops the run),
``ranges`` (the nine rangefinder readings in the MuJoCo rung's beam order, m, None where the
vehicle has none), ``timeout`` (the move ended by time, not arrival), ``yaw`` (scene frame, rad),
``statustext`` (what the vehicle said during the step) and ``dry_run``.

Modules: :mod:`~mfrl.rungs.mavlink.rung` (the rung: connecting, moves, failsafes),
:mod:`~mfrl.rungs.mavlink.airborne` (take-off and guided flight),
:mod:`~mfrl.rungs.mavlink.guard` (the safety layer), :mod:`~mfrl.rungs.mavlink.route` (cells a
flight may end in, shortest paths, the fence check), :mod:`~mfrl.rungs.mavlink.dry_run`.
"""

from mfrl.mavlink.prepare import home_amsl, prepare
from mfrl.rungs.mavlink.route import check_route
from mfrl.rungs.mavlink.rung import (
    ARRIVAL_FRACTION,
    ARRIVAL_MAX_FRACTION,
    ARRIVAL_SPEED,
    MavlinkRung,
)

__all__ = [
    "ARRIVAL_FRACTION",
    "ARRIVAL_MAX_FRACTION",
    "ARRIVAL_SPEED",
    "MavlinkRung",
    "check_route",
    "home_amsl",
    "prepare",
]
