"""Scene limits: every number finite and in range, sizes capped before anything is allocated,
reachability in compiled code, and an unreachable goal that names the obstacles cutting it off."""

from __future__ import annotations

import contextlib
import tracemalloc
from collections import deque
from pathlib import Path

import numpy as np
import pytest

from mfrl.errors import SceneError
from mfrl.scene_check import check_scene
from mfrl.world.grid import MAX_CELLS, GridSizeError, OccupancyGrid, grid_shape
from mfrl.world.scene import MAX_LEVEL, MAX_OBSTACLES, Obstacle, Rewards, Scene, load_scene
from scenes import scene_xml

ROOT = Path(__file__).resolve().parents[1]


def write(tmp_path: Path, world: str = "", name: str = "s.xml", **options) -> Path:
    path = tmp_path / name
    path.write_text(scene_xml(world, **options))
    return path


def with_numeric(path: Path, name: str, data: str) -> Path:
    """``path`` with the numeric ``name`` set to ``data`` (added if the template has none)."""
    text = path.read_text()
    tag = f'<numeric name="{name}" data="'
    if tag in text:
        head, rest = text.split(tag, 1)
        text = head + tag + data + rest[rest.index('"') :]
    else:
        text = text.replace("</custom>", f'  {tag}{data}"/>\n  </custom>')
    path.write_text(text)
    return path


def error(path: Path) -> SceneError:
    with pytest.raises(SceneError) as e:
        load_scene(path)
    return e.value


def peak_mib(fn) -> float:
    """Peak Python-tracked allocation while ``fn`` runs, MiB (numpy arrays are tracked)."""
    tracemalloc.start()
    with contextlib.suppress(SceneError):
        fn()
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return peak / 2**20


# --- sizes -------------------------------------------------------------------------------------
def test_grid_shape_refuses_more_than_the_cap_without_allocating():
    assert grid_shape((-10.5, -10.5, 10.5, 10.5), 1.0) == (21, 21)
    assert grid_shape((0, 0, 1000, 1000), 1.0) == (1000, 1000)  # exactly the cap
    for bounds, cell in [
        ((0, 0, 1001, 1000), 1.0),
        ((0, 0, 10_000, 10_000), 1.0),
        ((-1e300, -1e300, 1e300, 1e300), 1.0),
        ((0, 0, 1e7, 1e-3), 1e-3),  # a long thin strip: too many along x alone
        ((0, 0, 1, 1), float("nan")),
        ((0, 0, 1, 1), 0.0),
        ((0, 0, float("inf"), 1), 1.0),
    ]:
        with pytest.raises(GridSizeError):
            grid_shape(bounds, cell)
    with pytest.raises(ValueError):  # OccupancyGrid.empty applies the same cap
        OccupancyGrid.empty((0, 0, 10_000, 10_000), 1.0)
    assert MAX_CELLS == 1_000_000


def test_an_arena_of_ten_thousand_by_ten_thousand_cells_is_refused_before_allocating(tmp_path):
    path = with_numeric(write(tmp_path), "mfrl:arena", "-5000 -5000 5000 5000")
    err = error(path)
    assert "too large" in str(err) and "1,000,000 cells" in str(err)
    assert err.element == 'numeric name="mfrl:cell_size"' and err.line is not None
    assert peak_mib(lambda: load_scene(path)) < 64


def test_a_scene_at_the_cell_cap_loads_and_reports(tmp_path):
    half = 500.0  # 1000 x 1000 cells of 1 m, a wall with a gap
    wall = '\n    <geom name="wall" class="obstacle" pos="-50 0 1" size="450 0.5 1"/>'
    path = write(tmp_path, wall, half=half)
    scene = load_scene(path)
    assert scene.occupancy().n_cells == MAX_CELLS
    report = check_scene(path)
    assert "1000 x 1000 = 1000000 cells" in report
    assert "goal reachable in 1998 moves" in report


