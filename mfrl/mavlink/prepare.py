"""Getting a link ready to fly on: heartbeat, message rates, a valid position estimate.

:func:`prepare` waits for a booting autopilot with a progress line every few seconds and asks
for the telemetry the rung reads (:data:`RATES`, and the autopilot's own:
:attr:`~mfrl.mavlink.autopilots.Autopilot.extra_rates`); :func:`home_amsl` is the take-off
point's altitude above mean sea level, for PX4's take-off.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable

from mfrl.mavlink.client import VehicleClient
from mfrl.mavlink.errors import (
    CommandRefusedError,
    CommandTimeoutError,
    LinkTimeoutError,
    VehicleError,
)
from mfrl.mavlink.protocol import mavlink
from mfrl.mavlink.readiness import readiness, wait_until

__all__ = ["RATES", "home_amsl", "prepare"]

log = logging.getLogger("mfrl.mavlink")

#: Message rates the rung asks for (Hz, vehicle time).
RATES = {
    "LOCAL_POSITION_NED": 10.0,
    "ATTITUDE": 10.0,
    "DISTANCE_SENSOR": 10.0,
    "SYS_STATUS": 1.0,
    "EXTENDED_SYS_STATE": 2.0,
    "GLOBAL_POSITION_INT": 2.0,
}


def prepare(
    client: VehicleClient,
    timeout: float,
    ready_timeout: float | None = None,
    echo: Callable[[str], None] | None = None,
) -> None:
    """Heartbeat (``timeout`` s), message rates, a valid position estimate (``ready_timeout`` s,
    default ``timeout``): the link is ready to fly on. A booting autopilot is waited for, with a
    progress line every few seconds through ``echo``."""
    say = echo or client.opt.echo
    ready_timeout = timeout if ready_timeout is None else ready_timeout
    heard = wait_until(
        client,
        lambda: client.heartbeat is not None,
        timeout,
        f"a heartbeat from {client.address}",
        lambda: "nothing heard yet (is the autopilot booting?)",
        say,
        check_link=False,
    )
    if not heard:
        hint = "sending to this port" if client.address.listens else "running there"
        raise LinkTimeoutError(
            f"no MAVLink heartbeat from {client.address} within {timeout:g} s; is the vehicle "
            f"(or mfrl sitl) {hint}? (connect_timeout)"
        )
    client.wait_heartbeat(timeout)  # at once; raises if the autopilot cannot be flown
    rates = dict(RATES)
    if client.autopilot is not None:
        rates.update(client.autopilot.extra_rates)
    for name, hz in rates.items():
        msg_id = getattr(mavlink, f"MAVLINK_MSG_ID_{name}")
        try:
            client.set_message_interval(msg_id, hz)
        except (CommandRefusedError, CommandTimeoutError) as e:
            log.warning("%s", e)
    since = time.monotonic()
    if not wait_until(
        client,
        lambda: client.local_position() is not None and _position_ok(client),
        ready_timeout,
        "a position estimate",
        lambda: str(readiness(client, since)),
        say,
    ):
        raise LinkTimeoutError(
            f"{client.peer} sent no valid local position estimate within {ready_timeout:g} s "
            f"({readiness(client, since)}); wait for the EKF / GPS lock, or check the position "
            "source (ready_timeout)"
        )


def _position_ok(client: VehicleClient) -> bool:
    ekf = client.messages.get("EKF_STATUS_REPORT")
    if ekf is None:
        return client.autopilot is not None and not client.autopilot.needs_estimator_report
    need = mavlink.EKF_POS_HORIZ_ABS | mavlink.EKF_VELOCITY_HORIZ
    return (ekf.flags & need) == need


def home_amsl(client: VehicleClient) -> float:
    """The take-off point's altitude above mean sea level (m), for PX4's NAV_TAKEOFF: where the
    vehicle stands now (``GLOBAL_POSITION_INT``), else ``HOME_POSITION``. PX4's home can lie a
    metre off the ground it stands on after a flight (its altitude estimate drifts), and a
    take-off below the current altitude does not climb ("Already higher than takeoff
    altitude")."""
    gp = client.messages.get("GLOBAL_POSITION_INT")
    if gp is not None:
        return gp.alt / 1000.0
    home = client.request_message(mavlink.MAVLINK_MSG_ID_HOME_POSITION, "HOME_POSITION")
    if home is not None:
        return home.altitude / 1000.0
    raise VehicleError(f"{client.peer} reports no altitude (GLOBAL_POSITION_INT) for the take-off")
