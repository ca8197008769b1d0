"""Benchmark sweeps: many runs from one sweep file, on local processes or a Ray cluster.

A sweep file (TOML, docs/sweeps.md) names a base run config, the agents, the parameters to vary
and the seeds; the sweep is every combination of them. Each run gets its own run directory under
``OUT/runs/``; a directory that already holds ``summary.json`` is finished and is skipped when the
sweep is started again (an interrupted one is resumed from its sample log). At the end one table,
one row per run with its parameters and summary figures, is written as ``results.parquet`` and
``results.csv``, and the plots into ``OUT/plots/``.
"""

from __future__ import annotations

import copy
import itertools
import json
import math
import os
import re
import signal
import sys
import time
import warnings
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mfrl.config import AGENTS, Config, from_dict, read_toml
from mfrl.errors import ConfigError, MfrlError
from mfrl.evaluation.report import format_table, iqm_table, metric_columns
from mfrl.progress import ProgressBar
from mfrl.rundir_lock import SWEEP_LOCK, acquire, park
from mfrl.runlog import writes_to

SWEEP_KEYS = ("name", "base", "config", "agents", "vary", "seeds")
RESULTS = "results"  # results.parquet, results.csv
STATS_FILE = "stats.csv"  # IQM [95% CI] of the protocol's M2 and M4 per label
RUNS_DIR = "runs"
PLOTS_DIR = "plots"
SPEC_FILE = "sweep_spec.json"  # the config a sweep asked of a run directory


class SweepError(MfrlError):
    """A sweep file is malformed; the message names the sweep key and what is wrong."""

    def __init__(self, key: str, message: str, source: str | None = None):
        self.key = key
        prefix = f"{source}: " if source else ""
        super().__init__(f"{prefix}sweep key '{key}': {message}")


@dataclass(frozen=True)
class RunSpec:
    """One run of a sweep: its id (= directory name), agent label, varied values, seed, config."""

    id: str
    label: str
    params: dict[str, Any]
    seed: int
    config: dict[str, Any]


@dataclass
class Sweep:
    name: str
    path: Path
    agents: list[tuple[str, dict[str, Any]]]  # (label, dotted overrides incl. agent.name)
    vary: dict[str, list[Any]]
    seeds: list[int]
    base: dict[str, Any] = field(default_factory=dict)

    @property
    def n_runs(self) -> int:
        return len(self.agents) * math.prod(len(v) for v in self.vary.values()) * len(self.seeds)

    def runs(self) -> list[RunSpec]:
        """Every run: agents x the product of the varied values x seeds."""
        keys = list(self.vary)
        out = []
        for label, overrides in self.agents:
            for values in itertools.product(*(self.vary[k] for k in keys)):
                params = dict(zip(keys, values, strict=True))
                for seed in self.seeds:
                    data = copy.deepcopy(self.base)
                    for k, v in {**overrides, **params, "seed": seed}.items():
                        set_dotted(data, k, v)
                    out.append(RunSpec(run_id(label, params, seed), label, params, seed, data))
        _refuse_shared_ids(out, self.vary, str(self.path))
        return out


# --- reading ----------------------------------------------------------------------------------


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
    """A scene file's path relative to the sweep file made absolute (scene names stay)."""
    if isinstance(scene, str) and ("/" in scene or scene.endswith(".xml")):
        p = Path(scene)
        if not p.is_absolute():
            return str((sweep_file.parent / p).resolve())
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
            xs = np.linspace(start, stop, v["num"])
        else:
            step = v["step"]
            if step == 0 or (stop - start) * step < 0:
                raise SweepError(key, f"step {step} does not go from {start} to {stop}", src)
            n = math.floor((stop - start) / step + 1e-9) + 1
            xs = start + step * np.arange(n)
        ints = all(isinstance(v[k], int) for k in ("start", "stop", "step") if k in v)
        if ints and all(float(x).is_integer() for x in xs):
            return [int(x) for x in xs]
        return [round(float(x), 10) for x in xs]
    raise SweepError(key, f"must be a list or a range {{start, stop, step | num}}, got {v!r}", src)


