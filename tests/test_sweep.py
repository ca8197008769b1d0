"""`mfrl sweep`: expanding a sweep file, malformed files, running locally, in a process pool and on
a local Ray instance, resuming without repeating runs, and the results table."""

import json

import pyarrow.parquet as pq
import pytest
from click.testing import CliRunner

from mfrl.cli import main
from mfrl.sweep import SweepError, load_sweep, run_sweep
from scenes import scene_xml

TINY = scene_xml(
    '\n    <geom name="wall" class="level1" pos="0 0 1" size="1.5 0.5 1"/>', half=2.5, model="tiny"
)

SWEEP = """
seeds = 2
agents = ["rmax", {{ label = "gp", name = "gp-single" }}]

[config]
scene = "tiny.xml"
ladder = ["grid", "grid"]
max_samples = {budget}
max_episode_steps = 50
eval.episodes = 3
eval.curve_every = 10
eval.curve_episodes = 2
agent.m = 1

[vary]
"rungs.1.noise" = [0.0, 0.05]
"""


@pytest.fixture
def sweep_file(tmp_path):
    (tmp_path / "tiny.xml").write_text(TINY)
    path = tmp_path / "s.toml"
    path.write_text(SWEEP.format(budget=150))
    return path


def test_expansion_covers_every_combination(sweep_file, tmp_path):
    s = load_sweep(sweep_file)
    runs = s.runs()
    assert s.n_runs == len(runs) == 2 * 2 * 2
    assert len({r.id for r in runs}) == len(runs)
    r = next(r for r in runs if r.label == "gp" and r.seed == 1 and r.params["rungs.1.noise"])
    assert r.id == "gp__rungs.1.noise=0.05__s1"
    assert r.config["agent"]["name"] == "gp-single" and r.config["seed"] == 1
    assert r.config["rungs"] == [{}, {"noise": 0.05}]
    assert r.config["scene"] == str(tmp_path / "tiny.xml")  # relative to the sweep file
    assert r.config["eval"]["curve_every"] == 10
    path = tmp_path / "r.toml"
    path.write_text(
        'agents = ["gp-mfrl"]\nseeds = {start = 3, count = 2}\n[config]\nladder = ["grid", "grid"]'
        "\n[vary]\nagent.psi = {start = 0.1, stop = 0.3, step = 0.1}\n"
        "agent.history = {start = 4, stop = 8, num = 2}\n"
    )
    s = load_sweep(path)
    assert s.seeds == [3, 4]
    assert s.vary == {"agent.psi": [0.1, 0.2, 0.3], "agent.history": [4, 8]}
    with pytest.raises(SweepError) as e:  # 4, 5.33, ...: history must be an integer
        path.write_text("[vary]\nagent.history = {start = 4, stop = 8, num = 4}\n")
        load_sweep(path)
    assert e.value.key == "vary.agent.history"


@pytest.mark.parametrize(
    ("text", "key", "says"),
    [
        ("seed = 3\n", "seed", "allowed: name, base"),
        ("[vary]\nagent.psy = [0.1]\n", "vary.agent.psy", "unknown key"),
        ('[vary]\n"rungs.0.noise" = "loud"\n', "vary.rungs.0.noise", "list or a range"),
        ("[vary]\nagent.psi = {start = 0, stop = 1}\n", "vary.agent.psi", "one of step and num"),
        ("[vary]\nagent.psi = []\n", "vary.agent.psi", "at least one"),
        ('agents = ["sarsa"]\n', "agents[0]", "unknown agent 'sarsa'"),
        ('agents = [{label = "x"}]\n', "agents[0].name", "needs name"),
        ('agents = [{name = "rmax", agent.m = 0}]\n', "agents[0].agent.m", "1..100"),
        ("seeds = 0\n", "seeds", "at least 1"),
        ('[config]\nmax_samples = "many"\n', "config.max_samples", "integer"),
        ('base = "nowhere.toml"\n', "base", "no such file"),
        ("agents = = 1\n", "<file>", "not valid TOML"),
    ],
)
def test_malformed_sweep_file_names_the_key(tmp_path, text, key, says):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(SweepError) as e:
        load_sweep(path)
    assert e.value.key == key
    assert says in str(e.value) and f"'{key}'" in str(e.value)
    result = CliRunner().invoke(main, ["sweep", str(path)])
    assert result.exit_code == 2 and key in result.output


