"""Configuration of the batch-GPQ experiments (``mfrl gpq --config FILE``), read from TOML.

Every table and key is optional; see docs/gpq.md for what each one means. Unknown keys and bad
values raise :class:`~mfrl.errors.ConfigError` naming the key.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import tomli_w

from mfrl.config import (
    BIG,
    MAX_DT,
    MAX_FIT_POINTS,
    MAX_LENGTH,
    MAX_LEVEL,
    MAX_RESTARTS,
    MAX_SEED,
    MAX_SPEED,
    Range,
    check_range,
    load_dataclass,
)
from mfrl.errors import ConfigError

#: Horizontal beam directions of the quadrotor (body azimuth, degrees CCW from forward).
QUAD_BEAM_STEP_DEG = 45.0


@dataclass
class SensorConfig:
    """The rangefinder ring shared by the 2-D simulator and the quadrotor."""

    #: Beam directions relative to the heading, degrees, counter-clockwise (left) positive.
    #: Multiples of 45 degrees, so that the quadrotor's horizontal beams match them.
    angles_deg: list[float] = field(default_factory=lambda: [90.0, 45.0, 0.0, -45.0, -90.0])
    range_max: float = 6.0  # m; the quadrotor's rangefinders cut off at 6 m
    levels: int = 20  # readings 0 .. levels - 1 (the thesis's 0-19); 0: continuous metres


@dataclass
class TaskConfig:
    """Kinematics, actions and rewards common to every simulator of the skill."""

    speed: float = 1.0  # constant forward speed, m/s
    action_dt: float = 0.5  # duration of one action, s
    turn_deg: float = 30.0  # heading change of a turn action (spread over action_dt)
    robot_radius: float = 0.35  # m; the quadrotor's rotor tips reach 0.35 m from its centre
    crash_penalty: float = -5.0  # thesis section 3.4 (section 3.2.1 used -500)
    reward_scale: float = 1.0  # otherwise reward = scale * mean normalised reading
    sensor: SensorConfig = field(default_factory=SensorConfig)


@dataclass
class WorldConfig:
    """The 2-D simulator's world: random obstacles, or those of a scene file."""

    scene: str = ""  # "": a random world; else a scene file or the name of one in scenes/
    half_size: float = 8.0  # random world: the arena is [-half_size, half_size]^2, m
    n_static: int = 5  # static circles
    static_radius: list[float] = field(default_factory=lambda: [0.4, 1.0])
    n_boxes: int = 2  # static boxes (ray cast as four segments)
    box_half: list[float] = field(default_factory=lambda: [0.3, 1.5])  # half side lengths, m
    n_moving: int = 4  # moving circles, bouncing off walls and static obstacles
    moving_radius: list[float] = field(default_factory=lambda: [0.3, 0.7])
    moving_speed: list[float] = field(default_factory=lambda: [0.2, 1.0])  # m/s
    substeps: int = 5  # collision checks per action
    clearance: float = 1.0  # a (re)spawned robot has this much free space around it, m


@dataclass
class GPQConfig:
    """Batch GPQ (thesis Algorithm 2) and its Q-GP."""

    gamma: float = 0.9
    model: Literal["joint", "per_action"] = "joint"  # one GP over (s, a), or one GP per action
    gp: Literal["sparse", "exact"] = "sparse"
    n_inducing: int = 600  # total; benchmarks/README.md "Batch GPQ" (joint 600 vs 3 x 200)
    method: Literal["fitc", "dtc"] = "fitc"
    max_iters: int = 60  # fitted-Q iterations per hyperparameter setting
    tol: float = 1e-3  # stop when max |target change| <= tol * max |target|
    hyper_refits: int = 1  # hyperparameter fits after the first, each on converged targets
    max_fit_points: int = 300  # hyperparameters from the exact LML on this many random samples
    restarts: int = 0
    maxiter: int = 60  # L-BFGS-B iterations per hyperparameter fit
    length_scale_bounds: list[float] = field(default_factory=lambda: [0.15, 20.0])
    noise_var_bounds: list[float] = field(default_factory=lambda: [1e-4, 10.0])


@dataclass
class QLearningConfig:
    """Naive tabular epsilon-greedy Q-learning (thesis Algorithm 1)."""

    gamma: float = 0.9
    alpha: float = 0.3
    epsilon_start: float = 1.0  # exploration decays linearly ...
    epsilon_end: float = 0.05  # ... to this ...
    epsilon_decay: int = 2000  # ... over this many samples
    bins: int = 20  # levels per beam of the table's state (20: the thesis's readings)
    q_init: float = 0.0


