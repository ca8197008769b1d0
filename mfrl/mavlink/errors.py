"""Errors of the MAVLink layer: each names the peer and says what to do next.

All are :class:`~mfrl.errors.MfrlError`, so the CLI prints them as one line (exit status 2).
"""

from __future__ import annotations

import shlex
from pathlib import Path

from mfrl.errors import MfrlError


class MavlinkError(MfrlError):
    """Anything that went wrong talking to the vehicle."""


class LinkTimeoutError(MavlinkError):
    """The peer did not send what we waited for (heartbeat, position estimate, ...) in time."""


class CommandRefusedError(MavlinkError):
    """The vehicle answered a command with a COMMAND_ACK other than ACCEPTED."""


class CommandTimeoutError(MavlinkError):
    """The vehicle did not acknowledge a command after every retry."""


class ConsentError(MavlinkError):
    """Arming or moving the vehicle was asked for without the user's explicit consent."""


class FenceError(MavlinkError):
    """A setpoint outside the geofence or over the speed limit was refused (never sent)."""


class LinkLostError(MavlinkError):
    """The link was lost in flight; the failsafe ran. The run log is intact: resume the run.

    ``detected_at``, ``returned_at`` and ``last_setpoint_at`` are ``time.monotonic()`` times of
    the detection, of the first heartbeat after it and of the last setpoint sent (None if
    unknown); ``failsafe`` is how the failsafe command ended. With ``resumable`` the message
    ends with the command that continues the run, naming the run directory once
    :meth:`in_run` has given it.
    """

    def __init__(
        self,
        message: str,
        *,
        detected_at: float | None = None,
        returned_at: float | None = None,
        last_setpoint_at: float | None = None,
        failsafe: str | None = None,
        resumable: bool = False,
    ):
        self.what = message
        self.resumable = resumable
        self.run_dir: Path | None = None
        super().__init__(self._text())
        self.detected_at = detected_at
        self.returned_at = returned_at
        self.last_setpoint_at = last_setpoint_at
        self.failsafe = failsafe

    def in_run(self, run_dir: str | Path) -> LinkLostError:
        """Name the run directory in the message (the CLI knows it; the rung does not)."""
        self.run_dir = Path(run_dir)
        self.args = (self._text(),)
        return self

    def _text(self) -> str:
        if not self.resumable:
            return self.what
        if self.run_dir is None:
            how = "`mfrl run --resume` on its run directory"
        else:
            how = f"`mfrl run --resume {shlex.quote(str(self.run_dir))}`"
        return f"{self.what}. The run log is intact: continue with {how}"


class VehicleError(MavlinkError):
    """The vehicle is in a state the rung cannot fly from (crashed, disarmed in flight, ...)."""
