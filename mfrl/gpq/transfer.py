"""The MuJoCo quadrotor as a skill rung, flown by a Q-function learned in 2-D.

    rung = MujocoSkillRung(load_scene("scenes/moving_obstacles.xml"), task, seed=0)
    result = fly(rung, q.greedy, actions=500)

The vehicle flies at the scene's altitude at the task's constant ``speed`` along its heading
``psi``: every control period (0.01 s) the flight controller gets the velocity setpoint
``(speed cos psi, speed sin psi, altitude_gain * (altitude - z))`` with yaw setpoint ``psi``
(:meth:`~mfrl.vehicle.FlightController.set_velocity`). An action changes ``psi`` by
``+turn_deg`` (left), ``-turn_deg`` (right) or 0, spread evenly over the ``action_dt`` of the
action like the 2-D simulator's turns; the yaw loop lags behind it. The beams are the quadrotor's
horizontal rangefinders at the task's angles (body azimuth ``k * 45`` degrees), read (with their
noise) at the end of the action, clipped to the task's ``range_max`` and discretised exactly as in
2-D; a beam whose hit point lies below 0.1 m is a floor return of a tilted vehicle and reads
nothing (:func:`mfrl.rungs.moves.is_floor_return`). The scene's mocap obstacles are moved every
control period to ``c + amplitude * sin(2 pi t / period + phase)``
(:class:`~mfrl.world.scene.Motion`), ``t`` a clock that keeps running across respawns. With
``wind`` the vehicle flies in a :class:`~mfrl.world.wind.WindField` (steady wind, gusts, Dryden
turbulence).

A crash (:meth:`~mfrl.vehicle.Quadrotor.crashed`: any contact but a gentle landing) ends the
action: crash penalty, and the vehicle is respawned hovering at a random place where all eight
horizontal beams read at least ``clearance`` m, with a random heading.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import mujoco
import numpy as np

from mfrl.core import Transition
from mfrl.gpq.config import TaskConfig
from mfrl.gpq.skill import TURN, SkillRung, discretise, reward_of
from mfrl.rungs.moves import is_floor_return
from mfrl.rungs.mujoco import RANGE_NOISE
from mfrl.vehicle import FlightController, Quadrotor
from mfrl.world.compose import VEHICLE_PREFIX, compose
from mfrl.world.scene import Scene
from mfrl.world.wind import WindField, WindParams

__all__ = ["MujocoSkillRung", "fly"]


class MujocoSkillRung(SkillRung):
    """The quadrotor in ``scene`` (obstacles of levels <= ``level``) as a skill rung.

    Args:
        scene: a loaded scene (moving obstacles: mocap bodies with ``mfrl:motion``).
        task: kinematics, beams and rewards (the 2-D simulator's).
        wind: wind parameters; None flies in still air.
        range_noise: rangefinder noise, m.
        altitude_gain: vertical speed setpoint per metre of altitude error, 1/s.
        clearance: a respawned vehicle sees nothing nearer than this on any horizontal beam, m.
        seed: seeds the sensor noise, the wind and the respawns.
    """

    def __init__(
        self,
        scene: Scene,
        task: TaskConfig,
        *,
        wind: WindParams | None = None,
        level: int = 0,
        range_noise: float = RANGE_NOISE,
        altitude_gain: float = 2.0,
        clearance: float = 1.0,
        seed: int | None = None,
        cost: float = 1.0,
        name: str | None = None,
    ):
        self.scene = scene
        self.task = task
        self.level = int(level)
        self.cost = float(cost)
        self.name = name or ("mujoco-wind" if wind is not None else "mujoco")
        self.altitude = float(scene.altitude)
        self.altitude_gain = float(altitude_gain)
        self.clearance = float(clearance)
        self.model = compose(scene, self.level)
        seq = np.random.SeedSequence(seed)
        quad_seq, wind_seq, spawn_seq = seq.spawn(3)
        self.quad = Quadrotor(
            self.model,
            prefix=VEHICLE_PREFIX,
            range_noise=range_noise,
            seed=int(quad_seq.generate_state(1)[0]),
        )
        self.ctrl = FlightController(self.quad)
        self._rng = np.random.default_rng(spawn_seq)
        self.wind = (
            WindField(wind, self.ctrl.dt, int(wind_seq.generate_state(1)[0]))
            if wind is not None
            else None
        )
        m, d = self.model, self.quad.data
        # Beam k of the task is the quadrotor's horizontal rangefinder at body azimuth k * 45.
        self._beams = [round(a / 45.0) % 8 for a in task.sensor.angles_deg]
        self._sites = [m.site(f"{VEHICLE_PREFIX}rf_{i}").id for i in range(8)]
        self._data = d
        self._movers: list[tuple[int, np.ndarray, Any]] = []
        for body, motion in scene.motions.items():
            bid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, body)
            if bid < 0:  # dropped with its level
                continue
            mid = int(m.body_mocapid[bid])
            self._movers.append((mid, m.body_pos[bid].copy(), motion))
        self._periods = max(1, round(task.action_dt / self.ctrl.dt))
        self.time = 0.0  # the obstacles' clock, kept across respawns
        self.heading = 0.0
        self.crashes = 0
        self.steps = 0
        self._readings = np.zeros(len(self._beams))
        self._distances = np.zeros(len(self._beams))
        self.reset()

    # --- world -------------------------------------------------------------------------------
    def _move_obstacles(self) -> None:
        mocap = self.quad.data.mocap_pos
        for mid, centre, motion in self._movers:
            off = motion.offset(self.time)
            mocap[mid, 0] = centre[0] + off[0]
            mocap[mid, 1] = centre[1] + off[1]
            mocap[mid, 2] = centre[2]

    def horizontal_distances(self) -> np.ndarray:
        """The eight horizontal beams (with noise), m; floor returns read ``range_max``."""
        r = self.quad.ranges()[:8]
        rmax = self.quad.params.range_max
        xpos, xmat = self._data.site_xpos, self._data.site_xmat
        for i, s in enumerate(self._sites):
            # Hit height: beam origin z + r * (z component of the beam, the site's z axis).
            if r[i] < rmax and is_floor_return(r[i], xmat[s, 8], xpos[s, 2]):
                r[i] = rmax
        return r

    def distances(self) -> np.ndarray:
        """The task's beams, m."""
        return self.horizontal_distances()[self._beams]

    def _sense(self) -> None:
        self._distances = self.distances()
        self._readings = discretise(self._distances, self.task.sensor)

    @property
    def readings(self) -> np.ndarray:
        return self._readings.copy()

    @property
    def position(self) -> np.ndarray:
        return self.quad.position[:2]

    # --- episodes ----------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None) -> np.ndarray:
        if seed is not None:
            self._rng = np.random.default_rng(np.random.SeedSequence(seed).spawn(3)[2])
        self._spawn()
        return self.readings

    def place(self, position, heading: float) -> np.ndarray:
        """Hover at ``position`` (x, y) with ``heading`` (rad), settled; return the readings."""
        x, y = (float(v) for v in position)
        self._put(x, y, float(heading))
        return self.readings

    def _put(self, x: float, y: float, psi: float) -> None:
        quad = self.quad
        quad.reset((x, y, self.altitude), psi)
        if self.wind is not None:
            quad.wind = self.wind.value
        self._move_obstacles()
        mujoco.mj_forward(self.model, quad.data)
        self.ctrl.reset(quad)
        self.heading = psi
        self._command()
        self._sense()

    def _spawn(self) -> None:
        """Hover at a random place with ``clearance`` free on every horizontal beam."""
        xmin, ymin, xmax, ymax = self.scene.bounds
        c = self.clearance
        quad = self.quad
        best, best_r = None, -1.0
        for _ in range(200):
            x, y = self._rng.uniform((xmin + c, ymin + c), (xmax - c, ymax - c))
            psi = float(self._rng.uniform(-math.pi, math.pi))
            quad.reset((x, y, self.altitude), psi)
            self._move_obstacles()
            mujoco.mj_forward(self.model, quad.data)
            r = float(min(quad.true_ranges()[:8]))
            if r >= c:
                best = (x, y, psi)
                break
            if r > best_r:
                best, best_r = (x, y, psi), r
        x, y, psi = best  # type: ignore[misc]
        self._put(x, y, psi)

    def _command(self) -> None:
        v, psi = self.task.speed, self.heading
        vz = self.altitude_gain * (self.altitude - self.quad.height)
        self.ctrl.set_velocity(v * math.cos(psi), v * math.sin(psi), vz, psi)

    def step(self, action: int) -> Transition:
        if action not in (0, 1, 2):
            raise ValueError(f"action must be 0, 1 or 2, got {action!r}")
        task, quad, ctrl, wind = self.task, self.quad, self.ctrl, self.wind
        state = self._readings
        dpsi = math.radians(task.turn_deg) * float(TURN[action]) / self._periods
        dt = ctrl.dt
        crashed = False
        for _ in range(self._periods):
            self.heading += dpsi
            self.time += dt
            self._move_obstacles()
            if wind is not None:
                quad.wind = wind.step()
            self._command()
            quad.step(ctrl.update(quad), ctrl.substeps)
            if quad.crashed():
                crashed = True
                break
        self.heading = math.atan2(math.sin(self.heading), math.cos(self.heading))
        self.steps += 1
        info: dict[str, Any] = {
            "crashed": crashed,
            "position": self.position.copy(),
            "heading": self.heading,
        }
        if self.wind is not None:
            info["wind"] = self.wind.value
        if crashed:
            self.crashes += 1
            reward = reward_of(state, True, task)
            self._spawn()
        else:
            self._sense()
        next_state = self._readings.copy()
        if not crashed:
            reward = reward_of(next_state, False, task)
        info["distances"] = self._distances.copy()
        return Transition(state.copy(), int(action), next_state, reward, crashed, info)


def fly(
    rung: SkillRung,
    policy: Callable[[np.ndarray], int],
    actions: int,
    learn: Callable[[Transition], None] | None = None,
) -> list[Transition]:
    """``actions`` steps of ``policy(readings)`` in ``rung``; ``learn(t)`` after each if given."""
    out = []
    s = rung.readings
    for _ in range(actions):
        t = rung.step(policy(s))
        if learn is not None:
            learn(t)
        out.append(t)
        s = t.next_state
    return out
