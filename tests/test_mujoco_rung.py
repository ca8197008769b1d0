"""The MuJoCo rung: composition by level, grid moves, safety layer, crashes, rangefinders."""

from __future__ import annotations

import numpy as np
import pytest

from mfrl.config import SCENES_DIR, Config, RungConfig
from mfrl.core import ACTION_NAMES
from mfrl.ladder import Ladder, auto_dt, make_rung
from mfrl.rungs.grid import GridRung
from mfrl.rungs.mujoco import MujocoRung, default_dt
from mfrl.world.compose import compose
from mfrl.world.scene import Scene, load_scene

N, S, E, W = (ACTION_NAMES.index(a) for a in "NSEW")
SIGMA = 0.025  # the rung's default rangefinder noise


@pytest.fixture(scope="module")
def scene() -> Scene:
    return load_scene(SCENES_DIR / "four_walls.xml")


@pytest.fixture(scope="module")
def rung(scene: Scene) -> MujocoRung:
    return MujocoRung(scene, level=1, seed=0)


def geom_names(model) -> set[str]:
    return {model.geom(i).name for i in range(model.ngeom)}


def test_composition_keeps_only_the_levels_obstacles(scene: Scene) -> None:
    low, high = compose(scene, 0), compose(scene, 1)
    assert {"wall_A", "wall_B"} <= geom_names(low)
    assert not {"wall_C", "wall_D"} & geom_names(low)
    assert {"wall_A", "wall_B", "wall_C", "wall_D"} <= geom_names(high)
    assert "uav/hub_collision" in geom_names(high)
    assert high.opt.timestep == pytest.approx(0.002)


def test_composition_names_unnamed_obstacles_as_the_scene_does(tmp_path) -> None:
    text = (SCENES_DIR / "four_walls.xml").read_text().replace('name="wall_C" ', "")
    path = tmp_path / "unnamed.xml"
    path.write_text(text)
    scene = load_scene(path)
    (label,) = (o.name for o in scene.obstacles if o.name.startswith("geom #"))
    assert label not in geom_names(compose(scene, 0))
    model = compose(scene, 1)
    assert model.geom(label).size == pytest.approx([0.5, 3.5, 1.0])


def test_defaults(rung: MujocoRung) -> None:
    assert rung.dt == pytest.approx(2.0) == default_dt(1.0)
    assert rung.safety_distance == pytest.approx(0.35)
    assert rung.can_teleport
    assert auto_dt("mujoco", 2.0, 1.0) == pytest.approx(4.0)
    assert auto_dt("grid", 2.0, 1.0) == pytest.approx(2.0)


def test_one_cell_move_lands_in_the_target_cell(rung: MujocoRung) -> None:
    assert rung.reset(position=np.array([0.2, -4.9])) == pytest.approx([0.0, -5.0])
    for action, target in ((E, (1.0, -5.0)), (N, (1.0, -4.0)), (W, (0.0, -4.0)), (S, (0.0, -5.0))):
        tr = rung.step(action)
        assert not tr.done and not tr.info["blocked"] and not tr.info["crashed"]
        assert tr.reward == rung.scene.rewards.step
        assert rung.grid.cell_of(tr.next_state) == rung.grid.cell_of(target)
        assert np.linalg.norm(tr.next_state - target) < 0.1
        assert tr.info["ranges"].shape == (9,)
        assert np.array_equal(tr.next_state, rung.position)  # observed, not snapped
    assert not np.array_equal(tr.next_state, rung.grid.snap(tr.next_state))


def test_safety_layer_blocks_a_wall_the_level0_grid_cannot_see(scene: Scene, rung: MujocoRung):
    # wall_C (level 1) fills cell (-7, 2); from (-8, 2) moving east runs into it.
    grid = GridRung(scene, level=0, noise=0.0)
    grid.reset(position=np.array([-8.0, 2.0]))
    assert not grid.step(E).info["blocked"]

    start = rung.reset(position=np.array([-8.0, 2.0]))
    tr = rung.step(E)
    assert tr.info["blocked"] and tr.info["blocked_by"] == "safety"
    assert not tr.info["crashed"] and not tr.done
    assert tr.reward == scene.rewards.collision
    assert np.linalg.norm(tr.next_state - start) < 0.1  # held its cell
    # A move that ends next to the wall is not blocked: the target keeps 0.5 m of clearance.
    rung.reset(position=np.array([-9.0, 2.0]))
    tr = rung.step(E)
    assert not tr.info["blocked"]
    assert rung.grid.cell_of(tr.next_state) == rung.grid.cell_of((-8.0, 2.0))


