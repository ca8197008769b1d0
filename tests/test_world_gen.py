"""Generated scenes (``mfrl scene generate``) and the frozen suite in ``scenes/suite/``."""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner

from mfrl.cli import main
from mfrl.config import SCENES_DIR
from mfrl.errors import MfrlError
from mfrl.render import render_scene, rendering_unavailable
from mfrl.world.compose import compose
from mfrl.world.scene import load_scene
from mfrl.world_gen import KINDS
from mfrl.world_gen.generate import generate, save
from mfrl.world_gen.layout import Layout, add_shortcuts, add_walls
from mfrl.world_gen.mjcf import rectangles
from mfrl.world_gen.rand import Rand

SUITE = SCENES_DIR / "suite"
SUITE_FILES = sorted(SUITE.glob("*.xml"))
GENERATED = [(k, m) for k in KINDS for m in ("none", "shortcuts", "walls", "both")]


def _paths(scene) -> list[int | None]:
    """Fewest start-goal moves at each level of a loaded scene."""
    out = []
    for level in range(scene.max_level + 1):
        grid = scene.occupancy(level=level)
        out.append(grid.shortest_path_steps(grid.cell_of(scene.start), grid.cell_of(scene.goal)))
    return out


def _command(path: Path) -> list[str]:
    """The arguments (after ``mfrl``) of the command in a generated file's top comment."""
    line = next(
        ln for ln in path.read_text().splitlines() if ln.strip().startswith("mfrl scene generate")
    )
    return shlex.split(line)[1:]


def _invoke(args: list[str]):
    return CliRunner().invoke(main, args)


@pytest.mark.parametrize("size", [(11, 11), (31, 31), (12, 17)], ids=lambda s: f"{s[0]}x{s[1]}")
@pytest.mark.parametrize(("kind", "mislead"), GENERATED)
def test_generated_scene_passes_check_and_loads_at_every_level(tmp_path, kind, mislead, size):
    out = tmp_path / f"{kind}.xml"
    result = _invoke(
        ["scene", "generate", kind, "--seed", "5", "--size", *map(str, size), "--mislead", mislead,
         "--out", str(out)]
    )  # fmt: skip
    assert result.exit_code == 0, result.output
    assert result.output.startswith(f"wrote {out}: {kind} {size[0]} x {size[1]}")
    check = _invoke(["scene", "check", str(out)])
    assert check.exit_code == 0, check.output
    scene = load_scene(out)
    assert scene.occupancy().shape == size
    assert scene.max_level == (0 if mislead == "none" else 1)
    assert check.output.count("goal reachable in") == scene.max_level + 1
    paths = _paths(scene)
    assert None not in paths
    if mislead == "shortcuts":
        assert paths[0] < paths[1], "the lower level's route must be shorter than the top's"
    if mislead == "walls":
        assert paths[0] > paths[1], "the lower level's route must be longer than the top's"
    only_low = {o.name for o in scene.obstacles if o.below == 1}
    only_top = {o.name for o in scene.obstacles if o.level == 1}
    assert bool(only_low) == (mislead in ("walls", "both"))
    assert bool(only_top) == (mislead in ("shortcuts", "both"))
    assert all(n.startswith("ghost_") for n in only_low)
    assert all(n.startswith("gate_") for n in only_top)
    text = out.read_text()
    assert text.startswith("<!--") and "--" not in text.split("-->")[0][4:]
    assert f"mfrl scene generate {kind} -s 5 -S {size[0]} {size[1]} -m {mislead}" in text


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("mislead", ["shortcuts", "walls", "both"])
def test_mujoco_rungs_compose_every_level(tmp_path, kind, mislead):
    save(generate(kind, 2, (13, 11), mislead), tmp_path / "x.xml")
    scene = load_scene(tmp_path / "x.xml")
    for level in range(scene.max_level + 1):
        model = compose(scene, level)
        names = {model.geom(i).name for i in range(model.ngeom)}
        if mislead != "walls":
            assert ("gate_1" in names) == (level >= 1)
        if mislead != "shortcuts":
            assert ("ghost_1" in names) == (level < 1)


