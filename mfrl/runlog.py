"""The append-only run log: one JSON object per sample, flushed as it is written.

A run killed at any moment (even ``kill -9``) leaves every complete line intact; a torn last
line is dropped when the log is reopened, so a resumed run neither loses nor repeats a sample.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterator
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np

from mfrl.core import Transition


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
        self._repair()
        self._fh: IO[str] = open(self.path, "a", encoding="utf-8")  # noqa: SIM115

    def _repair(self) -> None:
        """Cut a torn last line (a write interrupted by a crash)."""
        if not self.path.exists():
            return
        data = self.path.read_bytes()
        end = data.rfind(b"\n") + 1
        if end != len(data):
            with open(self.path, "r+b") as fh:
                fh.truncate(end)

    def append(self, sample: Sample) -> None:
        self._fh.write(json.dumps(asdict(sample), separators=(",", ":")) + "\n")
        self._fh.flush()

    def close(self) -> None:
        if not self._fh.closed:
            self._fh.flush()
            os.fsync(self._fh.fileno())
            self._fh.close()

    def __enter__(self) -> RunLog:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def read_samples(path: str | Path) -> Iterator[Sample]:
    """The complete samples of a log, in order (a torn last line is skipped)."""
    path = Path(path)
    if not path.exists():
        return
    with open(path, encoding="utf-8") as fh:
        for line in fh:
            if not line.endswith("\n"):
                break
            yield Sample(**json.loads(line))
