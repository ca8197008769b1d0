"""The caps on a scene's sizes and values (docs/scenes.md, "Size limits"), and its prefixes."""

from __future__ import annotations

__all__ = [
    "MAX_COORD",
    "MAX_FILE_BYTES",
    "MAX_LEVEL",
    "MAX_OBSTACLES",
    "MAX_PERIOD",
    "MAX_REWARD",
    "MIN_CELL",
    "MOTION",
    "OBSTACLE_CLASS",
    "PREFIX",
    "TOUCH_TOL",
]

#: Prefix of the scene's ``<custom><numeric>`` elements.
PREFIX = "mfrl:"
#: Prefix (after :data:`PREFIX`) of a mocap body's motion, ``mfrl:motion:<body>``.
MOTION = "motion:"
#: Default class of obstacle geoms (the class itself or any class nested inside it).
OBSTACLE_CLASS = "obstacle"
#: Footprints overlapping a cell by less than this (metres) only touch it.
TOUCH_TOL = 1e-9
#: Highest ladder level a class ``levelN`` may name: loading checks each distinct level (one
#: rasterisation and labelling, about 0.1 s at the grid's cell cap) and ``mfrl scene check``
#: reports each (a search, about 0.5 s there). 16 levels is five times the thesis's ladder.
MAX_LEVEL = 15
#: Largest coordinate, length or motion amplitude, metres: a double resolves 1e6 to 1.2e-10 m,
#: so the footprint tests keep their TOUCH_TOL of slack anywhere inside it.
MAX_COORD = 1e6
#: Smallest cell, metres: a thousand times coarser than the double resolution at MAX_COORD, and
#: a million times TOUCH_TOL.
MIN_CELL = 1e-3
#: Largest reward magnitude and motion period (s): finite values a value function can add up.
MAX_REWARD = 1e6
MAX_PERIOD = 1e6
#: Largest scene file, bytes: the shipped scenes are under 10 KB, and MAX_OBSTACLES geoms take
#: under 1 MB.
MAX_FILE_BYTES = 4_000_000
#: Most obstacle geoms: loading rasterises each once and checks it against the start and goal;
#: 10,000 boxes on two levels loaded in about 6 s on a busy core.
MAX_OBSTACLES = 10_000
