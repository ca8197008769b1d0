"""The MuJoCo skill rung: beams, moving obstacles, crashes, and a 2-D Q-function flying it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mfrl.gpq.batch_gpq import BatchGPQ, collect_random
from mfrl.gpq.config import GPQConfig, GPQRunConfig, TaskConfig
from mfrl.gpq.qlearning import QLearner
from mfrl.gpq.runner import make_sim2d, transfer
from mfrl.gpq.skill import discretise
from mfrl.gpq.transfer import MujocoSkillRung, fly
from mfrl.world.scene import load_scene
from mfrl.world.wind import WindParams

SCENE = load_scene("scenes/moving_obstacles.xml")


@pytest.fixture(scope="module")
def rung():
    r = MujocoSkillRung(SCENE, TaskConfig(), range_noise=0.0, seed=0)
    yield r
    r.close()


def test_beams_are_the_quadrotors_horizontal_rangefinders(rung):
    # Facing south 1 m from the south wall's inner face (y = -8): ahead reads 1 m.
    r = rung.place((-1.5, -7.0), -math.pi / 2)
    d = rung.distances()
    assert d[2] == pytest.approx(1.0, abs=0.02)
    # Beams (90, 45, 0, -45, -90) are body azimuths 90, 45, 0, 315, 270 of the eight.
    full = rung.horizontal_distances()
    assert d == pytest.approx(full[[2, 1, 0, 7, 6]])
    assert r.tolist() == discretise(d, rung.task.sensor).tolist()
    # Right of a south-facing vehicle is west: the wall at x = -8 is 6.5 m away, out of range.
    assert d[4] == pytest.approx(6.0)


def test_mocap_obstacles_follow_their_motion(rung):
    rung.place((-6.0, -6.5), 0.0)
    for _ in range(4):
        rung.step(2)
    m = rung.model
    for body, motion in SCENE.motions.items():
        bid = m.body(body).id
        centre = m.body_pos[bid]
        pos = rung.quad.data.mocap_pos[m.body_mocapid[bid]]
        assert pos[:2] == pytest.approx(centre[:2] + motion.offset(rung.time))
    assert rung.time == pytest.approx(4 * 0.5)


def test_flying_into_a_wall_crashes_and_respawns(rung):
    rung.place((-1.5, -7.1), -math.pi / 2)  # 0.9 m from the wall, heading into it at 1 m/s
    for _ in range(4):
        t = rung.step(2)
        if t.done:
            break
    assert t.done and rung.crashes >= 1
    assert t.reward == rung.task.crash_penalty and t.info["crashed"]
    assert min(rung.quad.true_ranges()[:8]) >= 1.0  # respawned with clearance
    assert not rung.quad.crashed()


def test_keep_heading_flies_straight_at_the_task_speed(rung):
    rung.place((-6.5, 6.0), 0.0)  # east along y = 6: nothing ahead for a few metres
    for _ in range(6):
        t = rung.step(2)
    assert not t.done
    assert rung.quad.velocity[0] == pytest.approx(1.0, abs=0.1)
    assert abs(rung.quad.position[2] - SCENE.altitude) < 0.1


def test_turn_actions_turn_the_vehicle(rung):
    rung.place((0.0, -3.0), 0.0)
    for _ in range(3):
        rung.step(0)  # three left turns of 30 degrees
    rung.step(2)
    yaw = float(rung.quad.euler[2])
    assert yaw == pytest.approx(math.radians(90), abs=math.radians(10))


def test_a_2d_q_function_flies_mujoco_end_to_end_with_and_without_wind():
    cfg = GPQRunConfig()
    data = collect_random(make_sim2d(cfg, 0), 200, np.random.default_rng(0))
    q = BatchGPQ(GPQConfig(n_inducing=80), cfg.task.sensor).fit(data)
    for wind in (None, WindParams(altitude=SCENE.altitude)):
        r = MujocoSkillRung(SCENE, cfg.task, wind=wind, seed=1)
        ts = fly(r, q.greedy, 30)
        assert len(ts) == 30 and all(np.isfinite(t.reward) for t in ts)
        assert all(t.state.shape == (5,) for t in ts)
        if wind is not None:
            assert np.linalg.norm(ts[-1].info["wind"]) > 0


def test_runner_transfer_keeps_learning_on_a_short_budget():
    cfg = GPQRunConfig()
    cfg.mujoco.epochs, cfg.mujoco.refit_every = 2, 10
    data = collect_random(make_sim2d(cfg, 0), 150, np.random.default_rng(0))
    q = BatchGPQ(GPQConfig(n_inducing=60), cfg.task.sensor).fit(data)
    ql = QLearner(cfg.qlearning, cfg.task.sensor)
    res = transfer(cfg, 0, q, ql, SCENE, wind=True)
    for name in ("gpq", "qlearning"):
        assert len(res[name]["reward_per_epoch"]) == 2 and res[name]["actions"] == 40
        assert 0 <= res[name]["crashes_per_100"] <= 100
    assert res["gpq"]["fits"] == 4
