"""Scene files: loading, rasterisation, validation errors, the check report."""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
import pytest

from mfrl.errors import SceneError
from mfrl.scene_check import check_scene
from mfrl.world.scene import Obstacle, Rewards, Scene, load_scene

ROOT = Path(__file__).resolve().parents[1]
FOUR_WALLS = ROOT / "scenes" / "four_walls.xml"

WALL_A = {(x, 0) for x in range(-7, -3)}
WALL_B = {(x, 4) for x in range(-5, 8)}
WALL_C = {(-7, y) for y in range(7)}
WALL_D = {(x, 6) for x in range(-10, -6)}


# --- helpers -----------------------------------------------------------------------------------
CUSTOM = """
    <numeric name="mfrl:arena" data="-3.5 -3.5 3.5 3.5"/>
    <numeric name="mfrl:cell_size" data="1"/>"""
DEFAULTS = """
    <default class="obstacle">
      <geom type="box" size="0.5 0.5 1"/>
      <default class="level1"/>
      <default class="level2">
        <default class="tall"/>
      </default>
    </default>"""
SITES = """
    <site name="start" pos="-3 -3 0"/>
    <site name="goal" pos="3 3 0"/>"""


def write_scene(
    tmp_path: Path,
    world: str = "",
    *,
    custom: str = CUSTOM,
    defaults: str = DEFAULTS,
    sites: str = SITES,
    name: str = "scene.xml",
) -> Path:
    """A small scene: 7 x 7 cells of 1 m centred on the origin, start (-3,-3), goal (3,3)."""
    text = f"""<mujoco model="test">
  <custom>{custom}
  </custom>
  <default>{defaults}
  </default>
  <worldbody>
    <geom name="floor" type="plane" size="4 4 0.1"/>{sites}{world}
  </worldbody>
</mujoco>
"""
    path = tmp_path / name
    path.write_text(text)
    return path


def line_of(path: Path, needle: str) -> int:
    return next(i for i, line in enumerate(path.read_text().splitlines(), 1) if needle in line)


def blocked_cells(grid) -> set[tuple[int, int]]:
    """Blocked cells as world coordinates of their centres, rounded to integers."""
    return {tuple(round(c) for c in grid.centre(tuple(ix))) for ix in np.argwhere(grid.blocked)}


def make_scene(*obstacles: Obstacle, half: float = 3.5) -> Scene:
    return Scene(
        path=Path("memory.xml"),
        bounds=(-half, -half, half, half),
        cell_size=1.0,
        start=np.array([-3.0, -3.0]),
        goal=np.array([3.0, 3.0]),
        altitude=1.0,
        rewards=Rewards(),
        obstacles=obstacles,
    )


def rot(yaw: float = 0.0, pitch: float = 0.0, roll: float = 0.0) -> np.ndarray:
    cz, sz, cy, sy, cx, sx = (f(a) for a in (yaw, pitch, roll) for f in (math.cos, math.sin))
    Rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    Ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    Rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    return Rz @ Ry @ Rx


def obstacle(kind: str, size, pos=(0.0, 0.0, 1.0), R=None, level: int = 0) -> Obstacle:
    size = np.array([*size, 0.0, 0.0][:3], dtype=float)
    return Obstacle(kind, kind, level, np.array(pos, float), np.eye(3) if R is None else R, size)


def hull(points: np.ndarray) -> np.ndarray:
    """Convex hull, counter-clockwise (monotone chain)."""
    pts = sorted(map(tuple, points))

    def turn(o, a, b) -> float:
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    def half(seq):
        out: list = []
        for p in seq:
            while len(out) >= 2 and turn(out[-2], out[-1], p) <= 0:
                out.pop()
            out.append(p)
        return out[:-1]

    return np.array(half(pts) + half(pts[::-1]))