@dataclass
class MujocoConfig:
    """The MuJoCo quadrotor rungs the 2-D skill is transferred to."""

    scene: str = "moving_obstacles"
    level: int = 0
    range_noise: float = 0.025  # m
    altitude_gain: float = 2.0  # vertical speed per metre of altitude error, 1/s
    epochs: int = 25  # epochs flown per learner and rung
    epoch_actions: int = 20  # thesis Fig. 3.6
    learn: bool = True  # keep learning while flying (GPQ refits, Q-learning updates)
    refit_every: int = 20  # GPQ: refit the Q-GP after this many MuJoCo samples
    wind_speed: float = 3.0
    wind_direction_deg: float = 0.0
    gust_amplitude: float = 2.0
    gust_rate: float = 0.05
    gust_duration: float = 2.0
    turbulence: float = 7.7


@dataclass
class MFRLQConfig:
    """GPQ-MFRL: GPQ on a ladder, switching by the Q-GP's variance (GP-MFRL's rule)."""

    ladder: list[str] = field(default_factory=lambda: ["2d", "mujoco", "mujoco-wind"])
    world_from_scene: bool = True  # the 2-D rung flies the MuJoCo scene's world
    psi: float = 0.3  # step down when the lower rung's normalised variance at (s, a*) >= psi
    Psi: float = 2.0  # step up when the last L normalised variances sum to <= Psi
    history: int = 20  # L
    update_every: int = 20  # n_U: refit the current rung's Q-GP every n_U samples there
    initial_samples: int = 400  # random-action training phase in the bottom rung
    top_initial_samples: int = 400  # GPQ in the top rung alone: its training phase
    window: int = 100  # converged: the last `window` top-rung actions ...
    max_crashes: int = 1  # ... had at most this many crashes ...
    min_reward: float = 0.5  # ... and a mean reward of at least this (crash penalty included)
    max_samples: int = 6000  # budget of samples over all rungs
    max_top_samples: int = 3000  # budget of top-rung samples


@dataclass
class GPQRunConfig:
    """``mfrl gpq``: train both learners in 2-D, transfer to MuJoCo, and GPQ-MFRL."""

    seed: int = 0
    epochs_2d: int = 15  # epochs of training samples in 2-D
    epoch_actions_2d: int = 200  # thesis Fig. 3.5
    eval_epochs: int = 3  # final greedy evaluation in 2-D, epochs
    eval_seed: int = 1_000_003
    run_mujoco: bool = True
    run_wind: bool = True
    run_mfrl: bool = True
    task: TaskConfig = field(default_factory=TaskConfig)
    world: WorldConfig = field(default_factory=WorldConfig)
    gpq: GPQConfig = field(default_factory=GPQConfig)
    qlearning: QLearningConfig = field(default_factory=QLearningConfig)
    mujoco: MujocoConfig = field(default_factory=MujocoConfig)
    mfrl: MFRLQConfig = field(default_factory=MFRLQConfig)

    def __post_init__(self) -> None:
        validate(self)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def to_toml(self) -> str:
        return tomli_w.dumps(self.to_dict())


def _check(ok: bool, key: str, message: str) -> None:
    if not ok:
        raise ConfigError(key, message)


def _range(key: str, pair: list[float], low: float = 0.0) -> None:
    _check(
        len(pair) == 2 and low <= pair[0] <= pair[1] and math.isfinite(pair[1]),
        key,
        f"needs [low, high] with {low:g} <= low <= high, got {pair}",
    )


#: Samples of one learner in one simulator (a sparse GP of ``n_inducing`` points over n samples
#: holds n x n_inducing doubles: 0.8 GB at both caps).
MAX_SAMPLES = 50_000
#: Inducing points of the sparse Q-GP (its m x m factors: 32 MB at the cap).
MAX_INDUCING = 2000
#: Obstacles of a random world, collision sub-steps, readings per beam, Q-table bins, epochs,
#: fitted-Q iterations and optimiser iterations.
MAX_COUNT = 1000
MAX_ITERS = 10_000

_COUNT = Range(0, MAX_COUNT, integer=True)
_POSITIVE_COUNT = Range(1, MAX_COUNT, integer=True)
_SAMPLES = Range(1, MAX_SAMPLES, integer=True)
_ITERS = Range(1, MAX_ITERS, integer=True)
_LENGTH = Range(0, MAX_LENGTH, low_open=True)
_SPEED = Range(0, MAX_SPEED)
_SEED = Range(0, MAX_SEED, integer=True)
_FINITE = Range(-BIG, BIG)

