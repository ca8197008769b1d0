"""The ground side of the link: one vehicle, one I/O thread, commands with checked acknowledgements.

:class:`VehicleClient` owns a pymavlink connection. Its I/O thread reads everything the vehicle
sends into the telemetry cache (:mod:`~mfrl.mavlink.telemetry`), sends our GCS heartbeat at 1 Hz
and, while a stream is on, the current position setpoint at ``setpoint_rate`` Hz
(:mod:`~mfrl.mavlink.offboard`), both periods in vehicle time (see :mod:`mfrl.mavlink.clock`),
and watches the link (:mod:`~mfrl.mavlink.linkloss`). The main thread waits on the cache
(:meth:`VehicleClient.wait`) and sends commands (:mod:`~mfrl.mavlink.commands`), parameter
changes (:mod:`~mfrl.mavlink.parameters`) and flight actions (:mod:`~mfrl.mavlink.actions`).
The client is those parts, one job each, over one connection and one lock, in the manner of
MAVSDK's plugins (telemetry, action, offboard, param) on one system. Waits on the main thread
raise :class:`~mfrl.mavlink.errors.LinkLostError` when the link is lost.

A TCP peer that closes the connection (an autopilot restarting) is connected to again, one
attempt per half second.

Clients are shared by connection string (:func:`shared_client`), so the learning rung and the
evaluation rung of one run fly the same vehicle over one link. When the process exits with
clients open (an exception, Ctrl-C, SIGTERM), each lands its vehicle if it flew it.
"""

from __future__ import annotations

import atexit
import contextlib
import logging
import math
import signal
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from mfrl.mavlink.actions import STATE_SHOWN_WITHIN, Actions
from mfrl.mavlink.address import Address, parse_address
from mfrl.mavlink.autopilots import AUTOPILOTS
from mfrl.mavlink.commands import IN_PROGRESS_WAITS, Commands
from mfrl.mavlink.errors import LinkLostError, LinkTimeoutError, VehicleError
from mfrl.mavlink.linkloss import LinkLossFailsafe
from mfrl.mavlink.links import bound_address, open_link
from mfrl.mavlink.offboard import Offboard
from mfrl.mavlink.parameters import Parameters
from mfrl.mavlink.protocol import load_signing_key, mavlink
from mfrl.mavlink.telemetry import IN_AIR, LANDING, ON_GROUND, TAKEOFF, Range, Telemetry

__all__ = [
    "IN_AIR",
    "IN_PROGRESS_WAITS",
    "LANDING",
    "ON_GROUND",
    "STATE_SHOWN_WITHIN",
    "TAKEOFF",
    "ClientOptions",
    "Range",
    "VehicleClient",
    "client_options",
    "release",
    "shared_client",
]

log = logging.getLogger("mfrl.mavlink")

#: Our component id (MAV_COMP_ID_MISSIONPLANNER, as QGroundControl and Mission Planner use).
GCS_COMPONENT = mavlink.MAV_COMP_ID_MISSIONPLANNER


@dataclass
class ClientOptions:
    """How to talk to the vehicle (the ``RungConfig`` mavlink keys, resolved)."""

    gcs_system: int = 255
    gcs_component: int = GCS_COMPONENT
    target_system: int = 0  # 0: the first vehicle heard
    signing_key: bytes | None = None
    link_loss_timeout: float = 3.0  # wall s without a vehicle heartbeat
    link_loss_action: str = "land"  # or "hold"
    command_timeout: float = 1.0  # wall s per attempt
    command_retries: int = 5
    setpoint_rate: float = 10.0  # Hz, vehicle time
    heartbeat_rate: float = 1.0  # Hz, vehicle time
    connect_timeout: float = 15.0  # wall s for the first heartbeat
    allow_arming: bool = False
    dry_run: bool = False
    echo: Callable[[str], None] = field(default=lambda s: log.warning("%s", s))


def client_options(s: Any, echo: Callable[[str], None] | None = None) -> ClientOptions:
    """Client options from resolved :class:`~mfrl.mavlink.settings.FlightSettings`."""
    key = load_signing_key(s.signing_key_file) if s.signing_key_file else None
    opts = ClientOptions(
        gcs_system=s.gcs_system_id,
        target_system=s.vehicle_system_id,
        signing_key=key,
        link_loss_timeout=s.link_loss_timeout,
        link_loss_action=s.link_loss_action,
        command_timeout=s.command_timeout,
        command_retries=s.command_retries,
        setpoint_rate=s.setpoint_rate,
        connect_timeout=s.connect_timeout,
        allow_arming=s.allow_arming and not s.dry_run,
        dry_run=s.dry_run,
    )
    if echo is not None:
        opts.echo = echo
    return opts


