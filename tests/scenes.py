"""Small scene files for the tests, written from one template (docs/scenes.md)."""

from __future__ import annotations

from pathlib import Path

BOX = '<geom type="box" size="0.5 0.5 1"/>'


def scene_xml(
    world: str,
    *,
    half: float = 3.5,
    custom: str = "",
    obstacle: str = BOX,
    levels: tuple[str, ...] = ("level1",),
    model: str = "test",
) -> str:
    """A square arena of ``2 half`` m in cells of 1 m, start and goal in opposite corner cells
    ((-half + 0.5, -half + 0.5) and (half - 0.5, half - 0.5)), ``world`` in its worldbody and
    ``custom`` (more ``<numeric>``) in its ``<custom>``; ``obstacle`` is the obstacle class's
    default geom, with a child class for each of ``levels``."""
    c = half - 0.5
    classes = "".join(f'\n      <default class="{name}"/>' for name in levels)
    return f"""<mujoco model="{model}">
  <custom>
    <numeric name="mfrl:arena" data="{-half:g} {-half:g} {half:g} {half:g}"/>
    <numeric name="mfrl:cell_size" data="1"/>{custom}
  </custom>
  <default>
    <default class="obstacle">
      {obstacle}{classes}
    </default>
  </default>
  <worldbody>
    <geom name="floor" type="plane" size="{half + 0.5:g} {half + 0.5:g} 0.1"/>
    <site name="start" pos="{-c:g} {-c:g} 0"/>
    <site name="goal" pos="{c:g} {c:g} 0"/>{world}
  </worldbody>
</mujoco>
"""


def write_scene(path: Path, world: str, **options: object) -> Path:
    """:func:`scene_xml` written to ``path``."""
    path.write_text(scene_xml(world, **options))  # type: ignore[arg-type]
    return path


# 7 x 7 cells; the level-0 wall leaves a gap at x = 2, 3 in row y = 0; level 1 closes x = 2.
TINY = scene_xml(
    '\n    <geom name="wall_a" class="level0" pos="-1 0 1" size="2.5 0.5 1"/>'
    '\n    <geom name="wall_b" class="level1" pos="2 0 1" size="0.5 0.5 1"/>',
    custom='\n    <numeric name="mfrl:rewards" data="50 -1 -20"/>',
    levels=("level0", "level1"),
    model="tiny",
)
