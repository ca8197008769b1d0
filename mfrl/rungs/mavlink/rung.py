"""The mavlink rung itself: connecting, the Rung interface, moves, and what happens on errors.

See :mod:`mfrl.rungs.mavlink` for what the rung does; the take-off is
:mod:`~mfrl.rungs.mavlink.airborne`, the safety layer :mod:`~mfrl.rungs.mavlink.guard`, the
cells and paths :mod:`~mfrl.rungs.mavlink.route`, the dry run :mod:`~mfrl.rungs.mavlink.dry_run`.
"""

from __future__ import annotations

import logging
import math
import sys
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from mfrl.config import RungConfig
from mfrl.core import Transition
from mfrl.mavlink.client import VehicleClient, client_options, release, shared_client
from mfrl.mavlink.errors import ConsentError, LinkLostError, VehicleError
from mfrl.mavlink.prepare import prepare
from mfrl.mavlink.settings import FlightSettings, flight_settings
from mfrl.rungs.base import Rung
from mfrl.rungs.mavlink.airborne import HEIGHT_TOLERANCE, Airborne
from mfrl.rungs.mavlink.dry_run import DryRun
from mfrl.rungs.mavlink.ground import GroundDatum
from mfrl.rungs.mavlink.guard import SafetyLayer
from mfrl.rungs.mavlink.route import Routes, check_route
from mfrl.rungs.moves import default_safety_distance, neighbour
from mfrl.world.grid import OccupancyGrid
from mfrl.world.scene import Scene

__all__ = ["ARRIVAL_FRACTION", "ARRIVAL_MAX_FRACTION", "ARRIVAL_SPEED", "MavlinkRung"]

log = logging.getLogger("mfrl.mavlink")

#: A move has arrived within this fraction of a cell of its target (at least) ...
ARRIVAL_FRACTION = 0.1
#: ... when slower than this (m/s), unless the autopilot says otherwise
#: (:attr:`~mfrl.mavlink.autopilots.Autopilot.arrival`) ...
ARRIVAL_SPEED = 0.25
#: ... but never more than this fraction of a cell (the move must end in its target cell).
ARRIVAL_MAX_FRACTION = 0.45
#: A step starts with a flight to the cell centre when farther from it than this fraction.
SETTLE_FRACTION = 0.25


class MavlinkRung(Airborne, GroundDatum, SafetyLayer, Routes, DryRun, Rung):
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
        self._init_ground()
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
            self._follow_ground(client)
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
            self._sample_ground(client)
            lp = client.local_position()
            close = math.hypot(lp.x - ned[0], lp.y - ned[1]) < tol
            close = close and abs(lp.z - ned[2]) < max(tol, HEIGHT_TOLERANCE)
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
        autopilot's (``Autopilot.arrival``), at least :data:`ARRIVAL_FRACTION` of a cell."""
        s, ap = self.settings, client.autopilot
        tol, speed = ap.arrival if ap is not None else (0.0, ARRIVAL_SPEED)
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