def test_crash_without_the_safety_layer_ends_the_episode(scene: Scene) -> None:
    r = MujocoRung(scene, level=1, safety_distance=0.0, seed=0)
    r.reset(position=np.array([-8.0, 2.0]))
    tr = r.step(E)
    assert tr.done and tr.info["crashed"] and not tr.info["blocked"]
    assert tr.reward == scene.rewards.collision
    assert r.quad.model.geom(r.quad.crash_geom).name == "wall_C"
    assert r.step(N).done  # stays crashed until reset
    r.reset()
    assert not r.quad.crashed()
    assert not r.step(E).done


def test_arena_edge_blocks_and_goal_ends(rung: MujocoRung) -> None:
    rung.reset()
    tr = rung.step(W)
    assert tr.info["blocked_by"] == "arena" and tr.reward == rung.scene.rewards.collision
    assert np.linalg.norm(tr.next_state - rung.scene.start) < 0.05
    rung.reset(position=np.array([9.0, 10.0]))
    tr = rung.step(E)
    assert tr.done and tr.reward == rung.scene.rewards.goal and not tr.info["crashed"]


def _ray_box(origin: np.ndarray, d: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> float:
    """Distance along unit ``d`` from ``origin`` to the axis-aligned box, inf if missed."""
    with np.errstate(divide="ignore", invalid="ignore"):
        t1, t2 = (lo - origin) / d, (hi - origin) / d
    tmin = np.nanmax(np.minimum(t1, t2))
    tmax = np.nanmin(np.maximum(t1, t2))
    return tmin if tmax >= tmin >= 0 else np.inf


def expected_ranges(scene: Scene, level: int, xy: np.ndarray, altitude: float) -> np.ndarray:
    origin = np.array([xy[0], xy[1], altitude + 0.03])  # the beam sites, 3 cm above the centre
    out = []
    for k in range(8):
        a = np.radians(45.0 * k)
        d = np.array([np.cos(a), np.sin(a), 0.0])
        hits = [
            _ray_box(origin, d, o.pos - o.size, o.pos + o.size) for o in scene.obstacles_at(level)
        ]
        out.append(min(min(hits), 6.0))
    out.append(altitude - 0.03)  # the down beam, from 3 cm below the centre, to the floor
    return np.array(out)


@pytest.mark.parametrize("level", [0, 1])
def test_rangefinders_match_the_scene_geometry(scene: Scene, rung: MujocoRung, level: int):
    r = rung if level == 1 else MujocoRung(scene, level=0, seed=1)
    for xy in ([-8.0, 2.0], [-6.0, 1.0], [0.0, 3.0], [-9.0, 5.0]):
        r.reset(position=np.array(xy))
        ranges = r.quad.ranges()
        expect = expected_ranges(scene, level, np.array(xy), scene.altitude)
        assert ranges == pytest.approx(expect, abs=5 * SIGMA), (level, xy)
    if level == 0:  # wall_C does not exist at level 0: the east beam at (-8, 2) sees nothing
        r.reset(position=np.array([-8.0, 2.0]))
        assert r.quad.ranges()[0] == pytest.approx(6.0)


def test_equal_seeds_give_equal_trajectories(scene: Scene) -> None:
    def run(seed: int) -> list[np.ndarray]:
        r = MujocoRung(scene, level=1, seed=seed)
        r.reset(position=np.array([0.0, 0.0]))
        out = []
        for a in (E, N, N, W):
            tr = r.step(a)
            out += [tr.next_state, tr.info["ranges"]]
        return out

    a, b, c = run(3), run(3), run(4)
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    assert not all(np.array_equal(x, y) for x, y in zip(a, c, strict=True))  # range noise


def test_ladder_builds_mujoco_rungs_from_the_config(scene: Scene) -> None:
    cfg = Config(
        ladder=["grid", "mujoco"],
        rungs=[RungConfig(), RungConfig(level=1, dt=2.0, safety_distance=0.3, range_noise=0.0)],
    )
    ladder = Ladder.build(cfg, scene)
    top = ladder.top
    assert isinstance(top, MujocoRung) and top.name == "mujoco"
    assert (top.level, top.dt, top.safety_distance, top.quad.range_noise) == (1, 2.0, 0.3, 0.0)
    assert top.cost == pytest.approx(10.0)
    r = make_rung("mujoco", scene, RungConfig(), 0)  # unresolved: every auto default
    assert (r.level, r.dt, r.safety_distance) == (0, 2.0, 0.35)
