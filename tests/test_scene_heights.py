"""Obstacles with height: an obstacle blocks only where it meets the flight band, on every rung."""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
import pytest
from test_scene import blocked_cells, make_scene, obstacle, rot, write_scene

from mfrl.config import SCENES_DIR
from mfrl.errors import SceneError
from mfrl.rungs.grid import GridRung
from mfrl.rungs.moves import obstacle_ahead
from mfrl.scene_check import check_scene
from mfrl.world.scene import CLEARANCE, load_scene
from mfrl.world.scene.footprint import vertical_extent

BRIDGE = SCENES_DIR / "bridge.xml"
EAST = 2  # mfrl.core.MOVES[2] == (1, 0)


# --- vertical extents --------------------------------------------------------------------------
def _surface(kind: str, size: np.ndarray) -> np.ndarray:
    """Dense points on the surface of a geom in its own frame (the extremes along any axis)."""
    u = np.linspace(0.0, 2.0 * np.pi, 181)
    v = np.linspace(0.0, np.pi, 91)
    uu, vv = np.meshgrid(u, v)
    sphere = np.stack([np.sin(vv) * np.cos(uu), np.sin(vv) * np.sin(uu), np.cos(vv)], -1)
    sphere = sphere.reshape(-1, 3)
    if kind == "box":
        return np.array(list(itertools.product((-1, 1), repeat=3))) * size
    if kind == "sphere":
        return sphere * size[0]
    if kind == "ellipsoid":
        return sphere * size
    if kind == "capsule":
        return np.vstack([sphere * size[0] + np.array([0, 0, s * size[1]]) for s in (-1, 1)])
    circle = np.stack([np.cos(u), np.sin(u), np.zeros_like(u)], -1) * size[0]
    return np.vstack([circle + np.array([0, 0, s * size[1]]) for s in (-1, 1)])  # cylinder rims


@pytest.mark.parametrize("kind", ["box", "sphere", "ellipsoid", "capsule", "cylinder"])
def test_vertical_extent_is_the_shapes_support_along_z(kind):
    rng = np.random.default_rng(3)
    for _ in range(20):
        size = rng.uniform(0.1, 1.5, 3)
        R = rot(*rng.uniform(-math.pi, math.pi, 3))
        pos = rng.uniform(-2, 2, 3)
        z = (_surface(kind, size) @ R.T + pos)[:, 2]
        bottom, top = vertical_extent(kind, pos, R, size)
        assert bottom <= z.min() + 1e-9 and top >= z.max() - 1e-9  # never smaller
        assert bottom == pytest.approx(z.min(), abs=2e-3)  # and tight (sampling resolution)
        assert top == pytest.approx(z.max(), abs=2e-3)


def test_an_obstacle_passes_the_band_over_or_under_or_blocks():
    band = (0.5, 1.5)
    assert obstacle("box", (0.5, 0.5, 0.2), pos=(0, 0, 0.2)).passes(band) == "over"  # 0..0.4
    assert obstacle("box", (0.5, 0.5, 0.25), pos=(0, 0, 0.25)).passes(band) == "over"  # touches
    assert obstacle("box", (0.5, 0.5, 0.1), pos=(0, 0, 1.6)).passes(band) == "under"  # 1.5..1.7
    assert obstacle("box", (0.5, 0.5, 0.1), pos=(0, 0, 1.58)).passes(band) is None  # 1.48..
    assert obstacle("box", (0.5, 0.5, 1.0)).passes(band) is None  # 0..2: full height
    assert obstacle("box", (0.5, 0.5, 0.05), pos=(0, 0, 1.0)).passes(band) is None  # a shelf
    lying = rot(pitch=math.pi / 2)  # a pipe along x, 0.2 thick, its axis at 1.8 m
    assert obstacle("cylinder", (0.2, 2.0), pos=(0, 0, 1.8), R=lying).passes(band) == "under"


# --- the grid ----------------------------------------------------------------------------------
def test_the_bridge_scene_flies_under_the_deck_and_over_the_low_wall():
    scene = load_scene(BRIDGE)
    assert scene.band == (0.5, 1.5) and scene.clearance == CLEARANCE == 0.5
    ways = {o.name: o.passes(scene.band) for o in scene.obstacles}
    assert ways == {"bank_north": None, "bank_south": None, "deck": "under", "low_wall": "over"}
    grid = scene.occupancy()
    corridor = {(x, 0) for x in range(-7, 8)}
    assert not corridor & blocked_cells(grid)  # the deck and the low wall block nothing
    assert {(x, y) for x in range(-3, 4) for y in (1, 2, 3, 4, -1, -2, -3, -4)} == blocked_cells(
        grid
    )
    start, goal = grid.cell_of(scene.start), grid.cell_of(scene.goal)
    assert grid.shortest_path_steps(start, goal) == 14


def test_a_grid_rung_flies_the_corridor():
    scene = load_scene(BRIDGE)
    rung = GridRung(scene, noise=0.0, seed=0)
    for _ in range(14):
        t = rung.step(EAST)
        assert not t.info["blocked"]
    assert t.done and tuple(rung.position) == (7.0, 0.0)


def _bridge_with(tmp_path: Path, old: str, new: str) -> Path:
    text = BRIDGE.read_text()
    assert old in text
    path = tmp_path / "bridge.xml"
    path.write_text(text.replace(old, new))
    return path