def _seeds(v: Any, src: str) -> list[int]:
    if isinstance(v, int) and not isinstance(v, bool):
        if v < 1:
            raise SweepError("seeds", f"needs at least 1 seed, got {v}", src)
        return list(range(v))
    if isinstance(v, dict):
        if set(v) != {"start", "count"} or not all(isinstance(x, int) for x in v.values()):
            raise SweepError("seeds", "a seed range is {start = INT, count = INT}", src)
        return list(range(v["start"], v["start"] + v["count"]))
    if isinstance(v, list) and v and all(isinstance(x, int) for x in v):
        if len(set(v)) != len(v):
            raise SweepError("seeds", "a seed appears twice", src)
        return list(v)
    raise SweepError(
        "seeds", f"must be a count, a list of integers or {{start, count}}; got {v!r}", src
    )


def flatten(d: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested tables to dotted keys (lists, including lists of tables, are kept whole)."""
    out: dict[str, Any] = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(flatten(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def set_dotted(data: dict[str, Any], key: str, value: Any) -> None:
    """Set ``key`` such as ``agent.psi`` or ``rungs.0.noise`` (a list index) in ``data``."""
    parts = key.split(".")
    cur: Any = data
    for i, part in enumerate(parts):
        last = i == len(parts) - 1
        nxt_is_index = not last and parts[i + 1].isdigit()
        if isinstance(cur, list):
            if not part.isdigit():
                raise SweepError(key, f"{'.'.join(parts[:i])} is a list: {part!r} is no index")
            idx = int(part)
            while len(cur) <= idx:
                cur.append({})
            if last:
                cur[idx] = value
            else:
                if not isinstance(cur[idx], dict | list):
                    cur[idx] = [] if nxt_is_index else {}
                cur = cur[idx]
        elif isinstance(cur, dict):
            if last:
                cur[part] = value
            else:
                if not isinstance(cur.get(part), dict | list):
                    cur[part] = [] if nxt_is_index else {}
                cur = cur[part]
        else:
            raise SweepError(key, f"{'.'.join(parts[:i])} is not a table")


def run_id(label: str, params: dict[str, Any], seed: int) -> str:
    """The run's directory name: ``label__key=value__...__sSEED``. Values are exact (a float is
    written short only where that reads back as the same number) and escaped one to one (``/``
    is ``%2F``), so different values never share an id; a label's odd characters become ``_``."""
    parts = [_safe(label), *(f"{_safe(k)}={_escape(_fmt(v))}" for k, v in params.items())]
    return "__".join([*parts, f"s{seed}"])


def _safe(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9._=+-]", "_", text)


def _escape(text: str) -> str:
    """``text`` with every character but ``A-Za-z0-9._+-`` as ``%XX`` (its UTF-8 bytes)."""
    return re.sub(r"[^A-Za-z0-9._+-]", lambda m: "".join(f"%{b:02X}" for b in m[0].encode()), text)


def _fmt(v: Any) -> str:
    if isinstance(v, list):
        return "-".join(map(_fmt, v))
    if isinstance(v, float):
        short = f"{v:g}"
        return short if float(short) == v else repr(v)
    return str(v)


def _refuse_shared_ids(specs: list[RunSpec], vary: dict[str, list[Any]], src: str) -> None:
    """Two runs of a sweep never share a run directory: refuse the sweep if their ids meet."""
    seen: dict[str, RunSpec] = {}
    for spec in specs:
        other = seen.setdefault(spec.id, spec)
        if other is spec:
            continue
        if other.label != spec.label:
            raise SweepError(
                "agents",
                f"labels {other.label!r} and {spec.label!r} give the same run id {spec.id!r}; "
                "rename one",
                src,
            )
        for k, v in spec.params.items():
            w = other.params[k]
            if (type(v), v) != (type(w), w):
                raise SweepError(
                    f"vary.{k}", f"values {w!r} and {v!r} give the same run id {spec.id!r}", src
                )
        for k, values in vary.items():
            texts = [_fmt(v) for v in values]
            twice = next((t for t in texts if texts.count(t) > 1), None)
            if twice is not None:
                raise SweepError(f"vary.{k}", f"value {twice} appears twice", src)
        raise SweepError("vary", f"two runs share the id {spec.id!r}", src)  # pragma: no cover


# --- running ----------------------------------------------------------------------------------


