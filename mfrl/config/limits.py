"""Ranges and caps of the run configuration (docs/config.md, "Ranges and caps"): the
:class:`Range` of every number, the check that names the key, and the size caps with how each
was derived."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from mfrl.errors import ConfigError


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
    "start_jitter": Range(0, 1, high_open=True),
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
