"""Opening MAVLink links: pymavlink's UDP and serial connections, and TCP transports of our own.

The TCP transports are built as pymavlink builds its own: a subclass of its transport base
``mavutil.mavfile`` that implements ``recv``, ``write`` and ``close`` on a socket it owns (the
base's ``select`` waits on the descriptor given to it). Ours differ from pymavlink's
``mavtcp`` / ``mavtcpin`` where a flight needs it:

* :class:`TcpClient`: connect attempts bounded by a deadline (a peer that is starting up is
  retried until then), a small receive buffer set before connecting, end-of-file reported in
  :attr:`~TcpClient.closed_by_peer` instead of printed; :meth:`~TcpClient.reconnect` makes one
  new attempt (the client's I/O thread calls it when the peer closed the connection).
* :class:`TcpServer`: one client at a time, each with a fresh parser (bytes a previous client
  left half-parsed cannot swallow the next client's first packets), a client that closes its
  end frees the server for the next at once, and packets go out whole and in order: what the
  kernel does not take waits in :attr:`~TcpServer.backlog` (pymavlink drops the rest of a
  packet the kernel took in part).
"""

from __future__ import annotations

import socket
import time
from dataclasses import replace
from typing import Any

from pymavlink import mavutil

from mfrl.mavlink.address import Address
from mfrl.mavlink.errors import MavlinkError
from mfrl.mavlink.protocol import mavlink

__all__ = ["MAX_BACKLOG", "RECEIVE_BUFFER", "SEND_BUFFER", "TcpClient", "TcpServer", "open_link"]

#: Bytes the kernel may hold received and unread on a link's socket. Small, so that a reader
#: slower than its peer (a SITL speed-up on a loaded machine) gets each answer after a bounded
#: backlog of telemetry: over TCP the sender then waits (``mfrl sitl`` slows its clock), over
#: UDP the excess is lost. A real vehicle's ~100 messages a second take seconds to fill it.
RECEIVE_BUFFER = 16 * 1024
#: Bytes the kernel may hold for a client of a TCP server before :attr:`TcpServer.backlog`
#: grows (small, as :data:`RECEIVE_BUFFER`: what a slow reader has not read stays little).
SEND_BUFFER = 8 * 1024
#: A client's backlog beyond which further packets are dropped, bytes (a saturated link).
MAX_BACKLOG = 64 * 1024


def _connect(addr: tuple[str, int], deadline: float) -> socket.socket:
    """A connected non-blocking TCP socket; refused attempts are retried until ``deadline``."""
    while True:
        left = deadline - time.monotonic()
        sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RECEIVE_BUFFER)
        sock.settimeout(max(0.1, min(left, 2.0)))
        try:
            sock.connect(addr)
            break
        except ConnectionRefusedError:
            sock.close()
            if left <= 0:
                raise
            time.sleep(min(0.2, left))
        except BaseException:
            sock.close()
            raise
    sock.setblocking(False)
    sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    mavutil.set_close_on_exec(sock.fileno())
    return sock


class TcpClient(mavutil.mavfile):
    """A TCP MAVLink client (see the module docstring)."""

    def __init__(self, host: str, port: int, connect_timeout: float, **kwargs: Any):
        self.destination_addr = (host, port)
        self.closed_by_peer = False
        self.port: socket.socket | None = _connect(
            self.destination_addr, time.monotonic() + connect_timeout
        )
        super().__init__(self.port.fileno(), f"tcp:{host}:{port}", **kwargs)

    def reconnect(self) -> None:
        """One connection attempt to the same peer; raises ``OSError`` if it fails."""
        if self.port is not None:
            self.port.close()
            self.port = None
        self.port = _connect(self.destination_addr, time.monotonic())
        self.fd = self.port.fileno()
        self.closed_by_peer = False

    def recv(self, n: int | None = None) -> bytes:
        if self.port is None:
            return b""
        try:
            data = self.port.recv(self.mav.bytes_needed() if n is None else n)
        except BlockingIOError:
            return b""
        except OSError:
            self.closed_by_peer = True
            return b""
        if not data:
            self.closed_by_peer = True
        return data

    def write(self, buf: Any) -> None:
        if self.port is None:
            return
        try:
            self.port.send(buf)
        except BlockingIOError:
            pass
        except OSError:
            self.closed_by_peer = True

    def close(self) -> None:
        if self.port is not None:
            self.port.close()