#: The range of every number of ``mfrl gpq``'s config (docs/gpq.md); lists: each item.
RANGES: dict[str, Range] = {
    "seed": _SEED,
    "eval_seed": _SEED,
    "epochs_2d": _POSITIVE_COUNT,
    "epoch_actions_2d": _SAMPLES,
    "eval_epochs": _POSITIVE_COUNT,
    "task.speed": Range(0, MAX_SPEED, low_open=True),
    "task.action_dt": Range(0, MAX_DT, low_open=True),
    "task.turn_deg": Range(0, 90, low_open=True),
    "task.robot_radius": _LENGTH,
    "task.crash_penalty": _FINITE,
    "task.reward_scale": Range(0, BIG, low_open=True),
    "task.sensor.angles_deg": Range(-180, 180, low_open=True),
    "task.sensor.range_max": _LENGTH,
    "task.sensor.levels": _COUNT,
    "world.half_size": _LENGTH,
    "world.n_static": _COUNT,
    "world.static_radius": _LENGTH,
    "world.n_boxes": _COUNT,
    "world.box_half": _LENGTH,
    "world.n_moving": _COUNT,
    "world.moving_radius": _LENGTH,
    "world.moving_speed": _SPEED,
    "world.substeps": _POSITIVE_COUNT,
    "world.clearance": _LENGTH,
    "gpq.gamma": Range(0, 1, low_open=True, high_open=True),
    "gpq.n_inducing": Range(1, MAX_INDUCING, integer=True),
    "gpq.max_iters": _ITERS,
    "gpq.tol": Range(0, BIG, low_open=True),
    "gpq.hyper_refits": Range(0, MAX_COUNT, integer=True),
    "gpq.max_fit_points": Range(2, MAX_FIT_POINTS, integer=True),
    "gpq.restarts": Range(0, MAX_RESTARTS, integer=True),
    "gpq.maxiter": _ITERS,
    "gpq.length_scale_bounds": Range(1e-9, BIG),
    "gpq.noise_var_bounds": Range(1e-12, BIG),
    "qlearning.gamma": Range(0, 1, low_open=True, high_open=True),
    "qlearning.alpha": Range(0, 1, low_open=True),
    "qlearning.epsilon_start": Range(0, 1),
    "qlearning.epsilon_end": Range(0, 1),
    "qlearning.epsilon_decay": Range(1, MAX_SAMPLES, integer=True),
    "qlearning.bins": Range(2, MAX_COUNT, integer=True),
    "qlearning.q_init": _FINITE,
    "mujoco.level": Range(0, MAX_LEVEL, integer=True),
    "mujoco.range_noise": Range(0, MAX_LENGTH),
    "mujoco.altitude_gain": Range(0, MAX_SPEED, low_open=True),
    "mujoco.epochs": _POSITIVE_COUNT,
    "mujoco.epoch_actions": _SAMPLES,
    "mujoco.refit_every": _SAMPLES,
    "mujoco.wind_speed": _SPEED,
    "mujoco.wind_direction_deg": Range(-360, 360),
    "mujoco.gust_amplitude": _SPEED,
    "mujoco.gust_rate": Range(0, 1e3),
    "mujoco.gust_duration": Range(0, BIG, low_open=True),
    "mujoco.turbulence": _SPEED,
    "mfrl.psi": Range(0, BIG, low_open=True),
    "mfrl.Psi": Range(0, BIG, low_open=True),
    "mfrl.history": _SAMPLES,
    "mfrl.update_every": _SAMPLES,
    "mfrl.initial_samples": _SAMPLES,
    "mfrl.top_initial_samples": _SAMPLES,
    "mfrl.window": _SAMPLES,
    "mfrl.max_crashes": Range(0, MAX_SAMPLES, integer=True),
    "mfrl.min_reward": _FINITE,
    "mfrl.max_samples": _SAMPLES,
    "mfrl.max_top_samples": _SAMPLES,
}


def _check_ranges(cfg: GPQRunConfig) -> None:
    for key, allowed in RANGES.items():
        obj: Any = cfg
        *tables, name = key.split(".")
        for t in tables:
            obj = getattr(obj, t)
        value = getattr(obj, name)
        if isinstance(value, list):
            for i, v in enumerate(value):
                check_range(f"{key}[{i}]", v, allowed)
        else:
            check_range(key, value, allowed)
    for key, a, b in (
        ("epochs_2d", cfg.epochs_2d, cfg.epoch_actions_2d),
        ("mujoco.epochs", cfg.mujoco.epochs, cfg.mujoco.epoch_actions),
    ):
        _check(
            a * b <= MAX_SAMPLES,
            key,
            f"{a} epochs of {b} actions: at most {MAX_SAMPLES} samples per learner and simulator",
        )


