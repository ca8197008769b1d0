"""Parameters by their type: PX4 packs integers bytewise, ArduPilot casts them; the checklist
prints what the vehicle holds, and a parameter the vehicle does not answer for is a warning."""

from __future__ import annotations

import struct
import threading

import pytest
from pymavlink import mavutil
from test_mavlink_support import listening_client, load_small, peer_of, sitl_thread

from mfrl.config import RungConfig
from mfrl.mavlink.autopilots import ARDUPILOT, PX4
from mfrl.mavlink.client import ClientOptions, VehicleClient
from mfrl.mavlink.errors import MavlinkError
from mfrl.mavlink.params import (
    BYTEWISE,
    C_CAST,
    decode_param,
    encode_param,
    param_encoding,
    param_message,
    value_bytes,
)
from mfrl.mavlink.preflight import format_checklist, preflight
from mfrl.mavlink.protocol import mavlink
from mfrl.mavlink.settings import flight_settings
from mfrl.rungs.mavlink import prepare

pytestmark = pytest.mark.timeout(180)
T = mavlink  # MAV_PARAM_TYPE_* constants
#: (type, value, its struct format): one of each integer type, at awkward values
INTEGERS = [
    (T.MAV_PARAM_TYPE_UINT8, 200, "<B"),
    (T.MAV_PARAM_TYPE_INT8, -3, "<b"),
    (T.MAV_PARAM_TYPE_UINT16, 60000, "<H"),
    (T.MAV_PARAM_TYPE_INT16, -300, "<h"),
    (T.MAV_PARAM_TYPE_UINT32, 4_000_000_000, "<I"),
    (T.MAV_PARAM_TYPE_INT32, 2, "<i"),
    (T.MAV_PARAM_TYPE_INT32, -1, "<i"),  # all bits set: a NaN as a float
    (T.MAV_PARAM_TYPE_INT32, -5_000_000, "<i"),  # a signalling NaN as a float
]


def _bytewise(value: int, fmt: str) -> bytes:
    """What PX4 puts in the float field: the integer's bytes, zero-padded."""
    packed = struct.pack(fmt, value)
    return packed + bytes(4 - len(packed))


@pytest.mark.parametrize(("ptype", "value", "fmt"), INTEGERS)
def test_integers_decode_and_encode_by_type_in_both_encodings(ptype, value, fmt):
    raw = _bytewise(value, fmt)
    got = decode_param(raw, ptype, BYTEWISE)
    assert got == value and isinstance(got, int)
    assert encode_param(value, ptype, BYTEWISE) == raw
    if ptype != T.MAV_PARAM_TYPE_UINT32:  # 4e9 is not a float32
        cast = struct.pack("<f", float(value))  # ArduPilot: the value as a float
        assert decode_param(cast, ptype, C_CAST) == value
        assert encode_param(value, ptype, C_CAST) == cast


def test_reals_and_bad_integers():
    raw = struct.pack("<f", 2.5)
    for encoding in (BYTEWISE, C_CAST):
        assert decode_param(raw, T.MAV_PARAM_TYPE_REAL32, encoding) == 2.5
        assert encode_param(2.5, T.MAV_PARAM_TYPE_REAL32, encoding) == raw
    with pytest.raises(ValueError, match="not an integer"):
        encode_param(2.5, T.MAV_PARAM_TYPE_INT32, BYTEWISE)
    with pytest.raises(ValueError, match="out of the range of INT8"):
        encode_param(200, T.MAV_PARAM_TYPE_INT8, C_CAST)
    with pytest.raises(ValueError, match="not a finite number"):
        encode_param(float("nan"), T.MAV_PARAM_TYPE_REAL32, C_CAST)


def test_the_encoding_is_what_autopilot_version_announces_else_the_familys():
    bytewise = T.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
    c_cast = T.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST
    assert param_encoding(PX4) == BYTEWISE and param_encoding(ARDUPILOT) == C_CAST
    assert param_encoding(None) == C_CAST
    assert param_encoding(PX4, c_cast) == C_CAST and param_encoding(ARDUPILOT, bytewise) == BYTEWISE
    assert param_encoding(PX4, 0) == BYTEWISE  # announces neither: the family's


def test_the_four_bytes_go_on_the_wire_as_they_are():
    # a float conversion would quiet this signalling NaN and change the integer
    raw = _bytewise(-5_000_000, "<i")
    assert struct.pack("<f", struct.unpack("<f", raw)[0]) != raw
    sender, receiver = mavlink.MAVLink(None, 1, 1), mavlink.MAVLink(None)
    for msg in (
        sender.param_value_encode(b"CAL_ID", 0.0, T.MAV_PARAM_TYPE_INT32, 1, 0),
        sender.param_set_encode(1, 1, b"CAL_ID", 0.0, T.MAV_PARAM_TYPE_INT32),
    ):
        (m,) = receiver.parse_buffer(param_message(msg, raw).pack(sender))
        assert value_bytes(m) == raw
        assert decode_param(value_bytes(m), m.param_type, BYTEWISE) == -5_000_000


