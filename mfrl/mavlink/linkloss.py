"""The ground side's link-loss failsafe (a part of :class:`~mfrl.mavlink.client.VehicleClient`).

Link loss: nothing from the vehicle for ``link_loss_timeout`` wall seconds (any message counts:
at 20 % loss, three 1 Hz heartbeats in a row go missing every few minutes). The I/O thread then
stops the setpoint stream at once (it keeps sending heartbeats, so the autopilot sees us come
back) and, when a vehicle heartbeat arrives again, commands the failsafe mode (``land`` or
``hold``) until the heartbeat shows it: :attr:`LinkLossFailsafe.failsafe` goes
``none`` -> ``waiting for the link`` -> ``commanding`` -> ``done`` (or ``failed`` after
``2 * command_retries`` attempts). Only a vehicle we flew is commanded.
"""

from __future__ import annotations

import logging
import time
from typing import Any

from mfrl.mavlink.protocol import mavlink

__all__ = ["FS_COMMANDING", "FS_DONE", "FS_FAILED", "FS_NONE", "FS_WAITING", "LinkLossFailsafe"]

log = logging.getLogger("mfrl.mavlink")

#: Failsafe states after a link loss.
FS_NONE, FS_WAITING, FS_COMMANDING, FS_DONE, FS_FAILED = (
    "none",
    "waiting for the link",
    "commanding",
    "done",
    "failed",
)


class LinkLossFailsafe:
    """Detecting a lost link and commanding the failsafe mode when it returns."""

    opt: Any
    flew: bool

    def _init_linkloss(self) -> None:
        self.link_lost = False
        self.lost_at: float | None = None  # wall (monotonic) time the loss was detected
        self.returned_at: float | None = None
        self.failsafe = FS_NONE
        self._fs_tries = 0
        self._next_fs = 0.0

    def _heartbeat_heard(self) -> None:
        if self.link_lost and self.returned_at is None:
            self.returned_at = self.heartbeat_wall
            log.warning("link to %s is back", self.peer)
            if self.failsafe == FS_WAITING:
                self.failsafe = FS_COMMANDING

    def _check_link(self, drained: bool = True) -> None:
        """Declare the link lost after ``link_loss_timeout`` without a vehicle heartbeat, once
        nothing received waits unread (``drained``), or at twice the timeout regardless (a
        flood of other messages)."""
        if self.link_lost or self.heartbeat is None:
            return
        now = time.monotonic()
        silent = now - max(self.heartbeat_wall, self.heard_wall)  # nothing at all heard
        if silent > self.opt.link_loss_timeout and (
            drained or silent > 2 * self.opt.link_loss_timeout
        ):
            self.link_lost = True
            self.lost_at = now
            self._halt_stream()
            self.failsafe = FS_WAITING if (self.flew and not self.opt.dry_run) else FS_NONE
            log.error(
                "link to %s lost: nothing heard for %.1f s; setpoints stopped",
                self.peer,
                silent,
            )
            self._cond.notify_all()

    def _failsafe_tick(self, now: float) -> None:
        """While commanding: one attempt every ``command_timeout`` (at least 0.5 s)."""
        if self.failsafe != FS_COMMANDING or now < self._next_fs:
            return
        self._fs_tries += 1
        self._next_fs = now + max(0.5, self.opt.command_timeout)
        if not self._failsafe_step(self._fs_tries):
            self.failsafe = FS_FAILED
            self._cond.notify_all()

    def _failsafe_step(self, tries: int) -> bool:
        """Send the failsafe mode once more; False when out of tries."""
        hb, ap = self.heartbeat, self.autopilot
        action = self.opt.link_loss_action
        if hb is not None and ap is not None:
            armed = bool(hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
            if (
                not armed
                or ap.is_mode(hb.custom_mode, action)
                or (action == "hold" and ap.is_mode(hb.custom_mode, "land"))
            ):
                self.failsafe = FS_DONE
                log.warning("failsafe: %s is %s", self.peer, self.describe_state())
                self._cond.notify_all()
                return True
        if tries > 2 * self.opt.command_retries or ap is None:
            return False
        self.send_command(mavlink.MAV_CMD_DO_SET_MODE, *ap.set_mode_params(action))
        log.warning("failsafe: commanding %s to %s", self.peer, action)
        return True

    def wait_failsafe(self, timeout: float) -> str:
        """After a link loss: wait (wall s) until the failsafe mode was commanded; its state."""
        self.wait(lambda: self.failsafe in (FS_DONE, FS_FAILED, FS_NONE), timeout, check_link=False)
        return self.failsafe
