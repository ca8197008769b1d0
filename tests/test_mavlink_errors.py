"""Clear errors, never a hang: no consent, a refused command, a silent peer, a missing peer."""

from __future__ import annotations

import threading

import pytest
from click.testing import CliRunner
from pymavlink import mavutil
from test_mavlink_support import (
    listening_client,
    load_small,
    peer_of,
    refusing_tcp_port,
    sitl_thread,
    small_scene,
)

from mfrl.cli import main
from mfrl.config import Config, RungConfig
from mfrl.errors import ConfigError
from mfrl.mavlink.client import ClientOptions, VehicleClient
from mfrl.mavlink.errors import (
    CommandRefusedError,
    CommandTimeoutError,
    ConsentError,
    LinkTimeoutError,
    MavlinkError,
    VehicleError,
)
from mfrl.mavlink.protocol import mavlink
from mfrl.rungs.mavlink import MavlinkRung, prepare

pytestmark = pytest.mark.timeout(180)


def test_arming_without_consent_is_refused_with_a_clear_message(tmp_path):
    scene = load_small(tmp_path)
    with sitl_thread(scene) as vehicle:
        rung = MavlinkRung(scene, RungConfig(connect=peer_of(vehicle.address)))
        assert not rung.dry_run  # loopback: a live run, so consent is what stops it
        with pytest.raises(ConsentError, match=r"refusing to arm .*--allow-real-vehicle"):
            rung.step(0)
        with pytest.raises(ConsentError):  # and it stays refused
            rung.step(0)
        rung.close()
        assert not vehicle.armed and vehicle.setpoints_received == 0


def test_a_refused_command_names_the_vehicle_and_quotes_its_statustext(tmp_path):
    scene = load_small(tmp_path)
    with sitl_thread(scene) as vehicle:
        opts = ClientOptions(allow_arming=True, command_timeout=0.5, command_retries=3)
        client = VehicleClient(peer_of(vehicle.address), opts)
        try:
            prepare(client, 10)  # heartbeat, message rates, the EKF's position
            with pytest.raises(CommandRefusedError, match=r"refused the take-off.*not armed"):
                client.takeoff(1.0)  # disarmed on the ground
            client.set_mode("land")
            with pytest.raises(CommandRefusedError, match=r"refused arming.*LAND not armable"):
                client.arm()
        finally:
            client.close()


def _silent_peer(port: int, stop: threading.Event) -> None:
    """A vehicle that sends heartbeats (20 a second) and never answers anything."""
    conn = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=1)
    while not stop.wait(0.05):
        conn.mav.heartbeat_send(mavlink.MAV_TYPE_QUADROTOR, 3, 0, 4, 3)
    conn.close()


def test_an_unanswered_command_times_out_with_a_clear_error():
    client = listening_client(ClientOptions(command_timeout=0.3, command_retries=2))
    stop = threading.Event()
    peer = threading.Thread(target=_silent_peer, args=(client.address.port, stop), daemon=True)
    peer.start()
    try:
        client.wait_heartbeat(5)
        with pytest.raises(CommandTimeoutError, match=r"did not acknowledge .*after 2 attempts"):
            client.set_message_interval(mavlink.MAVLINK_MSG_ID_ATTITUDE, 10)
        with pytest.raises(LinkTimeoutError, match="no valid local position"):
            client.wait_position(0.5)
        assert client.get_param("FS_GCS_ENABLE", timeout=0.2) is None
    finally:
        stop.set()
        client.close()
        peer.join()


def _takeoff_peer(port: int, stop: threading.Event, climbs: bool) -> None:
    """A vehicle whose acknowledgement of the first take-off is lost: it refuses the repeat
    (as ArduPilot refuses a second take-off) and then, if ``climbs``, reports climbing."""
    conn = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=1)
    climbing = False
    while not stop.is_set():
        conn.mav.heartbeat_send(mavlink.MAV_TYPE_QUADROTOR, 3, 0, 4, 3)
        m = conn.recv_match(type="COMMAND_LONG", blocking=True, timeout=0.05)
        if m is not None and m.command == mavlink.MAV_CMD_NAV_TAKEOFF and m.confirmation > 0:
            conn.mav.command_ack_send(m.command, mavlink.MAV_RESULT_FAILED)
            climbing = climbs  # the state report follows the refusal
        if climbing:
            conn.mav.extended_sys_state_send(0, mavlink.MAV_LANDED_STATE_TAKEOFF)
    conn.close()


@pytest.mark.parametrize("climbs", [True, False])
def test_a_refused_repeat_of_a_command_that_took_effect_is_success(climbs):
    opts = ClientOptions(allow_arming=True, command_timeout=0.4, command_retries=3)
    client = listening_client(opts)
    stop = threading.Event()
    port = client.address.port
    peer = threading.Thread(target=_takeoff_peer, args=(port, stop, climbs), daemon=True)
    peer.start()
    try:
        client.wait_heartbeat(5)
        if climbs:
            client.takeoff(1.0)  # the first copy took effect: no error
        else:
            with pytest.raises(CommandRefusedError, match="refused the take-off"):
                client.takeoff(1.0)
    finally:
        stop.set()
        client.close()
        peer.join()


