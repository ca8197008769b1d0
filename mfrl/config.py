"""Typed, validated run configuration, read from TOML.

A config file holds any subset of the keys below; everything else takes its default. Unknown
keys and bad values raise :class:`~mfrl.errors.ConfigError` naming the key and what is allowed.
See docs/config.md for every key.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, get_args, get_origin, get_type_hints

import tomli_w

from mfrl.errors import ConfigError
from mfrl.resources import data_dir

SCENES_DIR = data_dir("scenes")
DEFAULT_SCENE = "four_walls"
#: Rung types a ladder may name, bottom first; the registry in mfrl.ladder builds them.
RUNG_TYPES = ("grid", "mujoco", "mujoco-wind", "mavlink")
#: Learner names (mfrl.agents.AGENTS builds them); docs/config.md says what each one is.
AGENTS = ("gp-mfrl", "gp-single", "ar-mfrl", "rmax-mfrl", "rmax", "qlearning")


@dataclass
class RungConfig:
    """Parameters of one rung of the ladder (position in ``Config.rungs`` = position in ladder)."""

    level: int | Literal["auto"] = "auto"  # the obstacles of this scene level; auto: 0 at bottom
    cell_size: float | Literal["auto"] = "auto"  # auto: the scene's cell size
    dt: float | Literal["auto"] = "auto"  # Delta_i, seconds per action; auto: cell_size / speed
    cost: float | Literal["auto"] = "auto"  # cost per sample; auto: 10 ** position
    noise: float | Literal["auto"] = "auto"  # grid: sigma of the transition noise, metres
    speed: float = 1.0  # nominal speed of a move, m/s
    # MuJoCo rungs (docs/wind.md, mfrl/rungs/mujoco.py):
    safety_distance: float | Literal["auto"] = "auto"  # clearance kept ahead, m; auto: 0.35 cell
    range_noise: float = 0.025  # rangefinder noise sigma, m
    # mujoco-wind only:
    wind_speed: float = 3.0  # steady wind, m/s
    wind_direction_deg: float = 0.0  # direction the wind blows toward, deg CCW from east (+x)
    gust_amplitude: float = 2.0  # peak of a 1-cosine gust, m/s
    gust_rate: float = 0.05  # gusts per second (Poisson)
    gust_duration: float = 2.0  # length of one gust, s
    turbulence: float = 7.7  # Dryden W20 (wind speed at 20 ft), m/s; 15 kt = "light"; 0: none
    # mavlink only (docs/flying.md, mfrl/rungs/mavlink.py):
    connect: str = "udpin:0.0.0.0:14550"  # udpin:, udpout:, tcp:, tcpin:HOST:PORT or DEVICE,BAUD
    allow_arming: bool = False  # explicit consent to arm and fly the vehicle
    dry_run: bool | Literal["auto"] = "auto"  # send no arming/motion command; auto: unless loopback
    altitude: float | Literal["auto"] = "auto"  # flight altitude over the take-off point, m
    heading_deg: float = 0.0  # compass bearing of the scene's +y axis, deg clockwise from north
    anchor_ned: list[float] = field(default_factory=lambda: [0.0, 0.0])  # start cell, local N, E
    fence: list[float] | Literal["auto"] = "auto"  # [xmin, ymin, xmax, ymax], scene m; auto: arena
    fence_alt: list[float] | Literal["auto"] = "auto"  # [min, max] m; auto: [alt / 2, alt + 1]
    max_speed: float = 1.0  # m/s; no setpoint moves faster
    link_loss_timeout: float = 3.0  # s without a message from the vehicle: link lost
    link_loss_action: Literal["land", "hold"] = "land"  # commanded when the link returns
    link_return_timeout: float = 60.0  # s to wait for the link to return after a loss
    connect_timeout: float = 60.0  # s for the first heartbeat (a booting autopilot, with progress)
    ready_timeout: float = 180.0  # s for a position estimate and, before arming, pre-arm readiness
    command_timeout: float = 1.0  # s per attempt of a command
    command_retries: int = 5  # attempts per command
    setpoint_rate: float = 10.0  # Hz of the position setpoint stream (vehicle time)
    move_timeout: float = 5.0  # s a move may take beyond its nominal time (vehicle time)
    # A move has arrived within this distance of its target cell centre (m) ... ; auto: per
    # autopilot, from its measured hover wander (docs/flying.md)
    arrival_tolerance: float | Literal["auto"] = "auto"
    arrival_speed: float | Literal["auto"] = "auto"  # ... moving slower than this (m/s)
    gcs_system_id: int = 255  # our MAVLink system id (the autopilot's GCS failsafe counts it)
    vehicle_system_id: int = 0  # 0: the first vehicle heard
    signing_key_file: str = ""  # MAVLink 2 signing: a file with 64 hex digits or a passphrase


@dataclass
class AgentConfig:
    name: str = "gp-mfrl"
    psi: float = 0.1  # step down when the lower rung's variance at (s, a*) >= psi
    Psi: float = 0.4  # step up when the summed variance of the last L state-actions <= Psi
    history: int = 10  # L
    update_every: int = 1  # n_U: GP update (and replan) every n_U samples
    gamma: float = 0.99
    vi_tol: float = 1e-3
    converge: float = 0.1  # converged when max |V_f - V_0| <= converge * max |V_0| in the top rung
    # Top rung: prefer flown state-actions among near-equal ones, and converge only when the
    # greedy route from the start has been flown there (false: the thesis; docs/config.md).
    verified_path: bool = False
    prior_mean: Literal["commanded", "zero"] = "commanded"
    # GP-MFRL variants (docs/config.md): the thesis's one pooled GP, one GP per rung with the
    # GP-VI-MFRL model choice by psi, or an autoregressive multi-fidelity GP.
    model: Literal["pooled", "per-rung", "mf-gp"] = "pooled"
    beta: float = 0.0  # fidelity bonus: reward added per rung between a borrowed model and this
    optimism: float = 0.0  # kappa: plan on r + kappa * sigma(s, a) (0: the thesis's mean model)
    # Where the mean model's value is no better than never reaching the goal, take the next
    # `history` actions on r + explore * sigma(s, a) (0: the thesis, which can loop for ever on a
    # wrong, confident model; docs/config.md).
    explore: float = 0.0
    # ar-mfrl (docs/config.md): known below this latent variance; the discrepancy's prior
    # variance (trust in the rung below); a contradiction, in moves; the distrusted
    # neighbourhood's radius in cells; the loop and stall stops (stall 0: 4 per top-rung cell).
    known_var: float = 0.05
    known_samples: int | Literal["auto"] = "auto"  # auto: 3 on a rung with noise >= cell / 4
    trust_var: float = 0.01
    contradiction: float = 0.5
    distrust_radius: int = 1
    repeat_limit: int = 10
    stall: int = 0
    # R-max learners (rmax, rmax-mfrl; Cutler, Walsh & How):
    m: int | list[int] = 5  # samples of a state-action before it is known (KWIK threshold);
    # a list: one per rung, bottom first (m = 1 is KWIK-correct on a deterministic rung)
    m_known: int = 40  # rmax-mfrl: move up after this many consecutive steps on known pairs
    vmax: float | Literal["auto"] = "auto"  # value of an unknown pair; auto: the goal reward
    # Q-learning:
    epsilon: float = 0.1  # probability of a random action
    learning_rate: float = 0.5  # alpha
    q_init: float = 0.0  # initial action value (0 is optimistic: every step costs)


@dataclass
class GPConfig:
    length_scales: list[float] = field(default_factory=lambda: [1.0, 1.0, 0.5, 0.5])
    signal_var: float = 1.0
    noise_var: float = 0.01
    optimize: bool = True
    refit: Literal["doubling", "never"] = "doubling"
    restarts: int = 1
    max_fit_points: int = 400
    # Bounds of the fitted hyperparameters (a weak prior: they keep the MLE from collapsing onto
    # degenerate length scales or a vanishing signal when most residuals are zero).
    length_scale_bounds: list[list[float]] = field(
        default_factory=lambda: [[0.3, 2.0], [0.3, 2.0], [0.2, 0.7], [0.2, 0.7]]
    )
    signal_var_bounds: list[float] = field(default_factory=lambda: [0.25, 4.0])
    noise_var_bounds: list[float] = field(default_factory=lambda: [1e-4, 1.0])


@dataclass
class EvalConfig:
    episodes: int = 20
    seed: int = 1_000_003
    curve_every: int = 0  # learning curve: evaluate every this many top-rung samples (0: off)
    curve_episodes: int = 10  # greedy roll-outs per learning-curve point
    curve_max_steps: int = 0  # step limit of a learning-curve roll-out; 0: max_episode_steps
    # The evaluation protocol (docs/config.md): "every" is the curve_every schedule above;
    # "protocol" measures at 0, every top-rung sample up to curve_dense, then curve_per_decade
    # points per decade, protocol_episodes roll-outs each from seeds drawn for the run.
    curve: Literal["every", "protocol"] = "every"
    curve_dense: int = 50
    curve_per_decade: int = 10
    protocol_episodes: int = 20
    epsilon: float = 1.0  # M2: evaluated return within this of the optimal return
    # A real vehicle on top (mavlink): `episodes` roll-outs run in the highest simulated rung,
    # plus this many confirmation flights on the vehicle; curve points fly it only if asked.
    vehicle_episodes: int = 2
    curve_on_vehicle: bool = False


@dataclass
class Config:
    seed: int = 0
    scene: str = DEFAULT_SCENE
    ladder: list[str] = field(default_factory=lambda: ["grid", "mujoco", "mujoco-wind"])
    max_samples: int = 20_000  # budget over all rungs
    max_episode_steps: int = 400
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
        _validate_mavlink(f"rungs[{i}]", r)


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


@dataclass(frozen=True)
class Range:
    """The allowed values of a number: ``low`` to ``high``, each end open or closed; an
    ``integer`` range holds whole numbers only; ``auto`` also allows the string "auto"."""

    low: float
    high: float
    low_open: bool = False
    high_open: bool = False
    integer: bool = False
    auto: bool = False

    def __contains__(self, value: object) -> bool:
        """Whether ``value`` is a number inside the range (never NaN or an infinity)."""
        if isinstance(value, bool) or not isinstance(value, int | float):
            return False
        if self.integer and not isinstance(value, int):
            return False
        above = value > self.low if self.low_open else value >= self.low
        below = value < self.high if self.high_open else value <= self.high
        return bool(above and below and math.isfinite(value))

    def __str__(self) -> str:
        if self.integer:
            return f"{int(self.low)}..{int(self.high)}"
        left, right = "(["[not self.low_open], ")]"[not self.high_open]
        return f"{left}{self.low:g}, {self.high:g}{right}"

    def describe(self) -> str:
        what = f"an integer in {self}" if self.integer else f"a finite number in {self}"
        return what + (' or "auto"' if self.auto else "")


def check_range(key: str, value: Any, allowed: Range) -> None:
    """Raise ConfigError naming ``key`` unless ``value`` lies in ``allowed``."""
    if allowed.auto and value == "auto":
        return
    if value not in allowed:
        raise ConfigError(key, f"must be {allowed.describe()}, got {value!r}")


# --- ranges and caps (docs/config.md, "Ranges and caps") ----------------------------------------
#: Longest path (Linux's PATH_MAX).
MAX_PATH = 4096
#: Seeds: what numpy and the standard library accept everywhere.
MAX_SEED = 2**32 - 1
#: Samples of one run: the sample log takes about 160 bytes a line (160 MB at the cap), and a
#: tabular learner's grid sample about 2 ms on a loaded core (half an hour at the cap).
MAX_SAMPLES = 1_000_000
#: Rungs of a ladder, and the highest scene level (as mfrl.world.scene.MAX_LEVEL).
MAX_RUNGS = 16
MAX_LEVEL = 15
#: Cells of one rung's grid: a GP learner keeps planning tables of about 3.5 KB a cell and spends
#: 30 to 50 microseconds a cell on each sample (0.35 GB and 3 to 5 s a sample at the cap).
MAX_RUNG_CELLS = 100_000
#: Lengths in metres (as mfrl.world.scene.MAX_COORD) and the finest cell (as
#: mfrl.world.scene.MIN_CELL).
MAX_LENGTH = 1e6
MIN_CELL = 1e-3
#: Seconds per action: a MuJoCo rung simulates it at 500 Hz (300,000 physics steps at the cap).
MAX_DT = 600.0
#: Speeds, m/s, and dimensionless tuning numbers (thresholds, bonuses, costs).
MAX_SPEED = 1e3
BIG = 1e6
#: Cost of one sample: auto gives 10 ** position, 1e15 at the top of the longest ladder.
MAX_COST = 1e18
#: KWIK threshold: R-max keeps m successors of each state-action.
MAX_M = 100
#: The GP's hyperparameter fit: a Cholesky of max_fit_points^2 (32 MB at the cap) per
#: evaluation, one optimisation per restart.
MAX_FIT_POINTS = 2000
MAX_RESTARTS = 20
#: Greedy roll-outs of an evaluation or a learning-curve point.
MAX_EPISODES = 10_000
#: A GP learner's memory if it spent its whole budget (check_gp_memory): the exact GP's packed
#: Cholesky factor plus the posterior caches of every rung, whose row capacities double.
GP_MEMORY_BUDGET = 8 * 2**30
#: Learners with a velocity GP.
GP_AGENTS = ("gp-mfrl", "gp-single", "ar-mfrl")


GP_RANGE = Range(1e-9, BIG)
_SAMPLES = Range(1, MAX_SAMPLES, integer=True)
_COUNT = Range(0, MAX_SAMPLES, integer=True)
_NONNEG = Range(0, BIG)
_SEED = Range(0, MAX_SEED, integer=True)
_SPEED = Range(0, MAX_SPEED)
_EPISODES = Range(1, MAX_EPISODES, integer=True)

#: The range of every number (``rungs.KEY``: each [[rungs]] table's KEY).
RANGES: dict[str, Range] = {
    "seed": _SEED,
    "max_samples": _SAMPLES,
    "max_episode_steps": _SAMPLES,
    "agent.psi": _NONNEG,
    "agent.Psi": _NONNEG,
    "agent.history": _SAMPLES,
    "agent.update_every": _SAMPLES,
    "agent.gamma": Range(0, 1, high_open=True),
    "agent.vi_tol": Range(1e-9, 1e3),
    "agent.converge": _NONNEG,
    "agent.beta": _NONNEG,
    "agent.optimism": _NONNEG,
    "agent.explore": _NONNEG,
    "agent.m_known": _SAMPLES,
    "agent.known_var": Range(0, BIG, low_open=True),
    "agent.known_samples": Range(1, MAX_SAMPLES, integer=True, auto=True),
    "agent.trust_var": Range(0, BIG, low_open=True),
    "agent.contradiction": _NONNEG,
    "agent.distrust_radius": Range(0, MAX_SAMPLES, integer=True),
    "agent.repeat_limit": _SAMPLES,
    "agent.stall": _COUNT,
    "agent.vmax": Range(-BIG, BIG, auto=True),
    "agent.epsilon": Range(0, 1),
    "agent.learning_rate": Range(0, 1, low_open=True),
    "agent.q_init": Range(-BIG, BIG),
    "gp.signal_var": GP_RANGE,
    "gp.noise_var": GP_RANGE,
    "gp.restarts": Range(0, MAX_RESTARTS, integer=True),
    "gp.max_fit_points": Range(1, MAX_FIT_POINTS, integer=True),
    "eval.episodes": _EPISODES,
    "eval.seed": _SEED,
    "eval.curve_every": _COUNT,
    "eval.curve_episodes": _EPISODES,
    "eval.curve_max_steps": _COUNT,
    "eval.curve_dense": _COUNT,
    "eval.curve_per_decade": Range(1, 1000, integer=True),
    "eval.protocol_episodes": _EPISODES,
    "eval.epsilon": Range(0, BIG),
    "eval.vehicle_episodes": _COUNT,
    "rungs.level": Range(0, MAX_LEVEL, integer=True, auto=True),
    "rungs.cell_size": Range(MIN_CELL, MAX_LENGTH, auto=True),
    "rungs.dt": Range(0, MAX_DT, low_open=True, auto=True),
    "rungs.cost": Range(0, MAX_COST, low_open=True, auto=True),
    "rungs.noise": Range(0, MAX_LENGTH, auto=True),
    "rungs.speed": Range(0, MAX_SPEED, low_open=True),
    "rungs.safety_distance": Range(0, MAX_LENGTH, auto=True),
    "rungs.range_noise": Range(0, MAX_LENGTH),
    "rungs.wind_speed": _SPEED,
    "rungs.wind_direction_deg": Range(-360, 360),
    "rungs.gust_amplitude": _SPEED,
    "rungs.gust_rate": Range(0, 1e3),
    "rungs.gust_duration": Range(0, BIG, low_open=True),
    "rungs.turbulence": _SPEED,
}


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


def _validate_mavlink(prefix: str, r: RungConfig) -> None:
    """The mavlink rung's keys (docs/flying.md)."""
    from mfrl.mavlink.address import parse_address  # no pymavlink import

    try:
        parse_address(r.connect)
    except ValueError as e:
        raise ConfigError(f"{prefix}.connect", str(e)) from None
    for key in (
        "max_speed",
        "link_loss_timeout",
        "link_return_timeout",
        "connect_timeout",
        "ready_timeout",
        "command_timeout",
    ):
        check_range(f"{prefix}.{key}", getattr(r, key), Range(0, BIG, low_open=True))
    for key in ("arrival_tolerance", "arrival_speed"):
        check_range(
            f"{prefix}.{key}", getattr(r, key), Range(0, MAX_LENGTH, low_open=True, auto=True)
        )
    if not 2.0 < r.setpoint_rate <= 1000.0:
        raise ConfigError(
            f"{prefix}.setpoint_rate",
            f"must be > 2 Hz (PX4 leaves OFFBOARD) and <= 1000 Hz, got {r.setpoint_rate}",
        )
    check_range(f"{prefix}.move_timeout", r.move_timeout, Range(0, BIG))
    check_range(f"{prefix}.command_retries", r.command_retries, Range(1, 1000, integer=True))
    if r.altitude != "auto" and not (r.altitude > 0 and r.altitude <= MAX_LENGTH):
        raise ConfigError(f"{prefix}.altitude", f'must be > 0 or "auto", got {r.altitude}')
    check_range(f"{prefix}.heading_deg", r.heading_deg, Range(-360, 360))
    length = Range(-MAX_LENGTH, MAX_LENGTH)
    if len(r.anchor_ned) != 2 or not all(v in length for v in r.anchor_ned):
        raise ConfigError(
            f"{prefix}.anchor_ned",
            f"needs [north, east] in m, each in {length}, got {r.anchor_ned}",
        )
    if r.fence != "auto" and (
        len(r.fence) != 4
        or not all(v in length for v in r.fence)
        or not (r.fence[0] < r.fence[2] and r.fence[1] < r.fence[3])
    ):
        raise ConfigError(
            f"{prefix}.fence",
            f'needs [xmin, ymin, xmax, ymax] with min < max or "auto", got {r.fence}',
        )
    if r.fence_alt != "auto" and (
        len(r.fence_alt) != 2
        or not all(v in length for v in r.fence_alt)
        or not 0 <= r.fence_alt[0] < r.fence_alt[1]
    ):
        raise ConfigError(
            f"{prefix}.fence_alt",
            f'needs [min, max] with 0 <= min < max or "auto", got {r.fence_alt}',
        )
    if "\0" in r.signing_key_file:
        raise ConfigError(f"{prefix}.signing_key_file", "must be a file path")
    known = r.fence_alt != "auto" and r.altitude != "auto"
    if known and not r.fence_alt[0] <= r.altitude <= r.fence_alt[1]:  # type: ignore[index]
        raise ConfigError(
            f"{prefix}.altitude",
            f"{r.altitude} m is outside fence_alt {r.fence_alt}: no setpoint could be sent",
        )
    for key, low in (("gcs_system_id", 1), ("vehicle_system_id", 0)):
        v = getattr(r, key)
        check_range(f"{prefix}.{key}", v, Range(low, 255, integer=True))