def test_sweep_runs_writes_the_table_and_resumes_without_repeating(sweep_file, tmp_path):
    out = tmp_path / "out"
    first = run_sweep(load_sweep(sweep_file), out, workers=2, progress=False)
    assert (first.ran, first.skipped, first.failed) == (8, 0, {})
    rows = pq.read_table(out / "results.parquet").to_pylist()
    assert len(rows) == 8 and (out / "results.csv").read_text().count("\n") == 9
    row = next(r for r in rows if r["run"] == "rmax__rungs.1.noise=0.05__s1")
    assert row["agent"] == "rmax" and row["seed"] == 1 and row["rungs.1.noise"] == 0.05
    assert row["samples_rung0"] == 0 and row["top_rung_samples"] == row["total_samples"]
    assert 0 <= row["eval_success_rate"] <= 1 and row["top_share"] == 1.0
    assert (out / "plots" / "learning_curves.png").stat().st_size > 0
    # The comparisons: M2 (from the curve) and the final return, profiled and compared.
    assert (out / "plots" / "profiles.png").stat().st_size > 0
    profiles = (out / "profiles.csv").read_text()
    assert "\nfinal score,gp,0.05," in profiles and "\nM2 top samples" in profiles
    improvement = (out / "improvement.csv").read_text().splitlines()
    assert len(improvement) == 1 + 2 * 2  # rmax against gp, per metric and varied noise value
    assert improvement[0].startswith("metric,rungs.1.noise,x,y,p_x_better,low,high")
    summaries = {p: p.stat().st_mtime_ns for p in out.glob("runs/*/summary.json")}
    assert len(summaries) == 8
    # Restart: every run is finished, none is repeated, the table is the same.
    again = CliRunner().invoke(main, ["sweep", str(sweep_file), "--out", str(out), "--quiet"])
    assert again.exit_code == 0, again.output
    assert "ran 0, skipped 8 finished" in again.output
    assert "probability of improvement" in again.output
    assert {p: p.stat().st_mtime_ns for p in summaries} == summaries
    assert pq.read_table(out / "results.parquet").to_pylist() == rows
    table = CliRunner().invoke(main, ["sweep", str(sweep_file), "--out", str(out), "--table-only"])
    assert table.exit_code == 0 and "table of 8 finished runs of 8" in table.output
    # An interrupted run (log, no summary) is resumed from its log, not started over.
    run_dir = out / "runs" / "gp__rungs.1.noise=0__s0"
    n_logged = len((run_dir / "samples.jsonl").read_text().splitlines())
    (run_dir / "summary.json").unlink()
    resumed = run_sweep(load_sweep(sweep_file), out, workers=1, progress=False, plots=False)
    assert (resumed.ran, resumed.skipped) == (1, 7)
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["resumed_samples"] == n_logged
    points = [json.loads(x) for x in (run_dir / "curve.jsonl").read_text().splitlines()]
    assert sum(bool(p.get("final")) for p in points) == 1 and points[-1]["final"]
    # A changed sweep never passes the old results off as its own.
    sweep_file.write_text(SWEEP.format(budget=120))
    result = CliRunner().invoke(main, ["sweep", str(sweep_file), "--out", str(out), "--quiet"])
    assert result.exit_code == 2 and "another config" in result.output


def test_only_runs_a_slice_that_the_whole_sweep_then_skips(sweep_file, tmp_path):
    sweep_file.write_text(SWEEP.format(budget=60))
    out = tmp_path / "out"
    args = ["sweep", str(sweep_file), "--out", str(out), "--quiet", "--no-plots", "--workers", "1"]
    none = CliRunner().invoke(main, [*args, "--only", "nothing*"])
    assert none.exit_code == 2 and "no run id" in none.output and not (out / "runs").exists()
    part = CliRunner().invoke(main, [*args, "--only", "rmax__*__s0", "--only", "gp__*=0__s1"])
    assert part.exit_code == 0, part.output
    assert "--only: 3 of them" in part.output and "ran 3, skipped 0" in part.output
    ran = sorted(p.parent.name for p in out.glob("runs/*/summary.json"))
    assert ran == [
        "gp__rungs.1.noise=0__s1",
        "rmax__rungs.1.noise=0.05__s0",
        "rmax__rungs.1.noise=0__s0",
    ]
    assert len(pq.read_table(out / "results.parquet")) == 3
    rest = CliRunner().invoke(main, args)
    assert rest.exit_code == 0 and "ran 5, skipped 3 finished" in rest.output


