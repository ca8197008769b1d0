"""The setpoint stream of guided flight (a part of :class:`~mfrl.mavlink.client.VehicleClient`).

While a stream is on, the client's I/O thread sends the current position setpoint
(``SET_POSITION_TARGET_LOCAL_NED``, LOCAL_NED, position only: :data:`MASK_POSITION`) at
``setpoint_rate`` Hz of vehicle time. The setpoint is a :class:`~mfrl.mavlink.safety.Carrot`
moving along a segment at a bounded speed (:meth:`Offboard.fly_to`). Every setpoint passes the
:class:`~mfrl.mavlink.safety.SafetyGate` first, in the only code that sends one; a setpoint the
gate refuses stops the stream, and the next wait raises its :class:`FenceError`. Its
coordinates are rounded to float32 before the check, as they travel.
"""

from __future__ import annotations

import logging
import struct
import time
from typing import Any

from mfrl.mavlink.errors import FenceError, LinkLostError, VehicleError
from mfrl.mavlink.protocol import MASK_POSITION, mavlink
from mfrl.mavlink.safety import Carrot, SafetyGate

__all__ = ["Offboard"]

log = logging.getLogger("mfrl.mavlink")


class Offboard:
    """Streaming position setpoints through the safety gate."""

    opt: Any

    def _init_offboard(self) -> None:
        self.gate: SafetyGate | None = None
        self._carrot: Carrot | None = None
        self._streaming = False
        self.stream_error: FenceError | None = None
        self.sent_setpoints = 0
        self.last_setpoint_wall = 0.0

    def _halt_stream(self) -> None:
        """Stop sending at once (the I/O thread, the link lost)."""
        self._streaming = False
        if self.gate is not None:
            self.gate.reset()

    def start_stream(self, gate: SafetyGate, seed: tuple[float, float, float]) -> None:
        """Stream setpoints holding ``seed`` (the vehicle's measured position, NED)."""
        if self.opt.dry_run:
            return
        if self.link_lost:
            raise LinkLostError(f"link to {self.peer} lost")
        with self._cond:
            t = self.clock.now()
            gate.seed(*seed, t)
            self.gate = gate
            self._carrot = Carrot(seed, seed, gate.max_speed, t)
            self.stream_error = None
            self._streaming = True
            self.flew = True

    def stop_stream(self) -> None:
        with self._cond:
            self._streaming = False
            self._carrot = None
            if self.gate is not None:
                self.gate.reset()

    @property
    def streaming(self) -> bool:
        return self._streaming

    def fly_to(self, target: tuple[float, float, float], speed: float) -> Carrot:
        """Move the streamed setpoint from where it is now to ``target`` at ``speed`` m/s."""
        with self._cond:
            if not self._streaming or self._carrot is None:
                raise VehicleError(f"no setpoint stream to {self.peer} (not in guided flight)")
            t = self.clock.now()
            c = Carrot(self._carrot.at(t), target, min(speed, self.gate.max_speed), t)  # type: ignore[union-attr]
            self._carrot = c
            return c

    def shift_down(self, delta: float, anchor: Any = None) -> None:
        """Move the streamed setpoint's target ``delta`` m down (NED), from where the setpoint
        is now, at the carrot's speed; with ``anchor``, the gate counts altitudes from it from
        now on (one step, under the lock: no setpoint is checked against the other datum)."""
        with self._cond:
            if anchor is not None and self.gate is not None:
                self.gate.anchor = anchor
            c = self._carrot
            if not self._streaming or c is None:
                return
            t = self.clock.now()
            n, e, d = c.end
            self._carrot = Carrot(c.at(t), (n, e, d + delta), c.speed, t)

    def _send_setpoint(self) -> None:
        """One setpoint of the stream, through the gate (the only place setpoints are sent)."""
        carrot, gate = self._carrot, self.gate
        if carrot is None or gate is None:
            return
        t_ms = int(self.clock.now() * 1000.0) & 0xFFFFFFFF
        n, e, d = (struct.unpack("f", struct.pack("f", v))[0] for v in carrot.at(t_ms / 1000.0))
        try:
            gate.check(n, e, d, t_ms / 1000.0)
        except FenceError as err:
            self._streaming = False
            self.stream_error = err
            log.error("%s", err)
            self._cond.notify_all()
            return
        self._write(
            self.conn.mav.set_position_target_local_ned_encode(
                t_ms,
                self.system,
                self.component,
                mavlink.MAV_FRAME_LOCAL_NED,
                MASK_POSITION,
                n,
                e,
                d,
                0.0,
                0.0,
                0.0,
                0.0,
                0.0,
                0.0,
                0.0,
                0.0,
            )
        )
        self.sent_setpoints += 1
        self.last_setpoint_wall = time.monotonic()
