"""pymavlink, pinned: MAVLink 2 with the ``ardupilotmega`` dialect, links, signing, flight modes.

Importing this module sets ``MAVLINK20`` and selects the dialect before any connection exists, so
every link in the process speaks MAVLink 2 and knows ArduPilot's messages (``EKF_STATUS_REPORT``)
as well as the common set PX4 uses. Modes are named by what the rung needs (``guided``, ``hold``,
``land``, ``rtl``) and mapped per autopilot:

===========  ======================  ==========================================
name         ArduPilot Copter        PX4 (``custom_mode = main << 16 | sub << 24``)
===========  ======================  ==========================================
guided       GUIDED (4)              OFFBOARD (main 6)
hold         LOITER (5)              AUTO.LOITER (main 4, sub 3)
land         LAND (9)                AUTO.LAND (main 4, sub 6)
rtl          RTL (6)                 AUTO.RTL (main 4, sub 5)
===========  ======================  ==========================================

Parameters travel as a float field (``PARAM_VALUE.param_value``, ``PARAM_SET.param_value``) with
a ``param_type``. How an integer fills that field is the autopilot's choice, announced in
``AUTOPILOT_VERSION.capabilities``: ArduPilot casts it (``MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_
C_CAST``: 2 is 2.0), PX4 copies its bytes (``..._PARAM_ENCODE_BYTEWISE``: the int32 2 is the float
whose bytes are ``02 00 00 00``, 2.8e-45). :func:`param_encoding`, :func:`decode_param` and
:func:`encode_param` do both; the four bytes are read from and written to the wire as they are, so
no integer is changed by a float conversion on the way (a byte pattern that is a signalling NaN
would be).
"""

from __future__ import annotations

import hashlib
import math
import os
import socket
import struct
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

os.environ["MAVLINK20"] = "1"
os.environ["MAVLINK_DIALECT"] = "ardupilotmega"

from pymavlink import mavutil

from mfrl.mavlink.address import Address
from mfrl.mavlink.errors import MavlinkError

#: The dialect every link uses.
DIALECT = "ardupilotmega"
mavutil.set_dialect(DIALECT)
mavlink: Any = mavutil.mavlink
if mavlink.WIRE_PROTOCOL_VERSION != "2.0":  # pragma: no cover - guarded by the env above
    raise ImportError("pymavlink did not load MAVLink 2")

__all__ = [
    "ARDUPILOT",
    "DIALECT",
    "MASK_POSITION",
    "MASK_VELOCITY",
    "PX4",
    "Autopilot",
    "autopilot_for",
    "bound_address",
    "decode_param",
    "encode_param",
    "load_signing_key",
    "mavlink",
    "open_link",
    "param_encoding",
    "param_message",
]

#: SET_POSITION_TARGET_LOCAL_NED type masks: position only, velocity only (yaw ignored).
MASK_POSITION = 0x0DF8
MASK_VELOCITY = 0x0DC7
#: Result names of COMMAND_ACK.
RESULTS = {
    0: "ACCEPTED",
    1: "TEMPORARILY_REJECTED",
    2: "DENIED",
    3: "UNSUPPORTED",
    4: "FAILED",
    5: "IN_PROGRESS",
    6: "CANCELLED",
}


def command_name(command: int) -> str:
    """``MAV_CMD_...`` name of a command id."""
    entry = mavlink.enums["MAV_CMD"].get(command)
    return entry.name if entry is not None else f"command {command}"