@pytest.mark.parametrize("kind", KINDS)
def test_seed_changes_the_world(kind):
    worlds = {
        tuple(generate(kind, seed, (15, 15)).layout.blocked()) for seed in range(4)
    }  # fmt: skip
    assert len(worlds) == 4


@pytest.mark.parametrize("kind", KINDS)
def test_same_arguments_give_the_same_bytes(kind):
    a = generate(kind, 9, (17, 13), "shortcuts").text("a.xml")
    b = generate(kind, 9, (17, 13), "shortcuts").text("a.xml")
    assert a == b


def test_output_does_not_depend_on_the_process(tmp_path):
    """Another interpreter with another string-hash seed writes the same file."""
    here = tmp_path / "here" / "maze.xml"
    save(generate("maze", 4, (15, 13), "shortcuts"), here)
    (tmp_path / "there").mkdir()
    env = {**os.environ, "PYTHONHASHSEED": "12345"}
    cmd = [sys.executable, "-m", "mfrl.cli", "scene", "generate", "maze", "--seed", "4",
           "--size", "15", "13", "--mislead", "shortcuts", "--out", "maze.xml"]  # fmt: skip
    subprocess.run(cmd, cwd=tmp_path / "there", env=env, check=True, timeout=300)
    assert (tmp_path / "there" / "maze.xml").read_bytes() == here.read_bytes()


def test_comment_names_the_file_not_its_folder(tmp_path):
    save(generate("rooms", 1, (11, 11)), tmp_path / "a" / "r.xml")
    save(generate("rooms", 1, (11, 11)), tmp_path / "b" / "r.xml")
    assert (tmp_path / "a" / "r.xml").read_bytes() == (tmp_path / "b" / "r.xml").read_bytes()
    assert "-o r.xml" in (tmp_path / "a" / "r.xml").read_text()


def test_walls_keep_ghosts_below_the_top_level(tmp_path):
    """``walls``: the ghosts are level-0 obstacles of class ``below1``, pale blue; ``both``: gates
    (from level 1 up) and ghosts (below level 1) in one file."""
    save(generate("maze", 1, (15, 15), "walls"), tmp_path / "w.xml")
    text = (tmp_path / "w.xml").read_text()
    assert '<default class="below1">' in text and 'material name="wall_below1"' in text
    assert 'class="level1"' not in text and "gate_" not in text
    assert "Level 1 lacks" in text and "ghost_K, pale blue" in text
    save(generate("maze", 1, (15, 15), "both"), tmp_path / "b.xml")
    text = (tmp_path / "b.xml").read_text()
    assert '<default class="below1">' in text and '<default class="level1">' in text
    assert "Level 1 adds" in text and "and lacks" in text


def test_both_misleads_each_way():
    """``both``: every top-level shortest path passes a ghost (a door the lower level does not
    see), and the level-0 shortest route uses an opening the top level closes."""
    for kind in KINDS:
        lay = generate(kind, 3, (21, 21), "both").layout
        low, top = lay.blocked(0), lay.blocked(1)
        ghosts = {lay.index(c) for c in lay.below} | {
            lay.index(c) for p in lay.pillars if p.below is not None for c in p.cells
        }
        with_ghosts_shut = [b or i in ghosts for i, b in enumerate(top)]
        assert lay.path_length(1) < lay.distances(with_ghosts_shut, lay.start)[lay.index(lay.goal)]
        gates = [i for i, (a, b) in enumerate(zip(low, top, strict=True)) if b and not a]
        assert gates and ghosts


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--size", "10", "21"], "must be 11 to 31 cells, got 10 x 21"),
        (["--size", "21", "32"], "must be 11 to 31 cells, got 21 x 32"),
        (["--out", "a--b.xml"], "cannot hold '--'"),
    ],
)
def test_bad_arguments_stop_with_one_line(tmp_path, monkeypatch, args, message):
    monkeypatch.chdir(tmp_path)
    result = _invoke(["scene", "generate", "pillars", "--seed", "1", "--out", "x.xml", *args])
    assert result.exit_code == 2
    assert message in result.output
    assert len(result.output.strip().splitlines()) == 1
    assert not list(tmp_path.glob("*.xml"))