@pytest.mark.parametrize(
    ("name", "data", "says"),
    [
        ("mfrl:cell_size", "1e-4", "[0.001, 1e+06] m"),
        ("mfrl:cell_size", "0.001", "too large"),  # in range, but 7000 x 7000 cells
        ("mfrl:cell_size", "1e300", "[0.001, 1e+06] m"),
        ("mfrl:arena", "-1e300 -1e300 1e300 1e300", "[-1e+06, 1e+06] m"),
        ("mfrl:arena", "-3.5 -3.5 3.5 nan", "finite"),
        ("mfrl:altitude", "1e9", "[0.001, 1e+06] m"),
        ("mfrl:rewards", "1e300 -1 -20", "[-1e+06, 1e+06]"),
    ],
)
def test_out_of_range_numerics_name_the_element(tmp_path, name, data, says):
    path = with_numeric(write(tmp_path), name, data)
    err = error(path)
    assert says in str(err), str(err)
    assert err.element == f'numeric name="{name}"' and err.line is not None
    assert str(err).startswith(f"{path}:{err.line}: <numeric name=")


@pytest.mark.parametrize("data", ["1 0 1e300 0", "1e7 0 10 0", "1 0 10 1e9"])
def test_out_of_range_motion_names_the_numeric(tmp_path, data):
    world = (
        '\n    <body name="cart" mocap="true" pos="0 0 1">'
        '\n      <geom name="mover" class="obstacle" type="cylinder" size="0.3 1"/>'
        "\n    </body>"
    )
    custom = f'\n    <numeric name="mfrl:motion:cart" data="{data}"/>'
    err = error(write(tmp_path, world, custom=custom))
    assert err.element == 'numeric name="mfrl:motion:cart"' and "period <=" in str(err)


def test_a_level_beyond_the_cap_is_refused_naming_the_class(tmp_path):
    name = "level1000000000"
    path = write(tmp_path, f'\n    <geom name="w" class="{name}" pos="0 0 1"/>', levels=(name,))
    err = error(path)
    assert err.element == f'default class="{name}"' and err.line is not None
    assert f"levels are 0 to {MAX_LEVEL}" in str(err)
    digits = "level" + "9" * 5000  # beyond Python's int-from-string limit
    path = write(tmp_path, f'\n    <geom name="w" class="{digits}" pos="0 0 1"/>', levels=(digits,))
    assert "levels are 0 to" in str(error(path))


def test_the_highest_level_loads_and_is_checked_once(tmp_path):
    name = f"level{MAX_LEVEL}"
    path = write(tmp_path, f'\n    <geom name="w" class="{name}" pos="0 0 1"/>', levels=(name,))
    scene = load_scene(path)
    assert scene.max_level == MAX_LEVEL and scene.levels == (0, MAX_LEVEL)
    assert check_scene(path).count("goal reachable") == MAX_LEVEL + 1


@pytest.mark.parametrize(
    ("geom", "says"),
    [
        ('pos="inf 0 1"', "must be finite"),
        ('pos="nan 0 1"', "must be finite"),
        ('pos="2e6 0 1"', "within 1e+06 m"),
        ('pos="0 0 1" size="1e300 0.5 1"', "within 1e+06 m"),
    ],
)
def test_an_obstacle_off_in_infinity_is_an_error_naming_it(tmp_path, geom, says):
    err = error(write(tmp_path, f'\n    <geom name="wall_A" class="obstacle" {geom}/>'))
    assert err.element == 'geom name="wall_A"' and err.line is not None
    assert says in str(err)


def test_a_site_at_infinity_is_an_error_naming_it(tmp_path):
    path = write(tmp_path)
    path.write_text(
        path.read_text().replace(
            '<site name="start" pos="-3 -3 0"', '<site name="start" pos="inf 0 0"'
        )
    )
    err = error(path)
    assert err.element == 'site name="start"' and "must be finite" in str(err)


