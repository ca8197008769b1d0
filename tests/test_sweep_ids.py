"""Sweep run ids: exact, never shared; every scene and config checked before any run starts."""

from __future__ import annotations

import pytest
from click.testing import CliRunner

from mfrl.cli import main
from mfrl.sweep import SweepError, load_sweep, run_id
from scenes import scene_xml

TINY = scene_xml(
    '\n    <geom name="wall" class="level1" pos="0 0 1" size="1.5 0.5 1"/>', half=2.5, model="tiny"
)
HEAD = '[config]\nladder = ["grid", "grid"]\nmax_samples = 60\neval.episodes = 1\n'


def sweep_file(tmp_path, text: str):
    (tmp_path / "tiny.xml").write_text(TINY)
    path = tmp_path / "s.toml"
    path.write_text(text)
    return path


def test_ids_keep_their_short_form_where_it_is_exact():
    assert run_id("gp", {"rungs.1.noise": 0.05}, 1) == "gp__rungs.1.noise=0.05__s1"
    assert run_id("gp", {"agent.psi": 0.1, "agent.history": 8}, 0) == (
        "gp__agent.psi=0.1__agent.history=8__s0"
    )
    assert run_id("gp-mfrl ucb k=1", {"scene": "four_walls"}, 3) == (
        "gp-mfrl_ucb_k=1__scene=four_walls__s3"
    )
    assert run_id("gp", {"x": 1e-05}, 0) == "gp__x=1e-05__s0"


@pytest.mark.parametrize(
    ("a", "b"),
    [
        (0.1, 0.1000001),  # one id under "{:g}"
        (1234567.0, 1234567.5),
        ("/x/a/b_c.xml", "/x/a_b/c.xml"),  # "/" and "_" were both "_"
        ("a b", "a_b"),
        ([0.1, 0.2], [0.1, 0.2000001]),
    ],
)
def test_different_values_never_share_an_id(a, b):
    assert run_id("gp", {"k": a}, 0) != run_id("gp", {"k": b}, 0)


def test_a_sweep_of_close_values_gets_one_directory_each(tmp_path):
    path = sweep_file(tmp_path, HEAD + '[vary]\n"agent.psi" = [0.1, 0.1000001]\n')
    ids = [r.id for r in load_sweep(path).runs()]
    assert ids == ["gp-mfrl__agent.psi=0.1__s0", "gp-mfrl__agent.psi=0.1000001__s0"]


def test_scene_paths_differing_in_slash_and_underscore_get_one_directory_each(tmp_path):
    for sub in ("a/b_c", "a_b/c"):
        (tmp_path / sub).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / f"{sub}.xml").write_text(TINY)
    path = sweep_file(tmp_path, HEAD + '[vary]\nscene = ["a/b_c.xml", "a_b/c.xml"]\n')
    ids = [r.id for r in load_sweep(path).runs()]
    assert len(set(ids)) == 2 and all("%2F" in i for i in ids)


@pytest.mark.parametrize(
    ("text", "key", "says"),
    [
        (
            'agents = [{ label = "gp a", name = "gp-single" },\n'
            '  { label = "gp_a", name = "gp-single" }]\n',
            "agents",
            "give the same run id 'gp_a__s0'",
        ),
        ('[vary]\n"agent.psi" = [0.1, 0.2, 0.1]\n', "vary.agent.psi", "0.1 appears twice"),
        ('[vary]\n"agent.psi" = [1, 1.0]\n', "vary.agent.psi", "values 1 and 1.0"),
    ],
)
def test_a_shared_id_is_refused_before_anything_runs(tmp_path, text, key, says):
    path = sweep_file(tmp_path, text + HEAD if text.startswith("agents") else HEAD + text)
    with pytest.raises(SweepError) as e:
        load_sweep(path)
    assert e.value.key == key and says in str(e.value), str(e.value)
    out = tmp_path / "out"
    result = CliRunner().invoke(main, ["sweep", str(path), "--out", str(out), "--quiet"])
    assert result.exit_code == 2 and not out.exists()


