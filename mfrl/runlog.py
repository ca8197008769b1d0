"""The append-only run log: one JSON object per sample, flushed as it is written.

A run killed at any moment (even ``kill -9``) leaves every complete line intact; a torn last
line is dropped (with a warning) when the log is reopened, so a resumed run neither loses nor
repeats a sample. Replaying checks every line: a line that is not a sample, or a sample whose
``i`` is not the next one (a duplicated or missing sample), is a :class:`LogError` naming
``samples.jsonl:LINE``. A run directory that cannot be written is a :class:`WriteError`.
"""

from __future__ import annotations

import hashlib
import json
import os
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np

from mfrl.core import Transition
from mfrl.errors import MfrlError


class LogError(MfrlError):
    """A line of a sample log is not the sample it should be."""

    def __init__(self, path: str | Path, line: int, message: str):
        self.path = Path(path)
        self.line = line
        super().__init__(f"{path}:{line}: {message}")


class WriteError(MfrlError):
    """A file of a run directory cannot be written (read-only, missing, full, ...) or read."""

    def __init__(self, error: OSError, target: str | Path, verb: str = "write"):
        where = error.filename if error.filename is not None else target
        super().__init__(f"cannot {verb} {where}: {error.strerror or error}")


class TornLineWarning(UserWarning):
    """A half-written last line was dropped from a sample log."""


@contextmanager
def writes_to(target: str | Path, verb: str = "write") -> Iterator[None]:
    """Report an ``OSError`` raised in the block as one :class:`WriteError` line."""
    try:
        yield
    except OSError as e:
        raise WriteError(e, target, verb) from None


@dataclass
class Sample:
    """One logged learning sample: what the run log stores, one JSON object per line."""

    i: int
    rung: str
    rung_index: int
    state: list[float]
    action: int
    next_state: list[float]
    reward: float
    done: bool
    variance: float
    info: dict[str, Any] = field(default_factory=dict)

    def transition(self) -> Transition:
        return Transition(
            np.asarray(self.state),
            self.action,
            np.asarray(self.next_state),
            self.reward,
            self.done,
            self.info,
        )


class RunLog:
    """Append samples to ``path`` (JSON lines); read back the complete ones."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        with writes_to(self.path):
            repair_log(self.path)
            self._fh: IO[str] = open(self.path, "a", encoding="utf-8")  # noqa: SIM115

    def append(self, sample: Sample) -> None:
        with writes_to(self.path):
            self._fh.write(json.dumps(asdict(sample), separators=(",", ":")) + "\n")
            self._fh.flush()

    def close(self) -> None:
        if not self._fh.closed:
            with writes_to(self.path):
                try:
                    self._fh.flush()
                    os.fsync(self._fh.fileno())
                finally:
                    self._fh.close()

    def __enter__(self) -> RunLog:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def repair_log(path: str | Path) -> bool:
    """Cut a half-written last line (no trailing newline, or not valid JSON: a write stopped
    by a crash), with a :class:`TornLineWarning`. Return whether a line was cut."""
    path = Path(path)
    if not path.exists():
        return False
    with open(path, "r+b") as fh:
        size = fh.seek(0, os.SEEK_END)
        start = _last_line_start(fh, size)
        fh.seek(start)
        last = fh.read()
        if not last or (last.endswith(b"\n") and _parse(last) is not None):
            return False
        fh.truncate(start)
    line = count_lines(path) + 1
    warnings.warn(
        f"{path}:{line}: dropped a half-written last line (its writer was stopped mid-write)",
        TornLineWarning,
        stacklevel=2,
    )
    return True


def _last_line_start(fh: IO[bytes], size: int, block: int = 1 << 16) -> int:
    """Offset of the first byte of the file's last line (a trailing newline ends that line)."""
    end = size - 1  # a newline in the last byte ends the last line; look before it
    while end > 0:
        lo = max(0, end - block)
        fh.seek(lo)
        chunk = fh.read(end - lo)
        nl = chunk.rfind(b"\n")
        if nl >= 0:
            return lo + nl + 1
        end = lo
    return 0


def count_lines(path: str | Path) -> int:
    """Complete lines in ``path`` (0 if it does not exist)."""
    path = Path(path)
    if not path.exists():
        return 0
    n = 0
    with open(path, "rb") as fh:
        while chunk := fh.read(1 << 20):
            n += chunk.count(b"\n")
    return n


def read_samples(
    path: str | Path, *, n_rungs: int | None = None, strict: bool = False
) -> Iterator[Sample]:
    """The samples of a log, in order, each checked: a JSON sample whose ``i`` is its position
    (and whose ``rung_index`` is below ``n_rungs``, if given). A bad line is a
    :class:`LogError` naming ``path:LINE``, except a torn last line, which is skipped unless
    ``strict`` (:func:`repair_log` has cut it before a log is replayed)."""
    path = Path(path)
    if not path.exists():
        return
    with writes_to(path, "read"), open(path, "rb") as fh:  # the consumer's errors stay its own
        for line, raw, last in _numbered(fh):
            obj = _parse(raw) if raw.endswith(b"\n") else None
            if obj is None and last and not strict:
                return
            yield _sample(path, line, raw, obj, line - 1, n_rungs)


