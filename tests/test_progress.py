"""The one progress bar: counts, status, and nothing at all when disabled."""

from types import SimpleNamespace

from mfrl.progress import LearningProgress, ProgressBar


def test_bar_counts_and_advances():
    with ProgressBar("runs", 5, completed=2, remaining=True) as bar:
        bar.update(advance=1, status="a")
        bar.update(completed=4, description="runs (2 already done)")
    assert bar.completed == 4


def test_disabled_learning_progress_has_no_callbacks():
    bar = LearningProgress(100, ["grid", "mujoco"], enabled=False)
    with bar:
        assert bar.on_sample is None and bar.on_replay is None


def test_learning_progress_follows_replay_then_samples():
    agent = SimpleNamespace(d=1, samples_per_rung=[3, 4], switches=[{}], episodes=2, n_samples=7)
    with LearningProgress(100, ["grid", "mujoco"]) as bar:
        bar.on_replay(5, 7)
        assert bar.completed == 5
        bar.on_sample(agent)
    assert bar.completed == 7
