"""The 2-D obstacle-avoidance simulator: ray casting, readings, collisions, moving obstacles."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mfrl.gpq.config import SensorConfig, TaskConfig, WorldConfig
from mfrl.gpq.sim2d import Sim2D, World, cast_rays, clearance, random_world, world_from_scene
from mfrl.gpq.skill import discretise, normalise, reward_of
from mfrl.world.scene import load_scene


def world(circles=(), boxes=(), moving=(), half=5.0) -> World:
    """A world on [-half, half]^2; ``moving``: (centre, radius, velocity) bouncing circles."""
    c = np.array([c for c, _ in circles], dtype=float).reshape(-1, 2)
    r = np.array([r for _, r in circles], dtype=float)
    mc = np.array([m[0] for m in moving], dtype=float).reshape(-1, 2)
    k = len(moving)
    return World(
        bounds=(-half, -half, half, half),
        static_centres=c,
        static_radii=r,
        boxes=np.array(boxes, dtype=float).reshape(-1, 4, 2),
        moving_centres=mc,
        moving_radii=np.array([m[1] for m in moving], dtype=float),
        velocities=np.array([m[2] for m in moving], dtype=float).reshape(-1, 2),
        origins=mc.copy(),
        amplitudes=np.zeros((k, 2)),
        omegas=np.zeros(k),
        phases=np.zeros(k),
    )


def unit(deg: float) -> np.ndarray:
    return np.array([[math.cos(math.radians(deg)), math.sin(math.radians(deg))]])


NO_SEGS = np.zeros((0, 2, 2))


# --- ray casting -------------------------------------------------------------------------------
def test_ray_circle_distances():
    c, r = np.array([[5.0, 0.0], [3.0, 0.5]]), np.array([1.0, 1.0])
    d = cast_rays(np.zeros(2), np.vstack([unit(0), unit(90), unit(180)]), c, r, NO_SEGS, 6.0)
    # Ahead: the nearer circle's entry at x = 3 - sqrt(1 - 0.5^2); up and behind: nothing.
    assert d == pytest.approx([3 - math.sqrt(0.75), 6.0, 6.0])


def test_ray_segment_distances():
    seg = np.array([[[2.0, -1.0], [2.0, 3.0]], [[-1.0, 1.0], [1.0, 1.0]]])
    dirs = np.vstack([unit(0), unit(45), unit(90), unit(-90), unit(180)])
    d = cast_rays(np.zeros(2), dirs, np.zeros((0, 2)), np.zeros(0), seg, 6.0)
    # x = 2 wall at 2 and at 2 sqrt(2) along 45 deg; y = 1 segment at 1 straight up.
    assert d == pytest.approx([2.0, 1.0 * math.sqrt(2), 1.0, 6.0, 6.0])
    # A ray parallel to a segment misses it; one ending short of it reads the range.
    par = np.array([[[1.0, 0.0], [3.0, 0.0]]])
    assert cast_rays(np.array([0.0, 0.5]), unit(0), np.zeros((0, 2)), np.zeros(0), par, 6) == 6
    assert cast_rays(np.zeros(2), unit(0), np.zeros((0, 2)), np.zeros(0), seg, 1.5) == 1.5


def test_ray_from_inside_a_circle_reads_zero():
    d = cast_rays(np.zeros(2), unit(30), np.array([[0.2, 0.0]]), np.array([1.0]), NO_SEGS, 6)
    assert d == pytest.approx([0.0])


def test_random_rays_match_brute_force_marching():
    rng = np.random.default_rng(3)
    w = random_world(WorldConfig(n_static=6, n_boxes=3, n_moving=3), rng)
    for _ in range(20):
        o = rng.uniform(-7, 7, 2)
        if clearance(o[None], w)[0] <= 0:
            continue
        dirs = unit(float(rng.uniform(0, 360)))
        d = cast_rays(o, dirs, w.centres, w.radii, w.segments, 6.0)[0]
        ts = np.linspace(0, 6, 6001)
        pts = o + ts[:, None] * dirs[0]
        touch = clearance(pts, w) < 1e-3  # 1 mm steps: a crossed wall comes within 0.5 mm
        marched = ts[np.argmax(touch)] if touch.any() else 6.0
        assert d == pytest.approx(marched, abs=3e-3)


# --- readings and rewards ----------------------------------------------------------------------
def test_discretise_and_normalise():
    s = SensorConfig(range_max=6.0, levels=20)
    d = np.array([0.0, 0.29, 0.3, 2.999, 5.99, 6.0, 9.0])
    assert discretise(d, s).tolist() == [0, 0, 1, 9, 19, 19, 19]
    assert normalise(np.array([0.0, 19.0]), s).tolist() == [0.0, 1.0]
    c = SensorConfig(range_max=6.0, levels=0)
    assert discretise(np.array([2.5, 7.0]), c).tolist() == [2.5, 6.0]
    assert normalise(np.array([3.0]), c).tolist() == [0.5]


def test_reward_is_penalty_or_mean_normalised_reading():
    task = TaskConfig(crash_penalty=-500.0, reward_scale=2.0)
    assert reward_of(np.array([19, 19, 19, 0, 0]), True, task) == -500.0
    assert reward_of(np.array([19, 19, 19, 0, 0]), False, task) == pytest.approx(2.0 * 3 / 5)


def test_sim_readings_against_hand_computed_distances():
    task = TaskConfig()  # beams 90, 45, 0, -45, -90 degrees; 6 m; 20 levels
    sim = Sim2D(task, world(circles=[((3.0, 0.0), 1.0)]), seed=0)
    r = sim.place((0.0, 0.0), 0.0)
    d = sim.distances()
    # Left: wall y = 5; 45 deg: walls beyond 5 sqrt 2 > 6 and the circle missed (2.12 > 1);
    # ahead: circle at 2; -45: nothing; right: wall y = -5.
    assert d == pytest.approx([5.0, 6.0, 2.0, 6.0, 5.0])
    assert r.tolist() == [16, 19, 6, 19, 16]
    # Heading north: ahead is the wall at 5, right (east) the circle at 2.
    sim.place((0.0, 0.0), math.pi / 2)
    assert sim.distances()[[2, 4]] == pytest.approx([5.0, 2.0])


def test_driving_into_a_wall_crashes_and_respawns():
    task = TaskConfig(speed=1.0, action_dt=0.5, robot_radius=0.35)
    sim = Sim2D(task, world(), world_cfg=WorldConfig(substeps=5, clearance=1.0), seed=0)
    sim.place((3.5, 0.0), 0.0)
    t1, t2 = sim.step(2), sim.step(2)  # keep heading: x 4.0, then 4.5 (clearance 0.5 > 0.35)
    assert not t1.done and not t2.done
    assert t2.info["position"] == pytest.approx([4.5, 0.0])
    t3 = sim.step(2)  # reaches 4.7 in its second substep: the disc touches the wall at x = 5
    assert t3.done and t3.reward == task.crash_penalty and t3.info["crashed"]
    assert t3.info["position"] == pytest.approx([4.7, 0.0])
    assert sim.world.clearance(sim.position) >= 1.0  # respawned with free space
    assert sim.crashes == 1


def test_turns_change_heading_by_turn_deg():
    task = TaskConfig(turn_deg=30.0)
    sim = Sim2D(task, world(half=50.0), seed=0)
    sim.place((0.0, 0.0), 0.0)
    sim.step(0)
    assert sim.heading == pytest.approx(math.radians(30))
    sim.step(1)
    sim.step(1)
    assert sim.heading == pytest.approx(math.radians(-30))


def test_collision_with_circle_and_box():
    task = TaskConfig(robot_radius=0.35)
    box = [[[1.0, -1.0], [2.0, -1.0], [2.0, 1.0], [1.0, 1.0]]]
    sim = Sim2D(task, world(circles=[((-2.0, 0.0), 0.5)], boxes=box), seed=0)
    for pos, hit in [((-1.2, 0.0), True), ((-1.1, 0.0), False), ((0.7, 0.0), True),
                     ((0.6, 0.0), False), ((1.5, 0.0), True)]:  # fmt: skip
        sim.place(pos, 0.0)
        assert sim.collides() is hit, pos


def test_moving_obstacles_bounce_and_stay_in_the_arena():
    w = world(circles=[((0.0, 0.0), 1.0)], moving=[((3.0, 3.0), 0.5, (2.0, 1.3))], half=5.0)
    for _ in range(2000):
        w.advance(0.05)
        c = w.moving_centres[0]
        assert np.all(np.abs(c) <= 5.0 - 0.5 + 0.11)  # one step of penetration at most
        assert np.linalg.norm(c) >= 1.5 - 0.11
    assert np.linalg.norm(w.velocities[0]) == pytest.approx(math.hypot(2.0, 1.3))


def test_random_world_has_the_configured_obstacles():
    cfg = WorldConfig(n_static=4, n_boxes=2, n_moving=3, moving_speed=[0.5, 0.5])
    w = random_world(cfg, np.random.default_rng(0))
    assert len(w.static_radii) == 4 and len(w.boxes) == 2 and len(w.moving_radii) == 3
    assert len(w.segments) == 4 + 2 * 4
    assert np.linalg.norm(w.velocities, axis=1) == pytest.approx([0.5] * 3)


def test_world_from_scene_oscillates_the_mocap_obstacles():
    scene = load_scene("scenes/moving_obstacles.xml")
    w = world_from_scene(scene)
    motions = scene.motions
    assert len(w.moving_radii) == len(motions) == 4
    assert len(w.static_radii) == 4 and len(w.boxes) == 6  # pillars; four walls, two crates
    names = [o.name for o in scene.obstacles if o.moving]
    w.advance(3.7)
    for k, name in enumerate(names):
        m = motions[name]
        ob = next(o for o in scene.obstacles if o.name == name)
        assert w.moving_centres[k] == pytest.approx(ob.pos[:2] + m.offset(3.7))
    w.restart()
    assert w.time == 0.0


def test_step_is_reproducible_with_a_seed():
    task = TaskConfig()

    def run(seed):
        sim = Sim2D(task, world_cfg=WorldConfig(), seed=seed)
        acts = np.random.default_rng(1).integers(0, 3, 100)
        return [sim.step(int(a)).reward for a in acts]

    assert run(4) == run(4)
    assert run(4) != run(5)
