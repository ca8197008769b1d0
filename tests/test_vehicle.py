"""The MuJoCo quadrotor and its cascaded flight controller (mfrl.vehicle)."""

from __future__ import annotations

import math
import warnings

import mujoco
import numpy as np
import pytest

from mfrl.vehicle import (
    DEFAULT_MODEL,
    N_RANGEFINDERS,
    FlightController,
    Quadrotor,
    QuadrotorParams,
)

MODEL_XML = DEFAULT_MODEL.parent / "model.xml"


def world(*boxes: tuple[str, tuple[float, float, float], tuple[float, float, float]]):
    """A floor plus named boxes ``(name, centre, half-sizes)`` with the vehicle attached."""
    spec = mujoco.MjSpec.from_file(str(DEFAULT_MODEL))
    for name, pos, size in boxes:
        spec.worldbody.add_geom(
            name=name, type=mujoco.mjtGeom.mjGEOM_BOX, pos=list(pos), size=list(size)
        )
    return spec.compile()


def fly(quad: Quadrotor, ctrl: FlightController, duration: float) -> np.ndarray:
    """Run the controller; rows ``(t, x, y, z, vx, vy, vz)`` once per control period."""
    log: list[list[float]] = []

    def record(q: Quadrotor, _c: FlightController) -> None:
        log.append([q.time, *q.position, *q.velocity])

    ctrl.run(quad, duration, record)
    return np.array(log)


@pytest.fixture
def quad() -> Quadrotor:
    return Quadrotor(seed=0)


# --- model -------------------------------------------------------------------------------------
def test_model_constants(quad: Quadrotor) -> None:
    assert quad.mass == pytest.approx(1.5)
    assert quad.inertia == pytest.approx([0.029125, 0.029125, 0.055225])
    assert quad.max_thrust == pytest.approx(5.84e-6 * 1100.0**2)
    assert sorted(quad.motor_yaw_moment) == pytest.approx([-0.06, -0.06, 0.06, 0.06])
    arm = np.hypot(quad.motor_xy[:, 0], quad.motor_xy[:, 1])
    assert arm == pytest.approx(np.full(4, 0.225), abs=1e-3)
    assert quad.dt == pytest.approx(0.002)
    assert 4 * quad.max_thrust / (quad.mass * quad.gravity) == pytest.approx(1.92, abs=0.01)
    m = quad.model
    cutoffs = [m.sensor_cutoff[m.sensor(f"range_{i}").id] for i in range(N_RANGEFINDERS)]
    assert cutoffs == [6.0] * N_RANGEFINDERS


def test_motor_lag_is_first_order_with_asymmetric_time_constants(quad: Quadrotor) -> None:
    quad.reset((0, 0, 5))
    t0 = quad.hover_thrust
    top = quad.max_thrust
    n = 10
    quad.step([top] * 4, n)
    expect = top + (t0 - top) * math.exp(-n * quad.dt / 0.0125)
    assert quad.motor_thrusts == pytest.approx(np.full(4, expect), rel=1e-9)
    quad.step([0.0] * 4, n)
    expect = expect * math.exp(-n * quad.dt / 0.025)
    assert quad.motor_thrusts == pytest.approx(np.full(4, expect), rel=1e-9)


def test_motor_torques_follow_the_x_layout(quad: Quadrotor) -> None:
    # More thrust on the left motors (1, 2: +y) rolls right-side-down (+x rate); front motors
    # (0, 2) pitch nose-up (-y rate); the CW motors (2, 3) yaw the body counter-clockwise.
    h = quad.hover_thrust
    for cmd, axis, sign in [
        ((h - 0.3, h + 0.3, h + 0.3, h - 0.3), 0, +1),
        ((h + 0.3, h - 0.3, h + 0.3, h - 0.3), 1, -1),
        ((h - 0.5, h - 0.5, h + 0.5, h + 0.5), 2, +1),
    ]:
        quad.reset((0, 0, 5))
        quad.step(cmd, 25)
        rates = quad.body_rates
        assert sign * rates[axis] > 0.05
        assert np.abs(np.delete(rates, axis)).max() < 0.01 * abs(rates[axis])


# --- flight controller -------------------------------------------------------------------------
def test_hover_holds_altitude(quad: Quadrotor) -> None:
    quad.reset((0.0, 0.0, 1.0))
    ctrl = FlightController(quad)
    log = fly(quad, ctrl, 6.0)
    assert np.abs(log[:, 3] - 1.0).max() < 0.05
    assert np.abs(log[:, 1:3]).max() < 0.01
    assert not quad.crashed()


