"""A lossy UDP relay on loopback, between a real autopilot's SITL and the learner.

``mfrl sitl --loss`` degrades its own link; a real PX4 or ArduPilot SITL needs a bad radio put
in front of it. :class:`LossyRelay` forwards UDP datagrams both ways and loses each with
probability ``loss`` (either way, independently), optionally after ``latency`` s, and can cut
the link (:meth:`LossyRelay.toggle_cut`):

* vehicle side: a socket bound to ``listen`` (where the SITL sends: PX4's offboard link sends to
  127.0.0.1:14540, ArduPilot with ``--serial0 udpclient:127.0.0.1:PORT``); replies go to the
  address the vehicle's last datagram came from (or to ``vehicle`` if given, for a SITL that
  listens);
* ground side: datagrams go to ``ground`` (the learner listens with ``udpin:HOST:PORT``), from
  an ephemeral port (:attr:`LossyRelay.ground_side`) the learner's replies come back to; with
  ``ground=None`` the learner connects ``udpout:`` to ``ground_side`` and the vehicle's
  datagrams go to wherever its last one came from (none until it has spoken).

Every address must be on loopback. ``python -m mfrl.mavlink.relay --listen 14540 --ground 14600
--loss 0.2`` runs one until Ctrl-C (``SIGUSR1`` cuts or restores the link) and prints the counts.
"""

from __future__ import annotations

import argparse
import ipaddress
import random
import select
import signal
import socket
import threading
import time
from collections import deque
from dataclasses import dataclass

__all__ = ["LossyRelay", "RelayCounts"]

Addr = tuple[str, int]


def _loopback(addr: Addr) -> Addr:
    if not ipaddress.ip_address(socket.gethostbyname(addr[0])).is_loopback:
        raise ValueError(f"the relay stays on loopback; {addr[0]} is not")
    return addr


@dataclass
class RelayCounts:
    """Datagrams forwarded and lost, each way."""

    up: int = 0  # ground -> vehicle, forwarded
    up_lost: int = 0
    down: int = 0  # vehicle -> ground, forwarded
    down_lost: int = 0


class LossyRelay:
    """See the module docstring. Use as a context manager, or :meth:`start` / :meth:`stop`."""

    def __init__(
        self,
        listen: Addr,
        ground: Addr | None,
        *,
        vehicle: Addr | None = None,
        loss: float = 0.0,
        latency: float = 0.0,
        seed: int = 0,
    ):
        if not 0.0 <= loss < 1.0:
            raise ValueError(f"loss must be in [0, 1), got {loss}")
        if latency < 0:
            raise ValueError(f"latency must be >= 0, got {latency}")
        self.loss, self.latency = float(loss), float(latency)
        self.ground = _loopback(ground) if ground is not None else None
        self._learn_ground = ground is None
        self.vehicle = _loopback(vehicle) if vehicle is not None else None
        self._rng = random.Random(seed)
        self.vsock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.vsock.bind(_loopback(listen))
        self.gsock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.gsock.bind(("127.0.0.1", 0))
        self.listen = self.vsock.getsockname()
        self.ground_side: Addr = self.gsock.getsockname()
        self.counts = RelayCounts()
        self.cut = False
        self._queue: deque[tuple[float, socket.socket, bytes, Addr]] = deque()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def toggle_cut(self) -> bool:
        """Cut the link both ways, or restore it; True if it is cut now."""
        self.cut = not self.cut
        return self.cut

    def _lost(self) -> bool:
        return self.cut or (self.loss > 0.0 and self._rng.random() < self.loss)

    def _forward(self, sock: socket.socket, data: bytes, to: Addr) -> None:
        if self.latency > 0.0:
            self._queue.append((time.monotonic() + self.latency, sock, data, to))
        else:
            sock.sendto(data, to)

    def serve(self) -> None:
        """Forward until :meth:`stop`."""
        while not self._stop.is_set():
            self.pump(0.05)

    def pump(self, timeout: float) -> int:
        """Forward what has arrived (waiting up to ``timeout`` s for something) and what is
        due; the number of datagrams received."""
        now = time.monotonic()
        while self._queue and self._queue[0][0] <= now:
            _, sock, data, to = self._queue.popleft()
            sock.sendto(data, to)
        if self._queue:
            timeout = max(0.0, min(timeout, self._queue[0][0] - now))
        got = 0
        while True:
            ready, _, _ = select.select([self.vsock, self.gsock], [], [], timeout)
            if not ready:
                return got
            timeout = 0.0
            for sock in ready:
                try:
                    data, src = sock.recvfrom(65536)
                except OSError:
                    continue
                got += 1
                if sock is self.vsock:  # from the vehicle
                    if self.vehicle is None or src[1] == self.vehicle[1]:
                        self.vehicle = (src[0], src[1])
                    if self.ground is None:  # no learner has spoken yet
                        continue
                    if self._lost():
                        self.counts.down_lost += 1
                    else:
                        self.counts.down += 1
                        self._forward(self.gsock, data, self.ground)
                    continue
                if self._learn_ground:
                    self.ground = (src[0], src[1])
                if self.vehicle is not None:  # from the ground
                    if self._lost():
                        self.counts.up_lost += 1
                    else:
                        self.counts.up += 1
                        self._forward(self.vsock, data, self.vehicle)

    def start(self) -> LossyRelay:
        self._thread = threading.Thread(target=self.serve, name="lossy relay", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        self.vsock.close()
        self.gsock.close()

    def __enter__(self) -> LossyRelay:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(prog="python -m mfrl.mavlink.relay", description=__doc__)
    p.add_argument("--listen", type=int, required=True, help="port the vehicle sends to")
    p.add_argument("--ground", type=int, required=True, help="port the learner listens on")
    p.add_argument("--vehicle", type=int, help="port the vehicle listens on (if it does)")
    p.add_argument("--loss", type=float, default=0.0, help="probability each way")
    p.add_argument("--latency", type=float, default=0.0, help="s each way")
    p.add_argument("--seed", type=int, default=0)
    a = p.parse_args(argv)
    vehicle = ("127.0.0.1", a.vehicle) if a.vehicle else None
    relay = LossyRelay(
        ("127.0.0.1", a.listen),
        ("127.0.0.1", a.ground),
        vehicle=vehicle,
        loss=a.loss,
        latency=a.latency,
        seed=a.seed,
    )
    signal.signal(signal.SIGUSR1, lambda *_: relay.toggle_cut())
    signal.signal(signal.SIGTERM, lambda *_: relay._stop.set())
    print(f"relay: vehicle side {relay.listen}, ground {relay.ground}, loss {a.loss:g}", flush=True)
    try:
        relay.serve()
    except KeyboardInterrupt:
        pass
    finally:
        relay.stop()
        print(f"relay: {relay.counts}", flush=True)


if __name__ == "__main__":
    main()
