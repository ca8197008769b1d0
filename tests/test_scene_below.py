"""Obstacles that exist only below a level (``belowN`` classes), the mirror of ``levelN``."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from test_scene import blocked_cells, line_of, write_scene

from mfrl.errors import SceneError
from mfrl.scene_check import check_scene
from mfrl.world.compose import compose, dropped_geoms
from mfrl.world.scene import load_scene

DEFAULTS = """
    <default class="obstacle">
      <geom type="box" size="0.5 0.5 1"/>
      <default class="level1"/>
      <default class="below1"/>
      <default class="below3">
        <default class="below2"/>
      </default>
      <default class="level2">
        <default class="below4"/>
      </default>
    </default>"""


def scene_with(tmp_path: Path, world: str, defaults: str = DEFAULTS) -> Path:
    return write_scene(tmp_path, world, defaults=defaults)


def test_below_classes_bound_the_levels_an_obstacle_exists_at(tmp_path):
    path = scene_with(
        tmp_path,
        """
    <geom name="always" class="obstacle" pos="0 0 1"/>
    <geom name="low" class="below1" pos="1 1 1"/>
    <geom name="band" class="below4" pos="-1 1 1"/>
    <geom name="under3" class="below3" pos="1 -1 1"/>""",
    )
    scene = load_scene(path)
    spans = {o.name: (o.level, o.below, o.span) for o in scene.obstacles}
    assert spans == {
        "always": (0, None, "level 0"),
        "low": (0, 1, "level 0 only"),
        "band": (2, 4, "levels 2 to 3"),  # below4 nested in level2
        "under3": (0, 3, "levels 0 to 2"),
    }
    assert scene.max_level == 4 and scene.levels == (0, 1, 2, 3, 4)
    expected = {
        0: {(0, 0), (1, 1), (1, -1)},
        1: {(0, 0), (1, -1)},
        2: {(0, 0), (1, -1), (-1, 1)},
        3: {(0, 0), (-1, 1)},
        4: {(0, 0)},
        9: {(0, 0)},
    }
    for level, cells in expected.items():
        assert blocked_cells(scene.occupancy(level=level)) == cells, level
        assert {o.name for o in scene.obstacles_at(level)} == {
            o.name for o in scene.obstacles if o.exists_at(level)
        }
    for level, grid in scene.occupancies():  # built incrementally: the same grids
        np.testing.assert_array_equal(grid.blocked, scene.occupancy(level=level).blocked)


def test_the_nearest_below_class_wins(tmp_path):
    path = scene_with(tmp_path, '\n    <geom name="g" class="below2" pos="1 1 1"/>')
    (ob,) = load_scene(path).obstacles  # below2 nested in below3
    assert (ob.level, ob.below, ob.span) == (0, 2, "levels 0 to 1")


def test_compose_drops_what_does_not_exist_at_the_level(tmp_path):
    path = scene_with(
        tmp_path,
        """
    <geom name="always" class="obstacle" pos="0 0 1"/>
    <geom name="low" class="below1" pos="1 1 1"/>
    <geom name="high" class="level1" pos="-1 -1 1"/>""",
    )
    scene = load_scene(path)
    assert dropped_geoms(scene, 0) == ["high"] and dropped_geoms(scene, 1) == ["low"]
    assert dropped_geoms(scene, None) == []
    for level, present in ((0, {"always", "low"}), (1, {"always", "high"}), (None, None)):
        model = compose(scene, level, vehicle=False)
        names = {model.geom(i).name for i in range(model.ngeom)} & {"always", "low", "high"}
        assert names == (present or {"always", "low", "high"})


def test_check_reports_each_level(tmp_path):
    path = scene_with(
        tmp_path,
        """
    <geom name="always" class="obstacle" pos="0 0 1"/>
    <geom name="low" class="below1" pos="1 1 1"/>""",
    )
    report = check_scene(path)
    level0 = report.split("level 0")[1].split("level 1")[0]
    level1 = report.split("level 1")[1]
    assert "2 obstacles: always (box), low (box)" in level0 and "2 blocked cells" in level0
    assert "1 obstacle: always (box)" in level1 and "1 blocked cells" in level1


def test_sites_and_reachability_count_obstacles_that_exist_only_below(tmp_path):
    path = scene_with(tmp_path, '\n    <geom name="low" class="below1" pos="-3 -3 1"/>')
    with pytest.raises(SceneError, match=r"start \(-3, -3\) lies inside obstacle 'low' "
                                         r"\(level 0 only\)"):  # fmt: skip
        load_scene(path)
    fence = """
    <geom name="fence_n" class="below3" pos="-2.5 -1.5 1" size="1 0.5 1"/>
    <geom name="fence_e" class="obstacle" pos="-1.5 -3 1" size="0.5 0.5 1"/>"""
    with pytest.raises(SceneError) as info:
        load_scene(scene_with(tmp_path, fence))
    message = str(info.value)
    assert "at level 0" in message
    assert "'fence_n' (levels 0 to 2), 'fence_e' (level 0)" in message


@pytest.mark.parametrize(
    ("classes", "geom_class", "message", "element"),
    [
        ('<default class="below0"/>', "below0", "belowN needs N from 1 to 15", "below0"),
        ('<default class="below16"/>', "below16", "belowN needs N from 1 to 15", "below16"),
        (
            '<default class="level2"><default class="below2"/></default>',
            "below2",
            "class 'below2' keeps its obstacles below level 2, but class 'level2' puts them at "
            "level 2 and up: they exist at no level",
            "below2",
        ),
    ],
)
def test_bad_below_classes_are_one_error_naming_the_class(
    tmp_path, classes, geom_class, message, element
):
    defaults = f"""
    <default class="obstacle">
      <geom type="box" size="0.5 0.5 1"/>
      {classes}
    </default>"""
    geom = f'\n    <geom name="g" class="{geom_class}" pos="1 1 1"/>'
    path = scene_with(tmp_path, geom, defaults)
    with pytest.raises(SceneError) as info:
        load_scene(path)
    err = info.value
    assert message in str(err) and f'<default class="{element}">' in str(err)
    assert err.line == line_of(path, f'<default class="{element}"')
