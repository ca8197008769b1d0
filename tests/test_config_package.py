"""The config package: every name the single-module ``mfrl.config`` had still imports from it,
each module is small, and one value read through it gives the same error as before."""

from __future__ import annotations

from pathlib import Path

import pytest

import mfrl.config as config
from mfrl.errors import ConfigError

#: The names of the former single module ``mfrl/config.py``.
NAMES = [
    "SCENES_DIR",
    "DEFAULT_SCENE",
    "RUNG_TYPES",
    "AGENTS",
    "RungConfig",
    "AgentConfig",
    "GPConfig",
    "EvalConfig",
    "Config",
    "resolve_scene",
    "validate",
    "_validate_m",
    "m_per_rung",
    "Range",
    "check_range",
    "MAX_PATH",
    "MAX_SEED",
    "MAX_SAMPLES",
    "MAX_RUNGS",
    "MAX_LEVEL",
    "MAX_RUNG_CELLS",
    "MAX_LENGTH",
    "MIN_CELL",
    "MAX_DT",
    "MAX_SPEED",
    "BIG",
    "MAX_COST",
    "MAX_M",
    "MAX_FIT_POINTS",
    "MAX_RESTARTS",
    "MAX_EPISODES",
    "GP_MEMORY_BUDGET",
    "GP_AGENTS",
    "GP_RANGE",
    "_SAMPLES",
    "_COUNT",
    "_NONNEG",
    "_SEED",
    "_SPEED",
    "_EPISODES",
    "gp_memory",
    "check_gp_memory",
    "check_rung_sizes",
    "_validate_mavlink",
    "_describe",
    "load_config",
    "load_dataclass",
    "MAX_FILE_BYTES",
    "read_toml",
    "_type_hints",
    "from_dict",
    "_coerce",
    "ConfigError",
]


def test_every_former_name_still_imports():
    assert [n for n in NAMES if not hasattr(config, n)] == []
    assert set(config.__all__) <= set(dir(config))


def test_no_config_module_is_over_400_lines():
    pkg = Path(config.__file__).parent
    sizes = {p.name: len(p.read_text().splitlines()) for p in pkg.glob("*.py")}
    assert len(sizes) >= 5 and max(sizes.values()) <= 400, sizes


def test_the_dataclasses_resolve_their_types_where_they_are_defined(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text('[[rungs]]\nconnect = "udpin:0.0.0.0:1"\nfence = "auto"\n[eval]\ncurve = "x"\n')
    with pytest.raises(ConfigError) as e:
        config.load_config(path)
    assert e.value.key == "eval.curve" and "'every', 'protocol'" in str(e.value)
    with pytest.raises(ConfigError, match=r"rungs\[0\]\.connect"):
        config.load_config(rungs=[{"connect": "bogus:1"}])
