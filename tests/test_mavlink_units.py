"""The mavlink layer's pieces on their own: addresses, frames, modes, the clock, the carrot."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from mfrl.config import Config, RungConfig
from mfrl.errors import ConfigError
from mfrl.mavlink.address import parse_address
from mfrl.mavlink.autopilots import ARDUPILOT, PX4
from mfrl.mavlink.clock import VehicleClock
from mfrl.mavlink.frames import Anchor, beam_of_rotation, beam_world_direction, rotation_of
from mfrl.mavlink.safety import Carrot
from mfrl.mavlink.settings import with_connect


def test_connection_strings():
    a = parse_address("udpin:0.0.0.0:14550")
    assert (a.scheme, a.host, a.port, a.listens) == ("udpin", "0.0.0.0", 14550, True)
    assert not a.is_loopback()  # a wildcard bind hears the network
    assert parse_address("udpout:127.0.0.1:14540").is_loopback()
    assert parse_address("tcp:localhost:5760").is_loopback()
    assert parse_address("tcpin:0.0.0.0:5760").pymavlink() == "tcpin:0.0.0.0:5760"
    s = parse_address("/dev/ttyUSB0,57600")
    assert (s.is_serial, s.device, s.baud, s.is_loopback()) == (True, "/dev/ttyUSB0", 57600, False)
    assert parse_address("/dev/ttyACM0").baud == 57600
    assert str(parse_address("COM3,921600")) == "COM3,921600"
    for bad, why in (
        ("", "empty"),
        ("tcp:5760", "HOST:PORT"),
        ("udpin:0.0.0.0:0", "not in 1..65535"),
        ("tcp:host:x", "not a number"),
        ("udp:1.2.3.4:5", "not supported"),
        ("/dev/ttyUSB0,fast", "baud rate"),
    ):
        with pytest.raises(ValueError, match=why):
            parse_address(bad)


@given(
    st.floats(-50, 50),
    st.floats(-50, 50),
    st.floats(0, 10),
    st.floats(-360, 360),
    st.floats(-20, 20),
    st.floats(-20, 20),
)
def test_scene_and_ned_frames_round_trip(x, y, alt, heading, an, ae):
    a = Anchor((-2.0, -2.0), heading, (an, ae))
    assert a.to_scene(*a.to_ned(x, y, alt)) == pytest.approx((x, y, alt), abs=1e-9)


def test_frames_follow_the_heading():
    north = Anchor((0.0, 0.0), 0.0)
    assert north.to_ned(1.0, 0.0, 2.0) == pytest.approx((0.0, 1.0, -2.0))  # x east
    assert north.to_ned(0.0, 1.0, 0.0) == pytest.approx((1.0, 0.0, -0.0))  # y north
    east = Anchor((0.0, 0.0), 90.0, (5.0, 0.0))  # scene +y points east
    assert east.to_ned(0.0, 1.0, 1.0) == pytest.approx((5.0, 1.0, -1.0))
    assert east.to_ned(1.0, 0.0, 1.0) == pytest.approx((4.0, 0.0, -1.0))  # +x south
    assert north.yaw_to_scene(math.pi / 2) == pytest.approx(0.0)  # nose east = scene +x
    assert east.yaw_to_scene(math.pi / 2) == pytest.approx(math.pi / 2)
    assert east.yaw_to_ned(east.yaw_to_scene(0.3)) == pytest.approx(0.3)


def test_rangefinder_orientations():
    assert [rotation_of(b) for b in range(9)] == [0, 7, 6, 5, 4, 3, 2, 1, 25]
    assert all(beam_of_rotation(rotation_of(b)) == b for b in range(9))
    assert beam_of_rotation(24) is None  # upward: not used
    assert beam_world_direction(2, 0.0, 0.0, 0.0) == pytest.approx((0.0, 1.0, 0.0))  # left
    _, dy, dz = beam_world_direction(0, 0.0, math.radians(10), 0.0)  # nose up 10 deg
    assert dz == pytest.approx(math.sin(math.radians(10))) and dy == pytest.approx(0.0)
    _, _, dz = beam_world_direction(6, math.radians(10), 0.0, 0.0)  # right wing down
    assert dz == pytest.approx(-math.sin(math.radians(10)))


def test_flight_modes_of_both_autopilots():
    assert ARDUPILOT.custom_mode("guided") == 4 and ARDUPILOT.custom_mode("land") == 9
    assert ARDUPILOT.custom_mode("rtl") == 6 and ARDUPILOT.mode_name(4) == "guided"
    assert PX4.custom_mode("guided") == 6 << 16
    assert PX4.custom_mode("land") == (4 << 16) | (6 << 24)
    assert PX4.is_mode((4 << 16) | (3 << 24), "hold") and not PX4.is_mode(6 << 16, "hold")
    assert PX4.set_mode_params("hold") == (1.0, 4.0, 3.0)
    assert PX4.takeoff_amsl and not ARDUPILOT.takeoff_amsl


def test_vehicle_clock_estimates_a_speed_up():
    clock = VehicleClock()
    assert clock.now(0.0) == 0.0 and clock.rate == 1.0
    for k in range(21):
        clock.update(k * 1000, wall=k * 0.05)  # 1 s of vehicle time every 50 ms
    assert clock.rate == pytest.approx(20.0)
    assert clock.now(1.05) == pytest.approx(21.0)
    assert clock.wall_seconds(1.0) == pytest.approx(0.05)
    clock.update(100, wall=1.1)  # rebooted
    assert clock.now(1.1) == pytest.approx(0.1)


def test_carrot_moves_at_its_speed_and_stops_at_the_end():
    c = Carrot((0.0, 0.0, -1.0), (2.0, 0.0, -1.0), 0.5, t0=10.0)
    assert c.duration == pytest.approx(4.0)
    assert c.at(9.0) == pytest.approx((0.0, 0.0, -1.0))
    assert c.at(11.0) == pytest.approx((0.5, 0.0, -1.0))
    assert c.at(20.0) == (2.0, 0.0, -1.0) and c.done(14.0) and not c.done(13.9)


def test_connect_option_sets_every_mavlink_rung():
    cfg = Config(ladder=["grid", "mavlink"])
    out = with_connect(cfg, "tcp:127.0.0.1:5760", allow_arming=True)
    assert out.rungs[1].connect == "tcp:127.0.0.1:5760" and out.rungs[1].allow_arming
    assert out.rungs[0] == RungConfig()
    assert with_connect(cfg, None) is cfg
    with pytest.raises(ConfigError, match="--connect"):
        with_connect(cfg, "bogus:1")
    toml = out.to_toml()
    assert 'connect = "tcp:127.0.0.1:5760"' in toml and "anchor_ned" in toml
