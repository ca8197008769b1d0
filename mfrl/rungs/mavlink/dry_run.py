"""The mavlink rung's dry run (a part of :class:`~mfrl.rungs.mavlink.MavlinkRung`).

Nothing that arms or moves the vehicle is sent: each move is checked as if flown (the fence, the
speed limit, through the same :class:`~mfrl.mavlink.safety.SafetyGate` the setpoint stream
uses) and printed, and the vehicle is assumed to reach the target cell.
"""

from __future__ import annotations

import math

import numpy as np

from mfrl.core import Transition
from mfrl.mavlink.protocol import MASK_POSITION
from mfrl.mavlink.safety import Carrot, SafetyGate
from mfrl.rungs.moves import neighbour

__all__ = ["DryRun"]


class DryRun:
    """Moves described, not flown."""

    def _dry_step(self, action: int) -> Transition:
        if not self._dry_started:
            self._dry_started = True
            self._echo(
                "dry run: would send COMMAND_LONG MAV_CMD_DO_SET_MODE (ArduPilot GUIDED / PX4 "
                "OFFBOARD), MAV_CMD_COMPONENT_ARM_DISARM(1), MAV_CMD_NAV_TAKEOFF to "
                f"{self.altitude:g} m, MAV_CMD_DO_CHANGE_SPEED({self.settings.max_speed:g} m/s)"
            )
        if self._pending is not None:
            goal = self.grid.centre(self._pending)
            if not np.allclose(goal, self._dry_position):
                self._echo(
                    f"dry run: would fly to the episode's start cell "
                    f"({goal[0]:g}, {goal[1]:g}) at {self.altitude:g} m"
                )
            self._dry_position = self._observed = goal
            self._pending = None
        state = self._dry_position.copy()
        cell = self.grid.cell_of(state)
        target_cell = neighbour(cell, action)
        blocked_by = self._refuse(target_cell)
        next_state = state
        if blocked_by is None:
            next_state = self.grid.centre(target_cell)
            self._dry_setpoints(state, next_state)
        self._dry_position = next_state.copy()
        self._observed = next_state.copy()  # what `position` reports
        return self._transition(self.client, state, action, next_state, blocked_by, False)

    def _dry_setpoints(self, start: np.ndarray, end: np.ndarray) -> None:
        """Check the setpoints a move would stream (fence, speed limit) and print them."""
        a, b = self._ned(start), self._ned(end)
        gate = SafetyGate(self.fence, self.anchor, self.settings.max_speed)
        gate.seed(*a, 0.0)
        carrot = Carrot(a, b, self.speed, 0.0)
        period = 1.0 / self.settings.setpoint_rate
        n = math.ceil(carrot.duration / period) + 1
        for k in range(n + 1):
            gate.check(*carrot.at(k * period), k * period)
        self._echo(
            f"dry run: would stream {n + 1} SET_POSITION_TARGET_LOCAL_NED (LOCAL_NED, mask "
            f"0x{MASK_POSITION:04X}) at {self.settings.setpoint_rate:g} Hz from N {a[0]:.2f} "
            f"E {a[1]:.2f} to N {b[0]:.2f} E {b[1]:.2f}, D {b[2]:.2f} (scene "
            f"({start[0]:g}, {start[1]:g}) -> ({end[0]:g}, {end[1]:g})), {self.speed:g} m/s"
        )
