"""Reading a configuration: a TOML file (size-capped, UTF-8) into typed dataclasses, every key
and type checked, with one-line errors naming the file, the key and what is allowed. The same
reader builds the run config (:func:`load_config`) and the GPQ config (mfrl.gpq.config)."""

from __future__ import annotations

import dataclasses
import functools
import tomllib
from pathlib import Path
from typing import Any, Literal, get_args, get_origin, get_type_hints

from mfrl.config.run_config import Config
from mfrl.errors import ConfigError


def _describe(tp: Any) -> str:
    if get_origin(tp) is Literal:
        return " or ".join(repr(v) for v in get_args(tp))
    return {int: "an integer", float: "a number", str: "a string", bool: "true or false"}.get(
        tp, str(tp)
    )


def load_config(path: str | Path | None = None, **overrides: Any) -> Config:
    """Read a TOML config (or the defaults) and apply top-level ``overrides`` (None = unset)."""
    return load_dataclass(Config, path, overrides)


def load_dataclass(cls: type, path: str | Path | None, overrides: dict[str, Any]) -> Any:
    """Dataclass ``cls`` from a TOML file (or its defaults) with top-level ``overrides`` applied
    (None = unset); a bad file or key is a :class:`ConfigError` naming the file and the key."""
    data: dict[str, Any] = {}
    source = None
    if path is not None:
        source = str(path)
        data = read_toml(Path(path), "--config")
    for key, value in overrides.items():
        if value is not None:
            data[key] = value
    try:
        return from_dict(cls, data, "")
    except ConfigError as e:
        if source:
            raise e.in_file(source) from None
        raise


#: Largest config file read, bytes: ample for any config (the resolved default is 2 KB).
MAX_FILE_BYTES = 1_000_000


def read_toml(path: Path, key: str) -> dict[str, Any]:
    """The table in the TOML file ``path``; any problem reading it is a ConfigError on ``key``
    naming the file (missing, a directory, unreadable, too large, not UTF-8, not TOML)."""
    try:
        with path.open("rb") as f:
            raw = f.read(MAX_FILE_BYTES + 1)
    except FileNotFoundError:
        raise ConfigError(key, f"no such file: {path}") from None
    except IsADirectoryError:
        raise ConfigError(key, f"{path} is a directory, not a TOML file") from None
    except OSError as e:
        raise ConfigError(key, f"cannot read {path}: {e.strerror or e}") from None
    if len(raw) > MAX_FILE_BYTES:
        raise ConfigError(key, f"{path} is larger than {MAX_FILE_BYTES:,} bytes")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise ConfigError(key, f"{path} is not UTF-8 text (byte {e.start})") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(key, f"{path} is not valid TOML: {e}") from None
    except RecursionError:
        raise ConfigError(key, f"{path} nests too deeply to be a config") from None


@functools.cache
def _type_hints(cls: type) -> dict[str, Any]:
    return get_type_hints(cls)


def from_dict(cls: type, data: dict[str, Any], prefix: str) -> Any:
    """Build dataclass ``cls`` from ``data``, checking every key and type."""
    if not isinstance(data, dict):
        raise ConfigError(prefix.rstrip(".") or "<root>", "must be a table")
    hints = _type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    kwargs: dict[str, Any] = {}
    for key, value in data.items():
        full = f"{prefix}{key}"
        if key not in names:
            raise ConfigError(full, f"unknown key; allowed: {', '.join(sorted(names))}")
        kwargs[key] = _coerce(hints[key], value, full)
    try:
        return cls(**kwargs)
    except TypeError as e:  # pragma: no cover - fields all have defaults
        raise ConfigError(prefix or "<root>", str(e)) from None


def _coerce(tp: Any, value: Any, key: str) -> Any:
    origin = get_origin(tp)
    if dataclasses.is_dataclass(tp):
        return from_dict(tp, value, f"{key}.")
    if origin is list:
        (item,) = get_args(tp)
        if isinstance(value, str) and item is str:
            names = [v.strip() for v in value.split(",")]
            for i, v in enumerate(names):
                if not v:
                    raise ConfigError(f"{key}[{i}]", f"empty name in {value!r}")
            value = names
        if not isinstance(value, list):
            raise ConfigError(key, f"must be a list, got {value!r}")
        return [_coerce(item, v, f"{key}[{i}]") for i, v in enumerate(value)]
    if origin is Literal:
        allowed = get_args(tp)
        if value not in allowed:
            raise ConfigError(key, f"got {value!r}; allowed: {', '.join(map(repr, allowed))}")
        return value
    if origin is not None:  # a union such as ``float | Literal["auto"]``
        for option in get_args(tp):
            try:
                return _coerce(option, value, key)
            except ConfigError:
                pass
        allowed = " or ".join(_describe(option) for option in get_args(tp))
        raise ConfigError(key, f"must be {allowed}, got {value!r}")
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(key, f"must be true or false, got {value!r}")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(key, f"must be an integer, got {value!r}")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(key, f"must be a number, got {value!r}")
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(key, f"must be a string, got {value!r}")
        return value
    raise ConfigError(key, f"unsupported type {tp}")  # pragma: no cover