@dataclass(frozen=True)
class Autopilot:
    """How one autopilot family encodes flight modes and takes off."""

    name: str
    autopilot_id: int  # HEARTBEAT.autopilot
    modes: dict[str, tuple[int, int]]  # name -> (main, sub); ArduPilot: (number, 0)
    takeoff_amsl: bool  # NAV_TAKEOFF param7 is above mean sea level (PX4), not relative
    guided_needs_stream: bool  # PX4 OFFBOARD: setpoints must stream before and during

    def custom_mode(self, name: str) -> int:
        main, sub = self.modes[name]
        return main | (sub << 8) if self.autopilot_id == 3 else (main << 16) | (sub << 24)

    def set_mode_params(self, name: str) -> tuple[float, float, float]:
        """``MAV_CMD_DO_SET_MODE`` params 1-3."""
        main, sub = self.modes[name]
        return float(mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float(main), float(sub)

    def mode_name(self, custom_mode: int) -> str:
        """Our name of a heartbeat's ``custom_mode`` (or the autopilot's number)."""
        for name in self.modes:
            if self.custom_mode(name) == custom_mode:
                return name
        if self.autopilot_id == 3:
            return f"mode {custom_mode}"
        return f"mode {(custom_mode >> 16) & 0xFF}.{(custom_mode >> 24) & 0xFF}"

    def is_mode(self, custom_mode: int, name: str) -> bool:
        if self.autopilot_id == 3:
            return custom_mode == self.custom_mode(name)
        main, sub = self.modes[name]
        got_main, got_sub = (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF
        return got_main == main and (sub == 0 or got_sub == sub)


ARDUPILOT = Autopilot(
    "ArduPilot",
    3,
    {
        "stabilize": (0, 0),
        "guided": (4, 0),
        "hold": (5, 0),
        "rtl": (6, 0),
        "land": (9, 0),
        "brake": (17, 0),
    },
    takeoff_amsl=False,
    guided_needs_stream=False,
)
PX4 = Autopilot(
    "PX4",
    12,
    {
        "posctl": (3, 0),
        "guided": (6, 0),
        "takeoff": (4, 2),
        "hold": (4, 3),
        "rtl": (4, 5),
        "land": (4, 6),
    },
    takeoff_amsl=True,
    guided_needs_stream=True,
)


def autopilot_for(autopilot_id: int) -> Autopilot | None:
    """The family of a heartbeat's ``autopilot`` field, or None if we cannot fly it."""
    return {3: ARDUPILOT, 12: PX4}.get(autopilot_id)


#: The two ways an autopilot puts an integer parameter into the float field.
BYTEWISE, C_CAST = "bytewise", "c-cast"
#: Integer ``MAV_PARAM_TYPE`` -> its little-endian struct format (the first bytes of the field).
INT_PARAM_FORMATS: dict[int, str] = {
    mavlink.MAV_PARAM_TYPE_UINT8: "<B",
    mavlink.MAV_PARAM_TYPE_INT8: "<b",
    mavlink.MAV_PARAM_TYPE_UINT16: "<H",
    mavlink.MAV_PARAM_TYPE_INT16: "<h",
    mavlink.MAV_PARAM_TYPE_UINT32: "<I",
    mavlink.MAV_PARAM_TYPE_INT32: "<i",
}


def param_encoding(autopilot: Autopilot | None, capabilities: int | None = None) -> str:
    """:data:`BYTEWISE` or :data:`C_CAST`: what ``AUTOPILOT_VERSION.capabilities`` announces, or
    without it the family's own (PX4 bytewise, ArduPilot and others C-cast)."""
    if capabilities is not None:
        if capabilities & mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE:
            return BYTEWISE
        if capabilities & mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST:
            return C_CAST
    return BYTEWISE if autopilot is PX4 else C_CAST


def value_bytes(m: Any) -> bytes:
    """The four bytes of a ``PARAM_VALUE`` or ``PARAM_SET``'s ``param_value`` as received (the
    first field of both payloads; MAVLink 2 drops trailing zero bytes)."""
    buf = bytes(m.get_msgbuf())
    if not buf:  # built here, never packed
        return struct.pack("<f", m.param_value)
    header = 10 if buf[0] == mavlink.PROTOCOL_MARKER_V2 else 6
    raw = buf[header : header + min(buf[1], 4)]
    return raw + bytes(4 - len(raw))


def decode_param(raw: bytes, param_type: int, encoding: str) -> float:
    """A parameter's value from the four bytes of its float field: an ``int`` for the integer
    types (INT8 ... UINT32), a float for REAL32 (and for the 64-bit types, which the float
    field cannot hold)."""
    value = struct.unpack("<f", raw)[0]
    fmt = INT_PARAM_FORMATS.get(param_type)
    if fmt is None:
        return value
    if encoding == BYTEWISE:
        return struct.unpack(fmt, raw[: struct.calcsize(fmt)])[0]
    return int(value) if math.isfinite(value) and value == int(value) else value


def encode_param(value: float, param_type: int, encoding: str) -> bytes:
    """The four bytes of the float field for ``value`` of ``param_type``; ``ValueError`` for a
    value that is not finite, and for an integer type given a fraction or a value out of its
    range."""
    if not math.isfinite(value):
        raise ValueError(f"{value!r} is not a finite number")
    fmt = INT_PARAM_FORMATS.get(param_type)
    if fmt is None:
        return struct.pack("<f", float(value))
    if value != int(value):
        raise ValueError(f"{value!r} is not an integer")
    try:
        packed = struct.pack(fmt, int(value))
    except struct.error:
        name = mavlink.enums["MAV_PARAM_TYPE"][param_type].name.removeprefix("MAV_PARAM_TYPE_")
        raise ValueError(f"{int(value)} is out of the range of {name}") from None
    if encoding == BYTEWISE:
        return packed + bytes(4 - len(packed))
    return struct.pack("<f", float(int(value)))


def param_message(msg: Any, raw: bytes) -> Any:
    """``msg`` (a ``PARAM_VALUE`` or ``PARAM_SET`` built by pymavlink) sending ``raw`` as its
    ``param_value`` bytes exactly (pymavlink would pack a float, which can change them)."""
    pack = msg._pack  # the payload packer every message's pack() ends in

    def exact(mav: Any, crc_extra: int, payload: bytes, force_mavlink1: bool = False) -> bytes:
        return pack(mav, crc_extra, raw + payload[4:], force_mavlink1=force_mavlink1)

    msg._pack = exact
    msg.param_value = struct.unpack("<f", raw)[0]
    return msg


def load_signing_key(path: str | Path) -> bytes:
    """A 32-byte MAVLink 2 signing key: a file holding 64 hex digits, or a passphrase (hashed
    with SHA-256, as MAVProxy's ``signing setup`` does)."""
    try:
        text = Path(path).read_text().strip()
    except OSError as e:
        raise MavlinkError(f"cannot read the signing key file {path}: {e.strerror}") from None
    if not text:
        raise MavlinkError(f"the signing key file {path} is empty")
    if len(text) == 64:
        try:
            return bytes.fromhex(text)
        except ValueError:
            pass
    return hashlib.sha256(text.encode()).digest()


#: Bytes the kernel may hold received and unread on a link's socket. Small, so that a reader
#: slower than its peer (a SITL speed-up on a loaded machine) gets each answer after a bounded
#: backlog of telemetry: over TCP the sender then waits (``mfrl sitl`` slows its clock), over
#: UDP the excess is lost. A real vehicle's ~100 messages a second take seconds to fill it.
RECEIVE_BUFFER = 16 * 1024


class _Tcp(mavutil.mavtcp):
    """pymavlink's TCP client: connect attempts bounded by a deadline (a peer that is starting
    up is retried until then), EOF reported in ``closed_by_peer`` instead of printed."""

    def __init__(self, device: str, connect_timeout: float, **kwargs: Any):
        self.deadline = time.monotonic() + connect_timeout
        self.closed_by_peer = False
        super().__init__(device, **kwargs)

    def do_connect(self) -> None:
        while True:
            left = self.deadline - time.monotonic()
            sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RECEIVE_BUFFER)
            sock.settimeout(max(0.1, min(left, 2.0)))
            try:
                sock.connect(self.destination_addr)
                self.port = sock
                break
            except ConnectionRefusedError:
                sock.close()
                if left <= 0:
                    raise
                time.sleep(min(0.2, left))
            except BaseException:
                sock.close()
                raise
        self.port.setblocking(False)
        self.port.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)

    def handle_eof(self) -> None:
        self.closed_by_peer = True

    def handle_disconnect(self) -> None:
        self.closed_by_peer = True