def test_no_peer_gives_a_clear_error_naming_it():
    client = listening_client(ClientOptions(connect_timeout=0.5))
    port = client.address.port
    try:
        with pytest.raises(
            LinkTimeoutError, match=f"no MAVLink heartbeat from udpin:127.0.0.1:{port}"
        ):
            client.wait_heartbeat()
    finally:
        client.close()
    with (
        refusing_tcp_port() as closed,
        pytest.raises(MavlinkError, match=f"cannot open tcp:127.0.0.1:{closed}: .*refused"),
    ):
        VehicleClient(f"tcp:127.0.0.1:{closed}", ClientOptions(connect_timeout=0.3))


def test_bad_mavlink_settings_name_their_key():
    with pytest.raises(ConfigError, match=r"rungs\[1\]\.connect.*unknown scheme 'udpx'"):
        Config(ladder=["grid", "mavlink"], rungs=[RungConfig(), RungConfig(connect="udpx:a:1")])
    with pytest.raises(ConfigError, match=r"rungs\[0\]\.altitude.*outside fence_alt"):
        Config(ladder=["mavlink"], rungs=[RungConfig(altitude=5.0, fence_alt=[0.5, 2.0])])
    with pytest.raises(ConfigError, match=r"setpoint_rate.*> 2 Hz"):
        Config(ladder=["mavlink"], rungs=[RungConfig(setpoint_rate=1.0)])
    result = CliRunner().invoke(main, ["run", "--ladder", "grid", "--connect", "tcp:x:1"])
    assert result.exit_code == 2 and "has no mavlink rung" in result.output


def test_fly_dry_run_prints_the_checklist_and_what_it_would_send_but_sends_none(tmp_path):
    scene_path = small_scene(tmp_path)
    config = tmp_path / "fly.toml"
    config.write_text("max_samples = 300\nmax_episode_steps = 40\n[eval]\nepisodes = 1\n")
    with sitl_thread(load_small(tmp_path)) as vehicle:
        result = CliRunner().invoke(
            main,
            [
                "fly",
                "--connect",
                peer_of(vehicle.address),
                "--config",
                str(config),
                "--scene",
                str(scene_path),
                "--ladder",
                "grid",
                "--dry-run",
                "--out",
                str(tmp_path / "run"),
                "--quiet",
            ],
        )
        assert result.exit_code == 0, result.output
        assert not vehicle.armed and vehicle.setpoints_received == 0
        assert vehicle.mode == "stabilize"  # not even a mode change
    out = result.output
    assert "DRY RUN" in out
    for item in ("[ OK ] link", "[ OK ] autopilot", "ArduPilot 4.7.0", "[ OK ] position estimate"):
        assert item in out, out
    assert "[WARN] link-loss failsafe" in out and "FS_GCS_ENABLE = 0" in out
    assert "[WARN] geofence" in out and "[ OK ] rangefinders" in out
    assert "dry run: would send COMMAND_LONG MAV_CMD_DO_SET_MODE" in out
    assert "MAV_CMD_COMPONENT_ARM_DISARM(1)" in out and "MAV_CMD_NAV_TAKEOFF" in out
    assert "dry run: would stream" in out and "mask 0x0DF8" in out
    assert "converged=True" in out and "eval on the vehicle: success=1.00" in out


def test_fly_on_loopback_without_consent_stops_after_the_checklist(tmp_path):
    scene_path = small_scene(tmp_path)
    with sitl_thread(load_small(tmp_path)) as vehicle:
        result = CliRunner().invoke(
            main,
            ["fly", "--connect", peer_of(vehicle.address), "--scene", str(scene_path), "--quiet"],
        )
        assert not vehicle.armed
    assert result.exit_code == 2
    assert "[ OK ] link" in result.output and "add --allow-real-vehicle" in result.output


def test_ctrl_c_in_a_step_lands_the_vehicle(tmp_path, monkeypatch):
    scene = load_small(tmp_path)
    with sitl_thread(scene) as vehicle:
        rung = MavlinkRung(scene, RungConfig(connect=peer_of(vehicle.address), allow_arming=True))
        rung.step(0)  # airborne, one cell north
        assert vehicle.armed and not vehicle.landed

        def interrupted(*args):
            raise KeyboardInterrupt

        monkeypatch.setattr(rung, "_move", interrupted)
        with pytest.raises(KeyboardInterrupt):
            rung.step(0)
        assert not vehicle.armed and vehicle.landed and vehicle.mode == "land"
        assert not vehicle.crashed and rung.client is None  # landed, link closed


def test_a_pilot_taking_over_stops_the_rung_without_landing(tmp_path):
    scene = load_small(tmp_path)
    with sitl_thread(scene) as vehicle:
        rung = MavlinkRung(scene, RungConfig(connect=peer_of(vehicle.address), allow_arming=True))
        rung.step(0)
        vehicle.command(mavlink.MAV_CMD_DO_SET_MODE, (1, 5, 0, 0, 0, 0, 0))  # RC: LOITER
        with pytest.raises(VehicleError, match=r"left guided flight.*hold"):
            rung.step(2)
        assert vehicle.mode == "hold" and vehicle.armed  # left alone, still flying
        assert rung.client is None
