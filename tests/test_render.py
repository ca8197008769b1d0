"""Offscreen scene rendering (needs an OpenGL library: OSMesa without a display)."""

from __future__ import annotations

import matplotlib.image as mpimg
import numpy as np
import pytest

from mfrl.config import SCENES_DIR
from mfrl.render import render_scene, rendering_unavailable, top_down_images
from mfrl.world.scene import load_scene

MISSING = rendering_unavailable()
pytestmark = pytest.mark.skipif(MISSING is not None, reason=f"no offscreen GL: {MISSING}")

PNG = b"\x89PNG\r\n\x1a\n"


def test_render_scene_writes_non_empty_pngs(tmp_path) -> None:
    paths = render_scene(SCENES_DIR / "four_walls.xml", tmp_path / "out")
    assert [p.name for p in paths] == ["four_walls_levels.png", "four_walls_perspective.png"]
    for p in paths:
        assert p.read_bytes()[:8] == PNG
        image = mpimg.imread(p)
        assert image.ndim == 3 and min(image.shape[:2]) > 100
        assert image[..., :3].std() > 0.05  # a picture, not a blank


def test_top_down_view_shows_only_the_levels_walls() -> None:
    scene = load_scene(SCENES_DIR / "four_walls.xml")
    (low, extent), (high, _) = top_down_images(scene)
    x0, x1, y0, y1 = extent

    def pixel(x: float, y: float) -> np.ndarray:
        h, w = low.shape[:2]
        return (int((y1 - y) / (y1 - y0) * h), int((x - x0) / (x1 - x0) * w))

    def redness(img: np.ndarray, xy) -> float:
        r, g, b = img[pixel(*xy)].astype(float)
        return r - 0.5 * (g + b)

    wall_c = (-7.0, 3.0)  # level 1, brick red: absent at level 0
    assert redness(high, wall_c) > 60 and redness(low, wall_c) < 0
    wall_b = (1.0, 4.0)  # level 0, sandstone: in both
    assert np.abs(low[pixel(*wall_b)].astype(int) - high[pixel(*wall_b)]).max() < 10
    assert redness(low, wall_b) > 0  # warm sand, not the blue floor


def test_env_renders_rgb_frames() -> None:
    from mfrl.envs import QuadrotorEnv

    env = QuadrotorEnv(render_mode="rgb_array", render_size=(120, 160))
    env.reset(seed=0)
    frame = env.render()
    env.close()
    assert frame.shape == (120, 160, 3) and frame.dtype == np.uint8 and frame.std() > 1


def test_top_down_view_shows_ghosts_only_below_the_top_level(tmp_path) -> None:
    """A ``walls`` scene: the pale-blue ghost is in the level-0 panel and gone at level 1."""
    from mfrl.world_gen.generate import generate, save

    path = tmp_path / "walls.xml"
    save(generate("maze", 1, (11, 11), "walls"), path)
    scene = load_scene(path)
    ghost = next(o for o in scene.obstacles if o.name == "ghost_1")
    (low, extent), (high, _) = top_down_images(scene)
    x0, x1, y0, y1 = extent
    h, w = low.shape[:2]
    row = int((y1 - ghost.pos[1]) / (y1 - y0) * h)
    col = int((ghost.pos[0] - x0) / (x1 - x0) * w)
    r, _, b = low[row, col].astype(float)
    assert b > r + 40 and b > 150  # blue
    assert np.abs(high[row, col].astype(int) - low[row, col]).max() > 40  # the floor instead


def test_obstacles_flown_over_or_under_are_drawn_apart(tmp_path) -> None:
    """The bridge: the deck and the low wall are translucent in the top-down view (the corridor
    shows through the deck), and their free cells are the panel's lighter hatching."""
    from mfrl.render import passed_cells

    scene = load_scene(SCENES_DIR / "bridge.xml")
    passed = {tuple(c) for c in np.argwhere(passed_cells(scene, 0))}
    grid = scene.occupancy()
    low_wall = {grid.cell_of((-5.0, y)) for y in range(-4, 5)}
    under_deck = {grid.cell_of((x, 0.0)) for x in (-1.0, 0.0, 1.0)}
    assert passed == low_wall | under_deck
    assert not passed_cells(load_scene(SCENES_DIR / "four_walls.xml"), 1).any()
    ((image, extent),) = top_down_images(scene)
    x0, x1, y0, y1 = extent
    h, w = image.shape[:2]

    def brightness(x: float, y: float) -> float:
        return float(image[int((y1 - y) / (y1 - y0) * h), int((x - x0) / (x1 - x0) * w)].mean())

    floor, deck = brightness(-2.0, 0.0), brightness(0.0, 0.0)  # same checker colour
    assert floor + 30 < deck < 220  # the floor through a translucent deck, not a white slab
    paths = render_scene(SCENES_DIR / "bridge.xml", tmp_path)
    assert all(p.read_bytes()[:8] == PNG for p in paths)
