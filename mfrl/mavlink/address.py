"""MAVLink connection strings, checked without opening anything (no pymavlink import here).

The forms users know from MAVProxy, QGroundControl and the autopilots' SITLs:

* ``udpin:HOST:PORT``: listen on a UDP port (a GCS; the vehicle sends to it);
* ``udpout:HOST:PORT``: send to a UDP port (PX4 SITL's side, or a GCS that knows the vehicle);
* ``tcp:HOST:PORT``: connect to a TCP server (ArduPilot SITL listens on 5760);
* ``tcpin:HOST:PORT``: listen for one TCP client (``mfrl sitl``'s ArduPilot-style side);
* ``DEVICE,BAUD`` or ``DEVICE``: a serial port (``/dev/ttyUSB0,57600``; default 57600 baud).
"""

from __future__ import annotations

import ipaddress
import socket
from dataclasses import dataclass

__all__ = ["DEFAULT_BAUD", "SCHEMES", "Address", "parse_address"]

#: Network schemes pymavlink understands that this project accepts.
SCHEMES = ("udpin", "udpout", "tcp", "tcpin")
#: Baud rate of a serial device given without one (SiK telemetry radios).
DEFAULT_BAUD = 57600


@dataclass(frozen=True)
class Address:
    """A parsed connection string."""

    scheme: str  # one of SCHEMES, or "serial"
    host: str = ""  # network schemes
    port: int = 0  # network schemes
    device: str = ""  # serial
    baud: int = 0  # serial

    @property
    def is_serial(self) -> bool:
        return self.scheme == "serial"

    @property
    def listens(self) -> bool:
        """True when this side waits for the peer to reach it (``udpin``, ``tcpin``)."""
        return self.scheme in ("udpin", "tcpin")

    def pymavlink(self) -> str:
        """The device string for ``pymavlink.mavutil.mavlink_connection``."""
        if self.is_serial:
            return self.device
        return f"{self.scheme}:{self.host}:{self.port}"

    def __str__(self) -> str:
        if self.is_serial:
            return f"{self.device},{self.baud}"
        return f"{self.scheme}:{self.host}:{self.port}"

    def is_loopback(self) -> bool:
        """Whether the peer is on this machine: a loopback host (``udpin`` and ``tcpin`` are
        loopback only when bound to a loopback address; a wildcard bind hears the network)."""
        if self.is_serial:
            return False
        try:
            infos = socket.getaddrinfo(self.host, None)
        except (socket.gaierror, UnicodeError):
            return False
        addrs = {info[4][0] for info in infos}
        return bool(addrs) and all(ipaddress.ip_address(a).is_loopback for a in addrs)


def parse_address(text: str, *, any_port: bool = False) -> Address:
    """Parse a connection string; ``ValueError`` says what is wrong and what is allowed.
    ``any_port``: a listening address (``udpin``, ``tcpin``) may give port 0, a free port."""
    text = text.strip()
    allowed = (
        "use udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT, tcpin:HOST:PORT "
        "or a serial device such as /dev/ttyUSB0,57600"
    )
    if not text:
        raise ValueError(f"empty connection string; {allowed}")
    scheme, sep, rest = text.partition(":")
    if sep and scheme in SCHEMES:
        host, sep, port_text = rest.rpartition(":")
        if not sep or not host:
            raise ValueError(f"{text!r} needs HOST:PORT after {scheme}:; {allowed}")
        try:
            port = int(port_text)
        except ValueError:
            raise ValueError(f"{text!r}: port {port_text!r} is not a number") from None
        if port == 0 and any_port and scheme in ("udpin", "tcpin"):
            return Address(scheme, host=host, port=0)
        if not 0 < port < 65536:
            raise ValueError(f"{text!r}: port {port} is not in 1..65535")
        return Address(scheme, host=host, port=port)
    if sep and (scheme in ("udp", "udpbcast", "mcast", "ws", "wss", "wsserver", "uds", "unix")):
        raise ValueError(f"{text!r}: scheme {scheme!r} is not supported; {allowed}")
    if sep and ("," not in text) and not text.startswith("/") and len(scheme) > 1:
        raise ValueError(f"{text!r}: unknown scheme {scheme!r}; {allowed}")
    device, _, baud_text = text.partition(",")
    if not device:
        raise ValueError(f"{text!r}: no serial device; {allowed}")
    baud = DEFAULT_BAUD
    if baud_text:
        try:
            baud = int(baud_text)
        except ValueError:
            raise ValueError(f"{text!r}: baud rate {baud_text!r} is not a number") from None
        if baud <= 0:
            raise ValueError(f"{text!r}: baud rate must be > 0")
    return Address("serial", device=device, baud=baud)
