"""Is the autopilot ready to arm and fly? Waiting for it, with progress, from a cold boot.

A booting autopilot sends heartbeats long before it can fly: ArduPilot Copter SITL calibrates its
barometer and waits for a GPS origin before its EKF has a position (and sends no
``LOCAL_POSITION_NED`` until then); PX4 accepts arming and a take-off seconds after boot, and then
does not climb while its estimator is still converging. :func:`readiness` reads what each says
about itself:

* **PX4:** ``HEARTBEAT.system_status`` (``BOOT``, ``CALIBRATING`` and ``UNINIT`` are not ready),
  ``SYS_STATUS`` (the pre-arm check health bit, which PX4 sets in ``health`` only, and each
  present and enabled sensor's health), ``ESTIMATOR_STATUS`` flags (attitude, velocity, position,
  altitude; no GPS glitch, no accelerometer error; its constant-position flag is set whenever
  the vehicle is at rest, so it does not count);
* **ArduPilot:** ``EKF_STATUS_REPORT`` flags (the same, and not uninitialised), the ``SYS_STATUS``
  pre-arm bit and its latest ``PreArm:`` ``STATUSTEXT`` (sent every 30 s while a check fails).

Both also need a ``LOCAL_POSITION_NED``. :func:`wait_until` waits for a test with a progress line
every :data:`PROGRESS_EVERY` wall seconds; :func:`wait_ready` raises
:class:`~mfrl.mavlink.errors.LinkTimeoutError` with one line naming what is not ready.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

from mfrl.mavlink.errors import LinkTimeoutError
from mfrl.mavlink.protocol import mavlink

__all__ = ["PROGRESS_EVERY", "Readiness", "readiness", "wait_ready", "wait_until"]

#: Wall seconds between progress lines while waiting.
PROGRESS_EVERY = 5.0
#: Estimator flags (``ESTIMATOR_STATUS_FLAGS`` = ArduPilot's ``EKF_STATUS_FLAGS`` bits 0-9) a
#: flight needs, with what to call each when missing.
NEEDED_FLAGS = {
    mavlink.ESTIMATOR_ATTITUDE: "attitude",
    mavlink.ESTIMATOR_VELOCITY_HORIZ: "horizontal velocity",
    mavlink.ESTIMATOR_VELOCITY_VERT: "vertical velocity",
    mavlink.ESTIMATOR_POS_HORIZ_REL: "horizontal position",
    mavlink.ESTIMATOR_POS_HORIZ_ABS: "absolute horizontal position",
    mavlink.ESTIMATOR_POS_VERT_ABS: "altitude",
}
CONST_POS_MODE = mavlink.ESTIMATOR_CONST_POS_MODE
#: What each estimator report's flags say is wrong (the bits above 9 differ), and what to call
#: the estimator.
BAD_FLAGS = {
    "ESTIMATOR_STATUS": {
        mavlink.ESTIMATOR_GPS_GLITCH: "GPS glitch",
        mavlink.ESTIMATOR_ACCEL_ERROR: "accelerometer error",
    },
    "EKF_STATUS_REPORT": {
        mavlink.EKF_UNINITIALIZED: "EKF not initialised",
        mavlink.EKF_GPS_GLITCHING: "GPS glitching",
    },
}
ESTIMATOR_NAMES = {"ESTIMATOR_STATUS": "estimator", "EKF_STATUS_REPORT": "EKF"}
#: HEARTBEAT.system_status values of an autopilot still starting.
BOOTING = {
    mavlink.MAV_STATE_UNINIT: "UNINIT",
    mavlink.MAV_STATE_BOOT: "BOOT",
    mavlink.MAV_STATE_CALIBRATING: "CALIBRATING",
}
PREARM_PREFIXES = ("PreArm:", "Preflight Fail", "Arming denied", "Preflight")


@dataclass(frozen=True)
class Readiness:
    """Whether the vehicle can arm and fly now, and if not, why (short phrases)."""

    ready: bool
    reasons: tuple[str, ...]

    def __str__(self) -> str:
        return "ready" if self.ready else "; ".join(self.reasons)


def _estimator(flags: int, bad: dict[int, str], name: str, at_rest_const: bool) -> list[str]:
    out = []
    missing = [what for bit, what in NEEDED_FLAGS.items() if not flags & bit]
    if missing:
        out.append(f"{name} without {', '.join(missing)}")
    if flags & CONST_POS_MODE and not at_rest_const:
        out.append(f"{name} in constant-position mode (no position aiding yet)")
    out += [f"{name}: {what}" for bit, what in bad.items() if flags & bit]
    return out


def _sensors(st) -> list[str]:
    """Present and enabled sensors that are not healthy (pre-arm bit excluded)."""
    prearm = mavlink.MAV_SYS_STATUS_PREARM_CHECK
    bad = st.onboard_control_sensors_present & st.onboard_control_sensors_enabled
    bad &= ~st.onboard_control_sensors_health & ~prearm
    names = []
    enum = mavlink.enums.get("MAV_SYS_STATUS_SENSOR", {})
    for bit in range(32):
        if bad & (1 << bit):
            entry = enum.get(1 << bit)
            name = entry.name.removeprefix("MAV_SYS_STATUS_") if entry else f"bit {bit}"
            names.append(name.lower())
    return names


def readiness(client, since: float = 0.0) -> Readiness:
    """What the vehicle's latest messages say (``since``: wall time from which its pre-arm
    STATUSTEXTs count)."""
    hb, ap = client.heartbeat, client.autopilot
    if hb is None or ap is None:
        return Readiness(False, ("no heartbeat",))
    reasons: list[str] = []
    if hb.system_status in BOOTING:
        reasons.append(f"system status {BOOTING[hb.system_status]}")
    if client.local_position() is None:
        reasons.append("no LOCAL_POSITION_NED yet")
    report = ap.estimator_message
    est = client.messages.get(report)
    if est is not None:
        # PX4 also sets CONST_POS_MODE whenever the vehicle is at rest (ekf_helper.cpp)
        at_rest = not ap.needs_estimator_report
        reasons += _estimator(int(est.flags), BAD_FLAGS[report], ESTIMATOR_NAMES[report], at_rest)
    elif ap.needs_estimator_report:
        reasons.append(f"no {report} yet")
    st = client.messages.get("SYS_STATUS")
    if st is not None:
        prearm = mavlink.MAV_SYS_STATUS_PREARM_CHECK
        # PX4 reports the pre-arm bit in health only (not in present)
        reported = st.onboard_control_sensors_present | st.onboard_control_sensors_enabled
        reported &= prearm
        if (
            reported or ap.prearm_in_health_only
        ) and not st.onboard_control_sensors_health & prearm:
            sensors = _sensors(st)
            said = [
                text
                for t, _, text in list(client.statustexts)
                if t >= since and text.startswith(PREARM_PREFIXES)
            ]
            what = "pre-arm checks failing"
            if said:
                what += f' ("{said[-1]}")'
            if sensors:
                what += f", unhealthy: {', '.join(sensors)}"
            reasons.append(what)
    elif ap.prearm_in_health_only:
        reasons.append("no SYS_STATUS yet")
    return Readiness(not reasons, tuple(reasons))


def wait_until(
    client,
    test: Callable[[], bool],
    timeout: float,
    what: str,
    describe: Callable[[], str],
    echo: Callable[[str], None],
    *,
    check_link: bool = True,
) -> bool:
    """Wait (wall s) until ``test()``, printing ``waiting for WHAT (N s of T): DESCRIBE`` every
    :data:`PROGRESS_EVERY` s; False on timeout."""
    start = time.monotonic()
    while True:
        left = start + timeout - time.monotonic()
        if client.wait(test, max(0.0, min(left, PROGRESS_EVERY)), check_link=check_link):
            return True
        if left <= PROGRESS_EVERY:
            return False
        echo(f"waiting for {what} ({time.monotonic() - start:.0f} s of {timeout:g}): {describe()}")


def wait_ready(client, timeout: float, echo: Callable[[str], None]) -> Readiness:
    """Wait until the vehicle is ready to arm (:func:`readiness`); raise
    :class:`~mfrl.mavlink.errors.LinkTimeoutError` with what is not ready."""
    since = time.monotonic() - 60.0
    name = client.autopilot.name if client.autopilot else "the vehicle"
    state: list[Readiness] = []

    def ready() -> bool:
        state[:] = [readiness(client, since)]
        return state[0].ready

    if not wait_until(
        client, ready, timeout, f"{name} to be ready to arm", lambda: str(state[0]), echo
    ):
        raise LinkTimeoutError(
            f"{client.peer} not ready to arm after {timeout:g} s: {state[0]}; wait for the "
            "autopilot (GPS, estimator, pre-arm checks) or raise ready_timeout"
        )
    return state[0]
