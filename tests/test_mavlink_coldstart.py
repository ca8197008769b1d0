"""What the real autopilots taught ``mfrl sitl`` and the rung: a cold start (waited for, with
progress, before arming), a take-off accepted but never climbing, hover wander, a lossy relay,
the recommended failsafes. Against ``mfrl sitl`` on loopback."""

from __future__ import annotations

import math
import socket

import numpy as np
import pytest
from test_mavlink_support import WireTap, load_small, peer_of, sitl_thread

import mfrl.rungs.mavlink.airborne as airborne
from mfrl.config import RungConfig
from mfrl.mavlink.client import ClientOptions, VehicleClient
from mfrl.mavlink.errors import LinkTimeoutError, VehicleError
from mfrl.mavlink.failsafes import recommended, set_failsafes
from mfrl.mavlink.prepare import home_amsl
from mfrl.mavlink.protocol import mavlink
from mfrl.mavlink.readiness import readiness
from mfrl.mavlink.relay import LossyRelay
from mfrl.rungs.base import ACTION_NAMES
from mfrl.rungs.mavlink import MavlinkRung, prepare
from mfrl.sitl import HOME_AMSL

N, S, E, W = (ACTION_NAMES.index(a) for a in "NSEW")
pytestmark = pytest.mark.timeout(180)


@pytest.fixture
def scene(tmp_path):
    return load_small(tmp_path)


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_a_cold_start_is_waited_for_with_progress_then_flown(scene, autopilot):
    said: list[str] = []
    # booting for 150 simulated s (7.5 s at 20x): not ready, then ready
    with sitl_thread(scene, autopilot=autopilot, boot_time=150) as v:
        # what a client hears while it boots (the rung's own connection waits for a position,
        # which ArduPilot sends only once it is ready)
        peek = VehicleClient(peer_of(v.address), ClientOptions(connect_timeout=20.0))
        try:
            peek.wait_heartbeat()
            peek.wait(lambda: "SYS_STATUS" in peek.messages, 20.0)
            early = readiness(peek)
        finally:
            peek.close()
        rc = RungConfig(connect=peer_of(v.address), allow_arming=True, command_timeout=0.3)
        rung = MavlinkRung(scene, rc, echo=said.append)
        try:
            tr = rung.step(N)
            assert v.time >= 150  # it armed only once the vehicle was ready
        finally:
            rung.close()
    assert not early.ready and early.reasons
    assert rung.grid.cell_of(tr.next_state) == (rung.grid.cell_of((-2.0, -1.0)))


def test_not_ready_in_time_is_one_line_saying_what(scene):
    with sitl_thread(scene, autopilot="ardupilot", boot_time=1e6) as v:
        rc = RungConfig(connect=peer_of(v.address), ready_timeout=1.0)
        with pytest.raises(LinkTimeoutError, match=r"no valid local position.*EKF") as err:
            MavlinkRung(scene, rc, echo=lambda _: None)
    assert "\n" not in str(err.value)


def test_a_take_off_accepted_but_not_climbing_is_retried_once_then_disarmed(scene, monkeypatch):
    # as PX4 does when asked before its estimator converged; the readiness wait is skipped here
    with sitl_thread(scene, autopilot="px4", boot_time=400) as v:
        monkeypatch.setattr(  # arms 100 s after boot, ready only after 400 s
            airborne, "wait_ready", lambda client, *a, **k: client.wait(v._armable, 60)
        )
        rc = RungConfig(connect=peer_of(v.address), allow_arming=True, command_timeout=0.3)
        rung = MavlinkRung(scene, rc, echo=lambda _: None)
        try:
            with pytest.raises(VehicleError, match=r"accepted the take-off.*twice.*not climb"):
                rung.step(N)
            assert rung.client is None  # the rung is dead, the link closed
        finally:
            rung.close()
        assert not v.armed and v.landed


