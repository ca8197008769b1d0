"""pymavlink, pinned: MAVLink 2 with the ``ardupilotmega`` dialect, and the tables we take from it.

Importing this module sets ``MAVLINK20`` and selects the dialect before any connection exists, so
every link in the process speaks MAVLink 2 and knows ArduPilot's messages (``EKF_STATUS_REPORT``)
as well as the common set PX4 uses. Names of results, commands, parameter types and sensors
come from the dialect's enums, the setpoint type masks from ``POSITION_TARGET_TYPEMASK``; the
flight modes from pymavlink's mode tables (:mod:`mfrl.mavlink.autopilots`).

The rest of the protocol side: :mod:`~mfrl.mavlink.links` (connections),
:mod:`~mfrl.mavlink.params` (parameter encodings), :mod:`~mfrl.mavlink.autopilots` (ArduPilot
and PX4).
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path
from typing import Any

os.environ["MAVLINK20"] = "1"
os.environ["MAVLINK_DIALECT"] = "ardupilotmega"

from pymavlink import mavutil

from mfrl.mavlink.errors import MavlinkError

#: The dialect every link uses.
DIALECT = "ardupilotmega"
mavutil.set_dialect(DIALECT)
mavlink: Any = mavutil.mavlink
if mavlink.WIRE_PROTOCOL_VERSION != "2.0":  # pragma: no cover - guarded by the env above
    raise ImportError("pymavlink did not load MAVLink 2")

__all__ = [
    "DIALECT",
    "MASK_POSITION",
    "MASK_VELOCITY",
    "command_name",
    "enum_name",
    "load_signing_key",
    "mavlink",
    "result_name",
]

_IGNORE_ACCEL = (
    mavlink.POSITION_TARGET_TYPEMASK_AX_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_AY_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_AZ_IGNORE
)
_IGNORE_YAW = (
    mavlink.POSITION_TARGET_TYPEMASK_YAW_IGNORE | mavlink.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE
)
#: ``POSITION_TARGET_TYPEMASK`` bits of the position and of the velocity.
IGNORE_POSITION = (
    mavlink.POSITION_TARGET_TYPEMASK_X_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_Y_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_Z_IGNORE
)
IGNORE_VELOCITY = (
    mavlink.POSITION_TARGET_TYPEMASK_VX_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_VY_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_VZ_IGNORE
)
#: SET_POSITION_TARGET_LOCAL_NED type masks: position only (0x0DF8), velocity only (0x0DC7),
#: yaw and yaw rate ignored.
MASK_POSITION = IGNORE_VELOCITY | _IGNORE_ACCEL | _IGNORE_YAW
MASK_VELOCITY = IGNORE_POSITION | _IGNORE_ACCEL | _IGNORE_YAW


def enum_name(enum: str, value: int, prefix: str | None = None) -> str:
    """The name of ``value`` in the dialect's ``enum`` without ``prefix`` (default:
    ``ENUM_``), or the number if the enum has no such entry."""
    entry = mavlink.enums.get(enum, {}).get(value)
    if entry is None:
        return str(value)
    return entry.name.removeprefix(f"{enum}_" if prefix is None else prefix)


def result_name(result: int) -> str:
    """``COMMAND_ACK.result`` by name (``ACCEPTED``, ``DENIED``, ...)."""
    return enum_name("MAV_RESULT", result)


def command_name(command: int) -> str:
    """``MAV_CMD_...`` name of a command id."""
    entry = mavlink.enums["MAV_CMD"].get(command)
    return entry.name if entry is not None else f"command {command}"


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
