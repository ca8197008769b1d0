"""``mfrl sitl`` behaves like the autopilots where the rung depends on it (a thread, loopback)."""

from __future__ import annotations

import socket

import numpy as np
import pytest
from test_mavlink_support import (
    TCP_ANY,
    WireTap,
    listening_client,
    load_small,
    peer_of,
    sitl_thread,
)

from mfrl.config import RungConfig
from mfrl.core import ACTION_NAMES
from mfrl.mavlink.autopilots import PX4
from mfrl.mavlink.client import IN_AIR, ON_GROUND, ClientOptions, VehicleClient
from mfrl.mavlink.errors import CommandRefusedError, LinkTimeoutError
from mfrl.mavlink.protocol import MASK_POSITION, MASK_VELOCITY, mavlink
from mfrl.rungs.mavlink import MavlinkRung, prepare

N, S, E, W = (ACTION_NAMES.index(a) for a in "NSEW")
pytestmark = pytest.mark.timeout(180)


@pytest.fixture
def scene(tmp_path):
    return load_small(tmp_path)


def _options(**opts) -> ClientOptions:
    return ClientOptions(allow_arming=True, command_timeout=0.5, **opts)


def _client(vehicle, **opts) -> VehicleClient:
    """A prepared client of ``vehicle`` (which listens)."""
    client = VehicleClient(peer_of(vehicle.address), _options(**opts))
    prepare(client, 10.0)
    return client


def _raw_setpoint(client: VehicleClient, n: float, e: float, d: float, mask: int) -> None:
    """A setpoint straight onto the link, past the rung's gate (to test the vehicle side)."""
    pos = (n, e, d) if mask == MASK_POSITION else (0.0, 0.0, 0.0)
    vel = (n, e, d) if mask == MASK_VELOCITY else (0.0, 0.0, 0.0)
    client.conn.mav.set_position_target_local_ned_send(
        0, 1, 1, mavlink.MAV_FRAME_LOCAL_NED, mask, *pos, *vel, 0, 0, 0, 0, 0
    )


def _take_off(client: VehicleClient, altitude: float = 1.0) -> None:
    client.set_mode("guided")
    client.arm()
    client.takeoff(altitude)
    assert client.wait(lambda: client.landed_state == IN_AIR, 20, vehicle_time=True)


def test_ardupilot_guided_rules(scene):
    params = {"FENCE_ENABLE": 1, "FENCE_RADIUS": 3, "FS_GCS_ENABLE": 5}
    client = listening_client(_options())  # the vehicle sends to us, as PX4 SITL does
    with sitl_thread(scene, f"udpout:127.0.0.1:{client.address.port}", params=params) as v:
        try:
            prepare(client, 10.0)
            assert client.heartbeat.autopilot == 3 and client.mode == "stabilize"
            # armed without a take-off: disarms after 10 s
            client.set_mode("guided")
            assert client.heartbeat.custom_mode == 4
            client.arm()
            assert client.wait(lambda: not client.armed, 15, vehicle_time=True)
            _take_off(client)
            assert client.landed_state == IN_AIR and client.armed
            # outside GUIDED a setpoint is ignored
            client.set_mode("hold")
            before = v.ctrl.position_setpoint
            _raw_setpoint(client, 1.0, 0.0, -1.0, MASK_POSITION)
            assert client.wait(lambda: v.setpoints_received >= 1, 30)
            assert v.ctrl.position_setpoint == before
            # in GUIDED: a target outside the autopilot's fence is dropped, one inside flown
            client.set_mode("guided")
            before = v.ctrl.position_setpoint
            _raw_setpoint(client, 5.0, 0.0, -1.0, MASK_POSITION)
            assert client.wait(lambda: v.setpoints_received >= 2, 30)
            assert v.ctrl.position_setpoint == before
            _raw_setpoint(client, 1.0, 0.0, -1.0, MASK_POSITION)
            assert client.wait(
                lambda: abs(client.local_position().x - 1.0) < 0.1, 20, vehicle_time=True
            )
            # a velocity target stops after 3 s unless resent: 0.3 m/s north for about 0.9 m
            _raw_setpoint(client, 0.3, 0.0, 0.0, MASK_VELOCITY)
            assert client.wait(lambda: v.ctrl.mode == "velocity", 30)
            assert client.wait(lambda: v.ctrl.mode == "position", 10, vehicle_time=True)
            assert client.wait(lambda: v.quad.velocity @ v.quad.velocity < 0.01, 60)
            assert 0.6 < v.ned()[0] - 1.0 < 1.1
            # GCS failsafe (FS_GCS_ENABLE = 5): our heartbeats (system 255) stop -> LAND
            v.toggle_cut()
            assert client.wait(lambda: v.mode == "land", 60, check_link=False)
            v.toggle_cut()
            assert client.wait(lambda: not v.armed, 30, check_link=False)
        finally:
            client.close()


