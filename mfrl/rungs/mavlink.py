"""The top rung: a real multicopter (ArduPilot or PX4) flying grid moves over MAVLink.

The grid is anchored at the take-off point (the scene's start cell centre, local NED
``anchor_ned``) with the configured heading (:mod:`mfrl.mavlink.frames`). An action is a flight
from the centre of the vehicle's cell to the centre of the neighbouring cell at the configured
altitude: a position setpoint (``SET_POSITION_TARGET_LOCAL_NED``, type mask 0x0DF8) streamed at
``setpoint_rate`` and moving along the segment at ``min(max_speed, cell_size / dt)``, until the
vehicle has arrived (within ``arrival_tolerance`` of the target and slower than
``arrival_speed``; auto: per autopilot, :data:`ARRIVAL`) or the move's time is up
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
"""

from __future__ import annotations

import logging
import math
import sys
import time
from collections import deque
from collections.abc import Callable
from typing import Any

import numpy as np

from mfrl.config import RungConfig
from mfrl.core import ACTIONS, MOVES, Transition
from mfrl.errors import ConfigError
from mfrl.mavlink.client import (
    IN_AIR,
    ON_GROUND,
    TAKEOFF,
    VehicleClient,
    client_options,
    release,
    shared_client,
)
from mfrl.mavlink.errors import (
    CommandRefusedError,
    CommandTimeoutError,
    ConsentError,
    LinkLostError,
    LinkTimeoutError,
    VehicleError,
)
from mfrl.mavlink.frames import beam_world_direction, rotation_of
from mfrl.mavlink.protocol import mavlink
from mfrl.mavlink.readiness import readiness, wait_ready, wait_until
from mfrl.mavlink.safety import Carrot, Fence, SafetyGate
from mfrl.mavlink.settings import FlightSettings, flight_settings
from mfrl.rungs.base import Rung
from mfrl.rungs.moves import beam_toward, default_safety_distance, neighbour, obstacle_ahead
from mfrl.world.grid import OccupancyGrid
from mfrl.world.scene import Scene

__all__ = ["ARRIVAL", "ARRIVAL_FRACTION", "ARRIVAL_SPEED", "MavlinkRung", "check_route", "prepare"]

log = logging.getLogger("mfrl.mavlink")

#: A move has arrived within this fraction of a cell of its target (at least) ...
ARRIVAL_FRACTION = 0.1
#: ... when slower than this (m/s).
ARRIVAL_SPEED = 0.25
#: Per autopilot: (arrival distance, m; arrival speed, m/s) that fit its measured hover wander
#: holding a position setpoint (docs/flying.md): PX4 SIH wandered up to 1 m at up to 0.9 m/s here.
ARRIVAL = {"ArduPilot": (0.15, 0.3), "PX4": (0.45, 0.8)}
#: ... but never more than this fraction of a cell (the move must end in its target cell).
ARRIVAL_MAX_FRACTION = 0.45
#: A take-off has started climbing once this far above the ground estimate at arming (m, at
#: most this fraction of the flight altitude) ...
CLIMB_RISE, CLIMB_FRACTION = 0.25, 0.25
#: ... within this many vehicle seconds of its acceptance; else it is tried once more.
CLIMB_WAIT = 8.0
#: A step starts with a flight to the cell centre when farther from it than this fraction.
SETTLE_FRACTION = 0.25
#: Half width of the path a move sweeps, as a fraction of the cell size: the safety layer
#: ignores returns beside it (beams at up to 22.5 degrees off the move's axis see them).
CORRIDOR = 0.4
#: Repositioning flights plan again at most this often around what the rangefinders see.
REPLANS = 5
#: Message rates the rung asks for (Hz, vehicle time).
RATES = {
    "LOCAL_POSITION_NED": 10.0,
    "ATTITUDE": 10.0,
    "DISTANCE_SENSOR": 10.0,
    "SYS_STATUS": 1.0,
    "EXTENDED_SYS_STATE": 2.0,
    "GLOBAL_POSITION_INT": 2.0,
}
AUTOPILOT_RATES = {
    "ArduPilot": {"EKF_STATUS_REPORT": 1.0},
    "PX4": {"ESTIMATOR_STATUS": 1.0, "HOME_POSITION": 0.5},
}


