"""The wind field (steady, 1-cosine gusts, Dryden turbulence) and the mujoco-wind rung."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mfrl.config import SCENES_DIR, Config, RungConfig
from mfrl.core import ACTION_NAMES
from mfrl.errors import ConfigError
from mfrl.ladder import Ladder
from mfrl.rungs.mujoco import MujocoRung, MujocoWindRung
from mfrl.vehicle import Quadrotor
from mfrl.world.compose import VEHICLE_PREFIX, compose
from mfrl.world.scene import Scene, load_scene
from mfrl.world.wind import FT, DrydenTurbulence, WindField, WindParams, dryden_params

N, S, E, W = (ACTION_NAMES.index(a) for a in "NSEW")
CALM = {"gust_rate": 0.0, "turbulence": 0.0}


@pytest.fixture(scope="module")
def scene() -> Scene:
    return load_scene(SCENES_DIR / "four_walls.xml")


def test_dryden_parameters_follow_mil_f_8785c() -> None:
    sigma, length = dryden_params(w20=10.0, altitude=30 * FT)
    k = 0.177 + 0.000823 * 30
    assert sigma[2] == pytest.approx(1.0)  # 0.1 W20
    assert sigma[0] == sigma[1] == pytest.approx(1.0 / k**0.4)
    assert length[2] == pytest.approx(30 * FT)
    assert length[0] == length[1] == pytest.approx(30 / k**1.2 * FT)
    # Below 10 ft the model is evaluated at 10 ft.
    assert np.array_equal(dryden_params(10.0, 1.0)[1], dryden_params(10.0, 10 * FT)[1])


@pytest.mark.parametrize("dt", [0.01, 0.2])
def test_dryden_turbulence_has_the_specified_intensity(dt: float) -> None:
    sigma, length = dryden_params(7.7, 1.0)
    turb = DrydenTurbulence(sigma, length, airspeed=3.0, dt=dt, rng=np.random.default_rng(0))
    tau = length[0] / 3.0  # 7.7 s, the slowest filter
    u = turb.sample(int(200 * tau / dt))  # 200 correlation times of u
    assert u.std(axis=0) == pytest.approx(sigma, rel=0.2)
    assert np.abs(u.mean(axis=0)).max() < 0.3 * sigma.max()


def test_dryden_autocorrelation_matches_the_spectra() -> None:
    sigma, length = dryden_params(7.7, 1.0)
    dt = 0.5
    turb = DrydenTurbulence(sigma, length, airspeed=3.0, dt=dt, rng=np.random.default_rng(1))
    y = turb.sample(60_000)
    lag = 2.0
    k = int(lag / dt)
    x = lag / (length / 3.0)
    theory = [math.exp(-x[0]), (1 - x[1] / 2) * math.exp(-x[1]), (1 - x[2] / 2) * math.exp(-x[2])]
    got = [np.mean(y[:-k, i] * y[k:, i]) / np.var(y[:, i]) for i in range(3)]
    assert got == pytest.approx(theory, abs=0.06)


def test_steady_wind_and_gusts() -> None:
    p = WindParams(speed=3.0, direction_deg=90.0, gust_amplitude=2.0, gust_rate=0.1, turbulence=0)
    field = WindField(p, dt=0.05, seed=0)
    w = np.array([field.step() for _ in range(40_000)])  # 2000 s, ~200 gusts
    gust = w - [0.0, 3.0, 0.0]
    assert np.abs(gust[:, 2]).max() == 0.0
    # A 1-cosine pulse averages A/2 over its length T; directions spread +-45 deg about the wind.
    expect = (
        p.gust_rate * p.gust_duration * p.gust_amplitude / 2 * math.sin(math.pi / 4) * 4 / math.pi
    )
    assert gust[:, 1].mean() == pytest.approx(expect, rel=0.2)
    assert abs(gust[:, 0].mean()) < 0.05
    assert np.linalg.norm(gust, axis=1).max() <= 3 * p.gust_amplitude
    assert np.linalg.norm(gust, axis=1).max() > 0.9 * p.gust_amplitude
    calm = WindField(WindParams(speed=3.0, direction_deg=90.0, **CALM), dt=0.05, seed=0)
    assert calm.step() == pytest.approx((0.0, 3.0, 0.0))


def test_wind_field_is_seeded() -> None:
    a, b = WindField(seed=4), WindField(seed=4)
    wa = [a.step() for _ in range(500)]
    assert wa == [b.step() for _ in range(500)]
    a.reset(seed=4)
    assert [a.step() for _ in range(500)] == wa
    assert [WindField(seed=5).step() for _ in range(5)] != wa[:5]


def test_wind_pushes_the_vehicle_downwind_with_the_controller_off(scene: Scene) -> None:
    quad = Quadrotor(compose(scene, 0), prefix=VEHICLE_PREFIX)
    quad.reset((0.0, -5.0, 1.0))
    quad.wind = (0.0, 3.0, 0.0)  # blowing toward north
    for _ in range(100):  # 1 s at hover thrust, no controller
        quad.step([quad.hover_thrust] * 4, 5)
    drift = quad.position - (0.0, -5.0, 1.0)
    assert drift[1] > 0.2 and quad.velocity[1] > 0.5
    assert abs(drift[0]) < 1e-6


def test_a_move_across_the_wind_ends_downwind(scene: Scene) -> None:
    still = MujocoRung(scene, level=1, seed=0)
    windy = MujocoWindRung(scene, level=1, seed=0, wind=WindParams(4.0, 90.0, **CALM))
    offsets = []
    for r in (still, windy):
        r.reset(position=np.array([0.0, -5.0]))
        tr = r.step(E)
        assert not tr.info["blocked"]
        offsets.append(tr.next_state[1] - (-5.0))
    assert abs(offsets[0]) < 0.01
    assert offsets[1] > 0.05  # the controller's integrator has not caught up yet
    assert windy.step(E).info["wind"] == pytest.approx([0.0, 4.0, 0.0], abs=1e-9)


def test_wind_rung_is_seeded_and_flyable(scene: Scene) -> None:
    def run(seed: int) -> list[np.ndarray]:
        r = MujocoWindRung(scene, level=1, seed=seed)  # the default wind
        r.reset(position=np.array([0.0, -8.0]))
        out = []
        for a in (E, E, N, W, S):
            tr = r.step(a)
            assert not tr.info["blocked"] and not tr.done
            out.append(tr.next_state)
        return out

    a, b, c = run(11), run(11), run(12)
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    assert not all(np.array_equal(x, y) for x, y in zip(a, c, strict=True))
    cells = [(1.0, -8.0), (2.0, -8.0), (2.0, -7.0), (1.0, -7.0), (1.0, -8.0)]
    for xy, cell in zip(a, cells, strict=True):
        assert np.linalg.norm(xy - cell) < 0.3


def test_wind_keys_reach_the_rung(scene: Scene) -> None:
    rc = RungConfig(level=1, wind_speed=2.0, wind_direction_deg=45.0, turbulence=0.0)
    ladder = Ladder.build(Config(ladder=["grid", "mujoco-wind"], rungs=[RungConfig(), rc]), scene)
    r = ladder.top
    assert isinstance(r, MujocoWindRung) and r.name == "mujoco-wind"
    assert r.wind.params.speed == 2.0 and r.wind.params.direction_deg == 45.0
    assert r.wind.turbulence is None
    assert r.wind.mean == pytest.approx([math.sqrt(2), math.sqrt(2), 0.0])


@pytest.mark.parametrize(
    "key, value",
    [
        ("wind_speed", -1.0),
        ("gust_rate", -0.1),
        ("gust_duration", 0.0),
        ("turbulence", -2.0),
        ("safety_distance", -0.1),
        ("range_noise", -0.01),
        ("wind_direction_deg", math.inf),
    ],
)
def test_bad_wind_keys_are_config_errors(key: str, value: float) -> None:
    with pytest.raises(ConfigError, match=f"rungs\\[0\\].{key}"):
        Config(ladder=["mujoco-wind"], rungs=[RungConfig(**{key: value})])


def test_wind_params_from_a_rung_configs_keys():
    from mfrl.config import RungConfig

    assert WindParams.from_keys(RungConfig(), 1.5) == WindParams(altitude=1.5)
    rc = RungConfig(wind_speed=5.0, wind_direction_deg=90.0, gust_rate=0.2, turbulence=0.0)
    w = WindParams.from_keys(rc, 1.0)
    assert (w.speed, w.direction_deg, w.gust_rate, w.turbulence) == (5.0, 90.0, 0.2, 0.0)
