"""The MuJoCo rungs: the quadrotor flying grid moves in the scene, in still air or in wind.

An action (N, S, E, W) is a position-setpoint move from the centre of the vehicle's cell to the
centre of the neighbouring cell at the scene's altitude, flown by the cascaded
:class:`~mfrl.vehicle.FlightController` for the rung's ``dt`` (Delta_i; default
:data:`SECONDS_PER_METRE` s per metre of cell, 2 s for 1-m cells). The observed next state is
where the vehicle is at the end of the move, not snapped to a cell centre.

* **Settling.** Before each move the vehicle holds the centre of its current cell until it is
  within :data:`SETTLE_POSITION` m of it and slower than :data:`SETTLE_SPEED` m/s (at most
  ``dt`` s), so every move starts settled at a cell centre, also after a blocked move or drift.
* **Safety layer** (:mod:`mfrl.rungs.moves`). Every control period the horizontal rangefinder
  whose beam points along the direction of travel is read (with its noise); when what it sees
  would leave less than ``safety_distance`` of clearance at the target, the move is stopped: the
  vehicle flies back to and holds its start cell's centre for the rest of ``dt``; the move is
  blocked (collision reward, ``info["blocked"]``). Beams of a tilted vehicle that hit the floor
  are ignored, and so are returns from above or below the scene's flight band (a deck the
  vehicle flies under, a kerb it flies over). ``safety_distance = 0`` turns it off.
* **Arena.** A move whose target cell lies outside the arena is blocked (the vehicle holds its
  cell for ``dt``), as in the grid rung.
* **Crash.** Any contact but a gentle landing (``Quadrotor.crashed``) ends the move and the
  episode: ``done``, collision reward, ``info["crashed"]``. Steps after a crash repeat it until
  :meth:`reset`.
* **Goal.** Ending a move in the goal cell: ``done``, goal reward.

``info`` holds ``blocked``, ``crashed``, ``blocked_by`` (``"safety"``, ``"arena"`` or None) and
``ranges``, the nine rangefinder readings at the end of the move (m). The wind rung adds
``wind``, the wind vector at the end of the move. Obstacles of levels above the rung's level do
not exist in the model (:mod:`mfrl.world.compose`). Seeded: equal seeds and actions give equal
trajectories.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from mfrl.core import ACTIONS, Transition
from mfrl.rungs.base import Rung
from mfrl.rungs.moves import (
    SAFETY_FRACTION,
    arena_mask,
    beam_toward,
    default_safety_distance,
    in_arena,
    neighbour,
    obstacle_ahead,
)
from mfrl.vehicle import FlightController, Quadrotor
from mfrl.world.compose import VEHICLE_PREFIX, compose
from mfrl.world.scene import Scene
from mfrl.world.wind import WindField, WindParams

__all__ = [
    "SAFETY_FRACTION",
    "SECONDS_PER_METRE",
    "MujocoRung",
    "MujocoWindRung",
    "default_dt",
    "default_safety_distance",
]

#: Default Delta_i of the MuJoCo rungs, seconds per metre of cell.
SECONDS_PER_METRE = 2.0
#: A move starts once the vehicle is this close to its cell centre (m) ...
SETTLE_POSITION = 0.05
#: ... and this slow (m/s).
SETTLE_SPEED = 0.1
#: Default standard deviation of the rangefinder noise, m (LIDAR-Lite v3 accuracy).
RANGE_NOISE = 0.025


def default_dt(cell_size: float) -> float:
    """Delta_i of a MuJoCo rung with ``cell_size`` m cells, s."""
    return SECONDS_PER_METRE * cell_size


class MujocoRung(Rung):
    """The quadrotor in the scene (obstacles of levels ``<= level``), in still air."""

    name = "mujoco"

    def __init__(
        self,
        scene: Scene,
        *,
        level: int = 0,
        cell_size: float | None = None,
        dt: float | None = None,
        cost: float = 1.0,
        safety_distance: float | None = None,
        range_noise: float = RANGE_NOISE,
        seed: int | None = None,
    ):
        self.scene = scene
        self.level = int(level)
        self.grid = scene.occupancy(cell_size or scene.cell_size, self.level)
        c = self.grid.cell_size
        self.dt = float(dt if dt is not None else default_dt(c))
        self.cost = float(cost)
        self.safety_distance = float(
            default_safety_distance(c) if safety_distance is None else safety_distance
        )
        if self.dt <= 0 or self.safety_distance < 0 or range_noise < 0:
            raise ValueError("dt must be > 0, safety_distance and range_noise >= 0")
        self.altitude = float(scene.altitude)
        self._band = scene.band  # returns outside it: obstacles flown over or under
        # Cells outside the arena (the geofence); obstacles are for the vehicle to find.
        self._outside = arena_mask(scene, c)
        self.model = compose(scene, self.level)
        self._seq = np.random.SeedSequence(seed)
        quad_seed, self._wind_seed = (int(s) for s in self._seq.generate_state(2))
        self.quad = Quadrotor(
            self.model, prefix=VEHICLE_PREFIX, range_noise=range_noise, seed=quad_seed
        )
        self.ctrl = FlightController(self.quad)
        self._quad_seed = quad_seed
        m, d = self.model, self.quad.data
        sites = [m.site(f"{VEHICLE_PREFIX}rf_{i}").id for i in range(8)]
        self._beam_xpos = [d.site_xpos[s] for s in sites]  # views, updated by MuJoCo
        self._beam_xmat = [d.site_xmat[s] for s in sites]
        self._range_max = self.quad.params.range_max
        self._periods = max(1, round(self.dt / self.ctrl.dt))
        self.wind: WindField | None = None
        self._crash: Transition | None = None
        self.reset()

    # --- Rung interface ----------------------------------------------------------------------
    @property
    def position(self) -> np.ndarray:
        return self.quad.position[:2]

    def reset(self, *, seed: int | None = None, position: np.ndarray | None = None) -> np.ndarray:
        """Teleport the vehicle, hovering and settled, to the centre of ``position``'s cell."""
        if seed is not None:
            self._seq = np.random.SeedSequence(seed)
            self._quad_seed, self._wind_seed = (int(s) for s in self._seq.generate_state(2))
            if self.wind is not None:
                self.wind.reset(self._wind_seed)
        target = self.scene.start if position is None else np.asarray(position, dtype=float)
        cell = self.grid.cell_of(target)
        if not self.grid.is_free(cell):  # the simulator knows its world: never inside a wall
            cell = self.grid.nearest_free(target)
        x, y = self.grid.centre(cell)
        quad_seed = self._quad_seed if seed is not None else None
        self.quad.reset((x, y, self.altitude), 0.0, seed=quad_seed)
        if self.wind is not None:
            self.quad.wind = self.wind.value
        self.ctrl.reset(self.quad)
        self._crash = None
        return self.position

    def step(self, action: int) -> Transition:
        if self._crash is not None:
            return self._crash
        self._settle()
        state = self.position
        if self.quad.crashed():
            return self._crash_transition(state, action)
        cell = self.grid.cell_of(state)
        centre = self.grid.centre(cell)
        target_cell = neighbour(cell, action)
        blocked_by = None
        if not in_arena(self.grid, self._outside, target_cell):
            blocked_by = "arena"
            self._hold(centre, self._periods)
        else:
            target = self.grid.centre(target_cell)
            if self._move(action, centre, target):
                blocked_by = "safety"
        if self.quad.crashed():
            return self._crash_transition(state, action)
        info = self._info(blocked_by)
        return self.transition(state, action, self.position, info, blocked=blocked_by is not None)

    # --- flight ------------------------------------------------------------------------------
    def _run(self, periods: int, guard: Callable[[], bool] | None = None) -> int:
        """Fly up to ``periods`` control periods; return how many are left when a crash or
        ``guard()`` returning True stopped the flight (0 if it ran to the end, or stopped in
        its last period by a crash)."""
        quad, ctrl, wind = self.quad, self.ctrl, self.wind
        update, step, n = ctrl.update, quad.step, ctrl.substeps
        for k in range(periods):
            if wind is not None:
                quad.wind = wind.step()
            step(update(quad), n)
            if quad.crashed():
                return periods - k - 1
            if guard is not None and guard():
                return max(1, periods - k - 1)
        return 0

    def _hold(self, centre: np.ndarray, periods: int) -> None:
        self.ctrl.set_position(float(centre[0]), float(centre[1]), self.altitude, 0.0)
        self._run(periods)

    def _move(self, action: int, centre: np.ndarray, target: np.ndarray) -> bool:
        """Fly to ``target`` for ``dt`` under the safety layer; True if the move was stopped."""
        ux, uy = (float(v) for v in ACTIONS[action])
        tx, ty = float(target[0]), float(target[1])
        periods = self._periods
        if self.safety_distance > 0:
            beam = beam_toward(action, float(self.quad.euler[2]))
            guard = self._guard(beam, ux, uy, tx, ty)
            if guard():
                self._hold(centre, periods)
                return True
        else:
            guard = None
        self.ctrl.set_position(tx, ty, self.altitude, 0.0)
        left = self._run(periods, guard)
        if left and not self.quad.crashed():
            self._hold(centre, left)
            return True
        return False

    def _guard(self, beam: int, ux: float, uy: float, tx: float, ty: float):
        """A check that the move toward ``(tx, ty)`` keeps ``safety_distance`` clear ahead."""
        quad, xpos, xmat = self.quad, self._beam_xpos[beam], self._beam_xmat[beam]
        ranges, rmax, safety, band = quad.ranges, self._range_max, self.safety_distance, self._band
        here, target, direction = quad.position_view, (tx, ty), (ux, uy)

        def unsafe() -> bool:
            r = float(ranges()[beam])
            if r >= rmax:
                return False
            beam_dir = (float(xmat[2]), float(xmat[5]), float(xmat[8]))  # beam = site z axis
            position = (float(here[0]), float(here[1]))
            return obstacle_ahead(
                r, beam_dir, float(xpos[2]), position, target, direction, safety, band
            )

        return unsafe

    def _settle(self) -> None:
        """Hold the current cell's centre until settled there (at most ``dt``)."""
        quad = self.quad
        centre = self.grid.centre(self.grid.cell_of(self.position))
        cx, cy, z = float(centre[0]), float(centre[1]), self.altitude
        p2, v2 = SETTLE_POSITION**2, SETTLE_SPEED**2

        def settled() -> bool:
            x, y, h, _, _, _, _, vx, vy, vz = quad.state_list()[:10]
            return (
                (x - cx) ** 2 + (y - cy) ** 2 < p2
                and (h - z) ** 2 < p2
                and vx * vx + vy * vy + vz * vz < v2
            )

        if settled():
            return
        self.ctrl.set_position(cx, cy, z, 0.0)
        self._run(self._periods, settled)

    # --- results -----------------------------------------------------------------------------
    def _info(self, blocked_by: str | None) -> dict:
        info = {
            "blocked": blocked_by is not None,
            "crashed": self.quad.crashed(),
            "blocked_by": blocked_by,
            "ranges": self.quad.ranges(),
        }
        if self.wind is not None:
            info["wind"] = self.wind.value
        return info

    def _crash_transition(self, state: np.ndarray, action: int) -> Transition:
        self._crash = self.transition(state, action, self.position, self._info(None), crashed=True)
        return self._crash


class MujocoWindRung(MujocoRung):
    """:class:`MujocoRung` in a seeded wind field (steady + gusts + Dryden turbulence)."""

    name = "mujoco-wind"

    def __init__(self, scene: Scene, *, wind: WindParams | None = None, **kwargs):
        self._wind_params = wind or WindParams(altitude=scene.altitude)
        super().__init__(scene, **kwargs)

    def reset(self, *, seed: int | None = None, position: np.ndarray | None = None) -> np.ndarray:
        if self.wind is None:  # first reset, from __init__: the field needs the control period
            self.wind = WindField(self._wind_params, self.ctrl.dt, self._wind_seed)
        return super().reset(seed=seed, position=position)