class MavlinkRung(Rung):
    """The real vehicle (or ``mfrl sitl``) as a rung; see the module docstring."""

    name = "mavlink"
    can_teleport = False

    def __init__(
        self,
        scene: Scene,
        settings_or_config: FlightSettings | RungConfig | None = None,
        *,
        level: int = 0,
        cell_size: float | None = None,
        dt: float | None = None,
        cost: float = 1.0,
        safety_distance: float | None = None,
        seed: int | None = None,
        echo: Callable[[str], None] | None = None,
    ):
        self.scene = scene
        self.level = int(level)
        self.grid = scene.occupancy(cell_size or scene.cell_size, self.level)
        c = self.grid.cell_size
        self.dt = float(dt if dt is not None else c)
        self.cost = float(cost)
        self.safety_distance = float(
            default_safety_distance(c) if safety_distance is None else safety_distance
        )
        start_cell = self.grid.cell_of(scene.start)
        start = tuple(float(v) for v in self.grid.centre(start_cell))
        rc = settings_or_config if settings_or_config is not None else RungConfig()
        s = rc if isinstance(rc, FlightSettings) else flight_settings(rc, scene, start)  # type: ignore[arg-type]
        self.settings = s
        self.anchor = s.anchor
        self.fence = s.fence
        self.altitude = s.altitude
        self.speed = min(s.max_speed, c / self.dt)
        self.dry_run = s.dry_run
        self._echo = echo or (lambda line: print(line, file=sys.stderr, flush=True))
        # Cells a flight may end in: inside the grid, the fence and free on the map.
        centres = self.grid.centres()
        inside = np.array([self.fence.contains(x, y) for x, y in centres]).reshape(self.grid.shape)
        self._outside_fence = ~inside
        self._arena = OccupancyGrid.empty(scene.bounds, c).blocked
        check_route(scene, self.grid, self.fence)  # before any link: nothing arms for nothing
        self._pending: tuple[int, int] | None = start_cell  # type: ignore[assignment]
        self._observed = np.array(start)
        self._dry_position = np.array(start)
        self._said = 0.0
        self._dead: Exception | None = None
        self._dry_started = False
        self._override = False  # someone else took the vehicle out of guided flight
        self._step_mark: tuple[float, int] | None = None  # vehicle time, retries at step start
        self._seen_blocked: set[tuple[int, int]] = set()  # cells the rangefinders saw blocked
        self.client: VehicleClient | None = None
        self.client = self._connect()

    # --- connecting --------------------------------------------------------------------------
    def _connect(self) -> VehicleClient:
        client = shared_client(self.settings.address, client_options(self.settings, self._echo))
        try:
            if client.users == 1:
                prepare(
                    client, self.settings.connect_timeout, self.settings.ready_timeout, self._echo
                )
            else:
                client.wait_heartbeat()
        except BaseException:
            release(client)
            raise
        self._said = time.monotonic()
        return client

    # --- Rung interface ----------------------------------------------------------------------
    @property
    def position(self) -> np.ndarray:
        if self._pending is not None:
            return self.grid.centre(self._pending)
        return self._observed.copy()

    def reset(self, *, seed: int | None = None, position: np.ndarray | None = None) -> np.ndarray:
        """Note the cell to start from (default: the start); the next step flies there."""
        target = self.scene.start if position is None else np.asarray(position, dtype=float)
        cell = self.grid.cell_of(target)
        if not self._may_end_in(cell):
            cell = self._nearest_allowed(target)
        self._pending = cell
        return self.grid.centre(cell)

    def step(self, action: int) -> Transition:
        if self._dead is not None:
            raise self._dead
        client = self._client()
        try:
            if self.dry_run:
                return self._dry_step(action)
            self._step_mark = (client.now(), client.commands_retried)
            self._ensure_flying(client)
            if self._pending is not None:
                self._reposition(client, self._pending)
            return self._move(client, action)
        except LinkLostError:
            raise self._link_lost(client) from None
        except BaseException as e:
            self._abort(client, e)
            raise

    def close(self) -> None:
        if self.client is not None:
            client, self.client = self.client, None
            release(client)

    # --- safety ------------------------------------------------------------------------------
    def _client(self) -> VehicleClient:
        if self.client is None:
            raise VehicleError("the mavlink rung is closed")
        if self.client.link_lost:
            raise self._link_lost(self.client)
        return self.client

    def _link_lost(self, client: VehicleClient) -> LinkLostError:
        """After a loss: wait for the failsafe, close the spent link, describe what happened."""
        s = self.settings
        lost_for = (client.lost_at or time.monotonic()) - client.heartbeat_wall
        state = client.wait_failsafe(s.link_return_timeout)
        if client.returned_at is not None and client.lost_at is not None:
            back = f"came back after {client.returned_at - client.lost_at:.1f} s"
            outcome = f"the vehicle was commanded to {s.link_loss_action.upper()}: {state}"
            if state == "done":
                outcome = f"the vehicle is {client.describe_state()}"
        else:
            back = f"did not come back within {s.link_return_timeout:g} s"
            outcome = "the autopilot's own link-loss failsafe (FS_GCS_ENABLE / NAV_DLL_ACT) has it"
        err = LinkLostError(
            f"link to {client.peer} lost: no heartbeat for {lost_for:.1f} s "
            f"(link_loss_timeout {s.link_loss_timeout:g} s); setpoints stopped; the link {back}; "
            f"{outcome}",
            detected_at=client.lost_at,
            returned_at=client.returned_at,
            last_setpoint_at=client.last_setpoint_wall or None,
            failsafe=state,
            resumable=True,
        )
        self._dead = err
        self.close()
        client.close()
        return err

    def _abort(self, client: VehicleClient, error: BaseException) -> None:
        """An exception (or Ctrl-C) in a step: land the vehicle, close the link."""
        if not isinstance(error, ConsentError) and not self._override:
            log.error("mavlink rung stopped by %s: landing", type(error).__name__)
            client.land()
        self._dead = error if isinstance(error, Exception) else VehicleError("interrupted")
        self.close()

    # --- getting airborne ----------------------------------------------------------------------
    def _ensure_flying(self, client: VehicleClient) -> None:
        if client.streaming:  # we fly it: still in our guided flight, or someone took it
            if not (client.armed and client.in_mode("guided")):
                self._let_go(client, "between moves")
            return
        if not self.settings.allow_arming:
            client.arm()  # raises ConsentError naming how to consent
        ap = client.autopilot
        assert ap is not None
        lp = client.local_position()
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
            if ap.name == "PX4" and client.in_mode("guided"):
                # PX4 stays in OFFBOARD after a landing, where it cannot arm without a stream
                client.set_mode("hold")
            wait_ready(client, self.settings.ready_timeout, self._echo)
        ground = client.local_position().z  # the ground estimate (NED down) before take-off
        if ap.name == "ArduPilot":
            client.set_mode("guided")
        offset = 0.0 if ap.name == "ArduPilot" else home_amsl(client)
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
        self._start_guided(client)

    def _wait_altitude(self, client: VehicleClient, ground: float) -> None:
        target = self.altitude - max(0.1, 0.1 * self.altitude)

        def high() -> bool:
            lp = client.local_position()
            up = min(-lp.z, ground - lp.z)  # above the origin and above the ground estimate
            return up >= target and client.landed_state in (0, IN_AIR, TAKEOFF)

        if not client.wait(high, self.altitude / 0.3 + 10.0, vehicle_time=True):
            lp = client.local_position()
            raise VehicleError(
                f"{client.peer} did not climb to {self.altitude:g} m after take-off "
                f"({client.describe_state()}, altitude {-lp.z:.2f} m, "
                f"{ground - lp.z:.2f} m above the ground estimate)"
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

    # --- flying ------------------------------------------------------------------------------
    def _ned(self, xy: np.ndarray) -> tuple[float, float, float]:
        return self.anchor.to_ned(float(xy[0]), float(xy[1]), self.altitude)

    def _observe(self, client: VehicleClient) -> np.ndarray:
        lp = client.local_position()
        x, y, _ = self.anchor.to_scene(lp.x, lp.y, lp.z)
        self._observed = np.array([x, y])
        return self._observed.copy()

    def _fly(
        self,
        client: VehicleClient,
        target: np.ndarray,
        guard: Callable[[], bool] | None = None,
    ) -> tuple[bool, bool]:
        """Fly to ``target`` (scene x, y at altitude); (tripped by ``guard``, timed out)."""
        ned = self._ned(target)
        carrot = client.fly_to(ned, self.speed)
        tol, slowest = self.arrival(client)
        tripped = False

        def finished() -> bool:
            nonlocal tripped
            if not (client.armed and client.in_mode("guided")):
                return True  # handled below
            if guard is not None and guard():
                tripped = True
                return True
            lp = client.local_position()
            close = math.dist((lp.x, lp.y, lp.z), ned) < tol
            slow = math.sqrt(lp.vx**2 + lp.vy**2 + lp.vz**2) < slowest
            return close and slow and carrot.done(client.clock.now())

        timeout = carrot.duration + self.settings.move_timeout + 2.0 * self.dt
        arrived = client.wait(finished, timeout, vehicle_time=True)
        self._observe(client)
        if not (client.armed and client.in_mode("guided")):
            self._let_go(client, "during a move")
        return tripped, not arrived

    def _let_go(self, client: VehicleClient, when: str) -> None:
        """A pilot, a failsafe or a crash took the vehicle out of our guided flight: stop
        sending, never take it back, and raise :class:`VehicleError`."""
        client.stop_stream()
        client.flew = False  # not ours to land any more
        self._override = True
        texts = client.recent_statustext(self._said)
        said = f'; it said: "{texts[-1]}"' if texts else ""
        raise VehicleError(
            f"{client.peer} left guided flight {when} ({client.describe_state()}){said}; the "
            "rung stopped sending and leaves the vehicle to whoever has it"
        )

    def arrival(self, client: VehicleClient) -> tuple[float, float]:
        """(distance, m; speed, m/s) within which a move has arrived: the settings', else the
        autopilot's (:data:`ARRIVAL`), at least :data:`ARRIVAL_FRACTION` of a cell."""
        s, ap = self.settings, client.autopilot
        tol, speed = ARRIVAL.get(ap.name if ap else "", (0.0, ARRIVAL_SPEED))
        c = self.grid.cell_size
        tol = min(max(tol, ARRIVAL_FRACTION * c), ARRIVAL_MAX_FRACTION * c)
        return (
            s.arrival_tolerance if s.arrival_tolerance is not None else tol,
            s.arrival_speed if s.arrival_speed is not None else speed,
        )

    def _settle(self, client: VehicleClient) -> np.ndarray:
        here = self._observe(client)
        centre = self.grid.snap(here)
        # not for hover wander within the arrival radius (PX4 SIH wanders up to a metre)
        limit = max(SETTLE_FRACTION * self.grid.cell_size, self.arrival(client)[0] + 0.05)
        if np.linalg.norm(here - centre) > limit:
            self._fly(client, centre)
        return self._observe(client)

    def _move(self, client: VehicleClient, action: int) -> Transition:
        t0, retried0 = self._step_mark or (client.now(), client.commands_retried)
        state = self._settle(client)
        cell = self.grid.cell_of(state)
        centre = self.grid.centre(cell)
        target_cell = neighbour(cell, action)
        blocked_by = self._refuse(target_cell)
        timeout = False
        if blocked_by is None:
            target = self.grid.centre(target_cell)
            guard = self._guard(client, action, target)
            if guard is not None and self._unsafe_now(client, guard):
                blocked_by = "safety"
            else:
                tripped, timeout = self._fly(client, target, guard)
                if tripped:
                    blocked_by = "safety"
                    self._fly(client, centre)
        next_state = self._observe(client)
        tr = self._transition(client, state, action, next_state, blocked_by, timeout)
        if blocked_by is None:  # how far from the target cell's centre the move ended, m
            tr.info["arrival_error"] = round(float(np.linalg.norm(next_state - target)), 3)
        tr.info["move_s"] = round(client.now() - t0, 3)  # vehicle s, settling included
        tr.info["commands_retried"] = client.commands_retried - retried0
        return tr

    def _transition(
        self,
        client: VehicleClient | None,
        state: np.ndarray,
        action: int,
        next_state: np.ndarray,
        blocked_by: str | None,
        timeout: bool,
    ) -> Transition:
        info: dict[str, Any] = {
            "blocked": blocked_by is not None,
            "crashed": False,
            "blocked_by": blocked_by,
            "timeout": timeout,
            "dry_run": self.dry_run,
        }
        if client is not None:
            info["ranges"] = self._ranges(client)
            att = client.messages.get("ATTITUDE")
            info["yaw"] = None if att is None else self.anchor.yaw_to_scene(att.yaw)
            info["statustext"] = client.recent_statustext(self._said)
            self._said = time.monotonic()
        return self.transition(state, action, next_state, info, blocked=blocked_by is not None)

    def _refuse(self, cell: tuple[int, int]) -> str | None:
        """Why a flight may not end in ``cell`` (None if it may)."""
        if not self.grid.in_bounds(cell) or self._arena[cell]:
            return "arena"
        if self._outside_fence[cell]:
            return "fence"
        if self.grid.blocked[cell]:
            return "map"
        return None

    def _may_end_in(self, cell: tuple[int, int]) -> bool:
        """A cell a repositioning flight may end in: allowed and not seen blocked."""
        return self._refuse(cell) is None and cell not in self._seen_blocked

    def _nearest_allowed(self, xy: np.ndarray) -> tuple[int, int]:
        ok = np.array([self._may_end_in(self.grid.unflat(i)) for i in range(self.grid.n_cells)])
        if not ok.any():
            raise VehicleError(f"no free cell of the grid lies inside the fence {self.fence}")
        d = np.linalg.norm(self.grid.centres() - np.asarray(xy)[:2], axis=1)
        d[~ok] = np.inf
        return self.grid.unflat(int(np.argmin(d)))

    def _reposition(self, client: VehicleClient, goal: tuple[int, int]) -> None:
        """Fly to the centre of ``goal`` along a shortest path of cells a flight may end in,
        planning again around what the safety layer finds on the way."""
        for _ in range(REPLANS):
            cell = self.grid.cell_of(self._settle(client))
            path = self._path(cell, goal)
            if cell == goal or len(path) < 2 or self._fly_path(client, path):
                break
        self._pending = None

    def _fly_path(self, client: VehicleClient, path: list[tuple[int, int]]) -> bool:
        """One straight flight per run of equal moves; False if the safety layer stopped one."""
        i = 0
        while i < len(path) - 1:
            j = i + 1
            d = (path[j][0] - path[i][0], path[j][1] - path[i][1])
            while (
                j + 1 < len(path)
                and (path[j + 1][0] - path[j][0], path[j + 1][1] - path[j][1]) == d
            ):
                j += 1
            target = self.grid.centre(path[j])
            tripped, _ = self._fly(client, target, self._guard(client, MOVES.index(d), target))
            if tripped:
                log.warning("the safety layer stopped a flight to the episode's start cell")
                self._fly(client, self.grid.snap(self._observed))
                return False
            i = j
        return True

    def _path(self, start: tuple[int, int], goal: tuple[int, int]) -> list[tuple[int, int]]:
        return _bfs(start, goal, self._may_end_in) or [start]

    # --- the safety layer --------------------------------------------------------------------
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
        anchor, safety, band = self.anchor, self.safety_distance, self.scene.band
        corridor = CORRIDOR * self.grid.cell_size
        since = client.clock.now()

        def unsafe() -> bool:
            att, lp = client.messages.get("ATTITUDE"), client.local_position()
            if att is None or lp is None:
                return False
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
            seen = obstacle_ahead(
                r.distance, (dx, dy, dz), -lp.z, (px, py), (tx, ty), (ux, uy), safety, band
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

    # --- dry run -----------------------------------------------------------------------------
    def _dry_step(self, action: int) -> Transition:
        if not self._dry_started:
            self._dry_started = True
            self._echo(
                "dry run: would send COMMAND_LONG MAV_CMD_DO_SET_MODE (ArduPilot GUIDED / PX4 "
                "OFFBOARD), MAV_CMD_COMPONENT_ARM_DISARM(1), MAV_CMD_NAV_TAKEOFF to "
                f"{self.altitude:g} m, MAV_CMD_DO_CHANGE_SPEED({self.settings.max_speed:g} m/s)"
            )
        if self._pending is not None:
            goal = self.grid.centre(self._pending)
            if not np.allclose(goal, self._dry_position):
                self._echo(
                    f"dry run: would fly to the episode's start cell "
                    f"({goal[0]:g}, {goal[1]:g}) at {self.altitude:g} m"
                )
            self._dry_position = self._observed = goal
            self._pending = None
        state = self._dry_position.copy()
        cell = self.grid.cell_of(state)
        target_cell = neighbour(cell, action)
        blocked_by = self._refuse(target_cell)
        next_state = state
        if blocked_by is None:
            next_state = self.grid.centre(target_cell)
            self._dry_setpoints(state, next_state)
        self._dry_position = next_state.copy()
        self._observed = next_state.copy()  # what `position` reports
        return self._transition(self.client, state, action, next_state, blocked_by, False)

    def _dry_setpoints(self, start: np.ndarray, end: np.ndarray) -> None:
        """Check the setpoints a move would stream (fence, speed limit) and print them."""
        a, b = self._ned(start), self._ned(end)
        gate = SafetyGate(self.fence, self.anchor, self.settings.max_speed)
        gate.seed(*a, 0.0)
        carrot = Carrot(a, b, self.speed, 0.0)
        period = 1.0 / self.settings.setpoint_rate
        n = math.ceil(carrot.duration / period) + 1
        for k in range(n + 1):
            gate.check(*carrot.at(k * period), k * period)
        self._echo(
            f"dry run: would stream {n + 1} SET_POSITION_TARGET_LOCAL_NED (LOCAL_NED, mask "
            f"0x0DF8) at {self.settings.setpoint_rate:g} Hz from N {a[0]:.2f} E {a[1]:.2f} to "
            f"N {b[0]:.2f} E {b[1]:.2f}, D {b[2]:.2f} (scene ({start[0]:g}, {start[1]:g}) -> "
            f"({end[0]:g}, {end[1]:g})), {self.speed:g} m/s"
        )


def check_route(scene: Scene, grid: OccupancyGrid, fence: Fence) -> None:
    """Raise :class:`~mfrl.errors.ConfigError` (key ``fence``) unless the start, the goal and a
    shortest path of free cells between them lie inside the fence: learning could not reach the
    goal otherwise, and would fly its whole budget against the fence."""
    arena = OccupancyGrid.empty(scene.bounds, grid.cell_size).blocked

    def allowed(cell: tuple[int, int], *, fenced: bool) -> bool:
        if not grid.in_bounds(cell) or arena[cell] or grid.blocked[cell]:
            return False
        return not fenced or fence.contains(*grid.centre(cell))

    start, goal = grid.cell_of(scene.start), grid.cell_of(scene.goal)
    for what, cell in (("start", start), ("goal", goal)):
        if not fence.contains(*grid.centre(cell)):
            x, y = grid.centre(cell)
            raise ConfigError(
                "fence",
                f"the {what} cell centre ({x:g}, {y:g}) lies outside the fence {fence}: "
                "widen the fence or move the scene's " + what,
            )
    if _bfs(start, goal, lambda c: allowed(c, fenced=True)) is not None:
        return
    path = _bfs(start, goal, lambda c: allowed(c, fenced=False))
    where = ""
    if path is not None:
        x, y = grid.centre(next(c for c in path if not allowed(c, fenced=True)))
        where = f" (the shortest path leaves it at ({x:g}, {y:g}))"
    raise ConfigError(
        "fence",
        f"no path of free cells from the start to the goal stays inside the fence {fence}"
        f"{where}: widen the fence",
    )


def _bfs(
    start: tuple[int, int], goal: tuple[int, int], allowed: Callable[[tuple[int, int]], bool]
) -> list[tuple[int, int]] | None:
    """A shortest four-connected path of ``allowed`` cells, or None."""
    prev: dict[tuple[int, int], tuple[int, int] | None] = {start: None}
    queue = deque([start])
    while queue:
        cell = queue.popleft()
        if cell == goal:
            path = [goal]
            while prev[path[-1]] is not None:
                path.append(prev[path[-1]])  # type: ignore[arg-type]
            return path[::-1]
        for dx, dy in MOVES:
            nxt = (cell[0] + dx, cell[1] + dy)
            if nxt not in prev and allowed(nxt):
                prev[nxt] = cell
                queue.append(nxt)
    return None


def prepare(
    client: VehicleClient,
    timeout: float,
    ready_timeout: float | None = None,
    echo: Callable[[str], None] | None = None,
) -> None:
    """Heartbeat (``timeout`` s), message rates, a valid position estimate (``ready_timeout`` s,
    default ``timeout``): the link is ready to fly on. A booting autopilot is waited for, with a
    progress line every few seconds through ``echo``."""
    say = echo or client.opt.echo
    ready_timeout = timeout if ready_timeout is None else ready_timeout
    heard = wait_until(
        client,
        lambda: client.heartbeat is not None,
        timeout,
        f"a heartbeat from {client.address}",
        lambda: "nothing heard yet (is the autopilot booting?)",
        say,
        check_link=False,
    )
    if not heard:
        hint = "sending to this port" if client.address.listens else "running there"
        raise LinkTimeoutError(
            f"no MAVLink heartbeat from {client.address} within {timeout:g} s; is the vehicle "
            f"(or mfrl sitl) {hint}? (connect_timeout)"
        )
    client.wait_heartbeat(timeout)  # at once; raises if the autopilot cannot be flown
    rates = dict(RATES)
    if client.autopilot is not None:
        rates.update(AUTOPILOT_RATES.get(client.autopilot.name, {}))
    for name, hz in rates.items():
        msg_id = getattr(mavlink, f"MAVLINK_MSG_ID_{name}")
        try:
            client.set_message_interval(msg_id, hz)
        except (CommandRefusedError, CommandTimeoutError) as e:
            log.warning("%s", e)
    since = time.monotonic()
    if not wait_until(
        client,
        lambda: client.local_position() is not None and _position_ok(client),
        ready_timeout,
        "a position estimate",
        lambda: str(readiness(client, since)),
        say,
    ):
        raise LinkTimeoutError(
            f"{client.peer} sent no valid local position estimate within {ready_timeout:g} s "
            f"({readiness(client, since)}); wait for the EKF / GPS lock, or check the position "
            "source (ready_timeout)"
        )


def _position_ok(client: VehicleClient) -> bool:
    ekf = client.messages.get("EKF_STATUS_REPORT")
    if ekf is None:
        return client.autopilot is not None and client.autopilot.name != "ArduPilot"
    need = mavlink.EKF_POS_HORIZ_ABS | mavlink.EKF_VELOCITY_HORIZ
    return (ekf.flags & need) == need


def home_amsl(client: VehicleClient) -> float:
    """The take-off point's altitude above mean sea level (m), for PX4's NAV_TAKEOFF: where the
    vehicle stands now (``GLOBAL_POSITION_INT``), else ``HOME_POSITION``. PX4's home can lie a
    metre off the ground it stands on after a flight (its altitude estimate drifts), and a
    take-off below the current altitude does not climb ("Already higher than takeoff
    altitude")."""
    gp = client.messages.get("GLOBAL_POSITION_INT")
    if gp is not None:
        return gp.alt / 1000.0
    home = client.request_message(mavlink.MAVLINK_MSG_ID_HOME_POSITION, "HOME_POSITION")
    if home is not None:
        return home.altitude / 1000.0
    raise VehicleError(f"{client.peer} reports no altitude (GLOBAL_POSITION_INT) for the take-off")