def test_walls_keep_a_wall_below_or_shut_a_gap_below():
    """The mirror of the shortcuts test: a wall with a detour round it keeps its middle cell
    below level 1 only (a door at the top); a gap every level-0 path passes is shut below."""
    walls = {(x, 3): 0 for x in range(0, 6)}
    lay = Layout(7, 7, (3, 0), (3, 6), walls)
    assert add_walls(lay, Rand(0), 1) == 1
    assert lay.below == {(3, 3): 1} and lay.walls[(3, 3)] == 0
    assert (lay.path_length(0), lay.path_length(1)) == (12, 6)
    gapped = {(x, 3): 0 for x in range(7) if x not in (1, 6)}
    lay = Layout(7, 7, (1, 0), (1, 6), dict(gapped))
    assert add_walls(lay, Rand(0), 1) == 1
    assert lay.below == {(1, 3): 1}
    assert (lay.path_length(0), lay.path_length(1)) == (16, 6)
    # Without shutting gaps, only doors at the top help, and the top path is straight already.
    lay = Layout(7, 7, (1, 0), (1, 6), dict(gapped))
    assert add_walls(lay, Rand(0), 1, shut=False) == 0 and lay.below == {}


def test_generate_rejects_unknown_names():
    with pytest.raises(MfrlError, match="unknown scene kind"):
        generate("cave", 1)
    with pytest.raises(MfrlError, match="allowed: none, shortcuts"):
        generate("maze", 1, mislead="some")


def test_shortcuts_open_a_wall_or_shut_a_gap():
    """A wall with a detour round it: opening its middle cell below is the best change."""
    walls = {(x, 3): 0 for x in range(0, 6)}
    lay = Layout(7, 7, (3, 0), (3, 6), walls)
    assert lay.path_length(0) == 12
    assert add_shortcuts(lay, Rand(0), 1) == 1
    assert [c for c, v in lay.walls.items() if v == 1] == [(3, 3)]
    assert (lay.path_length(0), lay.path_length(1)) == (6, 12)
    # One gap, in a wall with a second, longer way round: a gate shuts the gap from level 1.
    walls = {(x, 3): 0 for x in range(7) if x not in (1, 6)}
    lay = Layout(7, 7, (1, 0), (1, 6), walls)
    assert add_shortcuts(lay, Rand(0), 1) == 1
    assert lay.walls[(1, 3)] == 1
    assert (lay.path_length(0), lay.path_length(1)) == (6, 16)


def test_rectangles_cover_exactly():
    cells = {(0, 0), (1, 0), (2, 0), (2, 1), (2, 2), (5, 5)}
    rects = rectangles(cells)
    covered = [(x, y) for x0, y0, x1, y1 in rects for x in range(x0, x1 + 1)
               for y in range(y0, y1 + 1)]  # fmt: skip
    assert sorted(covered) == sorted(cells) and len(rects) == 3


def test_rand_repeats_known_draws():
    r = Rand(7)
    draws = [r.randint(0, 9) for _ in range(8)]
    assert draws == [int(x * 10) for x in _python_random(7, 8)]
    items = list(range(5))
    Rand(3).shuffle(items)
    assert sorted(items) == list(range(5))


def _python_random(seed: int, n: int) -> list[float]:
    import random

    r = random.Random(seed)
    return [r.random() for _ in range(n)]


@pytest.mark.skipif(rendering_unavailable() is not None, reason="no offscreen GL")
def test_generated_scene_renders(tmp_path):
    path = tmp_path / "rooms.xml"
    save(generate("rooms", 3, (11, 11), "shortcuts"), path)
    pngs = render_scene(path, tmp_path / "png")
    assert [p.name for p in pngs] == ["rooms_levels.png", "rooms_perspective.png"]
    assert all(p.stat().st_size > 1000 for p in pngs)