@pytest.mark.parametrize("direction", [(1, 0), (0, 1), (-1, 0), (0, -1)])
def test_one_cell_move_settles_within_the_rung_step(
    quad: Quadrotor, direction: tuple[int, int]
) -> None:
    quad.reset((0.0, 0.0, 1.0))
    ctrl = FlightController(quad)
    target = np.array([direction[0], direction[1], 1.0], dtype=float)
    ctrl.set_position(*target, yaw=0.0)
    log = fly(quad, ctrl, 3.0)
    t, pos = log[:, 0], log[:, 1:4]
    err = np.linalg.norm(pos - target, axis=1)
    outside = np.nonzero(err > 0.1)[0]
    settle = t[outside[-1]] + ctrl.dt if outside.size else 0.0
    assert settle <= 2.0
    travel = pos[:, :2] @ np.asarray(direction, dtype=float)
    assert travel.max() - 1.0 < 0.1  # overshoot under 10 % of the 1 m move
    assert np.abs(pos[:, 2] - 1.0).max() < 0.05


def test_velocity_mode_and_speed_limit(quad: Quadrotor) -> None:
    quad.reset((0.0, 0.0, 1.0))
    ctrl = FlightController(quad)
    ctrl.set_velocity(1.0, -0.5, 0.2)
    log = fly(quad, ctrl, 3.0)
    assert log[-1, 4:7] == pytest.approx([1.0, -0.5, 0.2], abs=0.05)

    quad.reset((0.0, 0.0, 1.0))
    ctrl.reset(quad)
    ctrl.max_speed_xy = 0.8
    ctrl.set_position(5.0, 3.0, 1.0)
    log = fly(quad, ctrl, 4.0)
    speed = np.hypot(log[:, 4], log[:, 5])
    assert speed.max() < 0.8 * 1.05
    assert speed[-1] > 0.7


@pytest.mark.parametrize("axis, rate", [(0, 1.0), (1, -1.0), (2, 0.5)])
def test_rate_loop_tracks_a_step(quad: Quadrotor, axis: int, rate: float) -> None:
    quad.reset((0.0, 0.0, 5.0))
    ctrl = FlightController(quad)
    sp = [0.0, 0.0, 0.0]
    sp[axis] = rate
    ctrl.set_rates(*sp, thrust=quad.mass * quad.gravity)
    ctrl.run(quad, 0.4)
    rates = quad.body_rates
    assert rates[axis] == pytest.approx(rate, rel=0.05)
    assert np.abs(np.delete(rates, axis)).max() < 0.05


@pytest.mark.parametrize("axis, angle", [(0, 0.3), (1, -0.3), (2, 1.0)])
def test_attitude_loop_tracks_a_step(quad: Quadrotor, axis: int, angle: float) -> None:
    quad.reset((0.0, 0.0, 5.0))
    ctrl = FlightController(quad)
    sp = [0.0, 0.0, 0.0]
    sp[axis] = angle
    ctrl.set_attitude(*sp, thrust=quad.mass * quad.gravity)
    ctrl.run(quad, 0.5 if axis < 2 else 1.5)
    assert quad.euler == pytest.approx(sp, abs=0.02 * abs(angle))


def test_yaw_half_turn_is_not_stuck(quad: Quadrotor) -> None:
    quad.reset((0.0, 0.0, 1.0))
    ctrl = FlightController(quad)
    ctrl.set_position(0.0, 0.0, 1.0, yaw=math.pi)
    ctrl.run(quad, 3.0)
    assert abs(math.remainder(quad.euler[2] - math.pi, 2 * math.pi)) < 0.02
    assert np.abs(quad.position - [0.0, 0.0, 1.0]).max() < 0.05


def test_mixer_keeps_motors_in_range_when_saturated(quad: Quadrotor) -> None:
    quad.reset((0.0, 0.0, 5.0))
    ctrl = FlightController(quad)
    ctrl.set_rates(20.0, -20.0, 10.0, thrust=4 * quad.max_thrust)
    cmd = ctrl.update(quad)
    assert ctrl.saturated
    assert min(cmd) >= -1e-12
    assert max(cmd) <= quad.max_thrust + 1e-12
    # Roll and pitch keep their sign and direction through the saturation.
    h = np.array(cmd)
    assert h[[1, 2]].sum() > h[[0, 3]].sum()  # left motors up: +roll
    assert h[[0, 2]].sum() > h[[1, 3]].sum()  # front motors up: -pitch (nose up)


