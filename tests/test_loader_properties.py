"""Property tests of the scene and config loaders: any mutation of a valid file (a number made NaN,
infinite, huge, tiny or negative; a line dropped or duplicated; bytes cut or garbled) loads into a
valid object or raises MfrlError (one clear line), never another exception.

Repeatable: derandomised, no example database; bounded: a fixed number of examples of small
files, each loader call capped in size by the loaders' own limits, and a pytest timeout."""

from __future__ import annotations

import contextlib
import re
import tempfile
from collections.abc import Iterator
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mfrl.config import Config, load_config
from mfrl.errors import MfrlError
from mfrl.gpq.config import GPQRunConfig, load_gpq_config
from mfrl.ladder import resolve_rungs
from mfrl.world.scene import Scene, load_scene
from scenes import scene_xml

ROOT = Path(__file__).resolve().parents[1]

PROFILE = settings(
    max_examples=200,
    deadline=None,  # no wall-clock limits on a shared machine; pytest's timeout bounds the test
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow],
)

#: What a number may become.
NUMBERS = [
    "nan",
    "-nan",
    "inf",
    "-inf",
    "1e308",
    "-1e308",
    "1e300",
    "1e-300",
    "0",
    "-0",
    "-1",
    "1e9",
    "-1e9",
    "123456789012345678901234567890",
    "0.001",
    "1e-4",
    "2.5",
    "-2.5",
    "7",
]
NUMBER = re.compile(r"(?<![\w.])[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?(?![\w.])")

MUTATIONS = st.lists(
    st.tuples(
        st.sampled_from(["number", "drop", "duplicate", "cut", "garble", "swap"]),
        st.integers(min_value=0, max_value=10**6),
        st.sampled_from(NUMBERS),
        st.binary(min_size=1, max_size=4),
    ),
    min_size=1,
    max_size=3,
)


def mutate(data: bytes, ops) -> bytes:
    """``data`` with each mutation in ``ops`` applied in turn."""
    for kind, where, number, junk in ops:
        text = data.decode("utf-8", errors="replace")
        lines = text.splitlines(keepends=True)
        if kind == "number":
            hits = list(NUMBER.finditer(text))
            if hits:
                m = hits[where % len(hits)]
                text = text[: m.start()] + number + text[m.end() :]
            data = text.encode()
        elif kind in ("drop", "duplicate", "swap") and lines:
            i = where % len(lines)
            if kind == "drop":
                del lines[i]
            elif kind == "duplicate":
                lines.insert(i, lines[i])
            else:
                j = (i + 1) % len(lines)
                lines[i], lines[j] = lines[j], lines[i]
            data = "".join(lines).encode()
        elif kind == "cut" and data:
            data = data[: where % len(data)]
        elif kind == "garble" and data:
            i = where % len(data)
            data = data[:i] + junk + data[i + len(junk) :]
    return data


@contextlib.contextmanager
def written(data: bytes, suffix: str) -> Iterator[Path]:
    """``data`` in a file of its own, removed afterwards."""
    with tempfile.TemporaryDirectory(prefix="mfrl-prop-") as directory:
        path = Path(directory) / f"mutated{suffix}"
        path.write_bytes(data)
        yield path


# --- scenes --------------------------------------------------------------------------------------
SMALL = scene_xml(
    '\n    <geom name="box" class="obstacle" pos="0 0 1" size="0.5 1.5 1" euler="0 0 30"/>'
    '\n    <geom name="post" class="level1" type="cylinder" pos="2 -2 1" size="0.4 1"/>'
    '\n    <geom name="ball" class="obstacle" type="sphere" pos="-2 2 1" size="0.4"/>'
    '\n    <geom name="pill" class="obstacle" type="capsule" fromto="1 2 0.5 2 3 1.5" size="0.2"/>'
    '\n    <body name="cart" mocap="true" pos="-2 -1 1">'
    '\n      <geom name="mover" class="obstacle" type="ellipsoid" size="0.3 0.2 0.5"/>'
    "\n    </body>",
    custom='\n    <numeric name="mfrl:motion:cart" data="1 0 5 90"/>'
    '\n    <numeric name="mfrl:rewards" data="50 -1 -20"/>',
)
SCENES = [
    (ROOT / "scenes" / "four_walls.xml").read_bytes(),
    (ROOT / "scenes" / "moving_obstacles.xml").read_bytes(),
    SMALL.encode(),
]


@PROFILE
@given(base=st.sampled_from(range(len(SCENES))), ops=MUTATIONS)
def test_a_mutated_scene_loads_or_raises_one_clear_error(base, ops):
    with written(mutate(SCENES[base], ops), ".xml") as path:
        try:
            scene = load_scene(path)
        except MfrlError as e:
            assert "\n" not in str(e).strip() and str(path) in str(e)
            return
    assert isinstance(scene, Scene)
    # What loaded is usable: finite, within the caps, start and goal free.
    assert np.isfinite(scene.bounds).all() and scene.max_level <= 15
    for ob in scene.obstacles:  # an obstacle at infinity would silently vanish from the grid
        assert (
            np.isfinite(ob.pos).all() and np.isfinite(ob.size).all() and np.isfinite(ob.rot).all()
        )
    grid = scene.occupancy()
    assert grid.n_cells <= 1_000_000
    assert grid.is_free(grid.cell_of(scene.start)) and grid.is_free(grid.cell_of(scene.goal))


# --- configs -------------------------------------------------------------------------------------
CONFIGS = [
    Config().to_toml().encode(),
    load_config(ladder="grid,grid", rungs=[{"level": 0, "noise": 0.3}, {"cell_size": 2.0}])
    .to_toml()
    .encode(),
    load_config(ladder="grid,mavlink", rungs=[{}, {"fence": [-10.0, -10.0, 10.0, 10.0]}])
    .to_toml()
    .encode(),
    b'seed = 3\nladder = ["grid"]\n[agent]\nname = "rmax"\nm = 3\n[eval]\nepisodes = 2\n',
]
FOUR_WALLS = load_scene(ROOT / "scenes" / "four_walls.xml")


@PROFILE
@given(base=st.sampled_from(range(len(CONFIGS))), ops=MUTATIONS)
def test_a_mutated_config_loads_or_raises_one_clear_error(base, ops):
    with written(mutate(CONFIGS[base], ops), ".toml") as path:
        try:
            cfg = load_config(path)
            resolved = resolve_rungs(cfg, FOUR_WALLS)  # the caps that need a scene
        except MfrlError as e:
            assert "\n" not in str(e).strip()
            return
    assert isinstance(cfg, Config) and len(resolved) == len(cfg.ladder)
    with written(cfg.to_toml().encode(), ".toml") as again:  # what a run writes reads back
        assert load_config(again).to_dict() == cfg.to_dict()


GPQ_CONFIGS = [GPQRunConfig().to_toml().encode()]


@PROFILE
@given(ops=MUTATIONS)
def test_a_mutated_gpq_config_loads_or_raises_one_clear_error(ops):
    with written(mutate(GPQ_CONFIGS[0], ops), ".toml") as path:
        try:
            cfg = load_gpq_config(path)
        except MfrlError as e:
            assert "\n" not in str(e).strip()
            return
    assert isinstance(cfg, GPQRunConfig)
