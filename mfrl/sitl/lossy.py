"""A bad radio between ``mfrl sitl`` and the ground: packet loss, latency, and a cut.

:class:`LossyLink` wraps the vehicle side's pymavlink connection. Each packet, either way, is
lost with probability ``loss`` and otherwise delivered ``latency`` wall seconds later (the
server passes its simulated latency divided by the speed-up). While :attr:`LossyLink.cut` is
set nothing gets through in either direction, as when a telemetry radio loses its peer.
"""

from __future__ import annotations

import random
import time
from collections import deque
from typing import Any

__all__ = ["LossyLink"]


class LossyLink:
    """Loss, latency and cuts on a ``mavfile`` (outgoing bytes and incoming messages)."""

    def __init__(self, conn: Any, *, loss: float = 0.0, latency: float = 0.0, seed: int = 0):
        if not 0.0 <= loss < 1.0:
            raise ValueError(f"loss must be in [0, 1), got {loss}")
        if latency < 0:
            raise ValueError(f"latency must be >= 0, got {latency}")
        self.conn = conn
        self.loss = float(loss)
        self.latency = float(latency)
        self.cut = False
        self._rng = random.Random(seed)
        self._out: deque[tuple[float, bytes]] = deque()
        self._in: deque[tuple[float, Any]] = deque()
        self.sent = self.dropped_out = self.received = self.dropped_in = 0
        self._write = conn.write
        conn.write = self._lossy_write  # MAVLink.send writes through the mavfile

    def _lost(self) -> bool:
        return self.cut or (self.loss > 0.0 and self._rng.random() < self.loss)

    def _lossy_write(self, buf: Any) -> None:
        if self._lost():
            self.dropped_out += 1
            return
        self.sent += 1
        if self.latency > 0.0:
            self._out.append((time.monotonic() + self.latency, bytes(buf)))
        else:
            self._write(buf)

    def flush(self) -> None:
        """Write the delayed packets that are due."""
        now = time.monotonic()
        out = self._out
        while out and out[0][0] <= now:
            self._write(out.popleft()[1])

    def poll(self) -> list[Any]:
        """Messages received and due now (after loss and latency)."""
        now = time.monotonic()
        while True:
            try:
                m = self.conn.recv_msg()
            except OSError:
                m = None
            if m is None:
                break
            if m.get_type() == "BAD_DATA":
                continue
            if self._lost():
                self.dropped_in += 1
                continue
            self.received += 1
            self._in.append((now + self.latency, m))
        ready = []
        q = self._in
        while q and q[0][0] <= now:
            ready.append(q.popleft()[1])
        return ready

    def next_due(self) -> float | None:
        """Wall time of the next delayed packet either way (None if none waits)."""
        times = [q[0][0] for q in (self._in, self._out) if q]
        return min(times) if times else None