def _px4_peer(port: int, stop: threading.Event, values: dict[str, tuple[int, float]]) -> None:
    """A PX4 that answers PARAM_REQUEST_READ the way PX4 does, packing integers bytewise (its
    floats built here with struct, not by mfrl)."""
    conn = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=1)
    names = list(values)
    while not stop.is_set():
        conn.mav.heartbeat_send(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4, 0, 0, 3)
        m = conn.recv_match(type="PARAM_REQUEST_READ", blocking=True, timeout=0.05)
        if m is None or m.param_id not in values:
            continue
        ptype, field = values[m.param_id]
        conn.mav.param_value_send(
            m.param_id.encode(), field, ptype, len(names), names.index(m.param_id)
        )
    conn.close()


def test_a_px4_peer_s_byte_packed_integers_read_as_integers():
    values = {}
    for k, (ptype, value, fmt) in enumerate(INTEGERS[:-1]):  # pymavlink sends floats: no sNaN
        values[f"P{k}"] = (ptype, struct.unpack("<f", _bytewise(value, fmt))[0])
    values["GF_ACTION"] = (T.MAV_PARAM_TYPE_INT32, 2.802596928649634e-45)  # 2, as PX4 sends it
    values["MIS_TAKEOFF_ALT"] = (T.MAV_PARAM_TYPE_REAL32, 2.5)
    client = listening_client(ClientOptions(command_timeout=1.0))
    stop = threading.Event()
    peer = threading.Thread(target=_px4_peer, args=(client.address.port, stop, values), daemon=True)
    peer.start()
    try:
        client.wait_heartbeat(10)
        assert client.param_encoding == BYTEWISE
        for k, (_, value, _) in enumerate(INTEGERS[:-1]):
            assert client.get_param(f"P{k}") == value
        assert client.get_param("GF_ACTION") == 2
        assert client.get_param("MIS_TAKEOFF_ALT") == 2.5
    finally:
        stop.set()
        client.close()
        peer.join()


def _prepared(vehicle, **opts) -> VehicleClient:
    client = VehicleClient(peer_of(vehicle.address), ClientOptions(command_timeout=1.0, **opts))
    prepare(client, 20.0)
    return client


def test_mfrl_sitl_as_px4_packs_integers_bytewise_and_the_client_sets_them(tmp_path):
    with sitl_thread(load_small(tmp_path), autopilot="px4", params={"GF_ACTION": 2}) as v:
        client = _prepared(v)
        try:
            assert client.get_param("GF_ACTION") == 2
            m = client.params["GF_ACTION"]  # on the wire: the int32's bytes
            assert m.param_type == T.MAV_PARAM_TYPE_INT32
            assert value_bytes(m) == b"\x02\x00\x00\x00"
            assert client.get_param("MIS_TAKEOFF_ALT") == 2.5
            assert client.set_param("NAV_DLL_ACT", 3) == 3
            assert v.params["NAV_DLL_ACT"] == 3
            assert client.get_param("NAV_DLL_ACT") == 3
            assert client.set_param("COM_OF_LOSS_T", 0.5) == 0.5 == v.params["COM_OF_LOSS_T"]
            with pytest.raises(MavlinkError, match=r"cannot set NAV_DLL_ACT.*not an integer"):
                client.set_param("NAV_DLL_ACT", 2.5)
            assert v.params["NAV_DLL_ACT"] == 3
            version = client.request_message(
                mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION, "AUTOPILOT_VERSION"
            )
            assert version.capabilities & T.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
            assert client.param_encoding == BYTEWISE
        finally:
            client.close()


def test_mfrl_sitl_as_ardupilot_casts_integers(tmp_path):
    with sitl_thread(load_small(tmp_path)) as v:
        client = _prepared(v)
        try:
            assert client.get_param("MAV_GCS_SYSID") == 255  # 4.7's name of SYSID_MYGCS
            m = client.params["MAV_GCS_SYSID"]
            assert m.param_type == T.MAV_PARAM_TYPE_INT16 and m.param_value == 255.0
            assert client.set_param("FENCE_ENABLE", 1) == 1 and v.params["FENCE_ENABLE"] == 1
            assert client.get_param("FENCE_RADIUS") == 300.0
            assert client.param_encoding == C_CAST
        finally:
            client.close()