@pytest.mark.parametrize(
    ("world", "element"),
    [
        ('\n    <light name="sun" pos="0 nan 20" dir="0 0 -1"/>', 'light name="sun"'),
        ('\n    <geom name="wall_A" class="obstacle" pos="nan 0 1"/>', 'geom name="wall_A"'),
    ],
)
def test_a_nan_anywhere_is_one_line_naming_its_element(tmp_path, world, element, capfd):
    """MuJoCo's own NaN warning is not printed beside the error, and a NaN in an element no other
    check reads (a light) is refused too."""
    err = error(write(tmp_path, world))
    assert err.element == element and err.line is not None and "finite" in str(err)
    out, errs = capfd.readouterr()
    assert "NaN" not in out + errs


def test_too_many_obstacles_or_too_large_a_file(tmp_path):
    geoms = "".join(
        f'\n    <geom class="obstacle" pos="{-450 + (i % 450) * 2} {-450 + (i // 450) * 2} 1"/>'
        for i in range(MAX_OBSTACLES + 1)
    )
    err = error(write(tmp_path, geoms, half=500.0))
    assert f"at most {MAX_OBSTACLES:,}" in str(err)
    big = write(tmp_path, name="big.xml")
    big.write_text(big.read_text() + "<!--" + "x" * 4_000_000 + "-->")
    assert "larger than" in str(error(big))


# --- reachability --------------------------------------------------------------------------------
def python_bfs(blocked: np.ndarray, target: tuple[int, int]) -> np.ndarray:
    """The reference: a plain breadth-first search."""
    dist = np.full(blocked.shape, -1)
    if blocked[target]:
        return dist
    dist[target] = 0
    queue = deque([target])
    while queue:
        x, y = queue.popleft()
        for dx, dy in ((0, 1), (0, -1), (1, 0), (-1, 0)):
            nx, ny = x + dx, y + dy
            inside = 0 <= nx < blocked.shape[0] and 0 <= ny < blocked.shape[1]
            if inside and not blocked[nx, ny] and dist[nx, ny] < 0:
                dist[nx, ny] = dist[x, y] + 1
                queue.append((nx, ny))
    return dist


@pytest.mark.parametrize("seed", range(5))
def test_distances_match_a_plain_search(seed):
    rng = np.random.default_rng(seed)
    blocked = rng.random((23, 17)) < 0.3
    grid = OccupancyGrid((0.0, 0.0), 1.0, blocked)
    for target in [(0, 0), (11, 8), (22, 16)]:
        np.testing.assert_array_equal(grid.distances_to(target), python_bfs(blocked, target))
        region = grid.region_of(target)
        np.testing.assert_array_equal(region, python_bfs(blocked, target) >= 0)


def test_the_search_does_not_visit_cells_one_by_one_in_python(monkeypatch):
    grid = OccupancyGrid.empty((0, 0, 300, 300), 1.0)
    calls = []
    original = OccupancyGrid.is_free
    monkeypatch.setattr(
        OccupancyGrid, "is_free", lambda self, c: calls.append(c) or original(self, c)
    )
    assert grid.shortest_path_steps((0, 0), (299, 299)) == 598
    assert len(calls) <= 2  # the plain search asked about every neighbour of every cell


# --- the unreachable goal names the cut --------------------------------------------------------
FENCED = (
    '\n    <geom name="fence_n" class="obstacle" pos="-2 -0.5 1" size="2 0.5 1"/>'
    '\n    <geom name="fence_e" class="level1" pos="0.5 -2 1" size="0.5 2 1"/>'
    '\n    <geom name="post" class="obstacle" pos="-1.5 -2 1" size="0.5 0.5 1"/>'
    '\n    <geom name="rock" class="obstacle" pos="2 1 1" size="0.5 0.5 1"/>'
)


def test_an_unreachable_goal_names_the_obstacles_that_wall_the_start_in(tmp_path):
    # 8 x 8 cells; the start (-3.5, -3.5) sits in a pocket closed by fence_n (level 0) and
    # fence_e (level 1); 'post' stands inside the pocket and 'rock' far away.
    path = write(tmp_path, FENCED, half=4.0)
    err = error(path)
    message = str(err)
    assert (
        "at level 1" in message and "cut off by 'fence_n' (level 0), 'fence_e' (level 1)" in message
    )
    assert "post" not in message and "rock" not in message
    assert err.element == 'site name="goal"'