def clip_area(poly: np.ndarray, x0: float, y0: float, x1: float, y1: float) -> float:
    """Area of a convex polygon clipped to a rectangle (Sutherland-Hodgman)."""
    pts = [tuple(p) for p in poly]
    for axis, bound, keep_less in ((0, x0, False), (0, x1, True), (1, y0, False), (1, y1, True)):

        def inside(p, a=axis, b=bound, k=keep_less):
            return p[a] <= b if k else p[a] >= b

        out = []
        for i, p in enumerate(pts):
            q = pts[i - 1]
            if inside(p) != inside(q):
                t = (bound - q[axis]) / (p[axis] - q[axis])
                out.append((q[0] + t * (p[0] - q[0]), q[1] + t * (p[1] - q[1])))
            if inside(p):
                out.append(p)
        pts = out
        if not pts:
            return 0.0
    xs, ys = np.array(pts).T
    return 0.5 * abs(float(np.dot(xs, np.roll(ys, 1)) - np.dot(ys, np.roll(xs, 1))))


# --- four_walls --------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def four_walls() -> Scene:
    return load_scene(FOUR_WALLS)


def test_four_walls_loads(four_walls):
    s = four_walls
    assert s.bounds == (-10.5, -10.5, 10.5, 10.5)
    assert s.cell_size == 1.0 and s.altitude == 1.0
    assert s.rewards == Rewards(goal=50.0, step=-1.0, collision=-20.0)
    np.testing.assert_allclose(s.start, [-10, -10])
    np.testing.assert_allclose(s.goal, [10, 10])
    assert [(o.name, o.geom_type, o.level) for o in s.obstacles] == [
        ("wall_A", "box", 0),
        ("wall_B", "box", 0),
        ("wall_C", "box", 1),
        ("wall_D", "box", 1),
    ]
    assert s.max_level == 1
    assert [o.name for o in s.obstacles_at(0)] == ["wall_A", "wall_B"]
    for o in s.obstacles:
        assert o.size[2] == 1.0 and o.pos[2] == 1.0  # 2 m tall, standing on the floor


def test_four_walls_level0_cells(four_walls):
    grid = four_walls.occupancy(level=0)
    assert grid.shape == (21, 21)
    expected = WALL_A | WALL_B
    assert len(expected) == 4 + 13
    assert blocked_cells(grid) == expected
    assert int(grid.blocked.sum()) == 17
    # cell (x, y) in metres is grid cell (x + 10, y + 10)
    for x, y in [(-7, 0), (-4, 0), (-5, 4), (7, 4)]:
        assert grid.blocked[x + 10, y + 10]
    for x, y in [(-8, 0), (-3, 0), (-6, 4), (8, 4), (-7, 1), (-7, 6), (1, 3), (1, 5)]:
        assert not grid.blocked[x + 10, y + 10]


def test_four_walls_level1_cells(four_walls):
    grid = four_walls.occupancy(level=1)
    expected = WALL_A | WALL_B | WALL_C | WALL_D
    assert len(expected) == 4 + 13 + 7 + 4 - 2  # C meets A at (-7, 0) and D at (-7, 6)
    assert blocked_cells(grid) == expected
    assert int(grid.blocked.sum()) == 26
    for x, y in [(-7, 0), (-7, 3), (-7, 6), (-10, 6), (-8, 6)]:
        assert grid.blocked[x + 10, y + 10]
    for x, y in [(-6, 3), (-8, 3), (-7, 7), (-6, 6)]:
        assert not grid.blocked[x + 10, y + 10]
    # levels above the top one see every obstacle
    assert blocked_cells(four_walls.occupancy(level=5)) == expected


@pytest.mark.parametrize("cell_size", [2.0, 4.0])
@pytest.mark.parametrize("level", [0, 1])
def test_four_walls_coarse_cells(four_walls, cell_size, level):
    grid = four_walls.occupancy(cell_size, level)
    n = math.ceil(21 / cell_size)
    assert grid.shape == (n, n) and grid.cell_size == cell_size
    np.testing.assert_allclose(grid.snap(four_walls.start), [-10, -10])
    np.testing.assert_allclose(grid.snap(four_walls.goal), [10, 10])
    walls = WALL_A | WALL_B | (WALL_C | WALL_D if level else set())
    # independent oracle: a coarse cell is blocked iff a 1 m wall cell overlaps it with area > 0
    h = cell_size / 2
    for ix, iy in itertools.product(range(n), repeat=2):
        cx, cy = grid.centre((ix, iy))
        hit = any(
            min(cx + h, x + 0.5) - max(cx - h, x - 0.5) > 1e-9
            and min(cy + h, y + 0.5) - max(cy - h, y - 0.5) > 1e-9
            for x, y in walls
        )
        assert grid.blocked[ix, iy] == hit, (ix, iy)
    for x, y in walls:  # no wall vanishes
        assert grid.blocked[grid.cell_of((x, y))]