def _describe(tp: Any) -> str:
    if get_origin(tp) is Literal:
        return " or ".join(repr(v) for v in get_args(tp))
    return {int: "an integer", float: "a number", str: "a string", bool: "true or false"}.get(
        tp, str(tp)
    )


# --- reading ------------------------------------------------------------------------------


def load_config(path: str | Path | None = None, **overrides: Any) -> Config:
    """Read a TOML config (or the defaults) and apply top-level ``overrides`` (None = unset)."""
    return load_dataclass(Config, path, overrides)


def load_dataclass(cls: type, path: str | Path | None, overrides: dict[str, Any]) -> Any:
    """Dataclass ``cls`` from a TOML file (or its defaults) with top-level ``overrides`` applied
    (None = unset); a bad file or key is a :class:`ConfigError` naming the file and the key."""
    data: dict[str, Any] = {}
    source = None
    if path is not None:
        source = str(path)
        data = read_toml(Path(path), "--config")
    for key, value in overrides.items():
        if value is not None:
            data[key] = value
    try:
        return from_dict(cls, data, "")
    except ConfigError as e:
        if source:
            raise e.in_file(source) from None
        raise


#: Largest config file read, bytes: ample for any config (the resolved default is 2 KB).
MAX_FILE_BYTES = 1_000_000


