"""The ground side of the link: one vehicle, one I/O thread, commands with checked acknowledgements.

:class:`VehicleClient` owns a pymavlink connection. Its I/O thread reads everything the vehicle
sends (keeping the latest of each message, the rangefinders by orientation, ``COMMAND_ACK``,
``STATUSTEXT`` and ``PARAM_VALUE``), sends our GCS heartbeat at 1 Hz and, while a stream is on,
the current position setpoint at ``setpoint_rate`` Hz, both periods in vehicle time (see
:mod:`mfrl.mavlink.clock`). Every setpoint passes the :class:`~mfrl.mavlink.safety.SafetyGate`
first, in the only code that sends ``SET_POSITION_TARGET_LOCAL_NED``.

Link loss: nothing from the vehicle for ``link_loss_timeout`` wall seconds (any message counts:
at 20 % loss, three 1 Hz heartbeats in a row go missing every few minutes). The I/O thread then
stops the setpoint stream at once (it keeps sending heartbeats, so the autopilot sees us come back)
and, when a vehicle heartbeat arrives again, commands the failsafe mode (``land`` or ``hold``)
until the heartbeat shows it. Waits on the main thread raise
:class:`~mfrl.mavlink.errors.LinkLostError` when the link is lost.

Commands go out as ``COMMAND_LONG`` and wait for their ``COMMAND_ACK`` (``command_timeout`` wall
seconds per attempt, ``command_retries`` attempts; ``IN_PROGRESS`` extends the wait); a refusal
raises :class:`~mfrl.mavlink.errors.CommandRefusedError` quoting the vehicle's latest STATUSTEXT, no
answer :class:`~mfrl.mavlink.errors.CommandTimeoutError`. A command may come with a ``done`` test
(armed, in the mode, climbing) that also counts as success, so a lost acknowledgement of a
command that took effect is not an error, nor is the refusal of its repeat (a second take-off)
if the test passes within one more ``command_timeout``. In a dry run, arming and motion commands,
parameter changes and the setpoint stream are not sent but described through ``echo``.

Parameters are read (:meth:`VehicleClient.get_param`) and set (:meth:`VehicleClient.set_param`) by
their ``param_type``, in the autopilot's encoding of integers (bytewise on PX4, C-cast on
ArduPilot, or what ``AUTOPILOT_VERSION`` announces; :func:`~mfrl.mavlink.protocol.param_encoding`).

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
import struct
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from mfrl.mavlink.address import Address, parse_address
from mfrl.mavlink.clock import VehicleClock
from mfrl.mavlink.errors import (
    CommandRefusedError,
    CommandTimeoutError,
    ConsentError,
    FenceError,
    LinkLostError,
    LinkTimeoutError,
    MavlinkError,
    VehicleError,
)
from mfrl.mavlink.protocol import (
    MASK_POSITION,
    RESULTS,
    Autopilot,
    autopilot_for,
    bound_address,
    command_name,
    decode_param,
    encode_param,
    load_signing_key,
    mavlink,
    open_link,
    param_encoding,
    param_message,
    value_bytes,
)
from mfrl.mavlink.safety import Carrot, SafetyGate

__all__ = ["ClientOptions", "VehicleClient", "client_options", "release", "shared_client"]

log = logging.getLogger("mfrl.mavlink")

#: Our component id (MAV_COMP_ID_MISSIONPLANNER, as QGroundControl and Mission Planner use).
GCS_COMPONENT = 190
#: Vehicle heartbeat types that are not a vehicle.
_NOT_VEHICLES = {6, 18, 26, 27}  # GCS, onboard controller, gimbal, ADS-B
#: EXTENDED_SYS_STATE.landed_state values.
ON_GROUND, IN_AIR, TAKEOFF, LANDING = 1, 2, 3, 4
#: A command answered IN_PROGRESS is waited for at most this many command timeouts.
IN_PROGRESS_WAITS = 30
#: Vehicle seconds an acknowledged mode change or arming has to show in the (1 Hz) heartbeat:
#: ten heartbeats, so a lossy link (20 % loss: three in a row lost 1 % of the time) is not a
#: refusal.
STATE_SHOWN_WITHIN = 10.0
#: STATUSTEXT severity -> logging level.
_LEVELS = {0: 50, 1: 50, 2: 50, 3: 40, 4: 30, 5: 20, 6: 20, 7: 10}
#: Failsafe states after a link loss.
FS_NONE, FS_WAITING, FS_COMMANDING, FS_DONE, FS_FAILED = (
    "none",
    "waiting for the link",
    "commanding",
    "done",
    "failed",
)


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


@dataclass
class Range:
    """One rangefinder reading."""

    distance: float  # m
    max_distance: float  # m
    time: float  # vehicle s


class VehicleClient:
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
        self._cond = threading.Condition(threading.RLock())
        self._send_lock = threading.Lock()
        self._stop = threading.Event()
        self.clock = VehicleClock()
        self.system = self.opt.target_system
        self.component = 1
        self.heartbeat: Any = None
        self.heartbeat_wall = 0.0
        self.heard_wall = 0.0  # the last message of any kind from the vehicle
        self.autopilot: Autopilot | None = None
        self.messages: dict[str, Any] = {}
        self.ranges: dict[int, Range] = {}
        self.attitudes: deque[Any] = deque(maxlen=64)  # recent ATTITUDE, for range readings
        self.params: dict[str, Any] = {}  # the latest PARAM_VALUE of each name
        self.capabilities: int | None = None  # AUTOPILOT_VERSION.capabilities
        self.statustexts: deque[tuple[float, int, str]] = deque(maxlen=200)
        self._acks: list[Any] = []
        self.gate: SafetyGate | None = None
        self._carrot: Carrot | None = None
        self._streaming = False
        self.stream_error: FenceError | None = None
        self.sent_setpoints = 0
        self.last_setpoint_wall = 0.0
        self.link_lost = False
        self.lost_at: float | None = None  # wall (monotonic) time the loss was detected
        self.returned_at: float | None = None
        self.failsafe = FS_NONE
        self.flew = False  # we armed it or sent it motion commands
        self.closed = False
        self._noted: set[str] = set()
        self.commands_sent = self.commands_retried = 0  # COMMAND_LONGs, and repeats of one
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

    # --- I/O thread --------------------------------------------------------------------------
    def _run(self) -> None:
        last_hb = last_sp = -math.inf  # periods follow the vehicle clock's current rate
        next_fs = 0.0
        fs_tries = 0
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
                if self.failsafe == FS_COMMANDING and now >= next_fs:
                    fs_tries += 1
                    next_fs = now + max(0.5, self.opt.command_timeout)
                    if not self._failsafe_step(fs_tries):
                        self.failsafe = FS_FAILED
                        self._cond.notify_all()

    def _reconnect_tcp(self) -> None:
        try:
            self.conn.deadline = time.monotonic()  # one attempt: this is the I/O thread
            self.conn.do_connect()
            self.conn.fd = self.conn.port.fileno()
            self.conn.closed_by_peer = False
            log.warning("reconnected to %s", self.address)
        except OSError:
            time.sleep(0.5)

    def _handle(self, m: Any) -> None:
        mtype = m.get_type()
        if mtype == "BAD_DATA":
            return
        src = m.get_srcSystem()
        with self._cond:
            if src == self.system and self.heartbeat is not None:
                self.heard_wall = time.monotonic()  # any message shows the link is up
            if mtype == "HEARTBEAT":
                if m.type in _NOT_VEHICLES or m.autopilot == mavlink.MAV_AUTOPILOT_INVALID:
                    return
                if self.system == 0:
                    self.system, self.component = src, m.get_srcComponent()
                if src != self.system:
                    return
                self.heartbeat = m
                self.heartbeat_wall = time.monotonic()
                self.autopilot = autopilot_for(m.autopilot)
                if self.link_lost and self.returned_at is None:
                    self.returned_at = self.heartbeat_wall
                    log.warning("link to %s is back", self.peer)
                    if self.failsafe == FS_WAITING:
                        self.failsafe = FS_COMMANDING
            elif self.system and src != self.system:
                return
            elif mtype == "COMMAND_ACK":
                if m.target_system in (0, self.opt.gcs_system):
                    self._acks.append(m)
            elif mtype == "STATUSTEXT":
                text = m.text if isinstance(m.text, str) else m.text.decode(errors="replace")
                text = text.rstrip("\x00")
                self.statustexts.append((time.monotonic(), m.severity, text))
                log.log(_LEVELS.get(m.severity, 20), "%s: %s", self.peer, text)
            elif mtype == "PARAM_VALUE":
                pid = m.param_id if isinstance(m.param_id, str) else m.param_id.decode()
                self.params[pid.rstrip("\x00")] = m
            elif mtype == "DISTANCE_SENSOR":
                self.ranges[m.orientation] = Range(
                    m.current_distance / 100.0, m.max_distance / 100.0, m.time_boot_ms / 1000.0
                )
            else:
                self.messages[mtype] = m
                if mtype == "ATTITUDE":
                    self.attitudes.append(m)
                elif mtype == "AUTOPILOT_VERSION":
                    self.capabilities = int(m.capabilities)
            boot = getattr(m, "time_boot_ms", None)
            if boot is not None:
                self.clock.update(boot)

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

    def _send_setpoint(self) -> None:
        """One setpoint of the stream, through the gate (the only place setpoints are sent)."""
        carrot, gate = self._carrot, self.gate
        if carrot is None or gate is None:
            return
        t_ms = int(self.clock.now() * 1000.0) & 0xFFFFFFFF
        n, e, d = (struct.unpack("f", struct.pack("f", v))[0] for v in carrot.at(t_ms / 1000.0))
        try:
            gate.check(n, e, d, t_ms / 1000.0)
        except FenceError as err:
            self._streaming = False
            self.stream_error = err
            log.error("%s", err)
            self._cond.notify_all()
            return
        self._write(
            self.conn.mav.set_position_target_local_ned_encode(
                t_ms,
                self.system,
                self.component,
                mavlink.MAV_FRAME_LOCAL_NED,
                MASK_POSITION,
                n,
                e,
                d,
                0.0,
                0.0,
                0.0,
                0.0,
                0.0,
                0.0,
                0.0,
                0.0,
            )
        )
        self.sent_setpoints += 1
        self.last_setpoint_wall = time.monotonic()

    def _check_link(self, drained: bool = True) -> None:
        """Declare the link lost after ``link_loss_timeout`` without a vehicle heartbeat, once
        nothing received waits unread (``drained``), or at twice the timeout regardless (a
        flood of other messages)."""
        if self.link_lost or self.heartbeat is None:
            return
        now = time.monotonic()
        silent = now - max(self.heartbeat_wall, self.heard_wall)  # nothing at all heard
        if silent > self.opt.link_loss_timeout and (
            drained or silent > 2 * self.opt.link_loss_timeout
        ):
            self.link_lost = True
            self.lost_at = now
            self._streaming = False
            if self.gate is not None:
                self.gate.reset()
            self.failsafe = FS_WAITING if (self.flew and not self.opt.dry_run) else FS_NONE
            log.error(
                "link to %s lost: nothing heard for %.1f s; setpoints stopped",
                self.peer,
                silent,
            )
            self._cond.notify_all()

    def _failsafe_step(self, tries: int) -> bool:
        """Send the failsafe mode once more; False when out of tries."""
        hb, ap = self.heartbeat, self.autopilot
        action = self.opt.link_loss_action
        if hb is not None and ap is not None:
            armed = bool(hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
            if (
                not armed
                or ap.is_mode(hb.custom_mode, action)
                or (action == "hold" and ap.is_mode(hb.custom_mode, "land"))
            ):
                self.failsafe = FS_DONE
                log.warning("failsafe: %s is %s", self.peer, self.describe_state())
                self._cond.notify_all()
                return True
        if tries > 2 * self.opt.command_retries or ap is None:
            return False
        p1, p2, p3 = ap.set_mode_params(action)
        self._write(
            self.conn.mav.command_long_encode(
                self.system, self.component, mavlink.MAV_CMD_DO_SET_MODE, 0, p1, p2, p3, 0, 0, 0, 0
            )
        )
        log.warning("failsafe: commanding %s to %s", self.peer, action)
        return True

    # --- state -------------------------------------------------------------------------------
    @property
    def lock(self) -> threading.Condition:
        """Held by the I/O thread while it handles what arrived and while it sends a setpoint
        (with the count :attr:`sent_setpoints`): hold it to read a consistent state."""
        return self._cond

    @property
    def param_encoding(self) -> str:
        """How the vehicle packs integer parameters: ``"bytewise"`` or ``"c-cast"``."""
        return param_encoding(self.autopilot, self.capabilities)

    @property
    def armed(self) -> bool:
        hb = self.heartbeat
        return hb is not None and bool(hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)

    def in_mode(self, name: str) -> bool:
        hb, ap = self.heartbeat, self.autopilot
        return hb is not None and ap is not None and ap.is_mode(hb.custom_mode, name)

    @property
    def mode(self) -> str:
        hb, ap = self.heartbeat, self.autopilot
        if hb is None:
            return "unknown"
        return ap.mode_name(hb.custom_mode) if ap else f"mode {hb.custom_mode}"

    @property
    def landed_state(self) -> int:
        m = self.messages.get("EXTENDED_SYS_STATE")
        return int(m.landed_state) if m is not None else 0

    def describe_state(self) -> str:
        ls = {1: "on the ground", 2: "in the air", 3: "taking off", 4: "landing"}
        where = ls.get(self.landed_state, "landed state unknown")
        return f"{'armed' if self.armed else 'disarmed'}, {self.mode}, {where}"

    def local_position(self) -> Any:
        return self.messages.get("LOCAL_POSITION_NED")

    def attitude_at(self, t: float) -> Any:
        """The ATTITUDE nearest to vehicle time ``t`` (s), None if none was received."""
        if not self.attitudes:
            return None
        ms = t * 1000.0
        return min(self.attitudes, key=lambda a: abs(a.time_boot_ms - ms))

    def now(self) -> float:
        """Vehicle time, s."""
        with self._cond:
            return self.clock.now()

    def recent_statustext(self, since: float) -> list[str]:
        return [text for t, _, text in list(self.statustexts) if t >= since]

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
            raise VehicleError(
                f"{self.peer} is autopilot {self.heartbeat.autopilot}; only ArduPilot (3) and "
                "PX4 (12) can be flown"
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
                return self.autopilot is not None and self.autopilot.autopilot_id != 3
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

    # --- commands ----------------------------------------------------------------------------
    def send_command(self, command: int, *params: float, confirmation: int = 0) -> None:
        p = [float(v) for v in params] + [0.0] * (7 - len(params))
        self._write(
            self.conn.mav.command_long_encode(
                self.system, self.component, command, confirmation, *p
            )
        )

    def command(
        self,
        command: int,
        *params: float,
        done: Callable[[], bool] | None = None,
        motion: bool = False,
        what: str | None = None,
    ) -> bool:
        """Send a command and check its COMMAND_ACK (see the module docstring). ``motion``
        commands are only described in a dry run (returns False then)."""
        name = what or command_name(command)
        if motion and self.opt.dry_run:
            shown = ", ".join(f"{v:g}" for v in params)
            self.opt.echo(f"dry run: would send COMMAND_LONG {command_name(command)}({shown})")
            return False
        retries, timeout = self.opt.command_retries, self.opt.command_timeout
        for attempt in range(retries):
            with self._cond:
                seen = len(self._acks)
            sent_at = time.monotonic()
            self.commands_sent += 1
            self.commands_retried += attempt > 0
            self.send_command(command, *params, confirmation=min(attempt, 255))
            ack = None

            def answered(seen: int = seen) -> bool:
                nonlocal ack
                for a in self._acks[seen:]:
                    if a.command == command:
                        ack = a
                        if a.result != mavlink.MAV_RESULT_IN_PROGRESS:
                            return True
                return bool(done and done())

            for _ in range(IN_PROGRESS_WAITS):  # IN_PROGRESS: wait on, but not for ever
                if self.wait(answered, timeout):
                    break
                if ack is None or ack.result != mavlink.MAV_RESULT_IN_PROGRESS:
                    break
            if done is not None and done():
                return True
            if ack is None or ack.result == mavlink.MAV_RESULT_IN_PROGRESS:
                continue
            if ack.result == mavlink.MAV_RESULT_ACCEPTED:
                return True
            if ack.result == mavlink.MAV_RESULT_TEMPORARILY_REJECTED:
                time.sleep(min(0.2, timeout))
                continue
            if attempt > 0 and done is not None and self.wait(done, timeout):
                # the refusal of a repeat whose first copy took effect, its ACCEPTED lost
                # (ArduPilot refuses a second take-off once climbing)
                return True
            texts = self.recent_statustext(sent_at - 0.5)
            said = f'; it said: "{texts[-1]}"' if texts else ""
            raise CommandRefusedError(
                f"{self.peer} refused {name}: {RESULTS.get(ack.result, ack.result)}{said}"
            )
        raise CommandTimeoutError(
            f"{self.peer} did not acknowledge {name} after {retries} attempts of "
            f"{timeout:g} s each; is the link up and the vehicle in a state to accept it?"
        )

    def set_mode(self, name: str, *, motion: bool = True) -> None:
        ap = self._need_autopilot()
        if self.in_mode(name):
            return
        p1, p2, p3 = ap.set_mode_params(name)
        self.command(
            mavlink.MAV_CMD_DO_SET_MODE,
            p1,
            p2,
            p3,
            done=lambda: self.in_mode(name),
            motion=motion,
            what=f"the mode change to {name} ({ap.name} {ap.modes[name]})",
        )
        if self.opt.dry_run and motion:
            return
        if not self.wait(lambda: self.in_mode(name), STATE_SHOWN_WITHIN, vehicle_time=True):
            raise CommandRefusedError(
                f"{self.peer} acknowledged the mode change to {name} but reports {self.mode}"
            )

    def arm(self) -> None:
        """Arm (needs ``allow_arming``: the user's explicit consent)."""
        if not self.opt.allow_arming:
            raise ConsentError(
                f"refusing to arm {self.peer}: no consent to arm. Arming makes the motors spin "
                "and the vehicle fly; give consent with `mfrl fly --allow-real-vehicle` or "
                "`allow_arming = true` in the mavlink rung's [[rungs]] table"
            )
        if self.armed:
            return
        self.flew = True
        self.command(
            mavlink.MAV_CMD_COMPONENT_ARM_DISARM,
            1,
            done=lambda: self.armed,
            motion=True,
            what="arming",
        )
        # the acknowledgement comes before the heartbeat that shows it (1 Hz)
        if not self.wait(lambda: self.armed, STATE_SHOWN_WITHIN, vehicle_time=True):
            raise CommandRefusedError(f"{self.peer} acknowledged arming but reports disarmed")

    def takeoff(
        self,
        altitude: float,
        amsl_offset: float = 0.0,
        *,
        ground: float | None = None,
        rise: float = 0.25,
    ) -> None:
        """``NAV_TAKEOFF`` to ``altitude`` m above the take-off point (PX4: plus
        ``amsl_offset``, the home altitude above mean sea level), at the current position
        (latitude and longitude NaN: PX4 takes 0, 0 as a target on the equator). The command
        counts as done once the vehicle is ``rise`` m above ``ground`` (its NED down before the
        take-off; default: the current estimate)."""
        self.flew = True
        lp0 = self.local_position()
        ground = ground if ground is not None else (lp0.z if lp0 is not None else 0.0)

        def climbing() -> bool:  # the rung checks the climb itself afterwards
            lp = self.local_position()
            up = lp is not None and ground - lp.z >= rise
            return up or self.landed_state in (IN_AIR, TAKEOFF)

        self.command(
            mavlink.MAV_CMD_NAV_TAKEOFF,
            0,
            0,
            0,
            math.nan,
            math.nan,
            math.nan,
            altitude + amsl_offset,
            done=climbing,
            motion=True,
            what=f"the take-off to {altitude:g} m",
        )

    def disarm_on_ground(self) -> bool:
        """After a take-off that did not climb: disarm if on the ground, else LAND. Never
        raises; True if it is disarmed."""
        self.stop_stream()
        if not self.armed:
            return True
        try:
            if self.landed_state in (0, ON_GROUND):
                self.command(
                    mavlink.MAV_CMD_COMPONENT_ARM_DISARM,
                    0,
                    done=lambda: not self.armed,
                    motion=True,
                    what="disarming",
                )
                return self.wait(lambda: not self.armed, 3.0, vehicle_time=True)
        except MavlinkError as e:
            log.error("could not disarm %s: %s", self.peer, e)
        self.land()
        return not self.armed

    def note_once(self, key: str) -> bool:
        """True the first time ``key`` is noted on this link (say a thing once per link)."""
        if key in self._noted:
            return False
        self._noted.add(key)
        return True

    def set_message_interval(self, message_id: int, hz: float) -> None:
        self.command(
            mavlink.MAV_CMD_SET_MESSAGE_INTERVAL,
            message_id,
            1e6 / hz if hz > 0 else -1,
            what=f"SET_MESSAGE_INTERVAL for message {message_id}",
        )

    def request_message(self, message_id: int, mtype: str, timeout: float | None = None) -> Any:
        """``MAV_CMD_REQUEST_MESSAGE`` and wait for the message (None if it never came)."""
        with self._cond:
            self.messages.pop(mtype, None)
        try:
            self.command(
                mavlink.MAV_CMD_REQUEST_MESSAGE,
                message_id,
                done=lambda: mtype in self.messages,
                what=f"the request for {mtype}",
            )
        except (CommandRefusedError, CommandTimeoutError):
            return None
        self.wait(lambda: mtype in self.messages, timeout or self.opt.command_timeout)
        return self.messages.get(mtype)

    def get_param(self, name: str, timeout: float | None = None) -> float | None:
        """Read one parameter, decoded by its type (an ``int`` for the integer types); None if
        the vehicle does not answer (``command_retries`` requests of ``timeout`` wall s)."""
        timeout = self.opt.command_timeout if timeout is None else timeout
        for _ in range(self.opt.command_retries):
            with self._cond:
                self.params.pop(name, None)
            self._write(
                self.conn.mav.param_request_read_encode(
                    self.system, self.component, name.encode(), -1
                )
            )
            if self.wait(lambda: name in self.params, timeout):
                return self._param_value(self.params[name])
        return None

    def _param_value(self, m: Any) -> float:
        return decode_param(value_bytes(m), m.param_type, self.param_encoding)

    def set_param(self, name: str, value: float, timeout: float | None = None) -> float | None:
        """Set a parameter, encoded for its type (read first if not yet known) and the
        vehicle's encoding; the value the vehicle reports back. A dry run describes it and
        returns None. Raises :class:`CommandRefusedError` if the vehicle keeps another value,
        :class:`CommandTimeoutError` if it does not answer."""
        timeout = self.opt.command_timeout if timeout is None else timeout
        known = self.params.get(name)
        if known is None:
            if self.get_param(name, timeout) is None:
                raise CommandTimeoutError(
                    f"{self.peer} did not report the parameter {name}, so it cannot be set; "
                    "is the name right and the link up?"
                )
            known = self.params[name]
        ptype, encoding = int(known.param_type), self.param_encoding
        try:
            raw = encode_param(value, ptype, encoding)
        except ValueError as e:
            raise MavlinkError(f"cannot set {name} on {self.peer}: {e}") from None
        want = decode_param(raw, ptype, encoding)
        if self.opt.dry_run:
            self.opt.echo(f"dry run: would send PARAM_SET {name} = {want:g}")
            return None
        last: float | None = None

        def reported() -> bool:
            nonlocal last
            m = self.params.get(name)
            if m is None:
                return False
            last = self._param_value(m)
            return last == want

        sent_at = time.monotonic()
        for _ in range(self.opt.command_retries):
            with self._cond:
                self.params.pop(name, None)
            msg = self.conn.mav.param_set_encode(
                self.system, self.component, name.encode(), 0.0, ptype
            )
            self._write(param_message(msg, raw))
            if self.wait(reported, timeout):
                return last
        if last is not None:
            texts = self.recent_statustext(sent_at - 0.5)
            said = f'; it said: "{texts[-1]}"' if texts else ""
            raise CommandRefusedError(
                f"{self.peer} kept {name} = {last:g} when set to {want:g}{said}"
            )
        raise CommandTimeoutError(
            f"{self.peer} did not confirm {name} = {want:g} after {self.opt.command_retries} "
            f"attempts of {timeout:g} s each"
        )

    def _need_autopilot(self) -> Autopilot:
        if self.autopilot is None:
            raise VehicleError(f"no heartbeat from a flyable autopilot at {self.address} yet")
        return self.autopilot

    # --- setpoint stream ---------------------------------------------------------------------
    def start_stream(self, gate: SafetyGate, seed: tuple[float, float, float]) -> None:
        """Stream setpoints holding ``seed`` (the vehicle's measured position, NED)."""
        if self.opt.dry_run:
            return
        if self.link_lost:
            raise LinkLostError(f"link to {self.peer} lost")
        with self._cond:
            t = self.clock.now()
            gate.seed(*seed, t)
            self.gate = gate
            self._carrot = Carrot(seed, seed, gate.max_speed, t)
            self.stream_error = None
            self._streaming = True
            self.flew = True

    def stop_stream(self) -> None:
        with self._cond:
            self._streaming = False
            self._carrot = None
            if self.gate is not None:
                self.gate.reset()

    @property
    def streaming(self) -> bool:
        return self._streaming

    def fly_to(self, target: tuple[float, float, float], speed: float) -> Carrot:
        """Move the streamed setpoint from where it is now to ``target`` at ``speed`` m/s."""
        with self._cond:
            if not self._streaming or self._carrot is None:
                raise VehicleError(f"no setpoint stream to {self.peer} (not in guided flight)")
            t = self.clock.now()
            c = Carrot(self._carrot.at(t), target, min(speed, self.gate.max_speed), t)  # type: ignore[union-attr]
            self._carrot = c
            return c

    # --- failsafes and closing ---------------------------------------------------------------
    def wait_failsafe(self, timeout: float) -> str:
        """After a link loss: wait (wall s) until the failsafe mode was commanded; its state."""
        self.wait(lambda: self.failsafe in (FS_DONE, FS_FAILED, FS_NONE), timeout, check_link=False)
        return self.failsafe

    def land(self, timeout: float = 30.0) -> bool:
        """Stop streaming and land if we flew the vehicle; wait (bounded) until it is on the
        ground. Never raises: this runs on the way out of errors. True if it landed."""
        self.stop_stream()
        if not self.flew or self.opt.dry_run or self.heartbeat is None or self.link_lost:
            return False
        try:
            if not self.armed and self.landed_state in (0, ON_GROUND):
                return True
            self.set_mode("land")
            log.warning("landing %s", self.peer)
            return self.wait(
                lambda: not self.armed or self.landed_state == ON_GROUND,
                timeout,
                vehicle_time=True,
            )
        except MavlinkError as e:
            log.error("could not land %s: %s", self.peer, e)
            return False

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
