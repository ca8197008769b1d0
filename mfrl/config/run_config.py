"""The run configuration (:class:`Config`): its top-level keys and sections, the cross-field
rules checked when it is built, the caps that need the scene (cells per rung, a GP learner's
memory), and where a scene name points."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import tomli_w

from mfrl.config.limits import (
    GP_MEMORY_BUDGET,
    GP_RANGE,
    MAX_M,
    MAX_PATH,
    MAX_RUNG_CELLS,
    MAX_RUNGS,
    RANGES,
    Range,
    check_range,
)
from mfrl.config.mavlink_keys import validate_mavlink
from mfrl.config.sections import (
    AGENTS,
    GP_AGENTS,
    RUNG_TYPES,
    AgentConfig,
    EvalConfig,
    GPConfig,
    RungConfig,
)
from mfrl.errors import ConfigError
from mfrl.resources import data_dir

SCENES_DIR = data_dir("scenes")
DEFAULT_SCENE = "four_walls"


@dataclass
class Config:
    seed: int = 0
    scene: str = DEFAULT_SCENE
    ladder: list[str] = field(default_factory=lambda: ["grid", "mujoco", "mujoco-wind"])
    max_samples: int = 20_000  # budget over all rungs
    max_episode_steps: int = 400
    # Each learning episode starts at a point drawn from the run's seed, uniformly in a
    # square of start_jitter cells centred on the start cell's centre (0: at the centre).
    start_jitter: float = 0.5
    agent: AgentConfig = field(default_factory=AgentConfig)
    gp: GPConfig = field(default_factory=GPConfig)
    eval: EvalConfig = field(default_factory=EvalConfig)
    rungs: list[RungConfig] = field(default_factory=list)

    def __post_init__(self) -> None:
        validate(self)

    # --- derived --------------------------------------------------------------------------
    def rung(self, i: int) -> RungConfig:
        """Parameters of ladder position ``i`` (defaults where the file gave none)."""
        return self.rungs[i] if i < len(self.rungs) else RungConfig()

    def scene_path(self) -> Path:
        return resolve_scene(self.scene)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def to_toml(self) -> str:
        return tomli_w.dumps(self.to_dict())


def resolve_scene(scene: str | Path) -> Path:
    """A scene path as given, or the name of a scene shipped with mfrl (``scenes/``)."""
    p = Path(scene)
    try:
        exists = p.exists()
    except (OSError, ValueError):  # a name too long or with a NUL: load_scene says so
        exists = False
    if p.suffix == "" and not exists:
        p = SCENES_DIR / f"{scene}.xml"
    return p


def validate(cfg: Config) -> None:
    """Check every value against its range (docs/config.md, "Ranges and caps") and the
    cross-field rules; raise ConfigError naming the first bad key."""
    if not cfg.ladder:
        raise ConfigError("ladder", "needs at least one rung")
    if len(cfg.ladder) > MAX_RUNGS:
        raise ConfigError("ladder", f"{len(cfg.ladder)} rungs; at most {MAX_RUNGS}")
    for i, name in enumerate(cfg.ladder):
        if name not in RUNG_TYPES:
            allowed = ", ".join(RUNG_TYPES)
            raise ConfigError(f"ladder[{i}]", f"unknown rung {name!r}; allowed: {allowed}")
    if len(cfg.rungs) > len(cfg.ladder):
        raise ConfigError(
            "rungs", f"{len(cfg.rungs)} [[rungs]] tables for a ladder of {len(cfg.ladder)} rungs"
        )
    if cfg.agent.name not in AGENTS:
        allowed = ", ".join(AGENTS)
        raise ConfigError("agent.name", f"unknown agent {cfg.agent.name!r}; allowed: {allowed}")
    if not cfg.scene or "\0" in cfg.scene or len(cfg.scene) > MAX_PATH:
        raise ConfigError("scene", f"must be a file path or scene name, got {cfg.scene!r:.80}")
    tables = {"": cfg, "agent": cfg.agent, "gp": cfg.gp, "eval": cfg.eval}
    for key, allowed in RANGES.items():
        table, _, name = key.rpartition(".")
        if table == "rungs":
            for i, r in enumerate(cfg.rungs):
                check_range(f"rungs[{i}].{name}", getattr(r, name), allowed)
        else:
            check_range(key, getattr(tables[table], name), allowed)
    a, g = cfg.agent, cfg.gp
    _validate_m(cfg)
    if a.name in GP_AGENTS and a.history > cfg.max_samples:
        raise ConfigError(
            "agent.history",
            f"{a.history} exceeds max_samples ({cfg.max_samples}): the step-up test needs that "
            "many samples in one epoch",
        )
    if len(g.length_scales) != 4:
        raise ConfigError("gp.length_scales", "needs 4 positive numbers (x, y, a_x, a_y)")
    for i, v in enumerate(g.length_scales):
        check_range(f"gp.length_scales[{i}]", v, GP_RANGE)
    bounds = {
        **{f"gp.length_scale_bounds[{i}]": b for i, b in enumerate(g.length_scale_bounds)},
        "gp.signal_var_bounds": g.signal_var_bounds,
        "gp.noise_var_bounds": g.noise_var_bounds,
    }
    if len(g.length_scale_bounds) != 4:
        raise ConfigError("gp.length_scale_bounds", "needs 4 [low, high] pairs (x, y, a_x, a_y)")
    for key, b in bounds.items():
        if len(b) != 2 or not (b[0] in GP_RANGE and b[1] in GP_RANGE and b[0] <= b[1]):
            raise ConfigError(
                key, f"needs [low, high] with low <= high, both in {GP_RANGE}, got {b}"
            )
    if a.name in GP_AGENTS:
        check_gp_memory(cfg, [0] * len(cfg.ladder))
    for i, r in enumerate(cfg.rungs):
        validate_mavlink(f"rungs[{i}]", r)


def _validate_m(cfg: Config) -> None:
    """``agent.m``: one integer for every rung, or a list with one per rung."""
    m_range = Range(1, MAX_M, integer=True)
    m = cfg.agent.m
    if not isinstance(m, list):
        check_range("agent.m", m, m_range)
        return
    if len(m) != len(cfg.ladder):
        raise ConfigError(
            "agent.m", f"a list needs one value per rung ({len(cfg.ladder)}), got {len(m)}"
        )
    for i, v in enumerate(m):
        check_range(f"agent.m[{i}]", v, m_range)


def m_per_rung(cfg: Config) -> list[int]:
    """R-max's KWIK threshold of every rung, bottom first."""
    m = cfg.agent.m
    return list(m) if isinstance(m, list) else [m] * len(cfg.ladder)