def test_a_dry_run_sets_no_parameter(tmp_path):
    said: list[str] = []
    with sitl_thread(load_small(tmp_path), autopilot="px4") as v:
        client = _prepared(v, dry_run=True, echo=said.append)
        try:
            assert client.set_param("NAV_DLL_ACT", 3) is None
            assert said == ["dry run: would send PARAM_SET NAV_DLL_ACT = 3"]
            assert v.params["NAV_DLL_ACT"] == 0
        finally:
            client.close()


def _checklist(vehicle, scene, monkeypatch, silent: set[str] | None = None) -> str:
    """The checklist against ``vehicle``; the parameters in ``silent`` go unanswered, as on a
    lossy radio (all of them if ``silent`` is None)."""
    client = _prepared(vehicle)
    real = client.get_param

    def get_param(name: str, timeout: float | None = None) -> float | None:
        return None if silent is None or name in silent else real(name, timeout)

    monkeypatch.setattr(client, "get_param", get_param)
    try:
        start = tuple(float(v) for v in scene.start)  # the start cell centre
        settings = flight_settings(RungConfig(connect=peer_of(vehicle.address)), scene, start)
        return format_checklist(preflight(client, settings))
    finally:
        client.close()


def test_the_checklist_prints_px4_integers_as_integers(tmp_path, monkeypatch):
    scene = load_small(tmp_path)
    params = {"GF_ACTION": 2, "GF_MAX_HOR_DIST": 50, "GF_MAX_VER_DIST": 10, "NAV_DLL_ACT": 3}
    with sitl_thread(scene, autopilot="px4", params=params) as v:
        out = _checklist(v, scene, monkeypatch, set())
    print(out)
    assert "[ OK ] geofence            GF_ACTION = 2, GF_MAX_HOR_DIST 50 m" in out
    assert "[ OK ] speed limit         MPC_XY_VEL_MAX = 12 m/s" in out
    assert "[ OK ] link-loss failsafe  NAV_DLL_ACT = 3 after 10 s" in out
    assert "e-45" not in out


@pytest.mark.parametrize(
    ("autopilot", "params", "silent", "expected"),
    [
        (
            "ardupilot",
            {"FENCE_ENABLE": 1, "FS_GCS_ENABLE": 5},
            {"FENCE_RADIUS", "FENCE_ALT_MAX", "WPNAV_SPEED", "MAV_GCS_SYSID", "FS_GCS_TIMEOUT"},
            [
                "[WARN] geofence            FENCE_ENABLE = 1, FENCE_RADIUS not reported, "
                "FENCE_ALT_MAX not reported;",
                "FENCE_RADIUS and FENCE_ALT_MAX not reported: cannot tell",
                "[WARN] speed limit         WPNAV_SPEED not reported",
                "[WARN] link-loss failsafe  FS_GCS_ENABLE = 5, SYSID_MYGCS not reported",
            ],
        ),
        (
            "px4",
            {"GF_ACTION": 2, "GF_MAX_HOR_DIST": 50, "NAV_DLL_ACT": 3},
            {"GF_MAX_VER_DIST", "MPC_XY_VEL_MAX", "COM_DL_LOSS_T"},
            [
                "[WARN] geofence            GF_ACTION = 2, GF_MAX_HOR_DIST 50 m, "
                "GF_MAX_VER_DIST not reported;",
                "[WARN] speed limit         MPC_XY_VEL_MAX not reported",
                "[ OK ] link-loss failsafe  NAV_DLL_ACT = 3 after ? s",
            ],
        ),
        ("ardupilot", {}, None, ["[WARN] geofence            FENCE_ENABLE not reported"]),
        ("px4", {}, None, ["[WARN] link-loss failsafe  NAV_DLL_ACT not reported"]),
    ],
)
def test_an_unanswered_parameter_is_a_warning_not_a_crash(
    tmp_path, monkeypatch, autopilot, params, silent, expected
):
    scene = load_small(tmp_path)
    with sitl_thread(scene, autopilot=autopilot, params=params) as v:
        out = _checklist(v, scene, monkeypatch, silent)
    print(out)
    for text in expected:
        assert text in out
    if silent is None:  # nothing answered: every parameter item warns
        for item in ("geofence", "speed limit", "link-loss failsafe"):
            assert f"[WARN] {item}" in out


def test_mfrl_sitl_as_ardupilot_4_7_takes_the_old_name_of_its_gcs_system_id(tmp_path):
    with sitl_thread(load_small(tmp_path), params={"SYSID_MYGCS": 200}) as v:
        assert v.params["MAV_GCS_SYSID"] == 200 and "SYSID_MYGCS" not in v.params
        assert v.profile.counts_gcs_heartbeat(200, v.params)
        assert not v.profile.counts_gcs_heartbeat(255, v.params)
