"""Generated scenes: mazes, rooms and doors, pillar forests and long corridors.

    from mfrl.world_gen.generate import generate, save
    save(generate("maze", seed=3, size=(21, 21), mislead="shortcuts"), "maze.xml")

``mfrl scene generate KIND --seed N [--size W H] [--mislead X] --out FILE`` does the same
(docs/scenes.md, "Generated scenes"). A builder per kind (``maze``, ``rooms``, ``pillars``,
``corridor``) lays the world out on whole cells of 1 m (:mod:`mfrl.world_gen.layout`),
``--mislead`` decides which obstacles exist only from level 1 up or only below it,
:mod:`mfrl.world_gen.mjcf` writes the scene file, and :func:`mfrl.world_gen.generate.save`
checks it with the scene loader before it writes it. This module stays light (the CLI imports
its names): it loads no MuJoCo.
"""

from __future__ import annotations

__all__ = ["KINDS", "MAX_CELLS", "MIN_CELLS", "MISLEADS"]

#: The kinds of world ``generate`` builds.
KINDS = ("maze", "rooms", "pillars", "corridor")
#: How the lower levels differ from the top one: not at all, openings the top level closes
#: (gates, class ``level1``), walls the top level lacks (ghosts, class ``below1``), or both.
MISLEADS = ("none", "shortcuts", "walls", "both")
#: Smallest and largest width or height, cells.
MIN_CELLS, MAX_CELLS = 11, 31
