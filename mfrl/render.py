"""Offscreen pictures of a scene: a top-down panel per ladder level and a perspective view.

    paths = render_scene("scenes/four_walls.xml", "out/")   # mfrl scene show FILE --out DIR

Each top-down panel is an orthographic MuJoCo image of the scene composed at that level (only the
obstacles that exist there) with the level's occupancy grid drawn over it: blocked cells
hatched red, cells under obstacles the vehicle flies over or under (outside the flight band)
hatched lighter, with those obstacles drawn translucent, cell edges, start and goal. The
perspective view shows every obstacle and the vehicle hovering over the start.

Rendering is offscreen with ``mujoco.Renderer``. Without a display (no ``DISPLAY`` or
``WAYLAND_DISPLAY``) it uses OSMesa (Debian package ``libosmesa6``), or whatever ``MUJOCO_GL``
names. MuJoCo picks its GL backend when ``mujoco`` is first imported, which usually happens
before this module sets ``MUJOCO_GL``; :func:`offscreen_renderer` therefore hands the renderer
the backend asked for while it is built. Renderers are always closed explicitly.
"""

from __future__ import annotations

import contextlib
import ctypes.util
import importlib
import os
from collections.abc import Iterator
from pathlib import Path

if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
    os.environ.setdefault("MUJOCO_GL", "osmesa")

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import mujoco
import numpy as np
from matplotlib.patches import Rectangle

from mfrl.errors import MfrlError
from mfrl.vehicle import Quadrotor
from mfrl.world.compose import VEHICLE_PREFIX, compose
from mfrl.world.scene import Scene, load_scene

__all__ = [
    "RenderError",
    "offscreen_renderer",
    "passed_cells",
    "render_scene",
    "rendering_unavailable",
    "top_down_images",
]

#: Size (width, height) of the offscreen images; top-down views are cropped to the arena.
IMAGE_SIZE = (960, 640)
#: Geom group, hidden in the top-down views, that takes the obstacles absent from a panel's level.
HIDDEN_GROUP = 5
#: Opacity, in the top-down views, of the obstacles the vehicle flies over or under.
PASSED_ALPHA = 0.35
#: GL backend -> shared library it needs (ctypes name) and the Debian package that has it.
_LIBRARIES = {"osmesa": ("OSMesa", "libosmesa6"), "egl": ("EGL", "libegl1")}


class RenderError(MfrlError):
    """Offscreen rendering is not possible here (no GL library, no display)."""


def _backend() -> str:
    return os.environ.get("MUJOCO_GL", "").lower().strip() or "glfw"


def rendering_unavailable() -> str | None:
    """Why offscreen rendering cannot work here (the missing library), or None if it can."""
    backend = _backend()
    if backend in _LIBRARIES:
        lib, package = _LIBRARIES[backend]
        if ctypes.util.find_library(lib) is None:
            return f"MUJOCO_GL={backend} needs lib{lib} (Debian package {package})"
        try:
            importlib.import_module("OpenGL")
        except ImportError:
            return f"MUJOCO_GL={backend} needs PyOpenGL (pip install PyOpenGL)"
    return None


def _context_class():
    """The GL context class of the backend ``MUJOCO_GL`` names now."""
    backend = _backend()
    if backend in _LIBRARIES:
        return importlib.import_module(f"mujoco.{backend}").GLContext
    return None


@contextlib.contextmanager
def offscreen_renderer(model: mujoco.MjModel, height: int, width: int) -> Iterator[mujoco.Renderer]:
    """A ``mujoco.Renderer`` on the backend ``MUJOCO_GL`` names, closed on exit."""
    reason = rendering_unavailable()
    if reason:
        raise RenderError(f"cannot render offscreen: {reason}")
    from mujoco.rendering.classic import gl_context

    wanted, chosen = _context_class(), getattr(gl_context, "GLContext", None)
    swap = wanted is not None and wanted is not chosen
    if swap:  # mujoco chose its backend at import, before MUJOCO_GL was set
        gl_context.GLContext = wanted
    try:
        renderer = mujoco.Renderer(model, height, width)
    except Exception as e:
        raise RenderError(f"cannot render offscreen ({_backend()}): {e}") from e
    finally:
        if swap:
            gl_context.GLContext = chosen
    try:
        yield renderer
    finally:
        renderer.close()


# --- views -------------------------------------------------------------------------------------
def _view(scene: Scene, margin: float = 0.5) -> tuple[np.ndarray, float, float]:
    """Centre, width and height (m) of the top-down view of the arena with ``margin``."""
    xmin, ymin, xmax, ymax = scene.bounds
    centre = np.array([0.5 * (xmin + xmax), 0.5 * (ymin + ymax)])
    return centre, xmax - xmin + 2 * margin, ymax - ymin + 2 * margin


def _scene_model(scene: Scene) -> tuple[mujoco.MjModel, Quadrotor]:
    """Every obstacle and the vehicle hovering over the start."""
    model = compose(scene, None, offscreen=IMAGE_SIZE)
    _separate_shared_faces(model, [o.name for o in scene.obstacles], max(_view(scene)[1:]))
    quad = Quadrotor(model, prefix=VEHICLE_PREFIX)
    quad.reset((*scene.start, scene.altitude))
    return model, quad


