"""Typed, validated run configuration, read from TOML.

A config file holds any subset of the keys below; everything else takes its default. Unknown
keys and bad values raise :class:`~mfrl.errors.ConfigError` naming the key and what is allowed.
See docs/config.md for every key.
"""

from __future__ import annotations

import dataclasses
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
AGENTS = ("gp-mfrl", "gp-single", "rmax-mfrl", "rmax", "qlearning")


@dataclass
class RungConfig:
    """Parameters of one rung of the ladder (position in ``Config.rungs`` = position in ladder)."""

    level: int | Literal["auto"] = "auto"  # obstacles of levels <= this exist; auto: 0 at bottom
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
    link_loss_timeout: float = 3.0  # s without a vehicle heartbeat: link lost
    link_loss_action: Literal["land", "hold"] = "land"  # commanded when the link returns
    link_return_timeout: float = 60.0  # s to wait for the link to return after a loss
    connect_timeout: float = 15.0  # s for the heartbeat and the position estimate
    command_timeout: float = 1.0  # s per attempt of a command
    command_retries: int = 5  # attempts per command
    setpoint_rate: float = 10.0  # Hz of the position setpoint stream (vehicle time)
    move_timeout: float = 5.0  # s a move may take beyond its nominal time (vehicle time)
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
    # R-max learners (rmax, rmax-mfrl; Cutler, Walsh & How):
    m: int = 5  # samples of a state-action before it is known (KWIK threshold)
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
    if p.suffix == "" and not p.exists():
        p = SCENES_DIR / f"{scene}.xml"
    return p


def validate(cfg: Config) -> None:
    """Cross-field checks that types alone do not express."""
    for i, name in enumerate(cfg.ladder):
        if name not in RUNG_TYPES:
            allowed = ", ".join(RUNG_TYPES)
            raise ConfigError(f"ladder[{i}]", f"unknown rung {name!r}; allowed: {allowed}")
    if not cfg.ladder:
        raise ConfigError("ladder", "needs at least one rung")
    if len(cfg.rungs) > len(cfg.ladder):
        raise ConfigError(
            "rungs", f"{len(cfg.rungs)} [[rungs]] tables for a ladder of {len(cfg.ladder)} rungs"
        )
    if cfg.agent.name not in AGENTS:
        allowed = ", ".join(AGENTS)
        raise ConfigError("agent.name", f"unknown agent {cfg.agent.name!r}; allowed: {allowed}")
    _positive(cfg, "max_samples", cfg.max_samples)
    _positive(cfg, "max_episode_steps", cfg.max_episode_steps)
    a = cfg.agent
    if not 0.0 <= a.gamma < 1.0:
        raise ConfigError("agent.gamma", f"must be in [0, 1), got {a.gamma}")
    for key in ("psi", "Psi", "vi_tol", "converge"):
        if getattr(a, key) < 0:
            raise ConfigError(f"agent.{key}", f"must be >= 0, got {getattr(a, key)}")
    _positive(cfg, "agent.history", a.history)
    _positive(cfg, "agent.update_every", a.update_every)
    for key in ("beta", "optimism", "explore"):
        if not getattr(a, key) >= 0:
            raise ConfigError(f"agent.{key}", f"must be >= 0, got {getattr(a, key)}")
    _positive(cfg, "agent.m", a.m)
    _positive(cfg, "agent.m_known", a.m_known)
    if a.vmax != "auto" and not math.isfinite(a.vmax):
        raise ConfigError("agent.vmax", f'must be a finite number or "auto", got {a.vmax}')
    if not 0.0 <= a.epsilon <= 1.0:
        raise ConfigError("agent.epsilon", f"must be in [0, 1], got {a.epsilon}")
    if not 0.0 < a.learning_rate <= 1.0:
        raise ConfigError("agent.learning_rate", f"must be in (0, 1], got {a.learning_rate}")
    if not math.isfinite(a.q_init):
        raise ConfigError("agent.q_init", f"must be finite, got {a.q_init}")
    g = cfg.gp
    if len(g.length_scales) != 4 or min(g.length_scales) <= 0:
        raise ConfigError("gp.length_scales", "needs 4 positive numbers (x, y, a_x, a_y)")
    if g.signal_var <= 0 or g.noise_var <= 0:
        raise ConfigError("gp.signal_var" if g.signal_var <= 0 else "gp.noise_var", "must be > 0")
    bounds = {
        **{f"gp.length_scale_bounds[{i}]": b for i, b in enumerate(g.length_scale_bounds)},
        "gp.signal_var_bounds": g.signal_var_bounds,
        "gp.noise_var_bounds": g.noise_var_bounds,
    }
    if len(g.length_scale_bounds) != 4:
        raise ConfigError("gp.length_scale_bounds", "needs 4 [low, high] pairs (x, y, a_x, a_y)")
    for key, b in bounds.items():
        if len(b) != 2 or not 0 < b[0] <= b[1]:
            raise ConfigError(key, f"needs [low, high] with 0 < low <= high, got {b}")
    _positive(cfg, "gp.max_fit_points", g.max_fit_points)
    _positive(cfg, "eval.episodes", cfg.eval.episodes)
    _positive(cfg, "eval.curve_episodes", cfg.eval.curve_episodes)
    for key in ("curve_every", "curve_max_steps"):
        if getattr(cfg.eval, key) < 0:
            raise ConfigError(f"eval.{key}", f"must be >= 0, got {getattr(cfg.eval, key)}")
    for i, r in enumerate(cfg.rungs):
        for key in ("cell_size", "dt", "cost", "speed"):
            v = getattr(r, key)
            if v != "auto" and v <= 0:
                raise ConfigError(f"rungs[{i}].{key}", f'must be > 0 or "auto", got {v}')
        if r.noise != "auto" and r.noise < 0:
            raise ConfigError(f"rungs[{i}].noise", f'must be >= 0 or "auto", got {r.noise}')
        if r.level != "auto" and r.level < 0:
            raise ConfigError(f"rungs[{i}].level", f'must be >= 0 or "auto", got {r.level}')
        if r.safety_distance != "auto" and not r.safety_distance >= 0:
            raise ConfigError(
                f"rungs[{i}].safety_distance", f'must be >= 0 or "auto", got {r.safety_distance}'
            )
        for key in ("range_noise", "wind_speed", "gust_amplitude", "gust_rate", "turbulence"):
            v = getattr(r, key)
            if not v >= 0:
                raise ConfigError(f"rungs[{i}].{key}", f"must be >= 0, got {v}")
        if not r.gust_duration > 0:
            raise ConfigError(f"rungs[{i}].gust_duration", f"must be > 0, got {r.gust_duration}")
        if not math.isfinite(r.wind_direction_deg):
            raise ConfigError(
                f"rungs[{i}].wind_direction_deg", f"must be finite, got {r.wind_direction_deg}"
            )
        _validate_mavlink(f"rungs[{i}]", r)


