"""The GPQ rungs built from a run config: the 2-D simulator and the quadrotor skill rung."""

from __future__ import annotations

from mfrl.config import resolve_scene
from mfrl.gpq.config import GPQRunConfig
from mfrl.gpq.sim2d import Sim2D, world_from_scene
from mfrl.gpq.transfer import MujocoSkillRung
from mfrl.world.scene import Scene, load_scene
from mfrl.world.wind import WindParams

__all__ = ["make_mujoco", "make_sim2d", "wind_params"]


def make_sim2d(cfg: GPQRunConfig, seed: int, scene: Scene | None = None) -> Sim2D:
    """The 2-D rung: a random world from ``seed``, or ``scene``'s (or ``world.scene``'s)."""
    if scene is None and cfg.world.scene:
        scene = load_scene(resolve_scene(cfg.world.scene))
    world = world_from_scene(scene, cfg.mujoco.level) if scene is not None else None
    return Sim2D(cfg.task, world, world_cfg=cfg.world, seed=seed)


def wind_params(cfg: GPQRunConfig, altitude: float) -> WindParams:
    """The wind of the ``mujoco-wind`` rung (the ``mujoco`` table's wind keys)."""
    return WindParams.from_keys(cfg.mujoco, altitude)


def make_mujoco(
    cfg: GPQRunConfig, scene: Scene, seed: int, *, wind: bool, cost: float = 1.0
) -> MujocoSkillRung:
    """The quadrotor skill rung in ``scene``, in still air or in wind."""
    m = cfg.mujoco
    return MujocoSkillRung(
        scene,
        cfg.task,
        wind=wind_params(cfg, scene.altitude) if wind else None,
        level=m.level,
        range_noise=m.range_noise,
        altitude_gain=m.altitude_gain,
        clearance=cfg.world.clearance,
        seed=seed,
        cost=cost,
    )