def test_a_double_wall_names_the_inner_one(tmp_path):
    # Two nested pockets round the start: the inner fence separates the start from the corridor
    # between the fences, not from the goal's side, so it is the one to name.
    walls = (
        '\n    <geom name="inner_n" class="obstacle" pos="-2.5 -1.5 1" size="1.5 0.5 1"/>'
        '\n    <geom name="inner_e" class="obstacle" pos="-0.5 -3 1" size="0.5 1 1"/>'
        '\n    <geom name="outer_n" class="obstacle" pos="-1.5 0.5 1" size="2.5 0.5 1"/>'
        '\n    <geom name="outer_e" class="obstacle" pos="1.5 -2 1" size="0.5 2 1"/>'
    )
    message = str(error(write(tmp_path, walls, half=4.0)))
    assert "cut off by 'inner_n' (level 0), 'inner_e' (level 0)" in message
    assert "outer" not in message


def test_four_walls_with_the_pocket_closed_names_its_walls(tmp_path):
    text = (ROOT / "scenes" / "four_walls.xml").read_text()
    text = text.replace('pos="-10 -10 0.01"', 'pos="-9 3 0.01"', 1)  # start in the pocket
    assert 'pos="-9 3 0.01"' in text
    wall_e = '<geom name="wall_E" class="level1" pos="-9 0 1" size="1.5 0.5 1"/>'
    text = text.replace("</worldbody>", f"  {wall_e}\n  </worldbody>")
    path = tmp_path / "closed.xml"
    path.write_text(text)
    message = str(error(path))
    assert "'wall_C' (level 1), 'wall_D' (level 1), 'wall_E' (level 1)" in message
    assert "wall_A" not in message and "wall_B" not in message


def test_shipped_scenes_load_unchanged():
    for path in sorted((ROOT / "scenes").glob("*.xml")):
        scene = load_scene(path)
        for level in range(scene.max_level + 1):
            assert (
                scene.occupancy(level=level).shortest_path_steps(
                    scene.occupancy().cell_of(scene.start), scene.occupancy().cell_of(scene.goal)
                )
                is not None
            )


@pytest.mark.parametrize("seed", range(4))
def test_rectangles_rasterised_by_intervals_match_the_general_test(seed):
    """Upright boxes at multiples of 90 degrees take the interval shortcut; it blocks exactly the
    cells the general footprint test does, edges and corners that only touch included."""
    rng = np.random.default_rng(seed)
    obstacles = []
    for i in range(40):
        yaw = rng.integers(4) * np.pi / 2
        c, s = np.cos(yaw), np.sin(yaw)
        rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        pos = np.append(np.round(rng.uniform(-6, 6, 2) * 4) / 4, 1.0)  # often on cell edges
        size = np.append(np.round(rng.uniform(0.1, 2.0, 2) * 4) / 4, 1.0)
        obstacles.append(Obstacle(f"b{i}", "box", 0, pos, rot, size))
    scene = Scene(
        path=Path("random.xml"),
        bounds=(-7.0, -7.0, 7.0, 7.0),
        cell_size=1.0,
        start=np.zeros(2),
        goal=np.zeros(2),
        altitude=1.0,
        rewards=Rewards(),
        obstacles=tuple(obstacles),
    )
    for cell in (1.0, 0.5, 0.75, 2.0):
        grid = scene.occupancy(cell_size=cell)
        reference = OccupancyGrid.empty(scene.bounds, cell).blocked.copy()
        centres = OccupancyGrid.empty(scene.bounds, cell).centres()
        for ob in obstacles:
            general = ob.footprint.overlaps(centres, 0.5 * cell)  # no shortcut here
            reference |= general.reshape(reference.shape)
        np.testing.assert_array_equal(grid.blocked, reference)


@pytest.mark.parametrize("name", ["a" * 300 + ".xml", "nul\0byte.xml"])
def test_an_unusable_file_name_is_one_error(tmp_path, name):
    with pytest.raises(SceneError, match=r"not a usable file name|file not found"):
        load_scene(str(tmp_path) + "/" + name)
