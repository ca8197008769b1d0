"""Scene composition for the MuJoCo rungs: the scene file plus the vehicle, one level's obstacles.

    model = compose(scene, level=1)                  # -> MjModel, vehicle named "uav/..."
    quad = Quadrotor(model, prefix=VEHICLE_PREFIX)

The scene is the same MJCF file the grid rung reads. Obstacle geoms that do not exist at ``level``
(of higher levels, or that exist only below it) are deleted from the spec before compiling, so
neither the rangefinders nor the contacts see them.
Every remaining obstacle geom is named as its :class:`~mfrl.world.scene.Obstacle` (unnamed ones get
``geom #id``, the label ``mfrl.world.scene`` gives them), so ``model.geom(obstacle.name)`` finds it.
The vehicle (``models/quadrotor/model.xml``) is attached with ``MjSpec`` at a world frame.

Why ``MjSpec`` and not ``dm_control.mjcf``: ``mjcf``'s ``attach`` nests the attached model in an
attachment-frame *body*, so the vehicle's own free joint is no longer on a top-level body and
MuJoCo refuses to compile ("free joint can only be used on top level"). Working around it means
stripping the vehicle's joint and giving the frame one, which moves the free body away from the
``quadrotor`` body that :class:`~mfrl.vehicle.Quadrotor` expects. ``MjSpec.attach_body`` at a
frame keeps the body top-level under a name prefix, and is what ``mfrl.world.scene`` already uses.
"""

from __future__ import annotations

import warnings

import mujoco

from mfrl.vehicle import DEFAULT_MODEL
from mfrl.world.scene import Scene

__all__ = ["PHYSICS_TIMESTEP", "VEHICLE_MODEL", "VEHICLE_PREFIX", "compose", "dropped_geoms"]

#: The vehicle's MJCF model (the body ``quadrotor`` with its actuators and sensors).
VEHICLE_MODEL = DEFAULT_MODEL.parent / "model.xml"
#: Name prefix of the vehicle's elements in a composed model.
VEHICLE_PREFIX = "uav/"
#: Physics time step of the composed model, s (the vehicle's; the scene's option would win).
PHYSICS_TIMESTEP = 0.002


def dropped_geoms(scene: Scene, level: int | None) -> list[str]:
    """Labels (``Obstacle.name``) of the scene's obstacles that do not exist at ``level`` (None:
    every obstacle exists)."""
    if level is None:
        return []
    return [o.name for o in scene.obstacles if not o.exists_at(level)]


def compose(
    scene: Scene,
    level: int | None,
    *,
    vehicle: bool = True,
    offscreen: tuple[int, int] | None = None,
) -> mujoco.MjModel:
    """Compile ``scene`` with the obstacles that exist at ``level`` only, and the vehicle.

    Args:
        scene: a loaded scene; its file is read again (the compiled model is not kept).
        level: ladder level; obstacles that do not exist there are deleted. None keeps the
            obstacles of every level (pictures of the whole scene).
        vehicle: attach the quadrotor (names prefixed :data:`VEHICLE_PREFIX`); False for the
            scene alone.
        offscreen: minimum offscreen framebuffer ``(width, height)`` for rendering.
    """
    spec = mujoco.MjSpec.from_file(str(scene.path))
    drop = set(dropped_geoms(scene, level))
    labels = {o.name for o in scene.obstacles}
    if drop or any(not g.name for g in spec.geoms):
        spec.compile()  # element ids, to name unnamed geoms as mfrl.world.scene does ("geom #id")
        for geom in list(spec.geoms):
            label = geom.name or f"geom #{geom.id}"
            if label in drop:
                spec.delete(geom)
            elif label in labels:
                geom.name = label  # every obstacle geom is named as its Obstacle
    spec.option.timestep = PHYSICS_TIMESTEP
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    if offscreen is not None:
        g = spec.visual.global_
        g.offwidth = max(g.offwidth, int(offscreen[0]))
        g.offheight = max(g.offheight, int(offscreen[1]))
    if vehicle:
        child = mujoco.MjSpec.from_file(str(VEHICLE_MODEL))
        frame = spec.worldbody.add_frame()
        with warnings.catch_warnings():  # MuJoCo warns that the parent keeps its own options
            warnings.simplefilter("ignore")
            frame.attach_body(child.body("quadrotor"), VEHICLE_PREFIX, "")
            return spec.compile()
    return spec.compile()