def run_one(spec: dict[str, Any]) -> dict[str, Any]:
    """Run (or resume) one run in its directory, holding it throughout (a directory another
    writer holds is refused); return its summary and learning curve."""
    from mfrl.run import (
        SAMPLES_FILE,
        SUMMARY_FILE,
        execute,
        load_run_config,
        resolve_config,
        start_run_dir,
    )

    run_dir = Path(spec["dir"])
    lock = acquire(run_dir)
    try:
        check_spec(run_dir, spec["config"])
        if (run_dir / SUMMARY_FILE).exists():
            lock.release()
            return read_result(run_dir)
        if (run_dir / SAMPLES_FILE).exists():  # interrupted: continue its log
            cfg = load_run_config(run_dir)
        else:
            cfg = resolve_config(from_dict(Config, spec["config"], ""))
            start_run_dir(cfg, run_dir)
    except BaseException:
        lock.release()
        raise
    park(lock)  # execute takes it over and releases it
    execute(cfg, run_dir, plots=False)
    return read_result(run_dir)


def check_spec(run_dir: Path, config: dict[str, Any]) -> None:
    """Record the config a run was asked for (``sweep_spec.json``); refuse a run directory that
    was made for another one, so a changed sweep never passes old results off as new."""
    path = run_dir / SPEC_FILE
    if path.exists():
        if json.loads(path.read_text()) != json.loads(json.dumps(config)):
            raise MfrlError(
                f"{run_dir} was made by a sweep with another config for this run; "
                "use another --out (or remove the directory)"
            )
        return
    with writes_to(path):
        run_dir.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(config, indent=1, sort_keys=True) + "\n")


def read_result(run_dir: Path) -> dict[str, Any]:
    from mfrl.run import CURVE_FILE, SUMMARY_FILE, read_curve

    curve = read_curve(run_dir / CURVE_FILE)
    return {"summary": json.loads((run_dir / SUMMARY_FILE).read_text()), "curve": curve}


@dataclass
class SweepResult:
    out: Path
    rows: list[dict[str, Any]]
    ran: int
    skipped: int
    failed: dict[str, str]
    seconds: float
    files: list[Path]
    stats: str = ""  # the IQM [95% CI] table of M2 and M4 per label (stats.csv)


def run_sweep(
    sweep: Sweep,
    out: Path,
    *,
    workers: int = 1,
    ray_address: str | None = None,
    progress: bool = True,
    plots: bool = True,
    run: bool = True,
) -> SweepResult:
    """Run every run of ``sweep`` not finished yet under ``out``; write the table and plots
    (with ``run`` false: only the table and plots of the runs finished so far). A running sweep
    holds ``out`` (``sweep.lock``): a second one on the same directory is refused. Ctrl-C stops
    it: queued runs never start, and running ones stop (starting the sweep again resumes them)."""
    if not run:
        with writes_to(out):
            out.mkdir(parents=True, exist_ok=True)
        return _sweep(sweep, out, workers, ray_address, progress, plots, run)
    lock = acquire(out, SWEEP_LOCK)
    try:
        return _sweep(sweep, out, workers, ray_address, progress, plots, run)
    finally:
        lock.release()


def _sweep(
    sweep: Sweep,
    out: Path,
    workers: int,
    ray_address: str | None,
    progress: bool,
    plots: bool,
    run: bool,
) -> SweepResult:
    from mfrl.run import SUMMARY_FILE

    t0 = time.perf_counter()
    specs = sweep.runs()
    dirs = {s.id: out / RUNS_DIR / s.id for s in specs}
    done = {}
    for s in specs:
        if (dirs[s.id] / SUMMARY_FILE).exists():
            check_spec(dirs[s.id], s.config)
            done[s.id] = read_result(dirs[s.id])
    todo = [s for s in specs if s.id not in done] if run else []
    payload = [{"id": s.id, "dir": str(dirs[s.id]), "config": s.config} for s in todo]
    failed: dict[str, str] = {}
    bar = ProgressBar(
        f"runs ({len(done)} already done)",
        len(specs),
        completed=len(done),
        enabled=progress,
        remaining=True,
    )

    def finished(run: str, result: dict[str, Any] | None, error: str | None) -> None:
        if result is not None:
            _persist(dirs[run], result)
            done[run] = result
        else:
            failed[run] = error or "failed"
        bar.update(advance=1, status=f"[red]failed {run}[/red]" if error else run)

    with bar:
        if ray_address is not None:
            _run_ray(payload, ray_address, workers, finished)
        elif workers <= 1:
            for p in payload:
                try:
                    finished(p["id"], run_one(p), None)
                except Exception as e:  # a failed run must not stop the sweep
                    finished(p["id"], None, f"{type(e).__name__}: {e}")
        else:
            _run_pool(payload, workers, finished)
    rows = [table_row(s, done[s.id]) for s in specs if s.id in done]
    files = write_table(rows, out)
    stats = iqm_table(rows, list(sweep.vary))
    if stats:
        files.append(write_stats(stats, out))
    if plots and rows:
        curves = {s.id: done[s.id]["curve"] for s in specs if s.id in done}
        files += plot_sweep(rows, curves, out / PLOTS_DIR, list(sweep.vary))
    return SweepResult(
        out=out,
        rows=rows,
        ran=len(todo) - len(failed),
        skipped=len(done) - (len(todo) - len(failed)),
        failed=failed,
        seconds=time.perf_counter() - t0,
        files=files,
        stats=format_table(stats),
    )


