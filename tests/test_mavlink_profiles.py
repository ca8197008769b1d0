"""What ``mfrl sitl`` imitates of each autopilot, as the real ones did it (docs/flying.md §9):
each a profile; PX4 back in OFFBOARD once landed, its fallback-mode heartbeat after the
offboard stream stops, its estimator's origin below the ground and its drifting height."""

from __future__ import annotations

import pytest
from pymavlink import mavutil
from test_mavlink_support import peer_of, sitl_thread

from mfrl.config import RungConfig
from mfrl.mavlink.autopilots import ARDUPILOT, PX4
from mfrl.mavlink.errors import CommandRefusedError
from mfrl.mavlink.protocol import mavlink
from mfrl.mavlink.safety import SafetyGate
from mfrl.rungs.base import ACTION_NAMES
from mfrl.rungs.mavlink import MavlinkRung
from mfrl.sitl import PROFILES
from mfrl.world.scene import load_scene
from scenes import scene_xml

N, S, E, W = (ACTION_NAMES.index(a) for a in "NSEW")
pytestmark = pytest.mark.timeout(300)
#: PX4 leaves OFFBOARD after 1 s (COM_OF_LOSS_T) without a setpoint: 0.5 s of wall time here,
#: more than a loaded machine's pauses
PX4_SPEEDUP = 2


@pytest.fixture
def scene(tmp_path):
    """5 x 5 open cells of 1 m (PX4's hover wander keeps clear of walls)."""
    path = tmp_path / "open.xml"
    path.write_text(
        scene_xml("", half=2.5, custom='\n    <numeric name="mfrl:altitude" data="1.0"/>')
    )
    return load_scene(path)


def test_modes_come_from_pymavlinks_tables():
    acm = {name: number for number, name in mavutil.mode_mapping_acm.items()}
    assert ARDUPILOT.custom_mode("guided") == acm["GUIDED"]
    assert ARDUPILOT.custom_mode("hold") == acm["LOITER"]
    assert PX4.set_mode_params("guided")[1:] == mavutil.px4_map["OFFBOARD"][1:]
    assert PX4.mode_name(PX4.custom_mode("posctl")) == "posctl"
    for profile in PROFILES.values():
        assert profile.initial_mode in profile.autopilot.modes
        assert set(profile.param_types) <= set(profile.params)
        assert profile.autopilot.autopilot_id in (
            mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
            mavlink.MAV_AUTOPILOT_PX4,
        )


def _rung(scene, v, **keys) -> MavlinkRung:
    rc = RungConfig(connect=peer_of(v.address), allow_arming=True, **keys)
    return MavlinkRung(scene, rc, echo=lambda _: None)


def test_px4_is_back_in_offboard_once_landed_and_the_rung_takes_off_again(scene):
    with sitl_thread(scene, autopilot="px4", speedup=PX4_SPEEDUP) as v:
        rung = _rung(scene, v)
        try:
            rung.step(N)
            client = rung.client
            assert client.land()
            assert client.wait(lambda: not client.armed and client.in_mode("guided"), 30)
            assert not v.crashed
            assert client.heartbeat.system_status == mavlink.MAV_STATE_UNINIT
            with pytest.raises(CommandRefusedError, match="offboard"):
                client.arm()  # OFFBOARD without a setpoint stream
        finally:
            rung.close()
        rung = _rung(scene, v)  # a new flight from there: HOLD, arm, take off
        try:
            tr = rung.step(E)
            assert not tr.info["blocked"] and v.armed and v.mode == "guided"
        finally:
            rung.close()


@pytest.mark.parametrize(("action", "shown"), [(0, "posctl"), (4, "land")])
def test_px4_offboard_loss_lands_showing_its_fallback_mode(scene, action, shown):
    params = {"COM_OBL_RC_ACT": action}
    with sitl_thread(scene, autopilot="px4", speedup=PX4_SPEEDUP, params=params) as v:
        rung = _rung(scene, v)
        try:
            rung.step(N)
            client = rung.client
            client.stop_stream()
            assert client.wait(lambda: client.in_mode(shown) and v.mode == "land", 20)
            critical = client.heartbeat.system_status == mavlink.MAV_STATE_CRITICAL
            assert critical == (shown != "land")  # a failsafe that needs RC it has not got
            assert client.wait(lambda: not client.armed, 60)
            assert client.wait(lambda: client.in_mode("guided"), 10)  # the pilot's mode again
        finally:
            if rung.client is not None:
                rung.client.flew = False  # it landed itself
            rung.close()


def test_altitude_is_above_the_ground_not_the_estimators_origin(scene):
    # PX4 SIH: origin 0.6 m below the ground; here the height estimate also rises 2 cm/s, and
    # the downward rangefinder keeps the rung at its altitude above the floor
    with sitl_thread(scene, autopilot="px4", speedup=PX4_SPEEDUP, height_drift=0.02) as v:
        rung = _rung(scene, v)
        try:
            heights = []
            for action in (N, E, S, W, N, E, S, W):
                rung.step(action)
                heights.append(v.altitude)  # the true height above the floor
            lp = rung.client.local_position()
            assert -lp.z > 1.0 + 0.6  # the estimate: higher than the floor by the bias
        finally:
            rung.close()
    drift = v.height_drift * v.time
    assert drift > 0.5  # without following the ground it would have flown that much lower
    assert all(abs(h - 1.0) < 0.3 for h in heights), heights


def test_a_take_off_ending_short_of_the_altitude_climbs_the_rest_in_guided_flight(
    scene, monkeypatch
):
    # PX4 SIH: its height estimate rose while it spun up on the ground, so its take-off held
    # its altitude by the estimate 0.4-1 m too low; the rangefinder sees it, the rung climbs on
    sent: list[float] = []  # each setpoint's altitude above the datum, as the gate checked it
    check = SafetyGate.check

    def checked(gate: SafetyGate, n: float, e: float, d: float, t: float) -> None:
        check(gate, n, e, d, t)
        sent.append(gate.anchor.to_scene(n, e, d)[2])

    monkeypatch.setattr(SafetyGate, "check", checked)
    rise = 0.6  # its take-off holds 0.4 m above the floor: below the fence's 0.5 m
    with sitl_thread(scene, autopilot="px4", speedup=PX4_SPEEDUP, takeoff_rise=rise) as v:
        rung = _rung(scene, v)
        try:
            tr = rung.step(N)
            first = v.altitude  # the true height above the floor
            rung.step(E)
            second = v.altitude
        finally:
            rung.close()
    assert not tr.info["blocked"] and not tr.info.get("timeout")
    assert abs(first - 1.0) < 0.3 and abs(second - 1.0) < 0.3, (first, second)
    assert sent and all(0.5 <= a <= 2.0 for a in sent)  # the fence's altitudes


def test_guided_mode_refused_for_too_few_setpoints_is_asked_again(scene, monkeypatch):
    # a lossy link or a busy host: PX4 has not yet seen enough of the stream when the rung asks
    # for OFFBOARD; the rung streams on and asks again, and the move is flown
    from mfrl.sitl.inbox import Inbox

    real = Inbox._offboard_ready
    refused = []

    def first_too_few(self):
        if not refused:
            refused.append(self.time)
            return False
        return real(self)

    monkeypatch.setattr(Inbox, "_offboard_ready", first_too_few)
    with sitl_thread(scene, autopilot="px4", speedup=PX4_SPEEDUP) as v:
        rung = _rung(scene, v)
        try:
            tr = rung.step(N)
        finally:
            rung.close()
    assert refused
    assert not tr.info["blocked"] and not tr.info.get("timeout")