def _numbered(fh: IO[bytes]) -> Iterator[tuple[int, bytes, bool]]:
    """(line number, line, whether it is the last) for each line of ``fh``."""
    line, raw = 1, fh.readline()
    while raw:
        nxt = fh.readline()
        yield line, raw, not nxt
        line, raw = line + 1, nxt


def _parse(raw: bytes) -> dict[str, Any] | None:
    try:
        obj = json.loads(raw)
    except ValueError:  # JSONDecodeError and UnicodeDecodeError
        return None
    return obj if isinstance(obj, dict) else None


def _sample(
    path: Path, line: int, raw: bytes, obj: dict[str, Any] | None, i: int, n_rungs: int | None
) -> Sample:
    if obj is None:
        what = "no newline at its end" if not raw.endswith(b"\n") else "not a JSON object"
        raise LogError(path, line, f"not a sample ({what}): {_clip(raw)}")
    try:
        sample = Sample(**obj)
    except TypeError as e:
        raise LogError(path, line, f"not a sample ({e}): {_clip(raw)}") from None
    if sample.i != i:
        if isinstance(sample.i, int) and sample.i < i:
            why = "repeats an earlier sample (a duplicated line, or two writers)"
        else:
            why = "skips samples (lines are missing)"
        raise LogError(path, line, f"sample i={sample.i!r} where i={i} was expected: {why}")
    if n_rungs is not None and not (
        isinstance(sample.rung_index, int) and 0 <= sample.rung_index < n_rungs
    ):
        rung = sample.rung_index
        raise LogError(
            path, line, f"rung_index {rung!r} is not a rung of the {n_rungs}-rung ladder"
        )
    return sample


def _clip(raw: bytes, n: int = 60) -> str:
    text = raw.decode("utf-8", "replace").rstrip("\n")
    return repr(text if len(text) <= n else text[:n] + "...")


# --- what a log was made with ------------------------------------------------------------------

#: Rung keys left out of the record: how to reach the vehicle, not what a sample means
#: (``mfrl run --resume DIR --connect ...`` may change them).
UNRECORDED_RUNG_KEYS = ("connect",)


class ConfigMismatchError(MfrlError):
    """A log is continued with another config than the one it was made with."""


def log_record(config: dict[str, Any], scene: str | Path) -> dict[str, Any]:
    """What a log is made with: the resolved config, its hash, and the scene file's hash."""
    recorded = _recorded(config)
    return {
        "config_sha256": _sha256(json.dumps(recorded, sort_keys=True).encode()),
        "scene_sha256": _file_sha256(Path(scene)),
        "config": recorded,
    }


def write_log_record(path: str | Path, record: dict[str, Any]) -> None:
    with writes_to(path):
        Path(path).write_text(json.dumps(record, indent=1, sort_keys=True) + "\n")


def check_log_record(path: str | Path, record: dict[str, Any], log: str | Path) -> None:
    """Refuse to continue ``log`` if ``record`` (the config now) differs from the one at ``path``
    (the config the log was made with), naming what differs."""
    try:
        old = json.loads(Path(path).read_text())
    except (OSError, ValueError) as e:
        raise ConfigMismatchError(f"{path}: unreadable ({e}); cannot check {log}") from None
    if old.get("config_sha256") == record["config_sha256"]:
        if old.get("scene_sha256") != record["scene_sha256"]:
            scene = record["config"].get("scene")
            raise ConfigMismatchError(
                f"{log} was made with another version of the scene file {scene}; "
                "restore it, or start a new run"
            )
        return
    diffs = config_diff(old.get("config", {}), record["config"])
    if not diffs and "config" in old:  # equal values written differently (1 and 1.0)
        return
    shown = ", ".join(f"{k} {a!r} -> {b!r}" for k, a, b in diffs[:3])
    more = f" (+{len(diffs) - 3} more)" if len(diffs) > 3 else ""
    raise ConfigMismatchError(
        f"{log} was made with another config: {shown or 'its hash differs'}{more}; "
        "restore the run's config.toml, or start a new run"
    )


def config_diff(old: dict[str, Any], new: dict[str, Any]) -> list[tuple[str, Any, Any]]:
    """Dotted keys (``rungs[1].noise``) whose values differ: (key, old, new); unset: None."""
    a, b = _leaves(old), _leaves(new)
    return [(k, a.get(k), b.get(k)) for k in dict.fromkeys([*a, *b]) if a.get(k) != b.get(k)]


def _leaves(value: Any, prefix: str = "") -> dict[str, Any]:
    if isinstance(value, dict):
        out: dict[str, Any] = {}
        for k, v in value.items():
            out.update(_leaves(v, f"{prefix}.{k}" if prefix else k))
        return out
    if isinstance(value, list) and value and all(isinstance(v, dict) for v in value):
        out = {}
        for i, v in enumerate(value):
            out.update(_leaves(v, f"{prefix}[{i}]"))
        return out
    return {prefix: value}


def _recorded(config: dict[str, Any]) -> dict[str, Any]:
    out = json.loads(json.dumps(config))  # a deep copy in JSON's types (tuples -> lists)
    for rung in out.get("rungs", []):
        for key in UNRECORDED_RUNG_KEYS:
            rung.pop(key, None)
    return out


def _sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _file_sha256(path: Path) -> str | None:
    try:
        return _sha256(path.read_bytes())
    except OSError:
        return None