class VehicleClient(LinkLossFailsafe, Commands, Parameters, Actions, Offboard, Telemetry):
    """One vehicle over one link; see the module docstring."""

    def __init__(self, address: Address | str, options: ClientOptions | None = None):
        self.address = parse_address(address) if isinstance(address, str) else address
        self.opt = options or ClientOptions()
        self.conn = open_link(
            self.address,
            source_system=self.opt.gcs_system,
            source_component=self.opt.gcs_component,
            signing_key=self.opt.signing_key,
            connect_timeout=self.opt.connect_timeout,
        )
        self.address = bound_address(self.address, self.conn)  # a port 0 made definite
        self._send_lock = threading.Lock()
        self._stop = threading.Event()
        self._init_telemetry(self.opt.target_system, self.opt.gcs_system)
        self._init_linkloss()
        self._init_commands()
        self._init_actions()
        self._init_offboard()
        self.closed = False
        self._noted: set[str] = set()
        self.users = 0
        self._thread = threading.Thread(
            target=self._run, name=f"mavlink {self.address}", daemon=True
        )
        self._thread.start()
        _OPEN.add(self)

    # --- identity ----------------------------------------------------------------------------
    @property
    def peer(self) -> str:
        who = f"vehicle {self.system}" if self.system else "the vehicle"
        return f"{who} at {self.address}"

    def __repr__(self) -> str:
        return f"VehicleClient({self.peer})"

    def note_once(self, key: str) -> bool:
        """True the first time ``key`` is noted on this link (say a thing once per link)."""
        if key in self._noted:
            return False
        self._noted.add(key)
        return True

    # --- I/O thread --------------------------------------------------------------------------
    def _run(self) -> None:
        last_hb = last_sp = -math.inf  # periods follow the vehicle clock's current rate
        while not self._stop.is_set():
            now = time.monotonic()
            rate = self.clock.rate
            next_hb = last_hb + 1.0 / (self.opt.heartbeat_rate * rate)
            next_sp = last_sp + 1.0 / (self.opt.setpoint_rate * rate)
            deadline = min(next_hb, next_sp if self._streaming else next_hb, now + 0.02)
            drained = False  # everything received so far has been handled
            try:
                self.conn.select(max(0.0, deadline - now))
                got = 0
                while True:  # drain, but never past the next send
                    m = self.conn.recv_msg()
                    if m is None:
                        drained = True
                        break
                    self._handle(m)
                    got += 1
                    if got % 8 == 0 and time.monotonic() >= deadline:
                        break
                if got:
                    with self._cond:
                        self._cond.notify_all()
            except Exception as e:  # a broken socket: the link-loss check takes over
                log.debug("receive error on %s: %s", self.address, e)
                drained = True
                time.sleep(0.02)
            if getattr(self.conn, "closed_by_peer", False):
                self._reconnect_tcp()
            now = time.monotonic()
            with self._cond:
                # first: a lost link sends no further setpoint; but a late thread (a loaded
                # machine) reads what waits before it calls the link lost
                self._check_link(drained)
                rate = self.clock.rate
                if now - last_hb >= 1.0 / (self.opt.heartbeat_rate * rate):
                    self._send_heartbeat()
                    last_hb = now
                if self._streaming and now - last_sp >= 1.0 / (self.opt.setpoint_rate * rate):
                    self._send_setpoint()
                    last_sp = now
                self._failsafe_tick(now)

    def _reconnect_tcp(self) -> None:
        try:
            self.conn.reconnect()  # one attempt: this is the I/O thread
            log.warning("reconnected to %s", self.address)
        except OSError:
            time.sleep(0.5)

    def _write(self, msg: Any) -> None:
        with self._send_lock:
            self.conn.mav.send(msg)

    def _send_heartbeat(self) -> None:
        self._write(
            self.conn.mav.heartbeat_encode(
                mavlink.MAV_TYPE_GCS,
                mavlink.MAV_AUTOPILOT_INVALID,
                0,
                0,
                mavlink.MAV_STATE_ACTIVE,
            )
        )

    # --- waiting -----------------------------------------------------------------------------
    def wait(
        self,
        predicate: Callable[[], bool],
        timeout: float,
        *,
        vehicle_time: bool = False,
        check_link: bool = True,
    ) -> bool:
        """Wait until ``predicate()`` (evaluated under the lock) holds; False on timeout
        (``timeout`` in vehicle seconds if ``vehicle_time``, else wall). Raises
        :class:`LinkLostError` if the link is lost meanwhile (``check_link``)."""
        with self._cond:
            start_v, start_w = self.clock.now(), time.monotonic()
            while True:
                if check_link and self.link_lost:
                    raise LinkLostError(f"link to {self.peer} lost")
                if self.stream_error is not None:
                    err, self.stream_error = self.stream_error, None
                    raise err
                if predicate():
                    return True
                if vehicle_time:
                    left = self.clock.wall_seconds(start_v + timeout - self.clock.now())
                    # never wait longer than the timeout at a rate of 1 without messages
                    left = min(left, start_w + max(timeout, 1.0) * 4.0 - time.monotonic())
                else:
                    left = start_w + timeout - time.monotonic()
                if left <= 0:
                    return False
                self._cond.wait(min(left, 0.05))

    def wait_heartbeat(self, timeout: float | None = None) -> Any:
        timeout = self.opt.connect_timeout if timeout is None else timeout
        if not self.wait(lambda: self.heartbeat is not None, timeout, check_link=False):
            hint = (
                "is the vehicle (or mfrl sitl) sending to this port?"
                if self.address.listens
                else "is the vehicle (or mfrl sitl) running there?"
            )
            raise LinkTimeoutError(
                f"no MAVLink heartbeat from {self.address} within {timeout:g} s; {hint}"
            )
        if self.autopilot is None:
            known = " and ".join(f"{ap.name} ({ap.autopilot_id})" for ap in AUTOPILOTS.values())
            raise VehicleError(
                f"{self.peer} is autopilot {self.heartbeat.autopilot}; only {known} can be flown"
            )
        return self.heartbeat

    def wait_position(self, timeout: float) -> Any:
        """Wait for a LOCAL_POSITION_NED (and, on ArduPilot, an EKF with horizontal position and
        velocity); raise :class:`LinkTimeoutError` naming what is missing."""

        def ready() -> bool:
            if self.local_position() is None:
                return False
            ekf = self.messages.get("EKF_STATUS_REPORT")
            if ekf is None:
                return self.autopilot is not None and not self.autopilot.needs_estimator_report
            need = mavlink.EKF_POS_HORIZ_ABS | mavlink.EKF_VELOCITY_HORIZ
            return (ekf.flags & need) == need

        if not self.wait(ready, timeout):
            what = (
                "LOCAL_POSITION_NED"
                if self.local_position() is None
                else "an EKF with horizontal position and velocity (EKF_STATUS_REPORT)"
            )
            raise LinkTimeoutError(
                f"{self.peer} sent no valid local position estimate within {timeout:g} s "
                f"(missing {what}); wait for the EKF / GPS lock, or check the position source"
            )
        return self.local_position()

    def close(self) -> None:
        if self.closed:
            return
        self.closed = True
        self._stop.set()
        if self._thread is not threading.current_thread():
            self._thread.join(timeout=2.0)
        with contextlib.suppress(Exception):
            self.conn.close()
        _OPEN.discard(self)
        for key, client in list(_SHARED.items()):
            if client is self:
                del _SHARED[key]