def read_toml(path: Path, key: str) -> dict[str, Any]:
    """The table in the TOML file ``path``; any problem reading it is a ConfigError on ``key``
    naming the file (missing, a directory, unreadable, too large, not UTF-8, not TOML)."""
    try:
        with path.open("rb") as f:
            raw = f.read(MAX_FILE_BYTES + 1)
    except FileNotFoundError:
        raise ConfigError(key, f"no such file: {path}") from None
    except IsADirectoryError:
        raise ConfigError(key, f"{path} is a directory, not a TOML file") from None
    except OSError as e:
        raise ConfigError(key, f"cannot read {path}: {e.strerror or e}") from None
    if len(raw) > MAX_FILE_BYTES:
        raise ConfigError(key, f"{path} is larger than {MAX_FILE_BYTES:,} bytes")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise ConfigError(key, f"{path} is not UTF-8 text (byte {e.start})") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(key, f"{path} is not valid TOML: {e}") from None
    except RecursionError:
        raise ConfigError(key, f"{path} nests too deeply to be a config") from None


@functools.cache
def _type_hints(cls: type) -> dict[str, Any]:
    return get_type_hints(cls)


def from_dict(cls: type, data: dict[str, Any], prefix: str) -> Any:
    """Build dataclass ``cls`` from ``data``, checking every key and type."""
    if not isinstance(data, dict):
        raise ConfigError(prefix.rstrip(".") or "<root>", "must be a table")
    hints = _type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    kwargs: dict[str, Any] = {}
    for key, value in data.items():
        full = f"{prefix}{key}"
        if key not in names:
            raise ConfigError(full, f"unknown key; allowed: {', '.join(sorted(names))}")
        kwargs[key] = _coerce(hints[key], value, full)
    try:
        return cls(**kwargs)
    except TypeError as e:  # pragma: no cover - fields all have defaults
        raise ConfigError(prefix or "<root>", str(e)) from None