def _persist(run_dir: Path, result: dict[str, Any]) -> None:
    """Keep a copy of a run's results where the driver runs (a Ray node may have written its
    run directory on another machine)."""
    from mfrl.run import CURVE_FILE, SUMMARY_FILE

    if (run_dir / SUMMARY_FILE).exists():
        return
    with writes_to(run_dir):
        run_dir.mkdir(parents=True, exist_ok=True)
        if result["curve"] and not (run_dir / CURVE_FILE).exists():
            lines = "".join(json.dumps(p) + "\n" for p in result["curve"])
            (run_dir / CURVE_FILE).write_text(lines)
        (run_dir / SUMMARY_FILE).write_text(json.dumps(result["summary"], indent=2) + "\n")


Finished = Callable[[str, "dict[str, Any] | None", "str | None"], None]


def _run_pool(payload: list[dict[str, Any]], workers: int, finished: Finished) -> None:
    """Runs on ``workers`` processes that die with this one. If this process is interrupted
    (Ctrl-C), runs that have not started never do, and the workers are stopped."""
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor, as_completed

    pool = ProcessPoolExecutor(
        max_workers=workers,
        mp_context=mp.get_context("spawn"),
        initializer=worker_init,
        initargs=(os.getpid(),),
    )
    try:
        futures = {pool.submit(_run_one_portably, p): p["id"] for p in payload}
        for fut in as_completed(futures):
            try:
                finished(futures[fut], fut.result(), None)
            except Exception as e:
                finished(futures[fut], None, _describe(e))
    except BaseException:
        _stop_pool(pool)
        raise
    pool.shutdown(wait=True)