class TcpServer(mavutil.mavfile):
    """A TCP MAVLink server, one client at a time (see the module docstring). ``clients``
    counts the clients accepted, ``dropped`` the packets dropped beyond :data:`MAX_BACKLOG`."""

    def __init__(self, host: str, port: int, **kwargs: Any):
        self.listen = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.listen.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self.listen.bind((host, port))
        self.listen.listen(1)
        self.listen.setblocking(False)
        mavutil.set_close_on_exec(self.listen.fileno())
        super().__init__(self.listen.fileno(), f"tcpin:{host}:{port}", **kwargs)
        self.port: socket.socket | None = None
        self.clients = 0
        self.dropped = 0
        self._pending = bytearray()
        self._signing: bytes | None = None

    def setup_signing(self, secret_key: bytes, *args: Any, **kwargs: Any) -> None:
        self._signing = secret_key
        super().setup_signing(secret_key, *args, **kwargs)

    def _fresh_parser(self) -> None:
        self.mav = mavlink.MAVLink(
            self, srcSystem=self.source_system, srcComponent=self.source_component
        )
        self.mav.robust_parsing = True
        if self._signing is not None:
            super().setup_signing(self._signing, sign_outgoing=True, allow_unsigned_callback=None)

    def _drop_client(self) -> None:
        if self.port is not None:
            self.port.close()
        self.port = None
        self.fd = self.listen.fileno()
        self._pending.clear()
        self._fresh_parser()

    def recv(self, n: int | None = None) -> bytes:
        if self.port is None:
            try:
                self.port, _ = self.listen.accept()
            except OSError:
                return b""
            self.port.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            self.port.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, SEND_BUFFER)
            self.port.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RECEIVE_BUFFER)
            self.port.setblocking(False)
            mavutil.set_close_on_exec(self.port.fileno())
            self.fd = self.port.fileno()
            self._fresh_parser()
            self.clients += 1
        try:
            data = self.port.recv(self.mav.bytes_needed() if n is None else n)
        except BlockingIOError:
            return b""
        except OSError:
            self._drop_client()
            return b""
        if not data:  # the client closed its end
            self._drop_client()
        return data

    def write(self, buf: Any) -> None:
        if self.port is None:
            return
        if len(self._pending) > MAX_BACKLOG:
            self.dropped += 1
            return
        self._pending += buf
        self._send()

    def _send(self) -> None:
        while self._pending and self.port is not None:
            try:
                n = self.port.send(self._pending)
            except BlockingIOError:
                return
            except OSError:  # the client is gone
                self._drop_client()
                return
            del self._pending[:n]

    @property
    def backlog(self) -> int:
        """Bytes written for the client that the kernel has not taken yet (after trying)."""
        self._send()
        return len(self._pending)

    def close(self) -> None:
        if self.port is not None:
            self.port.close()
        self.listen.close()


def open_link(
    address: Address,
    *,
    source_system: int,
    source_component: int,
    signing_key: bytes | None = None,
    connect_timeout: float = 5.0,
) -> Any:
    """Open a pymavlink connection (a ``mavfile``) for ``address``; MAVLink 2, signed if a key
    is given (incoming unsigned packets are then rejected). A listening address with port 0
    binds a free port: :func:`bound_address` names it."""
    ids = {"source_system": source_system, "source_component": source_component}
    try:
        if address.scheme == "tcp":
            conn = TcpClient(address.host, address.port, connect_timeout, **ids)  # type: ignore[arg-type]
        elif address.scheme == "tcpin":
            conn = TcpServer(address.host, address.port, **ids)  # type: ignore[arg-type]
        elif address.is_serial:
            conn = mavutil.mavlink_connection(address.device, baud=address.baud, **ids)
        else:
            conn = mavutil.mavlink_connection(address.pymavlink(), **ids)
    except OSError as e:
        raise MavlinkError(f"cannot open {address}: {e.strerror or e}") from None
    except Exception as e:  # pyserial raises its own SerialException
        raise MavlinkError(f"cannot open {address}: {e}") from None
    conn.WIRE_PROTOCOL_VERSION = "2.0"
    sock = getattr(conn, "port", None)
    if address.scheme in ("udpin", "udpout") and isinstance(sock, socket.socket):
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RECEIVE_BUFFER)
    if signing_key is not None:
        conn.setup_signing(signing_key, sign_outgoing=True, allow_unsigned_callback=None)
    return conn


def bound_address(address: Address, conn: Any) -> Address:
    """``address`` with the port its listening link actually bound (``udpin``, ``tcpin``)."""
    sock = conn.listen if address.scheme == "tcpin" else getattr(conn, "port", None)
    if not address.listens or not isinstance(sock, socket.socket):
        return address
    return replace(address, port=sock.getsockname()[1])
