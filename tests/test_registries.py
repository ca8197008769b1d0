"""The names a config accepts are the names the registries build, and nothing else."""

from mfrl import agents, config, ladder


def test_every_rung_type_a_config_accepts_is_registered():
    assert sorted(config.RUNG_TYPES) == sorted(ladder.available())


def test_every_agent_a_config_accepts_is_registered():
    assert list(config.AGENTS) == list(agents.AGENTS)
    for name, cls in agents.AGENTS.items():
        assert cls.name == name