def worker_init(driver: int) -> None:
    """A pool worker: Ctrl-C is the driver's to handle, and the worker dies with the driver
    (even one killed with SIGKILL), so no orphan goes on writing a run directory."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    die_with_parent()
    if os.getppid() != driver:  # the driver died before the worker could ask
        os._exit(1)


def die_with_parent() -> None:
    """Have the kernel SIGKILL this process when its parent ends (Linux); elsewhere, a thread
    that ends it once it has been orphaned."""
    if sys.platform.startswith("linux"):
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        pr_set_pdeathsig = 1
        if libc.prctl(pr_set_pdeathsig, int(signal.SIGKILL), 0, 0, 0) == 0:
            return
    import threading

    parent = os.getppid()

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, name="die-with-parent", daemon=True).start()


def _stop_pool(pool: Any) -> None:
    """Cancel the runs not started and end the workers (they may hold a queued run already).
    The executor has no public way to end its workers before Python 3.14, hence ``_processes``."""
    procs = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        p.terminate()
    for p in procs:
        p.join(timeout=10)
        if p.is_alive():
            p.kill()
            p.join(timeout=10)


class RunFailedError(Exception):
    """A run's error as one message: it crosses process boundaries where the original may not
    (an exception whose ``__init__`` takes other arguments than its message cannot be unpickled,
    and a pool that cannot unpickle a result breaks for every run still in it)."""


def _run_one_portably(spec: dict[str, Any]) -> dict[str, Any]:
    try:
        return run_one(spec)
    except Exception as e:
        raise RunFailedError(_describe(e)) from None


def _describe(e: BaseException) -> str:
    return str(e) if isinstance(e, RunFailedError) else f"{type(e).__name__}: {e}"


def _run_ray(payload: list[dict[str, Any]], address: str, workers: int, finished: Finished) -> None:
    """Ray's own API: one task per run (1 CPU each). ``local`` starts a local Ray instance with
    ``workers`` CPUs; any other address joins that cluster (``auto``, ``ray://host:10001``)."""
    try:
        import ray
    except ImportError:  # pragma: no cover - ray is a dependency
        raise MfrlError("--ray needs Ray: pip install ray") from None
    if address == "local":
        ray.init(
            num_cpus=max(1, workers),
            include_dashboard=False,
            log_to_driver=False,
            configure_logging=False,
        )
    else:
        ray.init(address=address, log_to_driver=False, configure_logging=False)
    try:
        task = ray.remote(num_cpus=1, max_retries=0)(_run_one_portably)
        pending = {task.remote(p): p["id"] for p in payload}
        try:
            while pending:
                ready, _ = ray.wait(list(pending), num_returns=1)
                for ref in ready:
                    run = pending.pop(ref)
                    try:
                        finished(run, ray.get(ref), None)
                    except Exception as e:  # Ray wraps the task's error
                        cause = getattr(e, "cause", None)
                        finished(run, None, _describe(cause if cause is not None else e))
        except BaseException:  # Ctrl-C: queued tasks never start, running ones stop
            for ref in pending:
                ray.cancel(ref, force=True)
            raise
    finally:
        ray.shutdown()


# --- the table --------------------------------------------------------------------------------


def table_row(spec: RunSpec, result: dict[str, Any]) -> dict[str, Any]:
    """One row of the results table: the run's parameters and its summary figures."""
    s = result["summary"]
    ev = s.get("eval", {})
    curve = s.get("curve") or {}
    total = s.get("total_samples") or 0
    row: dict[str, Any] = {
        "run": spec.id,
        "label": spec.label,
        "agent": s.get("agent"),
        "seed": spec.seed,
        **{k: _cell(v) for k, v in spec.params.items()},
        "rungs": ",".join(s.get("rungs", [])),
        "converged": s.get("converged"),
        "total_samples": total,
        "top_rung_samples": s.get("top_rung_samples"),
        "top_share": (s.get("top_rung_samples") or 0) / total if total else None,
        "cost": s.get("cost"),
        "switches": s.get("switches"),
        "episodes": s.get("episodes"),
        "eval_success_rate": ev.get("success_rate"),
        "eval_path_ratio": ev.get("path_ratio"),
        "eval_mean_return": ev.get("mean_return"),
        "eval_mean_discounted_return": ev.get("mean_discounted_return"),
        "top_samples_to_success": curve.get("top_samples_to_success"),
        "total_samples_to_success": curve.get("total_samples_to_success"),
        "learn_s": s.get("learn_s"),
        "wall_s": s.get("wall_s"),
    }
    for i, n in enumerate(s.get("samples_per_rung", [])):
        row[f"samples_rung{i}"] = n
    row.update(metric_columns(s))  # the evaluation protocol's M2-M5
    return row


def _cell(v: Any) -> Any:
    return ",".join(map(str, v)) if isinstance(v, list) else v


def write_table(rows: list[dict[str, Any]], out: Path) -> list[Path]:
    """``results.parquet`` and ``results.csv`` (every row has every column; missing: null)."""
    import pyarrow as pa
    import pyarrow.csv as pacsv
    import pyarrow.parquet as pq

    columns: list[str] = []
    for r in rows:
        columns += [k for k in r if k not in columns]
    table = pa.table({c: [r.get(c) for r in rows] for c in columns})
    pq.write_table(table, out / f"{RESULTS}.parquet")
    pacsv.write_csv(table, out / f"{RESULTS}.csv")
    return [out / f"{RESULTS}.parquet", out / f"{RESULTS}.csv"]


def write_stats(stats: list[dict[str, Any]], out: Path) -> Path:
    """``stats.csv``: per label (and varied values), IQM [95% CI] of M2 and M4."""
    import csv

    path = out / STATS_FILE
    cols = list(dict.fromkeys(k for r in stats for k in r))
    with writes_to(path), open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, fieldnames=cols)
        w.writeheader()
        w.writerows(stats)
    return path


