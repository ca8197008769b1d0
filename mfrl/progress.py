"""One progress display for the long jobs: a run's samples, a sweep's runs.

    with ProgressBar("runs", total=40, completed=3) as bar:
        bar.update(advance=1, status="gp-mfrl__s0")

A disabled bar shows nothing and costs nothing, so callers need no second code path.
"""

from __future__ import annotations

from typing import Any

__all__ = ["ProgressBar", "learning_progress"]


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
        self, *, completed: int | None = None, advance: int = 0, status: str | None = None
    ) -> None:
        """Set the count (``completed``) or add to it (``advance``), and the status text."""
        self.completed = (self.completed if completed is None else completed) + advance
        if self._progress is not None:
            fields = {} if status is None else {"status": status}
            self._progress.update(self._task, completed=self.completed, **fields)

    def __exit__(self, *exc: object) -> None:
        if self._progress is not None:
            self._progress.__exit__(*exc)
            self._progress = None


def learning_progress(max_samples: int, ladder: list[str], enabled: bool = True):
    """A :class:`ProgressBar` over a run's sample budget and the ``progress`` callback for
    :func:`mfrl.run.execute` that shows the agent's rung, samples per rung, switches, episodes:

        bar, update = learning_progress(cfg.max_samples, cfg.ladder)
        with bar:
            execute(cfg, run_dir, progress=update)
    """
    bar = ProgressBar("learning", max_samples, enabled=enabled)

    def update(agent: Any) -> None:
        status = (
            f"rung {agent.d} ({ladder[agent.d]})  per rung {agent.samples_per_rung}  "
            f"switches {len(agent.switches)}  episodes {agent.episodes}"
        )
        bar.update(completed=agent.n_samples, status=status)

    return bar, (update if enabled else None)
