"""Typed, validated run configuration, read from TOML.

A config file holds any subset of the keys in docs/config.md; everything else takes its default.
Unknown keys and bad values raise :class:`~mfrl.errors.ConfigError` naming the key and what is
allowed. The modules, each importing only those after it:

- ``loading``: TOML file -> dataclasses, every key and type checked (:func:`load_config`);
- ``run_config``: :class:`Config`, its cross-field rules and the caps that need the scene;
- ``mavlink_keys``: the keys of a ``mavlink`` rung;
- ``sections``: the ``[agent]``, ``[gp]``, ``[eval]`` and ``[[rungs]]`` dataclasses;
- ``limits``: :class:`Range`, the range of every number and the size caps.

This package re-exports their names, so ``from mfrl.config import Config, load_config`` works.
"""

from mfrl.config.limits import (
    _COUNT,
    _EPISODES,
    _NONNEG,
    _SAMPLES,
    _SEED,
    _SPEED,
    BIG,
    GP_MEMORY_BUDGET,
    GP_RANGE,
    MAX_COST,
    MAX_DT,
    MAX_EPISODES,
    MAX_FIT_POINTS,
    MAX_LENGTH,
    MAX_LEVEL,
    MAX_M,
    MAX_PATH,
    MAX_RESTARTS,
    MAX_RUNG_CELLS,
    MAX_RUNGS,
    MAX_SAMPLES,
    MAX_SEED,
    MAX_SPEED,
    MIN_CELL,
    RANGES,
    Range,
    check_range,
)
from mfrl.config.loading import (
    MAX_FILE_BYTES,
    _coerce,
    _describe,
    _type_hints,
    from_dict,
    load_config,
    load_dataclass,
    read_toml,
)
from mfrl.config.mavlink_keys import validate_mavlink
from mfrl.config.mavlink_keys import validate_mavlink as _validate_mavlink
from mfrl.config.run_config import (
    DEFAULT_SCENE,
    SCENES_DIR,
    Config,
    _validate_m,
    check_gp_memory,
    check_rung_sizes,
    gp_memory,
    m_per_rung,
    resolve_scene,
    validate,
)
from mfrl.config.sections import (
    AGENTS,
    GP_AGENTS,
    RUNG_TYPES,
    AgentConfig,
    EvalConfig,
    GPConfig,
    RungConfig,
)
from mfrl.errors import ConfigError

__all__ = [
    "AGENTS",
    "BIG",
    "DEFAULT_SCENE",
    "GP_AGENTS",
    "GP_MEMORY_BUDGET",
    "GP_RANGE",
    "MAX_COST",
    "MAX_DT",
    "MAX_EPISODES",
    "MAX_FILE_BYTES",
    "MAX_FIT_POINTS",
    "MAX_LENGTH",
    "MAX_LEVEL",
    "MAX_M",
    "MAX_PATH",
    "MAX_RESTARTS",
    "MAX_RUNGS",
    "MAX_RUNG_CELLS",
    "MAX_SAMPLES",
    "MAX_SEED",
    "MAX_SPEED",
    "MIN_CELL",
    "RANGES",
    "RUNG_TYPES",
    "SCENES_DIR",
    "AgentConfig",
    "Config",
    "ConfigError",
    "EvalConfig",
    "GPConfig",
    "Range",
    "RungConfig",
    "check_gp_memory",
    "check_range",
    "check_rung_sizes",
    "from_dict",
    "gp_memory",
    "load_config",
    "load_dataclass",
    "m_per_rung",
    "read_toml",
    "resolve_scene",
    "validate",
    "validate_mavlink",
]
# The private helpers of the single module this package replaced stay importable.
_PRIVATE = (
    _COUNT,
    _EPISODES,
    _NONNEG,
    _SAMPLES,
    _SEED,
    _SPEED,
    _coerce,
    _describe,
    _type_hints,
    _validate_m,
    _validate_mavlink,
)