# --- aerodynamics ------------------------------------------------------------------------------
def test_steady_wind_pushes_an_uncontrolled_vehicle_downwind(quad: Quadrotor) -> None:
    for wind in ([3.0, 0.0, 0.0], [0.0, -4.0, 0.0]):
        quad.wind = wind
        quad.reset((0.0, 0.0, 3.0))
        hover = [quad.hover_thrust] * 4
        for _ in range(100):
            quad.step(hover, 10)  # 2 s, controller off
        w = np.array(wind)
        d = quad.position[:2]  # started at the origin
        downwind = d @ w[:2] / np.linalg.norm(w)
        assert downwind > 0.1
        assert abs(d @ [-w[1], w[0]]) < 1e-6  # nothing sideways
        speed = quad.velocity[:2] @ w[:2] / np.linalg.norm(w)
        assert 0.0 < speed < np.linalg.norm(w)


def test_drag_depends_only_on_airspeed(quad: Quadrotor) -> None:
    hover = [quad.hover_thrust] * 4
    quad.wind = [0.0, 0.0, 0.0]
    quad.reset((0.0, 0.0, 3.0), velocity=[-2.0, 1.0, 0.5])
    quad.step(hover, 0)
    moving = quad.data.xfrc_applied[quad.body_id].copy()
    quad.wind = [2.0, -1.0, -0.5]
    quad.reset((0.0, 0.0, 3.0))
    quad.step(hover, 0)
    windy = quad.data.xfrc_applied[quad.body_id].copy()
    assert moving == pytest.approx(windy)
    assert moving[:3] @ [-2.0, 1.0, 0.5] < 0.0


def test_ground_effect_follows_cheeseman_bennett() -> None:
    params = QuadrotorParams()
    quad = Quadrotor(params=params)
    quad.wind = [0.0, 0.0, 0.0]
    quad.reset((0.0, 0.0, 0.3))
    hover = [quad.hover_thrust] * 4
    quad.step(hover, 0)
    h = quad.true_ranges()[-1] + params.rotor_height
    gain = 1.0 / (1.0 - (params.rotor_radius / (4.0 * h)) ** 2) - 1.0
    assert quad.data.xfrc_applied[quad.body_id, 2] == pytest.approx(4 * quad.hover_thrust * gain)
    quad.reset((0.0, 0.0, 3.0))
    quad.step(hover, 0)
    assert quad.data.xfrc_applied[quad.body_id, 2] == 0.0
    no_ge = Quadrotor(params=QuadrotorParams(ground_effect=False))
    no_ge.reset((0.0, 0.0, 0.3))
    quad.reset((0.0, 0.0, 0.3))
    for _ in range(50):
        quad.step(hover, 5)
        no_ge.step(hover, 5)
    assert no_ge.position[2] == pytest.approx(0.3)
    assert quad.position[2] > 0.3 + 0.005  # +0.9 % thrust lifts it about 1 cm in 0.5 s


# --- rangefinders ------------------------------------------------------------------------------
WALLS = (
    ("east_wall", (2.1, 0.0, 1.0), (0.1, 4.0, 1.0)),  # face at x = 2
    ("south_wall", (0.0, -1.6, 1.0), (2.0, 0.1, 1.0)),  # face at y = -1.5, x in [-2, 2]
)


def test_rangefinders_match_geometry() -> None:
    quad = Quadrotor(world(*WALLS))
    quad.reset((0.0, 0.0, 1.0))
    s2 = math.sqrt(2.0)
    # Beams at azimuth 0, 45, ..., 315 deg, then down (site 3 cm below the centre).
    expect = [2.0, 2.0 * s2, 6.0, 6.0, 6.0, 1.5 * s2, 1.5, 1.5 * s2, 0.97]
    assert quad.ranges() == pytest.approx(expect, abs=1e-6)
    quad.reset((0.0, 0.0, 1.0), yaw=math.pi / 2)  # nose north: beam 6 looks east
    r = quad.ranges()
    assert r[6] == pytest.approx(2.0, abs=1e-6)
    assert r[4] == pytest.approx(1.5, abs=1e-6)
    assert r[0] == 6.0


def test_rangefinder_noise_and_dropout_are_as_configured() -> None:
    quad = Quadrotor(world(*WALLS), range_noise=0.025, range_dropout=0.2, seed=3)
    quad.reset((0.0, 0.0, 1.0))
    truth = quad.true_ranges()
    reads = np.array([quad.ranges() for _ in range(2000)])
    hit = truth < 6.0
    dropped = reads[:, hit] == 6.0
    assert dropped.mean() == pytest.approx(0.2, abs=0.03)
    err = np.where(dropped, np.nan, reads[:, hit] - truth[hit])
    assert np.nanstd(err) == pytest.approx(0.025, rel=0.1)
    assert abs(np.nanmean(err)) < 0.003
    assert (reads[:, ~hit] == 6.0).all()  # no return stays at the maximum
    assert reads.min() >= 0.0


