"""Whatever the learner asks, no setpoint outside the geofence or over the speed limit goes out,
and a fence the learner could not reach the goal in is refused before anything flies.

The rung flies ``mfrl sitl`` (a thread, loopback UDP) with a fence smaller than the arena (that
holds the start, the goal and a path between them) and a map without the level-1 post; every
byte the rung's link writes is parsed back. Each test flies its own vehicle.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from click.testing import CliRunner
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_mavlink_support import SMALL_SCENE, WireTap, load_small, peer_of, sitl_thread

from mfrl.cli import main
from mfrl.config import Config, RungConfig
from mfrl.core import ACTION_NAMES
from mfrl.errors import ConfigError
from mfrl.mavlink.errors import FenceError
from mfrl.mavlink.frames import Anchor
from mfrl.mavlink.protocol import MASK_POSITION, mavlink
from mfrl.mavlink.safety import Fence, SafetyGate
from mfrl.rungs.mavlink import MavlinkRung
from mfrl.world.scene import load_scene
from scenes import write_scene

FENCE = [-2.5, -2.5, 1.2, 1.5]  # cells x <= 1, y <= 1 of the 5 x 5 arena
FENCE_ALT = [0.5, 2.0]
MAX_SPEED = 0.8
HEADING = 30.0
N, S, E, W = (ACTION_NAMES.index(a) for a in "NSEW")
pytestmark = pytest.mark.timeout(300)


def fenced_scene(tmp_path):
    """The small scene with its goal in cell (-2, 1), inside FENCE."""
    path = tmp_path / "fenced.xml"
    path.write_text(SMALL_SCENE.replace('name="goal" pos="2 2 0"', 'name="goal" pos="-2 1 0"'))
    return load_scene(path)


@pytest.fixture
def flight(tmp_path):
    """A rung flying its own vehicle, and a tap on what the rung sends."""
    scene = fenced_scene(tmp_path)
    with sitl_thread(scene, heading_deg=HEADING, speedup=25) as v:
        rc = RungConfig(
            connect=peer_of(v.address),
            allow_arming=True,
            heading_deg=HEADING,
            fence=FENCE,
            fence_alt=FENCE_ALT,
            max_speed=MAX_SPEED,
        )
        rung = MavlinkRung(scene, rc, level=0)  # the map lacks the level-1 post in (1, 1)
        tap = WireTap(rung.client.conn)
        yield rung, tap, v
        rung.close()


def check_wire(rung: MavlinkRung, tap: WireTap) -> int:
    """Every SET_POSITION_TARGET_LOCAL_NED on the wire is inside the fence and, from one to the
    next (their time_boot_ms), no faster than the speed limit. Returns how many there were, and
    checks that the gate counted as many (both read while the I/O thread cannot send)."""
    fence, anchor = rung.fence, rung.anchor
    prev = None
    n = 0
    with rung.client.lock:
        sent, counted = list(tap.sent), rung.client.sent_setpoints
    for _, m in sent:
        mtype = m.get_type()
        if mtype != "SET_POSITION_TARGET_LOCAL_NED":
            continue
        n += 1
        assert m.coordinate_frame == mavlink.MAV_FRAME_LOCAL_NED
        assert m.type_mask == MASK_POSITION  # position only: no velocity setpoints
        x, y, alt = anchor.to_scene(m.x, m.y, m.z)
        assert fence.xmin - 1e-4 <= x <= fence.xmax + 1e-4, (x, y, alt)
        assert fence.ymin - 1e-4 <= y <= fence.ymax + 1e-4, (x, y, alt)
        assert fence.alt_min - 1e-4 <= alt <= fence.alt_max + 1e-4, (x, y, alt)
        if prev is not None:
            dt = (m.time_boot_ms - prev.time_boot_ms) / 1000.0
            step = math.dist((m.x, m.y, m.z), (prev.x, prev.y, prev.z))
            assert dt >= 0 and step <= MAX_SPEED * dt + 2e-3, (step, dt)
        prev = m
    assert n == counted  # the gate saw every setpoint that went out
    return n


@settings(
    max_examples=10,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(actions=st.lists(st.integers(0, 3), min_size=1, max_size=10))
def test_no_setpoint_outside_the_fence_or_over_the_speed_limit(flight, actions):
    rung, tap, vehicle = flight
    rung.reset()  # every example starts at the start cell, whatever the one before did
    for a in actions:
        tr = rung.step(a)
        x, y = tr.next_state
        assert rung.fence.contains(x, y)
        if tr.info["blocked_by"] is None and not tr.info["timeout"]:  # (a starved SITL thread)
            assert rung.grid.cell_of(tr.next_state) != rung.grid.cell_of(tr.state)
    assert check_wire(rung, tap) > 0
    assert not vehicle.crashed


def test_moves_out_of_the_fence_or_into_obstacles_are_blocked(flight):
    rung, tap, vehicle = flight
    rung.reset(position=np.array([1.0, 0.0]))  # the fence's east edge, below the post
    tr = rung.step(E)  # the cell (2, 0) is in the arena but outside the fence
    assert tr.info["blocked_by"] == "fence" and tr.reward == rung.scene.rewards.collision
    assert rung.grid.cell_of(tr.next_state) == rung.grid.cell_of((1.0, 0.0))
    assert rung.step(W).info["blocked_by"] == "map"  # the wall, which the map knows
    tr = rung.step(N)  # the post in (1, 1): only the rangefinder sees it
    assert tr.info["blocked_by"] == "safety"
    assert np.linalg.norm(tr.next_state - [1.0, 0.0]) < 0.3
    assert not vehicle.crashed
    check_wire(rung, tap)


def test_the_gate_refuses_what_the_fence_or_speed_limit_forbids():
    anchor = Anchor((-2.0, -2.0), HEADING)
    gate = SafetyGate(Fence(*FENCE, *FENCE_ALT), anchor, MAX_SPEED)
    with pytest.raises(FenceError, match="no stream"):
        gate.check(*anchor.to_ned(-2.0, -2.0, 1.0), 0.0)
    gate.seed(*anchor.to_ned(-2.0, -2.0, 1.0), 0.0)
    gate.check(*anchor.to_ned(-2.0, -1.6, 1.0), 0.5)  # 0.4 m in 0.5 s: 0.8 m/s
    with pytest.raises(FenceError, match="speed limit"):
        gate.check(*anchor.to_ned(-2.0, -1.0, 1.0), 1.0)  # 0.6 m in 0.5 s
    with pytest.raises(FenceError, match="outside the geofence"):
        gate.check(*anchor.to_ned(1.5, -1.6, 1.0), 100.0)  # east of the fence
    with pytest.raises(FenceError, match="outside the geofence"):
        gate.check(*anchor.to_ned(-2.0, -1.6, 2.5), 100.0)  # above it
    assert gate.checked == 1


def test_a_fence_without_the_goal_is_refused_before_any_link(tmp_path):
    scene = load_small(tmp_path)
    with sitl_thread(scene) as vehicle:
        rc = RungConfig(connect=peer_of(vehicle.address), allow_arming=True, fence=FENCE)
        with pytest.raises(ConfigError, match=r"'fence'.*goal cell centre \(2, 2\) lies outside"):
            MavlinkRung(scene, rc)
        assert vehicle.link.received == 0  # not a packet: nothing armed, nothing flew
        assert not vehicle.armed and vehicle.setpoints_received == 0


#: 5 x 5 cells, start (-2, -2), goal (-2, 2); a wall over cells x -2..1 at y = 0: the only way
#: round is cell (2, 0).
CUT = '\n    <geom name="wall" class="obstacle" pos="-0.5 0 1" size="2.0 0.5 1"/>'


def test_a_fence_that_cuts_every_path_to_the_goal_is_refused_with_one_line(tmp_path):
    path = write_scene(tmp_path / "cut.xml", CUT, half=2.5, model="cut")
    path.write_text(path.read_text().replace('name="goal" pos="2 2 0"', 'name="goal" pos="-2 2 0"'))
    fence = [-2.5, -2.5, 1.5, 2.5]  # start and goal inside, cell (2, 0) not
    with sitl_thread(load_small(tmp_path)) as vehicle:
        connect = peer_of(vehicle.address)
        rungs = [RungConfig(), RungConfig(connect=connect, allow_arming=True, fence=fence)]
        config = tmp_path / "fly.toml"
        config.write_text(
            Config(scene=str(path), ladder=["grid", "mavlink"], rungs=rungs).to_toml()
        )
        for command in ("fly", "run"):
            result = CliRunner().invoke(
                main,
                [command, "--connect", connect, "--config", str(config), "--quiet"]
                + ["--out", str(tmp_path / command)]
                + (["--allow-real-vehicle"] if command == "fly" else []),
            )
            assert result.exit_code == 2, result.output
            (error,) = [x for x in result.output.splitlines() if x.startswith("error:")]
            assert error.startswith("error: config key 'fence': no path of free cells from the")
            assert re.search(r"leaves it at \(2, -?\d\)", error), error
        assert vehicle.link.received == 0 and not vehicle.armed