def test_lossy_relay_forwards_both_ways_and_loses_its_share():
    with (
        socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as vehicle,
        socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as learner,
    ):
        learner.bind(("127.0.0.1", 0))  # bound first: no port picked and hoped free
        relay = LossyRelay(("127.0.0.1", 0), learner.getsockname(), loss=0.3, seed=3)
        learner.setblocking(False)
        vehicle.setblocking(False)
        try:
            for i in range(100):  # the vehicle speaks first (as PX4 does); loopback delivers
                vehicle.sendto(b"v%d" % i, relay.listen)  # at once, so no waiting is needed
            relay.pump(0.0)
            down = [learner.recvfrom(100) for _ in range(relay.counts.down)]
            src = down[0][1]
            for i in range(100):
                learner.sendto(b"g%d" % i, src)
            relay.pump(0.0)
            up = [vehicle.recv(100) for _ in range(relay.counts.up)]
        finally:
            relay.stop()
    c = relay.counts
    assert c.down + c.down_lost == 100 and c.up + c.up_lost == 100
    assert 10 < c.down_lost < 50 and 10 < c.up_lost < 50
    assert all(d.startswith(b"v") for d, _ in down) and all(u.startswith(b"g") for u in up)


def test_take_off_and_moves_through_the_relay_with_20_percent_loss(scene):
    # both ends bound before anything is sent: the learner's side is learned from its packets
    relay = LossyRelay(("127.0.0.1", 0), None, loss=0.2, seed=2)
    with relay, sitl_thread(scene, f"udpout:127.0.0.1:{relay.listen[1]}", autopilot="px4"):
        rc = RungConfig(
            connect=f"udpout:127.0.0.1:{relay.ground_side[1]}",
            allow_arming=True,
            command_timeout=0.3,
            command_retries=10,
        )
        rung = MavlinkRung(scene, rc, echo=lambda _: None)
        try:
            cells = [rung.grid.cell_of(rung.step(a).next_state) for a in (N, E)]
        finally:
            rung.close()
    assert cells == [rung.grid.cell_of((-2.0, -1.0)), rung.grid.cell_of((-1.0, -1.0))]
    assert relay.counts.up_lost > 0 and relay.counts.down_lost > 0


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_set_failsafes_writes_the_recommended_values_and_reads_them_back(scene, autopilot):
    if not hasattr(VehicleClient, "set_param"):
        pytest.skip("needs typed parameter writes (VehicleClient.set_param)")
    with sitl_thread(scene, autopilot=autopilot, boot_time=0) as v:
        client = VehicleClient(peer_of(v.address), ClientOptions(command_timeout=0.5))
        try:
            prepare(client, 10.0)
            lines = set_failsafes(client)
        finally:
            client.close()
        recs = recommended(client.autopilot)
        assert len(lines) == len(recs)
        for rec in recs:  # ArduPilot 4.7 names SYSID_MYGCS MAV_GCS_SYSID
            assert np.isclose(v.params[v.profile.param_aliases.get(rec.name, rec.name)], rec.value)
        assert any(line.startswith("set MAV_GCS_SYSID") for line in lines) == (
            autopilot == "ardupilot"
        )


def test_px4_take_off_is_sent_here_as_nan_not_at_zero_zero_where_px4_does_not_climb(scene):
    with sitl_thread(scene, autopilot="px4", boot_time=0) as v:
        opts = ClientOptions(allow_arming=True, command_timeout=0.3)
        client = VehicleClient(peer_of(v.address), opts)
        tap = WireTap(client.conn)
        try:
            prepare(client, 10.0)
            client.arm()
            amsl = HOME_AMSL + 1.0
            client.send_command(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, 0, 0, amsl)
            assert client.wait(lambda: v._stuck_takeoff, 10.0)  # accepted, "ready for takeoff"
            assert v.landed and not v.taking_off
            client.takeoff(1.0, home_amsl(client))  # ours: latitude and longitude NaN, "here"
            assert client.wait(lambda: v.altitude > 0.5, 20.0)
        finally:
            client.close()
    ours = [m for _, m in tap.of_type("COMMAND_LONG") if m.command == 22][-1]
    assert math.isnan(ours.param5) and math.isnan(ours.param6)
