"""The sections of a run configuration, one dataclass each: ``[agent]``, ``[gp]``, ``[eval]`` and
a ``[[rungs]]`` table (docs/config.md says what every key means)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

#: Rung types a ladder may name, bottom first; the registry in mfrl.ladder builds them.
RUNG_TYPES = ("grid", "mujoco", "mujoco-wind", "mavlink")
#: Learner names (mfrl.agents.AGENTS builds them); docs/config.md says what each one is.
AGENTS = ("gp-mfrl", "gp-single", "ar-mfrl", "rmax-mfrl", "rmax", "qlearning")
#: Learners with a velocity GP.
GP_AGENTS = ("gp-mfrl", "gp-single", "ar-mfrl")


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