def test_every_varied_scene_is_checked_before_any_run(tmp_path):
    path = sweep_file(tmp_path, HEAD + '[vary]\nscene = ["tiny.xml", "broken.xml"]\n')
    (tmp_path / "broken.xml").write_text(TINY.replace('<site name="goal"', '<site name="nogoal"'))
    with pytest.raises(SweepError) as e:
        load_sweep(path)
    assert e.value.key == "vary.scene" and "broken.xml" in str(e.value) and "goal" in str(e.value)
    out = tmp_path / "out"
    result = CliRunner().invoke(main, ["sweep", str(path), "--out", str(out), "--quiet"])
    assert result.exit_code == 2 and "broken.xml" in result.output and not out.exists()


def test_every_run_is_resolved_against_its_scene_before_any_run(tmp_path):
    # 0.01 m cells over the 5 x 5 m arena: 250,000 cells, more than a rung may have
    path = sweep_file(
        tmp_path, HEAD + 'scene = "tiny.xml"\n[vary]\n"rungs.0.cell_size" = [1.0, 0.01]\n'
    )
    with pytest.raises(SweepError) as e:
        load_sweep(path)
    assert e.value.key == "run gp-mfrl__rungs.0.cell_size=0.01__s0"
    assert "250,000 cells" in str(e.value)


def test_a_budget_past_the_gp_cap_is_fine_for_a_tabular_sweep(tmp_path):
    """The shared [config] is checked as the listed agent runs it, not as the default GP one."""
    from mfrl.sweep import load_sweep

    (tmp_path / "s.toml").write_text(
        'agents = ["qlearning"]\n[config]\nladder = ["grid", "grid"]\nmax_samples = 1000000\n'
    )
    sweep = load_sweep(tmp_path / "s.toml")
    assert [label for label, _ in sweep.agents] == ["qlearning"]


@pytest.mark.timeout(60)  # without the cap, these expand and check 10^8 or more runs
@pytest.mark.parametrize(
    ("text", "key", "says"),
    [
        (
            '[vary]\n"agent.psi" = { start = 0.0, stop = 1.0, num = 100000000 }\n',
            "vary.agent.psi",
            "100,000,000 values",
        ),
        (
            '[vary]\n"agent.psi" = { start = 0.0, stop = 1.0, step = 1e-12 }\n',
            "vary.agent.psi",
            "values; a sweep runs at most 100,000",
        ),
        (
            '[vary]\n"agent.psi" = { start = 0.0, stop = 1.0, step = nan }\n',
            "vary.agent.psi",
            "must be finite",
        ),
        ("seeds = 1000000000\n", "seeds", "1,000,000,000 seeds"),
        ("seeds = { start = 0, count = 1000000000 }\n", "seeds", "1,000,000,000 seeds"),
        ("seeds = { start = 0, count = 0 }\n", "seeds", "at least 1 seed"),
        (
            '[vary]\n"agent.psi" = { start = 0.0, stop = 1.0, num = 1000 }\n'
            '"agent.Psi" = { start = 0.0, stop = 1.0, num = 1000 }\n',
            "vary",
            "1 agents x 1000 x 1000 varied values x 1 seeds make 1,000,000 runs; at most 100,000",
        ),
    ],
)
def test_a_sweep_too_large_to_check_is_refused_before_it_is_expanded(tmp_path, text, key, says):
    path = sweep_file(tmp_path, HEAD + text if text.startswith("[vary]") else text + HEAD)
    with pytest.raises(SweepError) as e:
        load_sweep(path)
    assert e.value.key == key and says in str(e.value), str(e.value)
    out = tmp_path / "out"
    result = CliRunner().invoke(main, ["sweep", str(path), "--out", str(out), "--quiet"])
    assert result.exit_code == 2 and not out.exists() and result.output.count("\n") == 1
