"""What a sweep is: its runs (agents x varied values x seeds), their configs and run ids.

A run id is the run's directory name; ids are exact and one to one, and a sweep whose runs would
share one is refused (docs/sweeps.md).
"""

from __future__ import annotations

import copy
import itertools
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mfrl.errors import MfrlError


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
    """A checked sweep file: its agents, varied values, seeds and the base config of every run."""

    name: str
    path: Path
    agents: list[tuple[str, dict[str, Any]]]  # (label, dotted overrides incl. agent.name)
    vary: dict[str, list[Any]]
    seeds: list[int]
    base: dict[str, Any] = field(default_factory=dict)

    @property
    def n_runs(self) -> int:
        """How many runs the sweep has."""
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


# --- dotted keys ------------------------------------------------------------------------------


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


# --- run ids ----------------------------------------------------------------------------------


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