# --- the frozen suite -------------------------------------------------------------------------
def test_suite_spans_sizes_kinds_and_misleads():
    assert len(SUITE_FILES) >= 28
    specs = [_command(f) for f in SUITE_FILES]
    sizes = {(int(a[6]), int(a[7])) for a in specs}
    assert (11, 11) in sizes and (31, 31) in sizes
    assert all(11 <= w <= 31 and 11 <= h <= 31 for w, h in sizes)
    assert {a[2] for a in specs} == set(KINDS)
    assert {a[9] for a in specs} == {"none", "shortcuts", "walls", "both"}
    for mislead in ("walls", "both"):  # every kind, small and large
        assert {a[2] for a in specs if a[9] == mislead} == set(KINDS)
        assert {11, 31} <= {int(a[6]) for a in specs if a[9] == mislead}


def test_suite_walls_scenes_mirror_their_shortcuts_scenes():
    """A ``walls`` file is the ``shortcuts`` file of its kind, size and seed, levels swapped."""
    pairs = 0
    for path in SUITE_FILES:
        if "_walls_" not in path.name:
            continue
        twin = path.with_name(path.name.replace("_walls_", "_shortcuts_"))
        walls = load_scene(path)
        assert walls.max_level == 1 and all(o.level == 0 for o in walls.obstacles)
        if twin.exists():
            pairs += 1
            shortcuts = load_scene(twin)
            for a, b in ((0, 1), (1, 0)):
                mirror = shortcuts.occupancy(level=b).blocked
                assert (walls.occupancy(level=a).blocked == mirror).all()
    assert pairs >= 3


BOTH_FILES = [p for p in SUITE_FILES if "_both_" in p.name]


@pytest.mark.parametrize("path", BOTH_FILES, ids=lambda p: p.stem)
def test_suite_both_scenes_mislead_each_way(path):
    """Gates close openings of level 0, and every level-1 shortest route passes a ghost: shut
    the ghosts at level 1 and its path grows."""
    import numpy as np

    from mfrl.world.grid import OccupancyGrid

    scene = load_scene(path)
    gates = [o for o in scene.obstacles if o.level == 1]
    ghosts = [o for o in scene.obstacles if o.below == 1]
    assert gates and ghosts
    top = scene.occupancy(level=1)
    shut = top.blocked.copy()
    for o in ghosts:
        shut |= o.overlaps(top.centres(), top.cell_size).reshape(shut.shape)
    start, goal = top.cell_of(scene.start), top.cell_of(scene.goal)
    longer = OccupancyGrid(top.origin, top.cell_size, shut).shortest_path_steps(start, goal)
    assert longer is None or longer > top.shortest_path_steps(start, goal)
    assert np.any(top.blocked & ~scene.occupancy(level=0).blocked)  # the gates block cells


@pytest.mark.parametrize("path", SUITE_FILES, ids=lambda p: p.stem)
def test_suite_file_is_what_its_command_writes(tmp_path, monkeypatch, path):
    args = _command(path)
    assert args[-1] == path.name
    monkeypatch.chdir(tmp_path)  # the command names the file only: it writes here
    result = _invoke(args)
    assert result.exit_code == 0, result.output
    assert (tmp_path / path.name).read_bytes() == path.read_bytes(), (
        f"{path.name} differs from what its command writes now: regenerate the suite "
        "(scenes/suite/README.md) if the generator changed on purpose"
    )


def test_suite_readme_table_matches_the_files():
    readme = (SUITE / "README.md").read_text()
    rows = set(re.findall(r"^\| \[`[^`]+`\].*\|$", readme, flags=re.M))
    expected = set()
    for path in SUITE_FILES:
        a = _command(path)
        scene = load_scene(path)
        paths = " / ".join(str(p) for p in _paths(scene))
        expected.add(
            f"| [`{path.name}`]({path.name}) | {a[2]} | {a[6]} x {a[7]} | {a[9]} | {paths} |"
        )
    assert rows == expected, "\n".join(sorted(expected))
