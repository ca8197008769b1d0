import pytest

from mfrl.config import Config, load_config
from mfrl.errors import ConfigError


def test_defaults_are_valid_and_round_trip(tmp_path):
    cfg = load_config()
    assert cfg.ladder == ["grid", "mujoco", "mujoco-wind"]
    path = tmp_path / "c.toml"
    path.write_text(cfg.to_toml())
    assert load_config(path).to_dict() == cfg.to_dict()


def test_file_values_and_overrides(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text(
        'seed = 3\nladder = ["grid"]\n[agent]\npsi = 0.2\nPsi = 0.5\n'
        "[[rungs]]\nnoise = 0.25\nlevel = 1\n"
    )
    cfg = load_config(path, seed=7, ladder="grid,grid")
    assert cfg.seed == 7
    assert cfg.ladder == ["grid", "grid"]
    assert cfg.agent.psi == 0.2 and cfg.agent.Psi == 0.5
    assert cfg.rung(0).noise == 0.25 and cfg.rung(0).level == 1
    assert cfg.rung(1).noise == "auto"


@pytest.mark.parametrize(
    ("overrides", "key", "allowed"),
    [
        ({"ladder": "grid,warp"}, "ladder[1]", "grid, mujoco"),
        ({"agent": {"psy": 1}}, "agent.psy", "allowed: Psi"),
        ({"agent": {"gamma": 1.5}}, "agent.gamma", "[0, 1)"),
        ({"gp": {"refit": "sometimes"}}, "gp.refit", "'doubling', 'never'"),
        ({"rungs": [{"noise": "loud"}]}, "rungs[0].noise", "a number or 'auto'"),
        ({"rungs": [{"cost": -1.0}]}, "rungs[0].cost", "(0, 1e+18]"),
        ({"max_samples": 0}, "max_samples", "1..1000000"),
        ({"gp": {"length_scales": [1.0, 2.0]}}, "gp.length_scales", "4 positive"),
        ({"seed": "zero"}, "seed", "integer"),
        ({"warp": 1}, "warp", "allowed: agent"),
    ],
)
def test_bad_values_name_the_key_and_what_is_allowed(overrides, key, allowed):
    with pytest.raises(ConfigError) as e:
        load_config(**overrides)
    assert e.value.key == key
    assert allowed in str(e.value)


def test_bad_toml_names_the_file(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text("seed = = 1\n")
    with pytest.raises(ConfigError, match=r"broken\.toml"):
        load_config(path)


def test_error_in_file_names_the_file(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text("[agent]\nhistory = -3\n")
    with pytest.raises(ConfigError, match=r"c\.toml: config key 'agent.history'"):
        load_config(path)


def test_more_rung_tables_than_rungs():
    with pytest.raises(ConfigError, match="rungs"):
        Config(ladder=["grid"], rungs=[{}, {}])  # type: ignore[list-item]