def _coerce(tp: Any, value: Any, key: str) -> Any:
    origin = get_origin(tp)
    if dataclasses.is_dataclass(tp):
        return from_dict(tp, value, f"{key}.")
    if origin is list:
        (item,) = get_args(tp)
        if isinstance(value, str) and item is str:
            names = [v.strip() for v in value.split(",")]
            for i, v in enumerate(names):
                if not v:
                    raise ConfigError(f"{key}[{i}]", f"empty name in {value!r}")
            value = names
        if not isinstance(value, list):
            raise ConfigError(key, f"must be a list, got {value!r}")
        return [_coerce(item, v, f"{key}[{i}]") for i, v in enumerate(value)]
    if origin is Literal:
        allowed = get_args(tp)
        if value not in allowed:
            raise ConfigError(key, f"got {value!r}; allowed: {', '.join(map(repr, allowed))}")
        return value
    if origin is not None:  # a union such as ``float | Literal["auto"]``
        for option in get_args(tp):
            try:
                return _coerce(option, value, key)
            except ConfigError:
                pass
        allowed = " or ".join(_describe(option) for option in get_args(tp))
        raise ConfigError(key, f"must be {allowed}, got {value!r}")
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(key, f"must be true or false, got {value!r}")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(key, f"must be an integer, got {value!r}")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(key, f"must be a number, got {value!r}")
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(key, f"must be a string, got {value!r}")
        return value
    raise ConfigError(key, f"unsupported type {tp}")  # pragma: no cover
