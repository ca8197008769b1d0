"""Gymnasium environments of the MuJoCo rungs: continuous control of the quadrotor in a scene.

    import gymnasium, mfrl.envs
    env = gymnasium.make("mfrl/Quadrotor-v0", scene="four_walls")       # still air
    env = gymnasium.make("mfrl/QuadrotorWind-v0", wind_speed=4.0)        # steady + gusts + Dryden

Importing this module registers both ids. Keyword arguments (all optional):

* ``scene``: scene file, or the name of one in ``scenes/`` (default ``four_walls``);
* ``level``: ladder level whose obstacles exist (default: the scene's highest);
* ``action_mode``: ``"velocity"`` (default): the action ``a`` in ``[-1, 1]^2`` commands the
  horizontal world-frame velocity ``a * max_speed`` m/s (east, north); ``"position"``: the
  position setpoint ``position + a * cell_size`` m, held for the step. Either way the flight
  controller holds the scene's altitude and heading 0;
* ``step_time``: seconds per environment step (default 0.1: 10 control periods of 10 ms);
* ``max_speed`` (m/s, default 2), ``range_noise`` (rangefinder sigma, m, default 0.025);
* wind env only: ``wind_speed``, ``wind_direction_deg``, ``gust_amplitude``, ``gust_rate``,
  ``gust_duration``, ``turbulence`` as in the rung config (docs/wind.md);
* ``render_mode``: None or ``"rgb_array"`` (a camera following the vehicle).

Observation (float32, 15): position ``x, y, z`` (m), velocity ``vx, vy, vz`` (m/s), world frame,
then the nine rangefinder readings (m, ``0 .. 6``; 8 horizontal beams at 0, 45, ..., 315 degrees
counter-clockwise from east, then down). Positions are clipped to the arena (and 0 .. altitude)
widened by 5 m, speeds to 20 m/s. Rewards are the scene's: ``goal`` on reaching the goal
cell, ``collision`` on a crash or on leaving the arena (all three end the episode), and otherwise
``step`` scaled by ``step_time`` over the MuJoCo rung's time for one cell move, so flying as
long as a cell move costs one step reward. ``reset(options={"position": (x, y)})`` starts
hovering at ``(x, y)`` (default: the scene's start) at the scene's altitude. Episodes are
truncated after 1000 steps.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any, ClassVar

import gymnasium
import mujoco
import numpy as np
from gymnasium import spaces

from mfrl.config import DEFAULT_SCENE, resolve_scene
from mfrl.core import outcome
from mfrl.rungs.mujoco import RANGE_NOISE, default_dt
from mfrl.vehicle import N_RANGEFINDERS, FlightController, Quadrotor
from mfrl.world.compose import VEHICLE_PREFIX, compose
from mfrl.world.scene import load_scene
from mfrl.world.wind import WindField, WindParams

__all__ = ["ENV_IDS", "QuadrotorEnv", "QuadrotorWindEnv"]

ENV_IDS = ("mfrl/Quadrotor-v0", "mfrl/QuadrotorWind-v0")
MAX_EPISODE_STEPS = 1000
ALTITUDE_GAIN = 2.0  # (m/s) per m of altitude error, velocity mode
MAX_CLIMB = 1.0  # m/s
POSITION_MARGIN = 5.0  # observed positions beyond the arena (and altitude) by this are clipped, m
MAX_OBSERVED_SPEED = 20.0  # observed speeds are clipped to this, m/s


class QuadrotorEnv(gymnasium.Env):
    """The quadrotor in a scene, in still air; see the module docstring."""

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        scene: str | Path = DEFAULT_SCENE,
        *,
        level: int | None = None,
        action_mode: str = "velocity",
        step_time: float = 0.1,
        max_speed: float = 2.0,
        range_noise: float = RANGE_NOISE,
        render_mode: str | None = None,
        render_size: tuple[int, int] = (480, 640),
        wind: WindParams | None = None,
    ):
        if action_mode not in ("velocity", "position"):
            raise ValueError(f"action_mode must be 'velocity' or 'position', got {action_mode!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        if not step_time > 0 or not max_speed > 0:
            raise ValueError("step_time and max_speed must be > 0")
        self.scene = load_scene(resolve_scene(scene))
        self.level = self.scene.max_level if level is None else int(level)
        self.action_mode = action_mode
        self.max_speed = float(max_speed)
        self.render_mode = render_mode
        self._render_size = render_size
        self.grid = self.scene.occupancy(self.scene.cell_size, self.level)
        self.model = compose(self.scene, self.level, offscreen=render_size[::-1])
        self.quad = Quadrotor(self.model, prefix=VEHICLE_PREFIX, range_noise=range_noise)
        self.ctrl = FlightController(self.quad)
        self._periods = max(1, round(step_time / self.ctrl.dt))
        self.step_time = self._periods * self.ctrl.dt
        # The Dryden scale lengths follow the flight altitude, which is the scene's.
        self._wind_params = None if wind is None else replace(wind, altitude=self.scene.altitude)
        self.wind: WindField | None = None
        rewards = self.scene.rewards
        self._step_reward = rewards.step * self.step_time / default_dt(self.scene.cell_size)
        self._goal_cell = self.grid.cell_of(self.scene.goal)
        rmax = self.quad.params.range_max
        xmin, ymin, xmax, ymax = self.scene.bounds
        m, v = POSITION_MARGIN, MAX_OBSERVED_SPEED
        low = [xmin - m, ymin - m, -m, -v, -v, -v] + [0.0] * N_RANGEFINDERS
        high = [xmax + m, ymax + m, self.scene.altitude + m, v, v, v] + [rmax] * N_RANGEFINDERS
        self.observation_space = spaces.Box(
            np.array(low, dtype=np.float32), np.array(high, dtype=np.float32), dtype=np.float32
        )
        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self._renderer = None
        self._camera = None

    # --- gymnasium API -----------------------------------------------------------------------
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        quad_seed, wind_seed = (int(s) for s in self.np_random.integers(0, 2**63, size=2))
        start = self.scene.start
        if options and options.get("position") is not None:
            start = np.asarray(options["position"], dtype=float)[:2]
        self.quad.reset(
            (float(start[0]), float(start[1]), self.scene.altitude), 0.0, seed=quad_seed
        )
        if self._wind_params is not None:
            if self.wind is None:
                self.wind = WindField(self._wind_params, self.ctrl.dt, wind_seed)
            else:
                self.wind.reset(wind_seed)
            self.quad.wind = self.wind.value
        self.ctrl.reset(self.quad)
        return self._observation(), self._info()

    def step(self, action) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        a = np.clip(np.asarray(action, dtype=float).reshape(2), -1.0, 1.0)
        quad, ctrl, wind = self.quad, self.ctrl, self.wind
        alt = self.scene.altitude
        if self.action_mode == "position":
            x, y = quad.position[:2] + a * self.grid.cell_size
            ctrl.set_position(float(x), float(y), alt, 0.0)
        vx, vy = (float(v) for v in a * self.max_speed)
        update, step, n = ctrl.update, quad.step, ctrl.substeps
        for _ in range(self._periods):
            if wind is not None:
                quad.wind = wind.step()
            if self.action_mode == "velocity":
                climb = ALTITUDE_GAIN * (alt - quad.height)
                ctrl.set_velocity(vx, vy, min(max(climb, -MAX_CLIMB), MAX_CLIMB), 0.0)
            step(update(quad), n)
            if quad.crashed():
                break
        xy = quad.position[:2]
        xmin, ymin, xmax, ymax = self.scene.bounds
        outside = not (xmin <= xy[0] <= xmax and ymin <= xy[1] <= ymax)
        at_goal = not outside and self.grid.cell_of(xy) == self._goal_cell
        # Leaving the arena ends the episode as a crash does.
        reward, terminated = outcome(
            self.scene.rewards, at_goal=at_goal, crashed=quad.crashed() or outside
        )
        if not terminated:
            reward = self._step_reward
        info = self._info()
        info.update(outside=outside, goal=at_goal)
        return self._observation(), float(reward), terminated, False, info

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array":
            return None
        if self._renderer is None:
            from mfrl.render import offscreen_renderer

            height, width = self._render_size
            self._renderer_cm = offscreen_renderer(self.model, height, width)
            self._renderer = self._renderer_cm.__enter__()
            self._camera = mujoco.MjvCamera()
            self._camera.type = mujoco.mjtCamera.mjCAMERA_FREE
            self._camera.distance, self._camera.elevation = 5.0, -30.0
            self._camera.azimuth = 45.0
        self._camera.lookat[:] = self.quad.position
        self._renderer.update_scene(self.quad.data, self._camera)
        return self._renderer.render().copy()

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer_cm.__exit__(None, None, None)
            self._renderer = None
        super().close()

    # --- helpers -----------------------------------------------------------------------------
    def _observation(self) -> np.ndarray:
        q, box = self.quad, self.observation_space
        obs = np.concatenate([q.position, q.velocity, q.ranges()]).astype(np.float32)
        return np.clip(obs, box.low, box.high)

    def _info(self) -> dict[str, Any]:
        info: dict[str, Any] = {"crashed": self.quad.crashed()}
        if self.wind is not None:
            info["wind"] = self.wind.value
        return info


class QuadrotorWindEnv(QuadrotorEnv):
    """:class:`QuadrotorEnv` in a seeded wind field (steady wind, gusts, Dryden turbulence)."""

    def __init__(
        self,
        scene: str | Path = DEFAULT_SCENE,
        *,
        wind_speed: float = WindParams.speed,
        wind_direction_deg: float = WindParams.direction_deg,
        gust_amplitude: float = WindParams.gust_amplitude,
        gust_rate: float = WindParams.gust_rate,
        gust_duration: float = WindParams.gust_duration,
        turbulence: float = WindParams.turbulence,
        **kwargs: Any,
    ):
        wind = WindParams(
            speed=wind_speed,
            direction_deg=wind_direction_deg,
            gust_amplitude=gust_amplitude,
            gust_rate=gust_rate,
            gust_duration=gust_duration,
            turbulence=turbulence,
        )
        super().__init__(scene, wind=wind, **kwargs)


def _register() -> None:
    for env_id, cls in zip(ENV_IDS, ("QuadrotorEnv", "QuadrotorWindEnv"), strict=True):
        if env_id not in gymnasium.registry:
            gymnasium.register(
                id=env_id,
                entry_point=f"mfrl.envs:{cls}",
                max_episode_steps=MAX_EPISODE_STEPS,
            )


_register()
