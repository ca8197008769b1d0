"""The fidelity ladder: ordered rungs, the state mapping rho between them, and the registry.

A registry maps rung names to factories (dm_control-suite style). Each factory gets the scene,
the rung's resolved configuration and a seed.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import replace

import numpy as np

from mfrl.config import Config, RungConfig, check_rung_sizes
from mfrl.errors import ConfigError
from mfrl.rungs.base import Rung
from mfrl.world.grid import GridSizeError, grid_shape
from mfrl.world.scene import Scene

RungFactory = Callable[[Scene, RungConfig, int], Rung]
#: Rungs that fly a real vehicle (or one in real time): evaluated sparingly (docs/flying.md).
VEHICLE_RUNGS = frozenset({"mavlink"})
_REGISTRY: dict[str, RungFactory] = {}


def register(name: str) -> Callable[[RungFactory], RungFactory]:
    def deco(factory: RungFactory) -> RungFactory:
        _REGISTRY[name] = factory
        return factory

    return deco


def available() -> tuple[str, ...]:
    return tuple(sorted(_REGISTRY))


@register("grid")
def _grid(scene: Scene, rc: RungConfig, seed: int) -> Rung:
    from mfrl.rungs.grid import GridRung

    return GridRung(
        scene,
        level=rc.level,
        cell_size=rc.cell_size,
        dt=rc.dt,
        cost=rc.cost,
        noise=rc.noise,
        seed=seed,
    )


def _mujoco_kwargs(rc: RungConfig) -> dict:
    """Keyword arguments of the MuJoCo rungs from a (possibly unresolved) rung config."""

    def given(v):
        return None if v == "auto" else v

    return {
        "level": 0 if rc.level == "auto" else rc.level,
        "cell_size": given(rc.cell_size),
        "dt": given(rc.dt),
        "cost": 1.0 if rc.cost == "auto" else rc.cost,
        "safety_distance": given(rc.safety_distance),
        "range_noise": rc.range_noise,
    }


@register("mujoco")
def _mujoco(scene: Scene, rc: RungConfig, seed: int) -> Rung:
    from mfrl.rungs.mujoco import MujocoRung

    return MujocoRung(scene, **_mujoco_kwargs(rc), seed=seed)


@register("mujoco-wind")
def _mujoco_wind(scene: Scene, rc: RungConfig, seed: int) -> Rung:
    from mfrl.rungs.mujoco import MujocoWindRung
    from mfrl.world.wind import WindParams

    wind = WindParams.from_keys(rc, scene.altitude)
    return MujocoWindRung(scene, wind=wind, **_mujoco_kwargs(rc), seed=seed)


@register("mavlink")
def _mavlink(scene: Scene, rc: RungConfig, seed: int) -> Rung:
    from mfrl.rungs.mavlink import MavlinkRung

    kw = _mujoco_kwargs(rc)
    kw.pop("range_noise")
    return MavlinkRung(scene, rc, **kw, seed=seed)


def auto_dt(name: str, cell_size: float, speed: float) -> float:
    """The ``auto`` Delta_i of rung type ``name``: ``SECONDS_PER_METRE`` (2 s) per metre of cell
    for the MuJoCo rungs (a one-cell move of the flight controller settles in about that),
    ``cell_size / speed`` otherwise."""
    if name in ("mujoco", "mujoco-wind"):
        from mfrl.rungs.mujoco import default_dt

        return default_dt(cell_size)
    return cell_size / speed


def resolve_rungs(cfg: Config, scene: Scene) -> list[RungConfig]:
    """Every rung's parameters with the ``auto`` values filled in, checked against the caps that
    depend on the scene (``check_rung_sizes``)."""
    out = []
    for i, _name in enumerate(cfg.ladder):
        rc = cfg.rung(i)
        level = rc.level if rc.level != "auto" else (0 if i == 0 else scene.max_level)
        cell = rc.cell_size if rc.cell_size != "auto" else scene.cell_size
        dt = rc.dt if rc.dt != "auto" else auto_dt(_name, cell, rc.speed)
        cost = rc.cost if rc.cost != "auto" else float(10**i)
        noise = rc.noise if rc.noise != "auto" else (0.3 if i == 0 and len(cfg.ladder) > 1 else 0.1)
        out.append(replace(rc, level=level, cell_size=cell, dt=dt, cost=cost, noise=noise))
    xmin, ymin, xmax, ymax = scene.bounds
    cells = []
    for rc in out:
        try:
            cells.append(math.prod(grid_shape(scene.bounds, rc.cell_size)))
        except GridSizeError:  # far too many: count them without the grid's rounding
            cells.append(round((xmax - xmin) * (ymax - ymin) / rc.cell_size**2))
    arena = f"the {xmax - xmin:g} x {ymax - ymin:g} m arena of {scene.path.name}"
    check_rung_sizes(cfg, out, cells, arena)
    return out


def make_rung(name: str, scene: Scene, rc: RungConfig, seed: int, index: int = 0) -> Rung:
    """Build one rung from the registry; ``index`` names its ladder position in errors."""
    if name not in _REGISTRY:
        raise ConfigError(
            f"ladder[{index}]",
            f"rung {name!r} is not available yet; available: {', '.join(available())}",
        )
    return _REGISTRY[name](scene, rc, seed)


def simulated_below(ladder: Sequence[str]) -> int | None:
    """Index of the highest rung that is not a vehicle (None if every rung is one)."""
    sims = [i for i, name in enumerate(ladder) if name not in VEHICLE_RUNGS]
    return sims[-1] if sims else None


class Ladder(Sequence[Rung]):
    """Rungs bottom first. ``ladder[d]`` is rung d; ``rho`` maps a state between rungs."""

    def __init__(self, rungs: list[Rung]):
        self.rungs = rungs

    @classmethod
    def build(cls, cfg: Config, scene: Scene, resolved: list[RungConfig] | None = None) -> Ladder:
        resolved = resolved or resolve_rungs(cfg, scene)
        rungs = [
            make_rung(name, scene, rc, cfg.seed * 1000 + i, i)
            for i, (name, rc) in enumerate(zip(cfg.ladder, resolved, strict=True))
        ]
        return cls(rungs)

    def __getitem__(self, i):  # type: ignore[override]
        return self.rungs[i]

    def __len__(self) -> int:
        return len(self.rungs)

    @property
    def names(self) -> list[str]:
        return [r.name for r in self.rungs]

    @property
    def top(self) -> Rung:
        return self.rungs[-1]

    def rho(self, state: np.ndarray, src: int, dst: int) -> np.ndarray:
        """Map a state of rung ``src`` to rung ``dst``: the centre of the cell containing it."""
        return self.rungs[dst].grid.snap(state)

    def close(self) -> None:
        for r in self.rungs:
            r.close()
