"""Learners. Each one drives a :class:`~mfrl.ladder.Ladder` through the rung interface."""

from __future__ import annotations

from mfrl.agents.ar_mfrl import ARMFRL
from mfrl.agents.base import Agent
from mfrl.agents.gp_mfrl import GPMFRL
from mfrl.agents.gp_single import GPSingle
from mfrl.agents.qlearning import QLearning
from mfrl.agents.rmax import RMax
from mfrl.agents.rmax_mfrl import RMaxMFRL
from mfrl.config import Config, RungConfig
from mfrl.ladder import Ladder

#: Agent registry: name -> class (the names `mfrl run` and config `agent.name` accept).
AGENTS: dict[str, type[Agent]] = {
    cls.name: cls for cls in (GPMFRL, GPSingle, ARMFRL, RMaxMFRL, RMax, QLearning)
}


def make_agent(cfg: Config, ladder: Ladder, rung_cfgs: list[RungConfig]) -> Agent:
    return AGENTS[cfg.agent.name](cfg, ladder, rung_cfgs)


__all__ = [
    "AGENTS",
    "ARMFRL",
    "GPMFRL",
    "Agent",
    "GPSingle",
    "QLearning",
    "RMax",
    "RMaxMFRL",
    "make_agent",
]