@pytest.mark.timeout(900)  # a local Ray start on a loaded machine (mfrl.sweep.ray_backend)
def test_sweep_on_a_local_ray_instance(sweep_file, tmp_path):
    pytest.importorskip("ray")
    sweep_file.write_text(SWEEP.format(budget=60).replace('"rungs.1.noise" = [0.0, 0.05]', ""))
    out = tmp_path / "ray"
    result = CliRunner().invoke(
        main,
        [
            "sweep",
            str(sweep_file),
            "--out",
            str(out),
            "--ray",
            "local",
            "--workers",
            "2",
            "--quiet",
            "--no-plots",
        ],
    )
    assert result.exit_code == 0, result.output
    assert "ran 4, skipped 0" in result.output
    rows = pq.read_table(out / "results.parquet").to_pylist()
    assert sorted(r["run"] for r in rows) == ["gp__s0", "gp__s1", "rmax__s0", "rmax__s1"]
    assert all(r["total_samples"] > 0 for r in rows)


def test_a_varied_scene_is_relative_to_the_sweep_file_and_a_bad_one_fails_alone(tmp_path):
    (tmp_path / "tiny.xml").write_text(TINY)
    (tmp_path / "broken.xml").write_text(TINY)
    path = tmp_path / "v.toml"
    path.write_text(
        'agents = ["gp-single"]\n[config]\nladder = ["grid", "grid"]\nmax_samples = 60\n'
        'eval.episodes = 1\n[vary]\nscene = ["tiny.xml", "broken.xml"]\n'
    )
    sweep = load_sweep(path)
    assert {r.config["scene"] for r in sweep.runs()} == {
        str(tmp_path / n) for n in ("tiny.xml", "broken.xml")
    }
    # A scene broken after the sweep was checked: in a process pool, its SceneError (not
    # picklable as raised) comes back as its message, and the other run still finishes.
    (tmp_path / "broken.xml").write_text(TINY.replace('<site name="goal"', '<site name="nogoal"'))
    result = run_sweep(sweep, tmp_path / "out", workers=2, progress=False, plots=False)
    assert result.ran == 1 and len(result.failed) == 1
    (error,) = result.failed.values()
    assert error.startswith("SceneError: ") and "broken.xml" in error and "goal" in error


class _StartingRay:
    """Ray's init and shutdown as a local start sees them: the first ``fails`` starts raise."""

    def __init__(self, fails: int, error: str):
        self.fails, self.error, self.calls = fails, error, []

    def init(self, **options) -> None:
        self.calls.append(("init", options["num_cpus"]))
        if self.fails:
            self.fails -= 1
            raise Exception(self.error)

    def shutdown(self) -> None:
        self.calls.append(("shutdown", None))


RAYLET_LATE = (
    "The current node timed out during startup. This could happen because some of the raylet "
    "failed to startup or the GCS has become overloaded."
)


def test_a_local_ray_start_whose_raylet_registers_late_is_tried_again():
    from mfrl.sweep.ray_backend import init_local

    ray = _StartingRay(fails=2, error=RAYLET_LATE)  # a loaded machine: Ray's fixed 30 s ran out
    init_local(ray, 2)
    assert ray.calls == [("init", 2), ("shutdown", None)] * 2 + [("init", 2)]
    always = _StartingRay(fails=10, error=RAYLET_LATE)
    with pytest.raises(Exception, match="timed out during startup"):
        init_local(always, 1, attempts=3)
    assert [c for c, _ in always.calls].count("init") == 3
    other = _StartingRay(fails=1, error="no such address")  # another error is not retried
    with pytest.raises(Exception, match="no such address"):
        init_local(other, 1)
    assert other.calls == [("init", 1)]
