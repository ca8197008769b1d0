"""One progress display for the long jobs: a run's samples, a sweep's runs.

    with ProgressBar("runs", total=40, completed=3) as bar:
        bar.update(advance=1, status="gp-mfrl__s0")

A disabled bar shows nothing and costs nothing, so callers need no second code path.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

__all__ = ["LearningProgress", "ProgressBar"]


class ProgressBar:
    """A one-line rich progress bar over ``total`` items, with a status text after it.

    Args:
        description: what is counted, shown before the bar.
        total: how many items make the whole.
        completed: how many are done already.
        enabled: False shows nothing (``--quiet``).
        remaining: also show the estimated time remaining.
    """

    def __init__(
        self,
        description: str,
        total: int,
        *,
        completed: int = 0,
        enabled: bool = True,
        remaining: bool = False,
    ):
        self.description = description
        self.total = total
        self.completed = completed
        self.enabled = enabled
        self.remaining = remaining
        self._progress: Any = None
        self._task: Any = None

    def __enter__(self) -> ProgressBar:
        if self.enabled:
            from rich.progress import (
                BarColumn,
                MofNCompleteColumn,
                Progress,
                TimeElapsedColumn,
                TimeRemainingColumn,
            )

            columns: list[Any] = [
                "[progress.description]{task.description}",
                BarColumn(),
                MofNCompleteColumn(),
                TimeElapsedColumn(),
            ]
            if self.remaining:
                columns.append(TimeRemainingColumn())
            columns.append("{task.fields[status]}")
            self._progress = Progress(*columns)
            self._progress.__enter__()
            self._task = self._progress.add_task(
                self.description, total=self.total, completed=self.completed, status=""
            )
        return self

    def update(
        self,
        *,
        completed: int | None = None,
        advance: int = 0,
        status: str | None = None,
        description: str | None = None,
    ) -> None:
        """Set the count (``completed``) or add to it (``advance``); the status text and the
        description if given."""
        self.completed = (self.completed if completed is None else completed) + advance
        if self._progress is not None:
            fields: dict[str, Any] = {} if status is None else {"status": status}
            if description is not None:
                fields["description"] = description
            self._progress.update(self._task, completed=self.completed, **fields)

    def __exit__(self, *exc: object) -> None:
        if self._progress is not None:
            self._progress.__exit__(*exc)
            self._progress = None


class LearningProgress(ProgressBar):
    """The bar over a run's sample budget: the log being replayed (a resumed run), then the
    agent's rung, samples per rung, switches and episodes.

        with LearningProgress(cfg.max_samples, cfg.ladder) as bar:
            execute(cfg, run_dir, progress=bar.on_sample, replay_progress=bar.on_replay)

    ``on_sample`` and ``on_replay`` are :func:`mfrl.run.execute`'s callbacks (None when the bar
    is disabled, so a quiet run calls nothing).
    """

    def __init__(self, max_samples: int, ladder: list[str], enabled: bool = True):
        super().__init__("learning", max_samples, enabled=enabled)
        self.ladder = ladder

    @property
    def on_sample(self) -> Callable[[Any], None] | None:
        return self._sample if self.enabled else None

    @property
    def on_replay(self) -> Callable[[int, int], None] | None:
        return self._replay if self.enabled else None

    def _replay(self, done: int, total: int) -> None:
        self.update(completed=done, description=f"replaying {total} samples")

    def _sample(self, agent: Any) -> None:
        status = (
            f"rung {agent.d} ({self.ladder[agent.d]})  per rung {agent.samples_per_rung}  "
            f"switches {len(agent.switches)}  episodes {agent.episodes}"
        )
        self.update(completed=agent.n_samples, status=status, description="learning")
