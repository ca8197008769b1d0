"""The sweep file (TOML, docs/sweeps.md): reading it and checking every run before any starts.

Each agent entry, each varied value and then every run's config is validated as a run config,
and every scene the runs use is loaded; a problem is one ``SweepError`` naming the sweep key.
"""

from __future__ import annotations

import copy
import math
from pathlib import Path
from typing import Any

import numpy as np

from mfrl.config import AGENTS, Config, from_dict, read_toml, resolve_scene
from mfrl.errors import ConfigError, MfrlError
from mfrl.sweep.spec import RunSpec, Sweep, SweepError, flatten, set_dotted

SWEEP_KEYS = ("name", "base", "config", "agents", "vary", "seeds")
#: The most runs one sweep may have (and so the most values of a varied key, or seeds). Every
#: run's config is checked before any starts, about 2 ms a run on a loaded core: 3 to 4 minutes
#: at the cap. Checked before a range or a seed count is expanded, so no sweep file allocates
#: or checks without bound.
MAX_SWEEP_RUNS = 100_000


def load_sweep(path: str | Path) -> Sweep:
    """Read and check a sweep file; every run's config is validated before anything runs."""
    path = Path(path)
    src = str(path)
    try:
        raw = read_toml(path, "<file>")
    except ConfigError as e:
        raise SweepError("<file>", e.message) from None  # the message names the file
    for key in raw:
        if key not in SWEEP_KEYS:
            raise SweepError(key, f"unknown key; allowed: {', '.join(SWEEP_KEYS)}", src)
    base: dict[str, Any] = {}
    if "base" in raw:
        if not isinstance(raw["base"], str):
            raise SweepError("base", f"must be a path to a run config, got {raw['base']!r}", src)
        base_path = (path.parent / raw["base"]).resolve()
        try:
            base = read_toml(base_path, "base")
        except ConfigError as e:
            raise SweepError("base", e.message, src) from None
    config = raw.get("config", {})
    if not isinstance(config, dict):
        raise SweepError("config", "must be a table of run-config keys", src)
    for k, v in flatten(config).items():
        set_dotted(base, k, v)
    # A relative scene path, in the base config or varied, is relative to the sweep file.
    if "scene" in base:
        base["scene"] = _scene_path(base["scene"], path)
    # The shared part is checked as the first listed agent would run it (a budget may suit a
    # tabular learner and not a GP one); every run is checked with its own agent below.
    probe = copy.deepcopy(base)
    if first := _first_agent_name(raw.get("agents", ["gp-mfrl"])):
        set_dotted(probe, "agent.name", first)
    _check(probe, "config", src)
    agents = _agents(raw.get("agents", ["gp-mfrl"]), base, src)
    vary = _vary(raw.get("vary", {}), probe, src)
    if "scene" in vary:
        vary["scene"] = [_scene_path(v, path) for v in vary["scene"]]
    seeds = _seeds(raw.get("seeds", 1), src)
    n_runs = len(agents) * math.prod(len(v) for v in vary.values()) * len(seeds)
    if n_runs > MAX_SWEEP_RUNS:
        raise SweepError(
            "vary" if vary else "seeds",
            f"{len(agents)} agents x {' x '.join(str(len(v)) for v in vary.values()) or '1'} "
            f"varied values x {len(seeds)} seeds make {n_runs:,} runs; "
            f"at most {MAX_SWEEP_RUNS:,} in one sweep",
            src,
        )
    name = raw.get("name", path.stem)
    if not isinstance(name, str):
        raise SweepError("name", f"must be a string, got {name!r}", src)
    sweep = Sweep(name=name, path=path, agents=agents, vary=vary, seeds=seeds, base=base)
    specs = sweep.runs()
    # cross-field checks (e.g. rungs beyond the ladder)
    configs = [_check(spec.config, f"run {spec.id}", src) for spec in specs]
    _check_scenes(specs, configs, "vary.scene" if "scene" in vary else "config.scene", src)
    return sweep