def read_table(out: Path) -> list[dict[str, Any]]:
    import pyarrow.parquet as pq

    return pq.read_table(out / f"{RESULTS}.parquet").to_pylist()


# --- summaries and plots ----------------------------------------------------------------------


def quartiles(values: Iterable[float | None]) -> tuple[float, float, float, int]:
    """Median, 25th and 75th percentile of the finite values, and how many there were."""
    xs = np.array([v for v in values if v is not None and np.isfinite(v)], dtype=float)
    if xs.size == 0:
        return (math.nan, math.nan, math.nan, 0)
    q25, q50, q75 = np.percentile(xs, [25, 50, 75])
    return float(q50), float(q25), float(q75), int(xs.size)


def curve_values(points: list[dict[str, Any]], xs: np.ndarray, key: str) -> np.ndarray:
    """A run's learning curve at top-rung sample counts ``xs``: the last point at or before each
    x (a finished run keeps its final value); NaN before the first point."""
    out = np.full(len(xs), np.nan)
    if not points:
        return out
    px = np.array([p["top_samples"] for p in points])
    py = np.array([p[key] for p in points], dtype=float)
    idx = np.searchsorted(px, xs, side="right") - 1
    ok = idx >= 0
    out[ok] = py[idx[ok]]
    return out


def plot_sweep(
    rows: list[dict[str, Any]], curves: dict[str, list], out: Path, varied: list[str]
) -> list[Path]:
    """Generic plots: each varied number against top-rung samples and share (median, IQR, one
    line per label), and the learning curves if the runs recorded them."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    files = []
    labels = list(dict.fromkeys(r["label"] for r in rows))
    for key in varied:
        xs = sorted({r[key] for r in rows if isinstance(r.get(key), int | float)})
        if not xs:
            continue
        others = [k for k in varied if k != key]
        fig, axes = plt.subplots(1, 2, figsize=(11, 4))
        for label in labels:
            groups = sorted({tuple(r.get(k) for k in others) for r in rows if r["label"] == label})
            for g in groups:
                sel = [
                    r for r in rows if r["label"] == label and tuple(r.get(k) for k in others) == g
                ]
                name = label + "".join(f", {k}={v}" for k, v in zip(others, g, strict=True))
                for ax, col in zip(axes, ("top_rung_samples", "top_share"), strict=True):
                    q = [quartiles(r[col] for r in sel if r.get(key) == x) for x in xs]
                    med, lo, hi = (np.array([t[i] for t in q]) for i in range(3))
                    ax.plot(xs, med, marker="o", label=name)
                    ax.fill_between(xs, lo, hi, alpha=0.2)
        for ax, col in zip(axes, ("top-rung samples", "top-rung share of samples"), strict=True):
            ax.set_xlabel(key)
            ax.set_ylabel(col)
            ax.grid(alpha=0.3)
        axes[0].legend(fontsize=7)
        fig.suptitle(f"median and interquartile range over seeds: {key}")
        path = out / f"vary_{re.sub(r'[^A-Za-z0-9]+', '_', key)}.png"
        fig.savefig(path, dpi=110, bbox_inches="tight")
        plt.close(fig)
        files.append(path)
    if any(curves.values()):
        fig, ax = plt.subplots(figsize=(7, 4.2))
        xmax = max((p["top_samples"] for c in curves.values() for p in c), default=1)
        grid = np.linspace(0, xmax, 200)
        for label in labels:
            ids = [r["run"] for r in rows if r["label"] == label and curves.get(r["run"])]
            if not ids:
                continue
            m = np.array([curve_values(curves[i], grid, "mean_discounted_return") for i in ids])
            with warnings.catch_warnings():  # columns before a run's first point are NaN
                warnings.simplefilter("ignore", RuntimeWarning)
                lo, med, hi = np.nanpercentile(m, [25, 50, 75], axis=0)
            ax.plot(grid, med, label=f"{label} (n={len(ids)})")
            ax.fill_between(grid, lo, hi, alpha=0.2)
        ax.set_xlabel("top-rung samples")
        ax.set_ylabel("discounted return from the start")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        path = out / "learning_curves.png"
        fig.savefig(path, dpi=110, bbox_inches="tight")
        plt.close(fig)
        files.append(path)
    return files