def test_four_walls_shortest_paths(four_walls):
    for level in (0, 1):
        grid = four_walls.occupancy(level=level)
        assert grid.shortest_path_steps(grid.cell_of((-10, -10)), grid.cell_of((10, 10))) == 40
    # the level-1 walls close the pocket west of wall_C: from (-8, 3) the way out is longer
    g0, g1 = four_walls.occupancy(level=0), four_walls.occupancy(level=1)
    a, b = g0.cell_of((-8, 3)), g0.cell_of((-6, 3))
    assert g0.shortest_path_steps(a, b) == 2
    # 4 down to y = -1, 5 east under wall_A, 4 up to y = 3, 3 west
    assert g1.shortest_path_steps(a, b) == 4 + 5 + 4 + 3


def test_four_walls_check_report():
    report = check_scene(FOUR_WALLS)
    assert "four_walls.xml" in report
    assert "x -10.5 .. 10.5 m, y -10.5 .. 10.5 m" in report
    assert "cell size   1 m: 21 x 21 = 441 cells" in report
    assert "start       (-10, -10)" in report and "goal        (10, 10)" in report
    assert "goal +50, step -1, collision -20" in report
    lines = report.splitlines()
    i0 = next(i for i, line in enumerate(lines) if line.startswith("level 0"))
    i1 = next(i for i, line in enumerate(lines) if line.startswith("level 1"))
    assert "2 obstacles: wall_A (box), wall_B (box)" in lines[i0]
    assert "17 blocked cells; goal reachable in 40 moves" in lines[i0 + 1]
    assert "4 obstacles" in lines[i1] and "wall_D" in lines[i1]
    assert "26 blocked cells; goal reachable in 40 moves" in lines[i1 + 1]


# --- rasterisation -----------------------------------------------------------------------------
def diamond(r: float) -> set[tuple[int, int]]:
    """Cells whose interior meets |x| + |y| < r."""
    return {
        (i, j)
        for i, j in itertools.product(range(-3, 4), repeat=2)
        if max(abs(i) - 0.5, 0) + max(abs(j) - 0.5, 0) < r - 1e-9
    }


def disc(r: float, cx: float = 0.0, cy: float = 0.0) -> set[tuple[int, int]]:
    """Cells whose interior meets the open disc of radius r."""
    return {
        (i, j)
        for i, j in itertools.product(range(-3, 4), repeat=2)
        if math.hypot(max(abs(i - cx) - 0.5, 0), max(abs(j - cy) - 0.5, 0)) < r - 1e-9
    }