def test_a_wider_band_meets_the_deck_and_closes_the_corridor(tmp_path):
    """With the vehicle flying higher the deck meets the band: the corridor is shut and the goal
    cut off, and the error names the deck."""
    path = _bridge_with(
        tmp_path, '"mfrl:altitude" data="1.0"', '"mfrl:altitude" data="1.2"'
    )  # band 0.7 .. 1.7
    with pytest.raises(SceneError) as info:
        load_scene(path)
    assert "is unreachable" in str(info.value) and "'deck' (level 0)" in str(info.value)
    path = _bridge_with(tmp_path, '"mfrl:clearance" data="0.5"', '"mfrl:clearance" data="0.7"')
    with pytest.raises(SceneError, match=r"unreachable .* cut off by 'low_wall' \(level 0\)"):
        load_scene(path)  # band 0.3 .. 1.7: the low wall fences the start in


def test_the_check_report_names_what_is_flown_over_and_under():
    report = check_scene(BRIDGE)
    assert "band        0.5 .. 1.5 m (altitude +- clearance 0.5 m)" in report
    assert "1 flown under (above the band): deck" in report
    assert "1 flown over (below it): low_wall" in report
    assert "goal reachable in 14 moves" in report
    assert "flown" not in check_scene(SCENES_DIR / "four_walls.xml")


def test_start_and_goal_may_lie_under_a_deck(tmp_path):
    deck = '\n    <geom name="roof" class="obstacle" pos="-3 -3 2.5" size="0.5 0.5 0.1"/>'
    scene = load_scene(write_scene(tmp_path, deck))
    assert scene.obstacles[0].passes(scene.band) == "under"
    assert not scene.occupancy().blocked[0, 0]


@pytest.mark.parametrize(
    ("data", "message"),
    [("0", "must be positive"), ("-1", "must be positive"), ("0.5 1", r"needs 1 value\(s\)")],
)
def test_a_bad_clearance_is_one_error(tmp_path, data, message):
    custom = (
        '\n    <numeric name="mfrl:arena" data="-3.5 -3.5 3.5 3.5"/>'
        f'\n    <numeric name="mfrl:clearance" data="{data}"/>'
    )
    path = write_scene(tmp_path, custom=custom)
    with pytest.raises(SceneError, match=message) as info:
        load_scene(path)
    assert '<numeric name="mfrl:clearance">' in str(info.value)


def test_a_scene_built_in_code_has_the_default_band():
    scene = make_scene(obstacle("box", (0.5, 0.5, 0.1), pos=(0, 0, 2.0)))
    assert scene.band == (0.5, 1.5) and not scene.occupancy().blocked.any()


# --- the safety layer --------------------------------------------------------------------------
def test_the_safety_layer_ignores_returns_outside_the_band():
    here, target, east, band = (0.0, 0.0), (1.0, 0.0), (1.0, 0.0), (0.5, 1.5)
    up = (math.cos(0.5), 0.0, math.sin(0.5))  # tilted 29 degrees up (braking)
    down = (math.cos(0.5), 0.0, -math.sin(0.5))
    # 0.9 m out the beam reaches 1.0 + 0.43 m (in the band) up, 0.57 m (in it) down
    assert obstacle_ahead(0.9, up, 1.0, here, target, east, 0.35, band)
    assert obstacle_ahead(0.9, down, 1.0, here, target, east, 0.35, band)
    # 1.2 m out: 1.58 m (a deck's underside) and 0.42 m (a low wall's top), outside the band
    assert not obstacle_ahead(1.2, up, 1.0, here, target, east, 0.35, band)
    assert not obstacle_ahead(1.2, down, 1.0, here, target, east, 0.35, band)
    assert obstacle_ahead(1.2, up, 1.0, here, target, east, 0.35)  # without a band: seen
    assert obstacle_ahead(1.2, down, 1.0, here, target, east, 0.35)


# --- the MuJoCo rungs fly it -------------------------------------------------------------------
@pytest.mark.parametrize("rung", ["mujoco", "mujoco-wind"])
def test_the_quadrotor_flies_over_the_low_wall_and_under_the_deck(rung):
    """A real roll-out: 14 moves east from the start, over the low wall, along the corridor under
    the deck, to the goal, none blocked and no contact; the vehicle stays below the deck."""
    from mfrl.rungs.mujoco import MujocoRung, MujocoWindRung

    scene = load_scene(BRIDGE)
    deck = next(o for o in scene.obstacles if o.name == "deck")
    cls = MujocoRung if rung == "mujoco" else MujocoWindRung
    r = cls(scene, level=0, seed=0)
    track = []
    step = r.quad.step

    def recorded(u, n):
        step(u, n)
        track.append(r.quad.position)

    r.quad.step = recorded
    for k in range(14):
        t = r.step(EAST)
        assert not t.info["blocked"] and not t.info["crashed"], (k, t.info["blocked_by"])
    assert t.done and r.grid.cell_of(r.position) == r.grid.cell_of(scene.goal)
    xyz = np.array(track)
    under = np.abs(xyz[:, 0]) < 1.0
    assert under.sum() > 100  # it spent time under the deck ...
    assert xyz[under, 2].max() < deck.heights[0] - 0.3  # ... well below it
    assert np.abs(xyz[under, 1]).max() < 0.2  # in the corridor


def test_without_the_band_the_safety_layer_refuses_the_low_wall():
    """Why the band is in the safety layer: the forward beam of a vehicle pitched into a move
    reaches the low wall's top, and a layer that counted that return would stop the move."""
    from mfrl.rungs.mujoco import MujocoRung

    r = MujocoRung(load_scene(BRIDGE), level=0, seed=0)
    r._band = None  # the layer as it would be without the band
    r.reset(position=np.array([-7.0, 0.0]))
    blocked = [r.step(EAST).info["blocked_by"] for _ in range(3)]
    assert "safety" in blocked