def _fix_vertical_extent(scn: mujoco.MjvScene, extent: float) -> None:
    """Make the orthographic view exactly ``extent`` metres tall, centred on the look-at point.

    How MuJoCo turns a free camera's ``fovy`` into an orthographic extent changed between
    releases (up to 4.0: ``fovy`` metres; from 4.1: ``2 * distance * tan(fovy / 2)``), so the
    frustum is set here, after ``update_scene``, where every release reads it from."""
    for glcam in scn.camera:  # both eyes; the mono view uses the first
        glcam.frustum_bottom, glcam.frustum_top = -0.5 * extent, 0.5 * extent
        glcam.frustum_center = 0.0


def _separate_shared_faces(model: mujoco.MjModel, names: list[str], span: float) -> None:
    """Keep walls that share a face (or a top) from z-fighting: grow each obstacle by a different
    few millimetres and fit the depth range to the scene (near 1 m, far 8 spans instead of MuJoCo's
    0.01-50 extents), so the depth buffer resolves the difference. Only this picture's model
    changes; 4 mm is far below a pixel."""
    for k, name in enumerate(names):
        model.geom_size[model.geom(name).id] += 1e-3 * (1 + k % 4)
    extent = float(model.stat.extent)
    model.vis.map.znear = 1.0 / extent
    model.vis.map.zfar = 8.0 * span / extent


def _top_down(
    scene: Scene, model: mujoco.MjModel, data: mujoco.MjData, r: mujoco.Renderer
) -> list[tuple[np.ndarray, tuple[float, float, float, float]]]:
    """One orthographic image per level, north up, cropped to the arena, with its extent."""
    centre, w, h = _view(scene)
    width, height = IMAGE_SIZE
    metres_per_px = max(w / width, h / height)
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.orthographic = 1
    cam.lookat[:] = (centre[0], centre[1], 0.0)
    cam.distance = 4.0 * max(w, h)
    cam.azimuth, cam.elevation = 90.0, -90.0  # looking down, image up = +y (north)
    opt = mujoco.MjvOption()  # default groups: 0, 1, 2 shown
    opt.geomgroup[2] = 0  # the vehicle's visual geoms: the markers show the start
    opt.geomgroup[HIDDEN_GROUP] = 0
    ids = {o.name: model.geom(o.name).id for o in scene.obstacles}
    saved, fovy = model.geom_group.copy(), float(model.vis.global_.fovy)
    saved_rgba = model.geom_rgba.copy()
    for o in scene.obstacles:
        if not scene.blocks(o):  # translucent, so what lies under a deck shows
            g = ids[o.name]
            mat = int(model.geom_matid[g])
            base = model.mat_rgba[mat] if mat >= 0 else model.geom_rgba[g]
            model.geom_rgba[g] = (*base[:3], PASSED_ALPHA)
    flags = (mujoco.mjtRndFlag.mjRND_SHADOW, mujoco.mjtRndFlag.mjRND_REFLECTION)
    saved_flags = [int(r.scene.flags[f]) for f in flags]
    cw, ch = round(w / metres_per_px), round(h / metres_per_px)
    c0, r0 = (width - cw) // 2, (height - ch) // 2
    out = []
    model.vis.global_.fovy = metres_per_px * height  # orthographic: vertical extent in metres
    try:
        for level in range(scene.max_level + 1):
            model.geom_group[:] = saved
            for o in scene.obstacles:
                if not o.exists_at(level):
                    model.geom_group[ids[o.name]] = HIDDEN_GROUP
            r.update_scene(data, cam, opt)
            _fix_vertical_extent(r.scene, metres_per_px * height)
            for flag in flags:
                r.scene.flags[flag] = 0  # meaningless from straight above, and slow
            image = r.render()[r0 : r0 + ch, c0 : c0 + cw].copy()
            half_w, half_h = 0.5 * cw * metres_per_px, 0.5 * ch * metres_per_px
            extent = (
                centre[0] - half_w,
                centre[0] + half_w,
                centre[1] - half_h,
                centre[1] + half_h,
            )
            out.append((image, extent))
    finally:
        model.geom_group[:] = saved
        model.geom_rgba[:] = saved_rgba
        model.vis.global_.fovy = fovy
        for flag, value in zip(flags, saved_flags, strict=True):
            r.scene.flags[flag] = value
    return out


def top_down_images(scene: Scene) -> list[tuple[np.ndarray, tuple[float, float, float, float]]]:
    """Top-down image of ``scene`` at each ladder level (only that level's obstacles), north
    up, with its extent ``(xmin, xmax, ymin, ymax)`` in metres."""
    model, quad = _scene_model(scene)
    width, height = IMAGE_SIZE
    with offscreen_renderer(model, height, width) as r:
        return _top_down(scene, model, quad.data, r)