def validate(cfg: GPQRunConfig) -> None:
    """Check every value (ranges: RANGES, docs/gpq.md); raise ConfigError naming the first bad
    key."""
    _check_ranges(cfg)
    s, t, w, g, q, m, f = (
        cfg.task.sensor,
        cfg.task,
        cfg.world,
        cfg.gpq,
        cfg.qlearning,
        cfg.mujoco,
        cfg.mfrl,
    )
    _check(3 <= len(s.angles_deg) <= 8, "task.sensor.angles_deg", "needs 3 to 8 beams")
    for a in s.angles_deg:
        k = a / QUAD_BEAM_STEP_DEG
        _check(
            abs(k - round(k)) < 1e-9 and -180 < a <= 180,
            "task.sensor.angles_deg",
            f"beams must be multiples of 45 degrees in (-180, 180] (the quadrotor's), got {a}",
        )
    _check(len(set(s.angles_deg)) == len(s.angles_deg), "task.sensor.angles_deg", "repeated beam")
    _check(s.range_max > 0, "task.sensor.range_max", "must be > 0")
    _check(s.levels == 0 or s.levels >= 2, "task.sensor.levels", "must be 0 or >= 2")
    for key in ("speed", "action_dt", "robot_radius", "reward_scale"):
        _check(getattr(t, key) > 0, f"task.{key}", "must be > 0")
    _check(0 < t.turn_deg <= 90, "task.turn_deg", "must be in (0, 90]")
    _check(math.isfinite(t.crash_penalty), "task.crash_penalty", "must be finite")
    _check(w.half_size > 2 * w.clearance, "world.half_size", "must exceed 2 * world.clearance")
    for key in ("n_static", "n_boxes", "n_moving"):
        _check(getattr(w, key) >= 0, f"world.{key}", "must be >= 0")
    for key in ("static_radius", "box_half", "moving_radius"):
        _range(f"world.{key}", getattr(w, key), 1e-3)
    _range("world.moving_speed", w.moving_speed)
    _check(w.substeps >= 1, "world.substeps", "must be >= 1")
    _check(w.clearance > 0, "world.clearance", "must be > 0")
    _check(0 < g.gamma < 1, "gpq.gamma", "must be in (0, 1)")
    for key in ("n_inducing", "max_iters", "max_fit_points", "maxiter"):
        _check(getattr(g, key) >= 1, f"gpq.{key}", "must be >= 1")
    _check(g.max_fit_points >= 2, "gpq.max_fit_points", "must be >= 2")
    _check(g.tol > 0 and g.hyper_refits >= 0 and g.restarts >= 0, "gpq.tol", "tol > 0, refits >= 0")
    _range("gpq.length_scale_bounds", g.length_scale_bounds, 1e-9)
    _range("gpq.noise_var_bounds", g.noise_var_bounds, 1e-12)
    _check(0 < q.gamma < 1, "qlearning.gamma", "must be in (0, 1)")
    _check(0 < q.alpha <= 1, "qlearning.alpha", "must be in (0, 1]")
    _check(
        0 <= q.epsilon_end <= q.epsilon_start <= 1,
        "qlearning.epsilon_start",
        "needs 0 <= epsilon_end <= epsilon_start <= 1",
    )
    _check(q.epsilon_decay >= 1 and q.bins >= 2, "qlearning.bins", "bins >= 2, epsilon_decay >= 1")
    _check(m.epochs >= 1 and m.epoch_actions >= 1, "mujoco.epochs", "epochs and epoch_actions >= 1")
    _check(m.refit_every >= 1, "mujoco.refit_every", "must be >= 1")
    _check(m.range_noise >= 0 and m.altitude_gain > 0, "mujoco.range_noise", "must be >= 0")
    _check(m.level >= 0, "mujoco.level", "must be >= 0")
    _check(len(f.ladder) >= 1, "mfrl.ladder", "needs at least one rung")
    for name in f.ladder:
        _check(name in RUNGS, "mfrl.ladder", f"unknown rung {name!r}; allowed: {', '.join(RUNGS)}")
    _check(f.psi > 0 and f.Psi > 0, "mfrl.psi", "psi and Psi must be > 0")
    for key in ("history", "update_every", "window", "max_samples", "max_top_samples"):
        _check(getattr(f, key) >= 1, f"mfrl.{key}", "must be >= 1")
    _check(f.initial_samples >= 1 and f.top_initial_samples >= 1, "mfrl.initial_samples", ">= 1")
    _check(f.max_crashes >= 0, "mfrl.max_crashes", "must be >= 0")
    for key in ("epochs_2d", "epoch_actions_2d", "eval_epochs"):
        _check(getattr(cfg, key) >= 1, key, "must be >= 1")


#: Rung names of a GPQ-MFRL ladder.
RUNGS = ("2d", "mujoco", "mujoco-wind")


def load_gpq_config(path: str | Path | None = None, **overrides: Any) -> GPQRunConfig:
    """Read a TOML file (or the defaults), then apply top-level ``overrides`` (None = unset)."""
    return load_dataclass(GPQRunConfig, path, overrides)
