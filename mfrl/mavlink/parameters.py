"""Reading and setting parameters by their type (a part of
:class:`~mfrl.mavlink.client.VehicleClient`).

Parameters are read (:meth:`Parameters.get_param`) and set (:meth:`Parameters.set_param`) by
their ``param_type``, in the autopilot's encoding of integers (bytewise on PX4, C-cast on
ArduPilot, or what ``AUTOPILOT_VERSION`` announces; :func:`~mfrl.mavlink.params.param_encoding`).
A dry run describes a change instead of sending it.
"""

from __future__ import annotations

import time
from typing import Any

from mfrl.mavlink.errors import CommandRefusedError, CommandTimeoutError, MavlinkError
from mfrl.mavlink.params import (
    decode_param,
    encode_param,
    param_encoding,
    param_message,
    value_bytes,
)

__all__ = ["Parameters"]


class Parameters:
    """``PARAM_REQUEST_READ`` / ``PARAM_SET`` answered by ``PARAM_VALUE``."""

    opt: Any

    @property
    def param_encoding(self) -> str:
        """How the vehicle packs integer parameters: ``"bytewise"`` or ``"c-cast"``."""
        return param_encoding(self.autopilot, self.capabilities)

    def get_param(self, name: str, timeout: float | None = None) -> float | None:
        """Read one parameter, decoded by its type (an ``int`` for the integer types); None if
        the vehicle does not answer (``command_retries`` requests of ``timeout`` wall s)."""
        timeout = self.opt.command_timeout if timeout is None else timeout
        for _ in range(self.opt.command_retries):
            with self._cond:
                self.params.pop(name, None)
            self._write(
                self.conn.mav.param_request_read_encode(
                    self.system, self.component, name.encode(), -1
                )
            )
            if self.wait(lambda: name in self.params, timeout):
                return self._param_value(self.params[name])
        return None

    def _param_value(self, m: Any) -> float:
        return decode_param(value_bytes(m), m.param_type, self.param_encoding)

    def set_param(self, name: str, value: float, timeout: float | None = None) -> float | None:
        """Set a parameter, encoded for its type (read first if not yet known) and the
        vehicle's encoding; the value the vehicle reports back. A dry run describes it and
        returns None. Raises :class:`CommandRefusedError` if the vehicle keeps another value,
        :class:`CommandTimeoutError` if it does not answer."""
        timeout = self.opt.command_timeout if timeout is None else timeout
        known = self.params.get(name)
        if known is None:
            if self.get_param(name, timeout) is None:
                raise CommandTimeoutError(
                    f"{self.peer} did not report the parameter {name}, so it cannot be set; "
                    "is the name right and the link up?"
                )
            known = self.params[name]
        ptype, encoding = int(known.param_type), self.param_encoding
        try:
            raw = encode_param(value, ptype, encoding)
        except ValueError as e:
            raise MavlinkError(f"cannot set {name} on {self.peer}: {e}") from None
        want = decode_param(raw, ptype, encoding)
        if self.opt.dry_run:
            self.opt.echo(f"dry run: would send PARAM_SET {name} = {want:g}")
            return None
        last: float | None = None

        def reported() -> bool:
            nonlocal last
            m = self.params.get(name)
            if m is None:
                return False
            last = self._param_value(m)
            return last == want

        sent_at = time.monotonic()
        for _ in range(self.opt.command_retries):
            with self._cond:
                self.params.pop(name, None)
            msg = self.conn.mav.param_set_encode(
                self.system, self.component, name.encode(), 0.0, ptype
            )
            self._write(param_message(msg, raw))
            if self.wait(reported, timeout):
                return last
        if last is not None:
            texts = self.recent_statustext(sent_at - 0.5)
            said = f'; it said: "{texts[-1]}"' if texts else ""
            raise CommandRefusedError(
                f"{self.peer} kept {name} = {last:g} when set to {want:g}{said}"
            )
        raise CommandTimeoutError(
            f"{self.peer} did not confirm {name} = {want:g} after {self.opt.command_retries} "
            f"attempts of {timeout:g} s each"
        )