# --- determinism and crashes -------------------------------------------------------------------
def trajectory(seed: int) -> tuple[np.ndarray, np.ndarray]:
    quad = Quadrotor(world(*WALLS), thrust_noise=0.03, range_noise=0.02, seed=seed)
    quad.wind = [1.0, 0.5, 0.0]
    quad.reset((0.0, 0.0, 1.0))
    ctrl = FlightController(quad)
    ctrl.set_position(0.5, 0.5, 1.2)
    log, ranges = [], []
    for _ in range(100):
        ctrl.run(quad, 0.02)
        log.append(quad.state_list())
        ranges.append(quad.ranges())
    return np.array(log), np.array(ranges)


def test_identical_seeds_give_identical_trajectories() -> None:
    a, ra = trajectory(11)
    b, rb = trajectory(11)
    c, rc = trajectory(12)
    assert np.array_equal(a, b)
    assert np.array_equal(ra, rb)
    assert not np.array_equal(a, c)
    assert not np.array_equal(ra, rc)


def test_crash_into_a_wall_is_detected() -> None:
    quad = Quadrotor(world(*WALLS))
    quad.reset((0.0, 0.0, 1.0))
    ctrl = FlightController(quad)
    ctrl.set_position(1.0, 0.0, 1.0)
    ctrl.run(quad, 3.0)
    assert not quad.crashed()  # 1 m from the wall: rotor tips 0.71 m clear
    ctrl.set_position(4.0, 0.0, 1.0)
    periods = ctrl.run(quad, 5.0)
    assert quad.crashed()
    assert periods < 500  # run() stops at the crash
    assert quad.model.geom(quad.crash_geom).name == "east_wall"
    assert quad.position[0] < 2.0
    quad.reset((0.0, 0.0, 1.0))
    assert not quad.crashed()


def test_gentle_landing_is_not_a_crash_but_a_drop_is(quad: Quadrotor) -> None:
    quad.reset((0.0, 0.0, 0.6))
    ctrl = FlightController(quad)
    ctrl.set_velocity(0.0, 0.0, -0.3)
    ctrl.run(quad, 3.0)
    assert quad.position[2] == pytest.approx(0.1, abs=0.02)  # on its feet
    assert not quad.crashed()

    quad.reset((0.0, 0.0, 2.0), motor_thrust=0.0)
    for _ in range(150):
        quad.step([0.0] * 4, 5)
    assert quad.crashed()


def test_composed_model_with_prefix() -> None:
    parent = mujoco.MjSpec()
    parent.worldbody.add_geom(name="ground", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 1])
    parent.worldbody.add_geom(
        name="pillar", type=mujoco.mjtGeom.mjGEOM_BOX, pos=[0, 2.5, 1], size=[0.5, 0.5, 1]
    )
    child = mujoco.MjSpec.from_file(str(MODEL_XML))
    with warnings.catch_warnings():  # MuJoCo warns that the parent keeps its own options
        warnings.simplefilter("ignore")
        parent.worldbody.add_frame().attach_body(child.body("quadrotor"), "uav/", "")
        model = parent.compile()
    quad = Quadrotor(model, prefix="uav/")
    quad.reset((0.0, 0.0, 1.0))
    assert quad.ranges()[2] == pytest.approx(2.0, abs=1e-6)
    ctrl = FlightController(quad)
    ctrl.set_position(0.0, 1.0, 1.0)
    ctrl.run(quad, 2.0)
    assert not quad.crashed()
    ctrl.set_position(0.0, 3.0, 1.0)
    ctrl.run(quad, 3.0)
    assert quad.crashed()
    assert quad.model.geom(quad.crash_geom).name == "pillar"


def test_a_move_does_not_change_at_half_the_physics_step() -> None:
    """The 2 ms step is fine enough: halving it moves the end of a one-cell move by < 1 cm."""
    ends = []
    for dt in (0.002, 0.001):
        quad = Quadrotor(timestep=dt)
        quad.reset((0.0, 0.0, 1.0))
        ctrl = FlightController(quad)
        ctrl.set_position(1.0, 0.0, 1.0, yaw=0.0)
        log = fly(quad, ctrl, 2.0)
        ends.append(log[-1, 1:4])
    assert np.linalg.norm(ends[0] - ends[1]) < 0.01


def test_position_view_is_live_and_read_only():
    quad = Quadrotor()
    view = quad.position_view
    quad.reset((1.0, 2.0, 3.0))
    np.testing.assert_array_equal(view, [1.0, 2.0, 3.0])
    assert quad.height == 3.0
    with pytest.raises(ValueError):
        view[0] = 0.0
