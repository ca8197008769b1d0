"""The link-loss failsafes ``mfrl fly`` recommends per autopilot, and setting them with consent.

When the learner dies (``kill -9``, a flat companion battery) or the radio drops, only the
autopilot can act. The recommended settings make it land on its own:

* **ArduPilot Copter:** ``FS_GCS_ENABLE = 5`` (land when our heartbeat stops), after
  ``FS_GCS_TIMEOUT = 5`` s, counting heartbeats from ``SYSID_MYGCS`` = our system id. Off by
  default: without it the vehicle holds its last GUIDED target.
* **PX4:** ``COM_OBL_RC_ACT = 4`` (land when the offboard setpoint stream stops, after
  ``COM_OF_LOSS_T = 1`` s) and ``NAV_DLL_ACT = 3`` (land when the data link is lost, after
  ``COM_DL_LOSS_T = 5`` s). PX4's defaults already leave OFFBOARD on a lost stream, but to
  position mode, which falls back to a failsafe of its own without RC.

:func:`set_failsafes` writes them (``mfrl fly --set-failsafes``) and reads each back.
"""

from __future__ import annotations

from dataclasses import dataclass

from mfrl.errors import MfrlError
from mfrl.mavlink.autopilots import ARDUPILOT, PX4, Autopilot

__all__ = ["ALIASES", "Recommendation", "param_name", "recommended", "set_failsafes"]

#: Names a parameter has in other autopilot versions (ArduPilot 4.7 renamed SYSID_MYGCS).
ALIASES = {"SYSID_MYGCS": ("MAV_GCS_SYSID",)}


@dataclass(frozen=True)
class Recommendation:
    name: str
    value: float
    why: str


def _recommendations(gcs_system_id: int) -> dict[int, list[Recommendation]]:
    return {
        ARDUPILOT.autopilot_id: [
            Recommendation("FS_GCS_ENABLE", 5, "land when the ground station's heartbeat stops"),
            Recommendation("FS_GCS_TIMEOUT", 5, "after 5 s without it"),
            Recommendation("SYSID_MYGCS", gcs_system_id, "our heartbeats are the ones counted"),
        ],
        PX4.autopilot_id: [
            Recommendation("COM_OBL_RC_ACT", 4, "land when the offboard setpoints stop"),
            Recommendation("COM_OF_LOSS_T", 1.0, "after 1 s without them"),
            Recommendation("NAV_DLL_ACT", 3, "land when the data link is lost"),
            Recommendation("COM_DL_LOSS_T", 5, "after 5 s without it"),
        ],
    }


def recommended(autopilot: Autopilot | None, gcs_system_id: int = 255) -> list[Recommendation]:
    """The link-loss parameters ``mfrl fly`` recommends for ``autopilot`` (ArduPilot or PX4)."""
    recs = _recommendations(gcs_system_id).get(autopilot.autopilot_id if autopilot else -1)
    if recs is None:
        name = autopilot.name if autopilot else "unknown"
        raise MfrlError(f"no failsafe recommendation for autopilot {name!r}")
    return recs


def param_name(client, name: str) -> str:
    """``name``, or the alias the vehicle reports instead (``name`` if it reports neither)."""
    for candidate in (name, *ALIASES.get(name, ())):
        if client.get_param(candidate) is not None:
            return candidate
    return name


def set_failsafes(client, gcs_system_id: int = 255) -> list[str]:
    """Set the recommended link-loss parameters on the connected vehicle and read each back;
    one line per parameter. Raises :class:`~mfrl.errors.MfrlError` if one does not stick."""
    ap = client.autopilot
    if ap is None:
        raise MfrlError(f"no flyable autopilot at {client.address}")
    setter = getattr(client, "set_param", None)
    if setter is None:  # pragma: no cover - a client without typed parameter writes
        raise MfrlError("this mfrl cannot set parameters")
    lines = []
    for rec in recommended(ap, gcs_system_id):
        name = param_name(client, rec.name)
        before = client.get_param(name)
        setter(name, rec.value)
        after = client.get_param(name)
        if after is None or float(after) != float(rec.value):
            raise MfrlError(f"{client.peer}: {name} reads back {after} after setting {rec.value:g}")
        was = "?" if before is None else f"{float(before):g}"
        lines.append(f"set {name} = {float(after):g} (was {was}): {rec.why}")
    return lines
