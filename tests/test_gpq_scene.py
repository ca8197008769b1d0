"""Moving obstacles in scene files: mocap bodies with an ``mfrl:motion:<body>``."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from mfrl.errors import SceneError
from mfrl.world.compose import compose
from mfrl.world.scene import load_scene
from scenes import write_scene

ROOT = Path(__file__).resolve().parents[1]


def write(tmp_path: Path, world: str, custom: str = "") -> Path:
    """A 7 x 7 m scene (cells of 1 m) with ``world`` added to its worldbody."""
    obstacle = '<geom type="cylinder" size="0.5 1"/>'
    return write_scene(tmp_path / "scene.xml", world, custom=custom, obstacle=obstacle)


MOVER = (
    '\n    <body name="cart" mocap="true" pos="0 0 1"><geom name="crate" class="obstacle"/></body>'
)
MOTION = '\n    <numeric name="mfrl:motion:cart" data="2 0 10 90"/>'


def test_mocap_obstacle_with_a_motion_loads():
    path = ROOT / "scenes" / "moving_obstacles.xml"
    scene = load_scene(path)
    moving = [o for o in scene.obstacles if o.moving]
    assert [o.name for o in moving] == ["mover_slow", "mover_mid", "mover_diag", "mover_fast"]
    m = scene.motions["mover_fast"]
    assert m.amplitude.tolist() == [4.0, 0.0] and m.period == 16.0
    assert m.phase == pytest.approx(math.radians(270))
    assert m.offset(0.0) == pytest.approx([-4.0, 0.0])  # sin(270 deg) = -1
    assert m.offset(4.0) == pytest.approx([0.0, 0.0], abs=1e-12)  # a quarter period later
    assert m.max_speed == pytest.approx(4.0 * 2 * math.pi / 16.0)


def test_moving_obstacles_are_absent_from_the_grid(tmp_path):
    scene = load_scene(write(tmp_path, MOVER, MOTION))
    (ob,) = scene.obstacles
    assert ob.moving and ob.motion.body == "cart" and ob.level == 0
    assert not scene.occupancy().blocked.any()
    assert ob.overlaps(np.array([[0.0, 0.0]]), 1.0)[0]  # its footprint at the centre still works


def test_moving_obstacle_may_start_on_the_start_site(tmp_path):
    world = MOVER.replace('pos="0 0 1"', 'pos="-3 -3 1"')
    assert load_scene(write(tmp_path, world, MOTION)).start.tolist() == [-3.0, -3.0]


def test_mocap_obstacle_without_a_motion_is_an_error(tmp_path):
    with pytest.raises(SceneError) as e:
        load_scene(write(tmp_path, MOVER))
    assert "mfrl:motion:cart" in str(e.value) and '<geom name="crate">' in str(e.value)


@pytest.mark.parametrize(
    "custom, message",
    [
        ('\n    <numeric name="mfrl:motion:floor_body" data="1 0 1 0"/>', "no body 'floor_body'"),
        ('\n    <numeric name="mfrl:motion:cart" data="1 0 1"/>', "needs 4 value(s)"),
        ('\n    <numeric name="mfrl:motion:cart" data="1 0 0 0"/>', "period must be positive"),
    ],
)
def test_bad_motions(tmp_path, custom, message):
    with pytest.raises(SceneError) as e:
        load_scene(write(tmp_path, MOVER, custom))
    assert message in str(e.value) and "mfrl:motion:" in str(e.value)


def test_motion_of_a_body_that_is_not_mocap(tmp_path):
    world = '\n    <body name="plain" pos="1 1 1"><geom name="g" type="sphere" size="0.1"/></body>'
    custom = '\n    <numeric name="mfrl:motion:plain" data="1 0 1 0"/>'
    with pytest.raises(SceneError, match="not mocap"):
        load_scene(write(tmp_path, world, custom))


def test_jointed_obstacles_are_still_rejected(tmp_path):
    world = '\n    <body pos="1 1 1"><freejoint/><geom name="ball" class="obstacle"/></body>'
    with pytest.raises(SceneError, match="can move"):
        load_scene(write(tmp_path, world))


def test_compose_keeps_mocap_bodies_and_drops_their_levels(tmp_path):
    world = MOVER + (
        '\n    <body name="cart2" mocap="true" pos="2 2 1">'
        '<geom name="crate2" class="level1"/></body>'
    )
    custom = MOTION + '\n    <numeric name="mfrl:motion:cart2" data="0 1 5 0"/>'
    scene = load_scene(write(tmp_path, world, custom))
    m0, m1 = compose(scene, 0, vehicle=False), compose(scene, 1, vehicle=False)
    assert m0.nmocap == 2 and m1.nmocap == 2
    names0 = {m0.geom(i).name for i in range(m0.ngeom)}
    assert "crate" in names0 and "crate2" not in names0
    assert "crate2" in {m1.geom(i).name for i in range(m1.ngeom)}