#: Bytes the kernel may hold for a client of a TCP server before :attr:`_TcpIn.backlog` grows
#: (small, as :data:`RECEIVE_BUFFER`: what a slow reader has not read stays little).
SEND_BUFFER = 8 * 1024
#: A client's backlog beyond which further packets are dropped, bytes (a saturated link).
MAX_BACKLOG = 64 * 1024


class _TcpIn(mavutil.mavtcpin):
    """pymavlink's TCP server, one client at a time.

    * Each client starts with a fresh parser, so bytes a previous client left half-parsed
      (garbage, a cut packet) cannot swallow the new client's first packets, and a client that
      closes its end frees the server for the next at once (pymavlink waits for a failed write).
      ``clients`` counts the clients accepted.
    * Packets go out whole and in order: what the kernel does not take waits in
      :attr:`backlog` (pymavlink drops the rest of a packet the kernel took in part).
      ``dropped`` counts packets dropped beyond :data:`MAX_BACKLOG`.
    """

    def __init__(self, device: str, **kwargs: Any):
        super().__init__(device, **kwargs)
        self.clients = 0
        self.dropped = 0
        self._pending = bytearray()

    def reset_parser(self) -> None:
        mav = self.mav
        mav.buf = bytearray()
        mav.buf_index = 0
        mav.expected_length = mavlink.HEADER_LEN_V1 + 2
        mav.have_prefix_error = False

    def _drop_client(self) -> None:
        if self.port is not None:
            self.port.close()
        self.port = None
        self.fd = self.listen.fileno()
        self._pending.clear()
        self.reset_parser()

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
            self.reset_parser()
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
    try:
        if address.scheme == "tcp":
            conn = _Tcp(
                f"{address.host}:{address.port}",
                connect_timeout,
                source_system=source_system,
                source_component=source_component,
            )
        elif address.scheme == "tcpin":
            conn = _TcpIn(
                f"{address.host}:{address.port}",
                source_system=source_system,
                source_component=source_component,
            )
        elif address.is_serial:
            conn = mavutil.mavlink_connection(
                address.device,
                baud=address.baud,
                source_system=source_system,
                source_component=source_component,
            )
        else:
            conn = mavutil.mavlink_connection(
                address.pymavlink(),
                source_system=source_system,
                source_component=source_component,
            )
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