def gp_memory(cfg: Config, cells: list[int], samples: int | None = None) -> tuple[int, int]:
    """Bytes of a GP learner's exact-GP factor and posterior caches once it holds ``samples``
    (default: its whole budget, ``max_samples``) on a ladder of ``cells`` per rung:
    ``8 tri(C)`` and ``32 C sum(k_i n_i)``, with ``C`` the row capacity for that many samples
    (it doubles from 64), ``n_i`` rung ``i``'s cells and ``k_i`` the models it views (1 pooled;
    ``i + 1`` per rung or multi-fidelity). Growing a buffer briefly holds its old copy too."""
    from mfrl.gp._linalg import grown_capacity, tri

    cap = grown_capacity(0, cfg.max_samples if samples is None else samples)
    views = [1 if cfg.agent.model == "pooled" else i + 1 for i in range(len(cells))]
    caches = 8 * 4 * cap * sum(k * n for k, n in zip(views, cells, strict=True))
    return 8 * tri(cap), caches


def check_gp_memory(cfg: Config, cells: list[int]) -> None:
    """Refuse a GP learner whose budget could take more than :data:`GP_MEMORY_BUDGET` bytes
    (``cells``: each rung's grid size, zeros before the scene is known)."""
    factor, caches = gp_memory(cfg, cells)
    if factor + caches <= GP_MEMORY_BUDGET:
        return
    most, n = 0, 64
    while sum(gp_memory(cfg, cells, n)) <= GP_MEMORY_BUDGET:
        most, n = n, 2 * n
    gib = 2.0**30
    where = f", posterior caches over {sum(cells):,} cells {caches / gib:.1f}" if any(cells) else ""
    fix = f"at most {most} samples here" if most else "larger cells"
    raise ConfigError(
        "max_samples",
        f"{cfg.max_samples} samples: {cfg.agent.name}'s GP could grow to "
        f"{(factor + caches) / gib:.1f} GiB (exact-GP factor {factor / gib:.1f}{where}); the cap "
        f"is {GP_MEMORY_BUDGET / gib:g} GiB, so {fix} (docs/config.md, Ranges and caps)",
    )


def check_rung_sizes(
    cfg: Config, resolved: list[RungConfig], cells: list[int], arena: str = "the arena"
) -> None:
    """The caps that need the scene: cells per rung, the resolved ``dt``, a GP learner's
    memory (``cells``: each rung's grid size; ``arena`` names the scene's arena)."""
    for i, (rc, n) in enumerate(zip(resolved, cells, strict=True)):
        if n > MAX_RUNG_CELLS:
            auto = " (auto: the scene's)" if cfg.rung(i).cell_size == "auto" else ""
            raise ConfigError(
                f"rungs[{i}].cell_size",
                f"cells of {rc.cell_size:g} m{auto} over {arena} make {n:,} cells; at most "
                f"{MAX_RUNG_CELLS:,} per rung: use larger cells",
            )
        if rc.dt not in RANGES["rungs.dt"]:
            raise ConfigError(
                f"rungs[{i}].dt", f"resolves to {rc.dt:g} s; must be in {RANGES['rungs.dt']}"
            )
    if cfg.agent.name in GP_AGENTS:
        check_gp_memory(cfg, cells)
