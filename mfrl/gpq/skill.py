"""The obstacle-avoidance skill's rung interface, shared by the 2-D simulator and the quadrotor.

A skill rung is one simulator of the ladder, like :class:`mfrl.rungs.base.Rung`, but its state is
what the robot *perceives*: the readings of its rangefinder beams (thesis section 3.2.1), not a
position. The robot flies at constant speed; its actions are

    0  turn left  (heading + turn_deg, counter-clockwise)
    1  turn right (heading - turn_deg)
    2  keep the heading

each lasting ``action_dt`` seconds. :meth:`SkillRung.step` returns a
:class:`mfrl.rungs.base.Transition` whose ``state`` and ``next_state`` are readings, whose
``done`` is a crash (after which the robot has been respawned at a random free place, so
``next_state`` is what it sees there) and whose ``info`` holds ``crashed``, ``position`` (x, y),
``heading`` (rad) and ``distances`` (m).

Readings: with ``levels > 0`` a beam reads ``min(levels - 1, floor(levels * d / range_max))`` for
a hit at distance ``d`` (``levels - 1`` when nothing is in range), the thesis's 0-19 for
``levels = 20``; with ``levels = 0`` it reads ``d`` in metres, clipped to ``range_max``.
:func:`normalise` maps either to [0, 1] (the learners' input). The reward is ``crash_penalty`` on
a crash, else ``reward_scale`` times the mean normalised reading of the new state: an increasing
function of the summed readings.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod

import numpy as np

from mfrl.core import Transition
from mfrl.gpq.config import SensorConfig, TaskConfig

__all__ = [
    "ACTION_NAMES",
    "N_ACTIONS",
    "TURN",
    "SkillRung",
    "discretise",
    "normalise",
    "reward_of",
]

#: Action names, in index order.
ACTION_NAMES: tuple[str, ...] = ("left", "right", "keep")
N_ACTIONS = len(ACTION_NAMES)
#: Heading change of each action, in units of ``turn_deg``.
TURN: np.ndarray = np.array([1.0, -1.0, 0.0])
TURN.setflags(write=False)


def discretise(distances: np.ndarray, sensor: SensorConfig) -> np.ndarray:
    """Readings from hit distances (m): levels ``0 .. levels - 1``, or metres if ``levels == 0``."""
    d = np.clip(np.asarray(distances, dtype=np.float64), 0.0, sensor.range_max)
    if sensor.levels == 0:
        return d
    return np.minimum(np.floor(d * (sensor.levels / sensor.range_max)), sensor.levels - 1)


def normalise(readings: np.ndarray, sensor: SensorConfig) -> np.ndarray:
    """Readings mapped to [0, 1] (``levels - 1`` or ``range_max`` is 1)."""
    top = sensor.range_max if sensor.levels == 0 else sensor.levels - 1
    return np.asarray(readings, dtype=np.float64) / top


def reward_of(readings: np.ndarray, crashed: bool, task: TaskConfig) -> float:
    """The crash penalty, or ``reward_scale`` times the mean normalised reading."""
    if crashed:
        return float(task.crash_penalty)
    return float(task.reward_scale * normalise(readings, task.sensor).mean())


def beam_angles(sensor: SensorConfig) -> np.ndarray:
    """Beam directions relative to the heading, rad."""
    return np.radians(np.asarray(sensor.angles_deg, dtype=np.float64))


def wrap(angle: float) -> float:
    """``angle`` wrapped to (-pi, pi]."""
    return math.atan2(math.sin(angle), math.cos(angle))


class SkillRung(ABC):
    """One simulator of the skill ladder (see the module docstring).

    Attributes set by every implementation: ``name``, ``level`` (ladder position), ``cost`` (of
    one sample, in units of the cheapest rung), ``task`` (kinematics, sensor and rewards).
    """

    name: str
    level: int
    cost: float
    task: TaskConfig

    @property
    def n_beams(self) -> int:
        return len(self.task.sensor.angles_deg)

    @property
    def n_actions(self) -> int:
        return N_ACTIONS

    @property
    @abstractmethod
    def readings(self) -> np.ndarray:
        """What the beams read now."""

    @abstractmethod
    def reset(self, *, seed: int | None = None) -> np.ndarray:
        """Respawn the robot at a random free place (reseeding if ``seed``); return readings."""

    @abstractmethod
    def step(self, action: int) -> Transition:
        """Execute one action for ``action_dt`` seconds."""

    def close(self) -> None:  # noqa: B027 - optional hook
        """Release what the rung holds."""

    def __repr__(self) -> str:
        return f"{type(self).__name__}(name={self.name!r}, level={self.level}, cost={self.cost})"