@pytest.mark.parametrize("r, count", [(1.5, 9), (1.6, 13)])
def test_rotated_box_in_nested_bodies(tmp_path, r, count):
    half = r / math.sqrt(2)  # a square turned 45 degrees is the diamond |x| + |y| < r
    c = math.sqrt(0.5)
    # body turns of 30 + 15 degrees; the geom's local offset puts it back on the origin
    path = write_scene(
        tmp_path,
        f"""
    <body pos="1 0 0" euler="0 0 30">
      <body euler="0 0 15">
        <geom name="turned" class="obstacle" pos="{-c!r} {c!r} 1" size="{half!r} {half!r} 1"/>
      </body>
    </body>""",
    )
    (ob,) = load_scene(path).obstacles
    np.testing.assert_allclose(ob.pos, [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(ob.rot, rot(yaw=math.pi / 4), atol=1e-12)
    grid = load_scene(path).occupancy()
    # at r = 1.5 the corners touch cells (+-2, 0) and (0, +-2) without blocking them
    assert blocked_cells(grid) == diamond(r)
    assert len(diamond(r)) == count
    unturned = make_scene(obstacle("box", (half, half, 1))).occupancy()
    assert blocked_cells(unturned) == {(i, j) for i in (-1, 0, 1) for j in (-1, 0, 1)}


def test_random_boxes_match_polygon_clipping():
    rng = np.random.default_rng(7)
    for trial in range(40):
        size = rng.uniform(0.1, 2.0, 3)
        R = rot(*rng.uniform(-math.pi, math.pi, 3)) if trial % 2 else rot(rng.uniform(-3, 3))
        pos = np.array([*rng.uniform(-2, 2, 2), 1.0])
        ob = Obstacle("b", "box", 0, pos, R, size)
        corners = np.array(list(itertools.product((-1, 1), repeat=3))) * size
        poly = hull((corners @ R.T + pos)[:, :2])
        grid = make_scene(ob).occupancy()
        for ix, iy in itertools.product(range(7), repeat=2):
            cx, cy = grid.centre((ix, iy))
            area = clip_area(poly, cx - 0.5, cy - 0.5, cx + 0.5, cy + 0.5)
            if 0 < area < 1e-6:
                continue  # too close to call
            assert grid.blocked[ix, iy] == (area > 0), (trial, ix, iy, area)


@pytest.mark.parametrize("r, count", [(0.5, 1), (1.0, 9), (1.6, 21)])
def test_cylinder(tmp_path, r, count):
    path = write_scene(
        tmp_path,
        f'\n    <geom name="post" class="obstacle" type="cylinder" pos="0 0 1" size="{r} 1"/>',
    )
    grid = load_scene(path).occupancy()
    assert blocked_cells(grid) == disc(r)  # r = 0.5 touches the 4 neighbours: not blocked
    assert len(disc(r)) == count


def test_off_centre_cylinder_and_sphere():
    for kind in ("cylinder", "sphere"):
        grid = make_scene(obstacle(kind, (0.7, 1.0), pos=(0.8, -0.3, 1))).occupancy()
        assert blocked_cells(grid) == disc(0.7, 0.8, -0.3)


def test_capsule_cylinder_ellipsoid_footprints():
    lying = rot(pitch=math.pi / 2)  # local z along world x
    capsule = obstacle("capsule", (0.4, 1.0), R=lying)  # stadium |x| < 1.4, |y| < 0.4
    assert blocked_cells(make_scene(capsule).occupancy()) == {(-1, 0), (0, 0), (1, 0)}
    upright = obstacle("capsule", (0.4, 1.0))
    assert blocked_cells(make_scene(upright).occupancy()) == {(0, 0)}
    cylinder = obstacle("cylinder", (0.6, 1.6), R=rot(yaw=math.pi / 2) @ lying)  # |x|<.6 |y|<1.6
    assert blocked_cells(make_scene(cylinder).occupancy()) == {
        (i, j) for i in (-1, 0, 1) for j in range(-2, 3)
    }
    ellipsoid = obstacle("ellipsoid", (2.0, 0.4, 1.0), R=rot(yaw=math.pi / 2))  # long along y
    assert blocked_cells(make_scene(ellipsoid).occupancy()) == {(0, j) for j in range(-2, 3)}
    tilted = obstacle("ellipsoid", (1.0, 1.0, 1.0), R=rot(0.3, 0.7, 0.2))  # still a unit disc
    assert blocked_cells(make_scene(tilted).occupancy()) == disc(1.0)


def test_contains_is_strict():
    box = obstacle("box", (0.5, 0.5, 1))
    assert box.contains((0.2, -0.4)) and not box.contains((0.5, 0.0))
    ball = obstacle("sphere", (1.0,))
    assert ball.contains((0.6, 0.6)) and not ball.contains((1.0, 0.0))


def test_levels_from_nested_classes(tmp_path):
    path = write_scene(
        tmp_path,
        """
    <geom name="base" class="obstacle" pos="0 0 1"/>
    <geom name="one" class="level1" pos="1 1 1"/>
    <geom name="two" class="tall" pos="-1 1 1"/>
    <geom name="deco" pos="2 -2 1" size="0.4 0.4 0.4" type="box"/>""",
    )
    scene = load_scene(path)
    assert [(o.name, o.level) for o in scene.obstacles] == [("base", 0), ("one", 1), ("two", 2)]
    assert scene.max_level == 2
    assert blocked_cells(scene.occupancy(level=0)) == {(0, 0)}
    assert blocked_cells(scene.occupancy(level=1)) == {(0, 0), (1, 1)}
    assert blocked_cells(scene.occupancy(level=2)) == {(0, 0), (1, 1), (-1, 1)}
    report = check_scene(path)
    assert "level 2" in report and "two (box)" in report
    assert "deco" not in report  # not an obstacle


def test_defaults_when_optional_numerics_are_missing(tmp_path):
    path = write_scene(
        tmp_path, custom='\n    <numeric name="mfrl:arena" data="-3.5 -3.5 3.5 3.5"/>'
    )
    scene = load_scene(path)
    assert scene.cell_size == 1.0 and scene.altitude == 1.0 and scene.rewards == Rewards()
    assert scene.obstacles == () and scene.max_level == 0


# --- errors ------------------------------------------------------------------------------------
def raises(path: Path) -> SceneError:
    with pytest.raises(SceneError) as info:
        load_scene(path)
    with pytest.raises(SceneError) as again:
        check_scene(path)
    assert str(again.value) == str(info.value)
    assert path.name in str(info.value)
    return info.value


def test_missing_file(tmp_path):
    err = raises(tmp_path / "nowhere.xml")
    assert "nowhere.xml" in str(err) and "not found" in str(err)


def test_malformed_xml(tmp_path):
    path = tmp_path / "broken.xml"
    path.write_text("<mujoco>\n  <worldbody>\n    <geom>\n  </worldbody>\n</mujoco>\n")
    err = raises(path)
    assert err.line == 4 and "malformed XML" in str(err) and "mismatched tag" in str(err)
    assert "broken.xml:4:" in str(err)


def test_mujoco_parse_error_passed_through(tmp_path):
    path = write_scene(tmp_path, '\n    <geom name="w" class="obstacle" bogus="1"/>')
    err = raises(path)
    assert "unrecognized attribute: 'bogus'" in str(err)
    assert err.line == line_of(path, "bogus") and err.element == "geom"


def test_mujoco_compile_error_passed_through(tmp_path):
    path = write_scene(tmp_path, '\n    <geom name="dot" class="obstacle" type="sphere" size="0"/>')
    err = raises(path)
    assert "size 0 must be positive" in str(err) and "'dot'" in str(err)
    assert err.line == line_of(path, 'name="dot"')


@pytest.mark.parametrize("site", ["start", "goal"])
def test_missing_site(tmp_path, site):
    other = "goal" if site == "start" else "start"
    path = write_scene(tmp_path, sites=f'\n    <site name="{other}" pos="0 0 0"/>')
    err = raises(path)
    assert f"missing {site} site" in str(err) and f'<site name="{site}">' in str(err)


@pytest.mark.parametrize("site", ["start", "goal"])
def test_site_outside_arena(tmp_path, site):
    sites = SITES.replace(
        f'name="{site}" pos="{"-3 -3" if site == "start" else "3 3"}', f'name="{site}" pos="4 0'
    )
    path = write_scene(tmp_path, sites=sites)
    err = raises(path)
    assert f"{site} (4, 0) lies outside the arena [-3.5, 3.5] x [-3.5, 3.5]" in str(err)
    assert f'<site name="{site}">' in str(err) and err.line == line_of(path, f'name="{site}"')


def test_site_inside_obstacle(tmp_path):
    path = write_scene(
        tmp_path, '\n    <geom name="rock" class="level1" pos="3 3 1" size="0.3 0.3 1"/>'
    )
    err = raises(path)
    assert "goal (3, 3) lies inside obstacle 'rock' (level 1)" in str(err)
    assert err.line == line_of(path, 'name="goal"')


def test_site_cell_blocked_by_obstacle(tmp_path):
    path = write_scene(
        tmp_path, '\n    <geom name="pebble" class="obstacle" pos="-2.7 -3.2 1" size="0.1 0.1 1"/>'
    )
    err = raises(path)
    assert "start (-3, -3) lies in cell (0, 0), which obstacle 'pebble' (level 0) blocks" in str(
        err
    )


def test_goal_unreachable_names_level(tmp_path):
    walls = "".join(
        f'\n    <geom name="fence{i}" class="level2" pos="{x} 0 1"/>'
        for i, x in enumerate(range(-3, 4))
    )
    path = write_scene(tmp_path, walls)
    err = raises(path)
    assert "unreachable" in str(err) and "at level 2" in str(err)
    assert '<site name="goal">' in str(err)


@pytest.mark.parametrize(
    "numeric, message",
    [
        ('<numeric name="mfrl:arena" data="-3.5 -3.5 3.5"/>', "needs 4 value(s) in data, got 3"),
        ('<numeric name="mfrl:arena" data="3.5 -3.5 -3.5 3.5"/>', "needs xmin < xmax"),
        ('<numeric name="mfrl:cell_size" data="0"/>', "must be positive, got 0"),
        ('<numeric name="mfrl:cell_size" data="-1"/>', "must be positive, got -1"),
        ('<numeric name="mfrl:cell_size" data="1 1"/>', "needs 1 value(s) in data, got 2"),
        ('<numeric name="mfrl:altitude" data="0"/>', "must be positive"),
        ('<numeric name="mfrl:rewards" data="50 -1"/>', "needs 3 value(s) in data, got 2"),
        ('<numeric name="mfrl:cellsize" data="1"/>', "unknown scene setting"),
    ],
)
def test_bad_numeric(tmp_path, numeric, message):
    key = numeric.split('"')[1]
    custom = CUSTOM if key != "mfrl:arena" else ""
    if key == "mfrl:cell_size":
        custom = custom.replace('\n    <numeric name="mfrl:cell_size" data="1"/>', "")
    path = write_scene(tmp_path, custom=custom + "\n    " + numeric)
    err = raises(path)
    assert message in str(err)
    assert f'<numeric name="{key}">' in str(err) and err.line == line_of(path, key)


def test_missing_arena(tmp_path):
    path = write_scene(tmp_path, custom='\n    <numeric name="mfrl:cell_size" data="1"/>')
    err = raises(path)
    assert "missing arena" in str(err) and '<numeric name="mfrl:arena">' in str(err)


def test_unsupported_obstacle_type(tmp_path):
    path = write_scene(
        tmp_path, '\n    <geom name="pad" class="obstacle" type="plane" size="1 1 0.1"/>'
    )
    err = raises(path)
    assert "unsupported type 'plane'" in str(err) and '<geom name="pad">' in str(err)
    assert err.line == line_of(path, 'name="pad"')


def test_moving_obstacle(tmp_path):
    path = write_scene(
        tmp_path, '\n    <body pos="1 1 1"><freejoint/><geom name="crate" class="obstacle"/></body>'
    )
    err = raises(path)
    assert "can move" in str(err) and '<geom name="crate">' in str(err)


def test_undefined_class(tmp_path):
    path = write_scene(
        tmp_path, '\n    <frame><geom name="typo" class="levle1" pos="1 1 1"/></frame>'
    )
    err = raises(path)
    assert "unknown default class name 'levle1'" in str(err)
    assert err.line == line_of(path, "typo")


def test_include_rejected(tmp_path):
    (tmp_path / "part.xml").write_text("<mujoco/>")
    path = write_scene(tmp_path, '\n    <include file="part.xml"/>')
    err = raises(path)
    assert "<include> is not supported" in str(err) and err.line == line_of(path, "include")


def test_the_split_package_keeps_its_public_names():
    """Every public name of the scene package is importable from mfrl.world.scene itself, as the
    same object its module defines, and each module of the package stays small."""
    import importlib
    import pkgutil

    import mfrl.world.scene as scene

    for name in scene.__all__:
        assert getattr(scene, name) is not None
    modules = [m.name for m in pkgutil.iter_modules(scene.__path__)]
    assert {"checks", "footprint", "levels", "limits", "mjcf", "model"} <= set(modules)
    for m in modules:
        module = importlib.import_module(f"mfrl.world.scene.{m}")
        for name in getattr(module, "__all__", ()):
            if name in scene.__all__:
                assert getattr(scene, name) is getattr(module, name), (m, name)
        assert len(Path(module.__file__).read_text().splitlines()) <= 400, m