# --- sharing and exit ----------------------------------------------------------------------
_SHARED: dict[tuple, VehicleClient] = {}
_OPEN: set[VehicleClient] = set()
_LOCK = threading.Lock()


def shared_client(address: Address, options: ClientOptions) -> VehicleClient:
    """The open client for ``address`` (same GCS identity), or a new one; count the user."""
    key = (str(address), options.gcs_system, options.target_system)
    with _LOCK:
        client = _SHARED.get(key)
        if client is None or client.closed or client.link_lost:
            client = VehicleClient(address, options)
            _SHARED[key] = client
            _install_exit_handlers()
        client.users += 1
        return client


def release(client: VehicleClient) -> None:
    """One user fewer; the last one lands the vehicle (if we flew it) and closes the link."""
    with _LOCK:
        client.users -= 1
        last = client.users <= 0
    if last:
        client.land()
        client.close()


_installed = False


def _install_exit_handlers() -> None:
    global _installed
    if _installed:
        return
    _installed = True
    atexit.register(_land_all)
    main = threading.current_thread() is threading.main_thread()
    if main and signal.getsignal(signal.SIGTERM) in (signal.SIG_DFL, None):
        signal.signal(signal.SIGTERM, _sigterm)


def _sigterm(signum: int, frame: Any) -> None:
    raise SystemExit(128 + signum)


def _land_all() -> None:
    for client in list(_OPEN):
        client.land()
        client.close()