def test_px4_offboard_needs_a_setpoint_stream_and_the_rung_flies_it(scene):
    with sitl_thread(scene, autopilot="px4", speedup=5) as v:
        client = _client(v)
        try:
            assert client.autopilot is PX4
            assert client.heartbeat.custom_mode == (4 << 16) | (3 << 24)  # AUTO.LOITER
            with pytest.raises(CommandRefusedError, match=r"guided.*DENIED"):
                client.set_mode("guided")  # OFFBOARD without a setpoint stream
        finally:
            client.close()
        rung = MavlinkRung(scene, RungConfig(connect=peer_of(v.address), allow_arming=True))
        try:
            for action, target in ((N, (-2.0, -1.0)), (E, (-1.0, -1.0)), (S, (-1.0, -2.0))):
                tr = rung.step(action)
                assert np.linalg.norm(tr.next_state - target) < 0.5, tr  # PX4 wanders
            assert v.mode == "guided" and v.ap is PX4  # OFFBOARD
            assert abs(v.altitude - 1.0) < 0.15  # NAV_TAKEOFF went above mean sea level
            rung.client.stop_stream()  # PX4 leaves OFFBOARD when setpoints stop: no RC, LAND
            assert rung.client.wait(lambda: v.mode == "land", 10)
        finally:
            rung.close()
        assert rung.client is None and not v.armed and v.landed


def test_signed_link(scene, tmp_path):
    key_file = tmp_path / "key"
    key_file.write_text("correct horse battery staple\n")
    from mfrl.mavlink.protocol import load_signing_key

    key = load_signing_key(key_file)
    assert len(key) == 32 and load_signing_key(key_file) == key
    with sitl_thread(scene, signing_key=key) as v:
        client = _client(v, signing_key=key)
        tap = WireTap(client.conn)
        try:
            client.set_mode("guided")
            assert client.in_mode("guided")
            assert tap.sent and all(m.get_header().incompat_flags & 1 for _, m in tap.sent)
        finally:
            client.close()
    with sitl_thread(scene) as v:  # an unsigned vehicle is not heard
        client = VehicleClient(
            peer_of(v.address), ClientOptions(signing_key=key, connect_timeout=1.0)
        )
        try:
            with pytest.raises(LinkTimeoutError):
                client.wait_heartbeat()
        finally:
            client.close()


def test_landing_reports_landed_state_and_disarms(scene):
    with sitl_thread(scene, TCP_ANY) as v:
        client = _client(v)
        try:
            assert client.landed_state == ON_GROUND
            _take_off(client)
            assert client.land(timeout=30)
            on_ground = lambda: not client.armed and client.landed_state == ON_GROUND  # noqa: E731
            assert client.wait(on_ground, 10, vehicle_time=True)
            assert not v.crashed and v.landed
        finally:
            client.close()


def test_a_client_after_garbage_from_another_gets_its_first_commands_answered(scene):
    # one TCP client sends the start of a MAVLink 2 frame that claims 255 payload bytes and a
    # signature, and leaves; the next one's first DO_SET_MODE and ARM must each be answered
    garbage = bytes([0xFD, 255, 0x01, 0, 0, 0, 0, 0, 0])
    with sitl_thread(scene, TCP_ANY) as v:
        port = v.address.port
        with socket.create_connection(("127.0.0.1", port)) as first:
            first.sendall(garbage)
        opts = ClientOptions(allow_arming=True, command_timeout=5.0, command_retries=1)
        client = VehicleClient(f"tcp:127.0.0.1:{port}", opts)  # one attempt per command
        try:
            client.wait_heartbeat(20)
            client.set_mode("guided")  # the client's first command
            client.wait_position(20)
            client.arm()
            assert v.armed and v.mode == "guided"
        finally:
            client.close()
        assert v.conn.clients == 2