def _check_scenes(specs: list[RunSpec], configs: list[Config], key: str, src: str) -> None:
    """Load every scene the runs use and resolve every run's rungs against it (the checks that
    need the scene: cells per rung, a GP learner's memory), before any run starts."""
    from mfrl.ladder import resolve_rungs
    from mfrl.world.scene import load_scene

    scenes: dict[Path, Any] = {}
    for spec, cfg in zip(specs, configs, strict=True):
        path = cfg.scene_path().resolve()
        try:
            if path not in scenes:
                scenes[path] = load_scene(path)
            resolve_rungs(cfg, scenes[path])
        except ConfigError as e:
            raise SweepError(f"run {spec.id}", str(e), src) from None
        except MfrlError as e:
            raise SweepError(key, str(e), src) from None


def _scene_path(scene: Any, sweep_file: Path) -> Any:
    """A scene file's path relative to the sweep file made absolute; scene names stay, those of
    a subdirectory of ``scenes/`` too (``suite/maze_11x11_shortcuts_s1``: no ``.xml``, and no
    such file beside the sweep file), so run ids and configs do not depend on the checkout."""
    if isinstance(scene, str) and ("/" in scene or scene.endswith(".xml")):
        p = Path(scene)
        if p.is_absolute():
            return scene
        beside = sweep_file.parent / p
        if p.suffix == "" and not beside.exists() and resolve_scene(scene).exists():
            return scene
        return str(beside.resolve())
    return scene


def _check(data: dict[str, Any], where: str, src: str) -> Config:
    try:
        return from_dict(Config, data, "")
    except ConfigError as e:
        key = where if where.startswith("run ") else _join(where, e.key)
        raise SweepError(key, str(e), src) from None


def _first_agent_name(value: Any) -> str | None:
    """The name of the first entry of a sweep's ``agents`` list, if it has a plain one."""
    item = value[0] if isinstance(value, list) and value else None
    name = item.get("name") if isinstance(item, dict) else item
    return name if name in AGENTS else None  # an unknown one is reported as agents[0]


def _join(where: str, key: str) -> str:
    return f"{where}.{key}" if where == "config" else where


def _agents(value: Any, base: dict[str, Any], src: str) -> list[tuple[str, dict[str, Any]]]:
    if not isinstance(value, list) or not value:
        raise SweepError("agents", "must be a non-empty list of agent names or tables", src)
    out, labels = [], set()
    for i, item in enumerate(value):
        key = f"agents[{i}]"
        if isinstance(item, str):
            label, overrides = item, {"agent.name": item}
        elif isinstance(item, dict):
            flat = flatten(item)
            name = flat.pop("name", None)
            label = flat.pop("label", name)
            if not isinstance(name, str):
                raise SweepError(f"{key}.name", "every agent table needs name = AGENT", src)
            if not isinstance(label, str):
                raise SweepError(f"{key}.label", f"must be a string, got {label!r}", src)
            overrides = {"agent.name": name, **flat}
        else:
            raise SweepError(key, f"must be an agent name or a table, got {item!r}", src)
        if label in labels:
            raise SweepError(key, f"label {label!r} appears twice; give each a label", src)
        labels.add(label)
        for k, v in overrides.items():
            data = copy.deepcopy(base)
            try:
                set_dotted(data, k, v)
            except SweepError as e:
                raise SweepError(f"{key}.{k}", str(e).split(": ", 1)[-1], src) from None
            try:
                from_dict(Config, data, "")
            except ConfigError as e:
                raise SweepError(f"{key}.{k}" if k != "agent.name" else key, str(e), src) from None
        out.append((label, overrides))
    return out


def _vary(value: Any, base: dict[str, Any], src: str) -> dict[str, list[Any]]:
    if not isinstance(value, dict):
        raise SweepError("vary", "must be a table of dotted keys to lists or ranges", src)
    out: dict[str, list[Any]] = {}
    for k, v in _flatten_vary(value).items():
        key = f"vary.{k}"
        values = _values(v, key, src)
        for x in values:
            data = copy.deepcopy(base)
            try:
                set_dotted(data, k, x)
                from_dict(Config, data, "")
            except (ConfigError, SweepError) as e:
                raise SweepError(key, f"value {x!r}: {e}", src) from None
        out[k] = values
    return out


