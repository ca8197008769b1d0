"""The names a config accepts are the names the registries build; its defaults are the models'."""

from mfrl import agents, config, ladder
from mfrl.dynamics import VelocityModel
from mfrl.rungs.mujoco import RANGE_NOISE
from mfrl.world.wind import WindParams


def test_every_rung_type_a_config_accepts_is_registered():
    assert sorted(config.RUNG_TYPES) == sorted(ladder.available())


def test_every_agent_a_config_accepts_is_registered():
    assert list(config.AGENTS) == list(agents.AGENTS)
    for name, cls in agents.AGENTS.items():
        assert cls.name == name


def test_a_rung_configs_defaults_are_the_models():
    rc = config.RungConfig()
    assert WindParams.from_keys(rc, 1.0) == WindParams(altitude=1.0)
    assert rc.range_noise == RANGE_NOISE


def test_the_velocity_gp_takes_its_settings_from_the_config():
    gp = config.GPConfig(signal_var=2.0, noise_var=0.05, optimize=False)
    model = VelocityModel(gp)
    assert model.gp.kernel.signal_var == 2.0 and model.gp.noise_var == 0.05
