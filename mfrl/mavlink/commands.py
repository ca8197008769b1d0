"""Commands and their acknowledgements (a part of :class:`~mfrl.mavlink.client.VehicleClient`).

Commands go out as ``COMMAND_LONG`` and wait for their ``COMMAND_ACK`` (``command_timeout`` wall
seconds per attempt, ``command_retries`` attempts, the confirmation field counting the repeats;
``IN_PROGRESS`` extends the wait, ``TEMPORARILY_REJECTED`` is tried again); a refusal raises
:class:`~mfrl.mavlink.errors.CommandRefusedError` quoting the vehicle's latest STATUSTEXT, no
answer :class:`~mfrl.mavlink.errors.CommandTimeoutError`. A command may come with a ``done`` test
(armed, in the mode, climbing) that also counts as success, so a lost acknowledgement of a
command that took effect is not an error, nor is the refusal of its repeat (a second take-off)
if the test passes within one more ``command_timeout``. In a dry run, ``motion`` commands are
not sent but described through ``echo``. ``commands_sent`` and ``commands_retried`` count them.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

from mfrl.mavlink.errors import CommandRefusedError, CommandTimeoutError
from mfrl.mavlink.protocol import command_name, mavlink, result_name

__all__ = ["IN_PROGRESS_WAITS", "Commands"]

#: A command answered IN_PROGRESS is waited for at most this many command timeouts.
IN_PROGRESS_WAITS = 30


class Commands:
    """``COMMAND_LONG`` with checked ``COMMAND_ACK``; message rates and requests."""

    opt: Any

    def _init_commands(self) -> None:
        self.commands_sent = self.commands_retried = 0  # COMMAND_LONGs, and repeats of one

    def send_command(self, command: int, *params: float, confirmation: int = 0) -> None:
        p = [float(v) for v in params] + [0.0] * (7 - len(params))
        self._write(
            self.conn.mav.command_long_encode(
                self.system, self.component, command, confirmation, *p
            )
        )

    def command(
        self,
        command: int,
        *params: float,
        done: Callable[[], bool] | None = None,
        motion: bool = False,
        what: str | None = None,
    ) -> bool:
        """Send a command and check its COMMAND_ACK (see the module docstring). ``motion``
        commands are only described in a dry run (returns False then)."""
        name = what or command_name(command)
        if motion and self.opt.dry_run:
            shown = ", ".join(f"{v:g}" for v in params)
            self.opt.echo(f"dry run: would send COMMAND_LONG {command_name(command)}({shown})")
            return False
        retries, timeout = self.opt.command_retries, self.opt.command_timeout
        for attempt in range(retries):
            with self._cond:
                seen = len(self._acks)
            sent_at = time.monotonic()
            self.commands_sent += 1
            self.commands_retried += attempt > 0
            self.send_command(command, *params, confirmation=min(attempt, 255))
            ack = None

            def answered(seen: int = seen) -> bool:
                nonlocal ack
                for a in self._acks[seen:]:
                    if a.command == command:
                        ack = a
                        if a.result != mavlink.MAV_RESULT_IN_PROGRESS:
                            return True
                return bool(done and done())

            for _ in range(IN_PROGRESS_WAITS):  # IN_PROGRESS: wait on, but not for ever
                if self.wait(answered, timeout):
                    break
                if ack is None or ack.result != mavlink.MAV_RESULT_IN_PROGRESS:
                    break
            if done is not None and done():
                return True
            if ack is None or ack.result == mavlink.MAV_RESULT_IN_PROGRESS:
                continue
            if ack.result == mavlink.MAV_RESULT_ACCEPTED:
                return True
            if ack.result == mavlink.MAV_RESULT_TEMPORARILY_REJECTED:
                time.sleep(min(0.2, timeout))
                continue
            if attempt > 0 and done is not None and self.wait(done, timeout):
                # the refusal of a repeat whose first copy took effect, its ACCEPTED lost
                # (ArduPilot refuses a second take-off once climbing)
                return True
            texts = self.recent_statustext(sent_at - 0.5)
            said = f'; it said: "{texts[-1]}"' if texts else ""
            raise CommandRefusedError(
                f"{self.peer} refused {name}: {result_name(ack.result)}{said}"
            )
        raise CommandTimeoutError(
            f"{self.peer} did not acknowledge {name} after {retries} attempts of "
            f"{timeout:g} s each; is the link up and the vehicle in a state to accept it?"
        )

    def set_message_interval(self, message_id: int, hz: float) -> None:
        self.command(
            mavlink.MAV_CMD_SET_MESSAGE_INTERVAL,
            message_id,
            1e6 / hz if hz > 0 else -1,
            what=f"SET_MESSAGE_INTERVAL for message {message_id}",
        )

    def request_message(self, message_id: int, mtype: str, timeout: float | None = None) -> Any:
        """``MAV_CMD_REQUEST_MESSAGE`` and wait for the message (None if it never came)."""
        with self._cond:
            self.messages.pop(mtype, None)
        try:
            self.command(
                mavlink.MAV_CMD_REQUEST_MESSAGE,
                message_id,
                done=lambda: mtype in self.messages,
                what=f"the request for {mtype}",
            )
        except (CommandRefusedError, CommandTimeoutError):
            return None
        self.wait(lambda: mtype in self.messages, timeout or self.opt.command_timeout)
        return self.messages.get(mtype)