def _flatten_vary(d: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """Dotted keys down to a list or a range table (``{start, stop, step | num}``)."""
    out: dict[str, Any] = {}
    for k, v in d.items():
        full = f"{prefix}{k}"
        if isinstance(v, dict) and not ({"start", "stop"} & set(v)):
            out.update(_flatten_vary(v, f"{full}."))
        else:
            out[full] = v
    return out


def _values(v: Any, key: str, src: str) -> list[Any]:
    if isinstance(v, list):
        if not v:
            raise SweepError(key, "needs at least one value", src)
        _cap(len(v), key, "values", src)
        return v
    if isinstance(v, dict):
        extra = set(v) - {"start", "stop", "step", "num"}
        if extra:
            raise SweepError(
                key,
                f"unknown range key {sorted(extra)[0]!r}; use start, stop, and step or num",
                src,
            )
        try:
            start, stop = v["start"], v["stop"]
        except KeyError as e:
            raise SweepError(key, f"a range needs {e.args[0]}", src) from None
        if ("step" in v) == ("num" in v):
            raise SweepError(key, "a range needs exactly one of step and num", src)
        if not all(isinstance(x, int | float) and not isinstance(x, bool) for x in v.values()):
            raise SweepError(key, "range bounds, step and num must be numbers", src)
        if "num" in v:
            if not isinstance(v["num"], int) or v["num"] < 1:
                raise SweepError(key, f"num must be an integer >= 1, got {v['num']}", src)
            _cap(v["num"], key, "values", src)
            xs = np.linspace(start, stop, v["num"])
        else:
            step = v["step"]
            if step == 0 or (stop - start) * step < 0:
                raise SweepError(key, f"step {step} does not go from {start} to {stop}", src)
            if not all(math.isfinite(x) for x in (start, stop, step)):
                raise SweepError(key, "range bounds and step must be finite", src)
            n = math.floor((stop - start) / step + 1e-9) + 1
            _cap(n, key, "values", src)
            xs = start + step * np.arange(n)
        ints = all(isinstance(v[k], int) for k in ("start", "stop", "step") if k in v)
        if ints and all(float(x).is_integer() for x in xs):
            return [int(x) for x in xs]
        return [round(float(x), 10) for x in xs]
    raise SweepError(key, f"must be a list or a range {{start, stop, step | num}}, got {v!r}", src)


def _cap(n: int, key: str, what: str, src: str) -> None:
    """Refuse ``n`` values (or seeds) of one key beyond what a sweep may run."""
    if n > MAX_SWEEP_RUNS:
        raise SweepError(key, f"{n:,} {what}; a sweep runs at most {MAX_SWEEP_RUNS:,}", src)


def _seeds(v: Any, src: str) -> list[int]:
    if isinstance(v, int) and not isinstance(v, bool):
        if v < 1:
            raise SweepError("seeds", f"needs at least 1 seed, got {v}", src)
        _cap(v, "seeds", "seeds", src)
        return list(range(v))
    if isinstance(v, dict):
        if set(v) != {"start", "count"} or not all(isinstance(x, int) for x in v.values()):
            raise SweepError("seeds", "a seed range is {start = INT, count = INT}", src)
        if v["count"] < 1:
            raise SweepError("seeds", f"needs at least 1 seed, got count = {v['count']}", src)
        _cap(v["count"], "seeds", "seeds", src)
        return list(range(v["start"], v["start"] + v["count"]))
    if isinstance(v, list) and v and all(isinstance(x, int) for x in v):
        if len(set(v)) != len(v):
            raise SweepError("seeds", "a seed appears twice", src)
        return list(v)
    raise SweepError(
        "seeds", f"must be a count, a list of integers or {{start, count}}; got {v!r}", src
    )