def _perspective(scene: Scene, data: mujoco.MjData, r: mujoco.Renderer) -> np.ndarray:
    """From behind and above the vehicle at the start, looking toward the arena's centre."""
    centre, w, h = _view(scene)
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    to_centre = centre - scene.start
    azimuth = float(np.degrees(np.arctan2(to_centre[1], to_centre[0])))
    span = max(w, h)
    ahead = 0.2 * span / max(float(np.hypot(*to_centre)), 1e-9)
    cam.lookat[:] = (*(scene.start + ahead * to_centre), 0.5 * scene.altitude)
    cam.distance = 0.45 * span
    cam.azimuth, cam.elevation = azimuth, -25.0
    r.update_scene(data, cam)
    return r.render().copy()


def passed_cells(scene: Scene, level: int) -> np.ndarray:
    """Cells of the native grid at ``level`` that are free but lie under (or over) a static
    obstacle the vehicle flies over or under: the footprints of the obstacles that exist there
    and miss the flight band, less the blocked cells."""
    grid = scene.occupancy(scene.cell_size, level)
    centres = grid.centres()
    covered = np.zeros(grid.n_cells, dtype=bool)
    for o in scene.obstacles_at(level):
        if not o.moving and not scene.blocks(o):
            covered |= o.overlaps(centres, grid.cell_size)
    return covered.reshape(grid.shape) & ~grid.blocked


def _overlay(ax, scene: Scene, level: int, image: np.ndarray, extent) -> None:
    grid = scene.occupancy(scene.cell_size, level)
    outside = type(grid).empty(scene.bounds, grid.cell_size).blocked
    ax.imshow(image, extent=extent, origin="upper", interpolation="lanczos")
    c = grid.cell_size
    nx, ny = grid.shape
    x0, y0 = grid.origin
    for i in range(nx + 1):
        ax.plot([x0 + i * c] * 2, [y0, y0 + ny * c], color="w", lw=0.4, alpha=0.5)
    for j in range(ny + 1):
        ax.plot([x0, x0 + nx * c], [y0 + j * c] * 2, color="w", lw=0.4, alpha=0.5)
    cells = np.argwhere(grid.blocked & ~outside)
    for ix, iy in cells:
        ax.add_patch(
            Rectangle(
                (x0 + ix * c, y0 + iy * c),
                c,
                c,
                facecolor=(0.9, 0.1, 0.1, 0.15),
                edgecolor=(0.85, 0.0, 0.0, 0.9),
                hatch="//",
                lw=0.6,
            )
        )
    passed = np.argwhere(passed_cells(scene, level))
    for ix, iy in passed:
        ax.add_patch(
            Rectangle(
                (x0 + ix * c, y0 + iy * c),
                c,
                c,
                facecolor=(1.0, 1.0, 1.0, 0.08),
                edgecolor=(1.0, 1.0, 1.0, 0.7),
                hatch="\\\\",
                lw=0.4,
            )
        )
    for xy, label, colour in ((scene.start, "S", "#2ecc40"), (scene.goal, "G", "#ffdc00")):
        ax.plot(*xy, "o", ms=11, mfc=colour, mec="k")
        ax.annotate(label, xy, ha="center", va="center", fontsize=7, weight="bold")
    ax.set_xlim(extent[0], extent[1])
    ax.set_ylim(extent[2], extent[3])
    ax.set_aspect("equal")
    ax.set_xlabel("x (m, east)")
    ax.set_ylabel("y (m, north)")
    n_obst = len(scene.obstacles_at(level))
    title = f"level {level}: {n_obst} obstacles, {len(cells)} blocked cells"
    if len(passed):
        title += f", {len(passed)} flown over or under"
    ax.set_title(title)


def render_scene(path: str | Path, out_dir: str | Path) -> list[Path]:
    """Write ``<scene>_levels.png`` (top-down, one panel per ladder level, occupancy drawn) and
    ``<scene>_perspective.png`` (vehicle at the start) into ``out_dir``; return their paths.

    Raises SceneError for a bad scene and RenderError when offscreen rendering is impossible.
    """
    scene = load_scene(path)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    stem = Path(scene.path).stem
    model, quad = _scene_model(scene)
    width, height = IMAGE_SIZE
    with offscreen_renderer(model, height, width) as r:
        tops = _top_down(scene, model, quad.data, r)
        persp = _perspective(scene, quad.data, r)
    fig, axes = plt.subplots(1, len(tops), figsize=(6.2 * len(tops), 6.4), squeeze=False)
    for level, (ax, (image, extent)) in enumerate(zip(axes[0], tops, strict=True)):
        _overlay(ax, scene, level, image, extent)
    legend = "(hatched: blocked)"
    if any(not scene.blocks(o) for o in scene.obstacles):
        legend = "\n(hatched red: blocked; hatched light: flown over or under)"
    fig.suptitle(f"{stem}: occupancy of each ladder level {legend}")
    fig.tight_layout()
    paths = [out / f"{stem}_levels.png", out / f"{stem}_perspective.png"]
    fig.savefig(paths[0], dpi=110)
    plt.close(fig)
    plt.imsave(paths[1], persp)
    return paths
