"""A :class:`Layout` as scene MJCF, with the conventions of ``scenes/four_walls.xml``.

Wall cells become boxes 2 m tall that cover whole cells (runs of cells of one level merged into
rectangles), pillars become cylinders 2 m tall; obstacles of level 0 are sandstone and named
``wall_K`` / ``pillar_K``, those that exist only from level 1 up are brick red and named
``gate_K`` (class ``level1``), those that exist only below level 1 are pale blue and named
``ghost_K`` (class ``below1``). The header comment is given by the caller.
"""

from __future__ import annotations

from mfrl.world_gen.layout import Cell, Layout

__all__ = ["rectangles", "scene_xml"]

_MATERIALS = {0: "0.70 0.62 0.45 1", 1: "0.75 0.25 0.20 1"}
#: Colour of the obstacles that exist only below a level (ghosts).
_GHOST = "0.30 0.50 0.90 1"


def _num(v: float) -> str:
    return f"{v:g}" if v != 0 else "0"


def rectangles(cells: set[Cell]) -> list[tuple[int, int, int, int]]:
    """``(x0, y0, x1, y1)`` (inclusive) rectangles that cover ``cells`` exactly, each grown east
    from its south-west cell and then north, in row order from the south."""
    left = set(cells)
    out = []
    for x, y in sorted(cells, key=lambda c: (c[1], c[0])):
        if (x, y) not in left:
            continue
        x1 = x
        while (x1 + 1, y) in left:
            x1 += 1
        y1 = y
        while all((t, y1 + 1) in left for t in range(x, x1 + 1)):
            y1 += 1
        left.difference_update((a, b) for a in range(x, x1 + 1) for b in range(y, y1 + 1))
        out.append((x, y, x1, y1))
    return out


def scene_xml(layout: Layout, model: str, comment: str) -> str:
    """The scene file: ``comment`` (lines without ``--``) above ``<mujoco model=...>``."""
    w, h = layout.width, layout.height
    hx, hy = w / 2, h / 2

    def x(ix: float) -> str:
        return _num(ix + 0.5 - hx)

    def y(iy: float) -> str:
        return _num(iy + 0.5 - hy)

    walls = {c: v for c, v in layout.walls.items() if c not in layout.below}
    pillars = [p for p in layout.pillars if p.below is None]
    levels = sorted({0, *walls.values(), *(p.level for p in pillars)})
    ends = sorted({*layout.below.values(), *(p.below for p in layout.pillars if p.below)})
    late = [layout.walls[c] for c in layout.below] + [p.level for p in layout.pillars if p.below]
    if any(late):
        raise ValueError("a ghost must exist from level 0: the writer has no class for others")

    def shapes(cls: str, cells: set[Cell], round_ones: list) -> list[str]:
        out = []
        for x0, y0, x1, y1 in rectangles(cells):
            out.append(
                f'class="{cls}" pos="{x((x0 + x1) / 2)} {y((y0 + y1) / 2)} 1" '
                f'size="{_num((x1 - x0 + 1) / 2)} {_num((y1 - y0 + 1) / 2)} 1"'
            )
        for p in round_ones:
            cx, cy = p.centre
            out.append(
                f'class="{cls}" type="cylinder" pos="{x(cx)} {y(cy)} 1" '
                f'size="{_num(p.radius_cm / 100)} 1"'
            )
        return out

    groups: list[tuple[str, list[str]]] = []
    for lvl in levels:
        cells = {c for c, v in walls.items() if v == lvl}
        kind = "gate" if lvl > 0 else None
        groups.append((kind, shapes(f"level{lvl}", cells, [p for p in pillars if p.level == lvl])))
    for end in ends:
        cells = {c for c, v in layout.below.items() if v == end}
        ghosts = [p for p in layout.pillars if p.below == end]
        groups.append(("ghost", shapes(f"below{end}", cells, ghosts)))
    lines = []
    counts = {"wall": 0, "pillar": 0, "gate": 0, "ghost": 0}
    for named, group in groups:
        for g in group:
            kind = named or ("pillar" if "cylinder" in g else "wall")
            counts[kind] += 1
            lines.append(f'    <geom name="{kind}_{counts[kind]}" {g}/>')
    colours = [(f"level{lvl}", _MATERIALS[lvl]) for lvl in levels]
    colours += [(f"below{end}", _GHOST) for end in ends]
    materials = "\n".join(
        f'    <material name="wall_{cls}" rgba="{rgba}"/>' for cls, rgba in colours
    )
    classes = "\n".join(
        f'      <default class="{cls}">\n        <geom material="wall_{cls}"/>\n      </default>'
        for cls, _ in colours
    )
    sx, sy = layout.start
    gx, gy = layout.goal
    obstacles = "\n".join(lines)
    note = (
        "    <!-- Everything in this class is an obstacle; `levelN` gives the lowest level it "
        "exists at. -->"
    )
    if ends:
        note += "\n    <!-- `belowN`: it exists only below level N. -->"
    return f"""<!--
{comment}
-->
<mujoco model="{model}">
  <custom>
    <numeric name="mfrl:arena" data="{_num(-hx)} {_num(-hy)} {_num(hx)} {_num(hy)}"/>
    <numeric name="mfrl:cell_size" data="1"/>
    <numeric name="mfrl:altitude" data="1.0"/>
    <numeric name="mfrl:rewards" data="50 -1 -20"/>
  </custom>

  <statistic center="0 0 1" extent="{round(0.75 * max(w, h))}"/>

  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <rgba haze="0.15 0.25 0.35 1"/>
    <global azimuth="-120" elevation="-45"/>
    <quality shadowsize="8192"/>
  </visual>

  <asset>
    <texture type="skybox" builtin="gradient" rgb1="0.3 0.5 0.7" rgb2="0 0 0" width="512"
             height="3072"/>
    <texture type="2d" name="cells" builtin="checker" mark="edge" rgb1="0.2 0.3 0.4"
             rgb2="0.1 0.2 0.3" markrgb="0.8 0.8 0.8" width="300" height="300"/>
    <material name="cells" texture="cells" texuniform="true" texrepeat="1 1"
              reflectance="0.2"/>
{materials}
  </asset>

  <default>
    <default class="floor">
      <geom type="plane" material="cells" condim="3"/>
    </default>
    <default class="marker">
      <site type="cylinder" size="0.35 0.01" group="1"/>
    </default>
{note}
    <default class="obstacle">
      <geom type="box" size="0.5 0.5 1" condim="3" group="0"/>
{classes}
    </default>
  </default>

  <worldbody>
    <light name="sun" pos="0 0 20" dir="0 0 -1" directional="true" castshadow="true"/>
    <geom name="floor" class="floor" size="{_num(hx)} {_num(hy)} 0.05"/>

    <site name="start" class="marker" pos="{x(sx)} {y(sy)} 0.01" rgba="0.2 0.8 0.3 0.8"/>
    <site name="goal" class="marker" pos="{x(gx)} {y(gy)} 0.01" rgba="1.0 0.8 0.1 0.8"/>

{obstacles}
  </worldbody>
</mujoco>
"""