def _positive(cfg: Config, key: str, value: float) -> None:
    if value <= 0:
        raise ConfigError(key, f"must be > 0, got {value}")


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
        "command_timeout",
        "setpoint_rate",
    ):
        v = getattr(r, key)
        if not (v > 0 and math.isfinite(v)):
            raise ConfigError(f"{prefix}.{key}", f"must be a finite number > 0, got {v}")
    if r.setpoint_rate <= 2.0:
        raise ConfigError(
            f"{prefix}.setpoint_rate",
            f"must be > 2 Hz (PX4 leaves OFFBOARD), got {r.setpoint_rate}",
        )
    if not r.move_timeout >= 0:
        raise ConfigError(f"{prefix}.move_timeout", f"must be >= 0, got {r.move_timeout}")
    if r.command_retries < 1:
        raise ConfigError(f"{prefix}.command_retries", f"must be >= 1, got {r.command_retries}")
    if r.altitude != "auto" and not (r.altitude > 0 and math.isfinite(r.altitude)):
        raise ConfigError(f"{prefix}.altitude", f'must be > 0 or "auto", got {r.altitude}')
    if not math.isfinite(r.heading_deg):
        raise ConfigError(f"{prefix}.heading_deg", f"must be finite, got {r.heading_deg}")
    if len(r.anchor_ned) != 2 or not all(math.isfinite(v) for v in r.anchor_ned):
        raise ConfigError(f"{prefix}.anchor_ned", f"needs [north, east] in m, got {r.anchor_ned}")
    if r.fence != "auto" and (
        len(r.fence) != 4 or not (r.fence[0] < r.fence[2] and r.fence[1] < r.fence[3])
    ):
        raise ConfigError(
            f"{prefix}.fence",
            f'needs [xmin, ymin, xmax, ymax] with min < max or "auto", got {r.fence}',
        )
    if r.fence_alt != "auto" and (
        len(r.fence_alt) != 2 or not 0 <= r.fence_alt[0] < r.fence_alt[1]
    ):
        raise ConfigError(
            f"{prefix}.fence_alt",
            f'needs [min, max] with 0 <= min < max or "auto", got {r.fence_alt}',
        )
    known = r.fence_alt != "auto" and r.altitude != "auto"
    if known and not r.fence_alt[0] <= r.altitude <= r.fence_alt[1]:  # type: ignore[index]
        raise ConfigError(
            f"{prefix}.altitude",
            f"{r.altitude} m is outside fence_alt {r.fence_alt}: no setpoint could be sent",
        )
    for key in ("gcs_system_id", "vehicle_system_id"):
        v = getattr(r, key)
        low = 1 if key == "gcs_system_id" else 0
        if not low <= v <= 255:
            raise ConfigError(f"{prefix}.{key}", f"must be in {low}..255, got {v}")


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
        try:
            data = tomllib.loads(Path(path).read_text())
        except FileNotFoundError:
            raise ConfigError("--config", f"no such file: {path}") from None
        except tomllib.TOMLDecodeError as e:
            raise ConfigError("--config", f"{path} is not valid TOML: {e}") from None
    for key, value in overrides.items():
        if value is not None:
            data[key] = value
    try:
        return from_dict(cls, data, "")
    except ConfigError as e:
        if source:
            raise ConfigError(e.key, str(e).split(": ", 1)[1], source) from None
        raise


def from_dict(cls: type, data: dict[str, Any], prefix: str) -> Any:
    """Build dataclass ``cls`` from ``data``, checking every key and type."""
    if not isinstance(data, dict):
        raise ConfigError(prefix.rstrip(".") or "<root>", "must be a table")
    hints = get_type_hints(cls)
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
            value = [v.strip() for v in value.split(",") if v.strip()]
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
