"""What ``mfrl sitl`` imitates differently for ArduPilot Copter and for PX4: one profile each.

A :class:`SitlProfile` carries an autopilot's differences as the real SITLs showed them
(docs/flying.md): its flight modes and mode encoding (the ground side's
:class:`~mfrl.mavlink.autopilots.Autopilot`), its parameters with their types and its integer
encoding, the hover wander, when it reports a position and can arm after boot, how it takes off,
which setpoints it takes, its fence, and its failsafes. The vehicle (:mod:`mfrl.sitl.vehicle`)
asks its profile and never compares autopilot names.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from mfrl.mavlink.autopilots import ARDUPILOT, PX4, Autopilot
from mfrl.mavlink.protocol import mavlink

__all__ = ["ARDUPILOT_SITL", "PROFILES", "PX4_SITL", "SitlProfile"]

#: Simulated s after boot until the estimator reports a position when ``boot_time`` is 0.
EKF_READY_AFTER = 2.0
#: ArduPilot's SITL home (CMAC): where the SITL vehicle is on Earth.
HOME_LAT, HOME_LON, HOME_AMSL = -35.363261, 149.165230, 584.0

_I8, _I16, _I32 = (
    mavlink.MAV_PARAM_TYPE_INT8,
    mavlink.MAV_PARAM_TYPE_INT16,
    mavlink.MAV_PARAM_TYPE_INT32,
)
_LOCAL_NED, _LOCAL_OFFSET_NED = mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_LOCAL_OFFSET_NED
_BODY_NED, _BODY_OFFSET_NED = mavlink.MAV_FRAME_BODY_NED, mavlink.MAV_FRAME_BODY_OFFSET_NED


@dataclass(frozen=True)
class SitlProfile:
    """One autopilot as ``mfrl sitl`` imitates it (the base: what both do)."""

    key: str  # the --autopilot name
    title: str  # as the first line names it
    autopilot: Autopilot
    params: dict[str, float]  # defaults (failsafes and fence off, as on the autopilots)
    param_types: dict[str, int]  # the integer ones (the others are REAL32)
    #: Cold start as the real SITLs were measured: simulated s after boot until the estimator
    #: has a position and pre-arm checks pass.
    boot_time: float
    wander: float  # m of hover wander holding a position (about two standard deviations)
    initial_mode: str
    version: tuple[int, int]  # AUTOPILOT_VERSION major, minor
    frames: tuple[int, ...]  # SET_POSITION_TARGET_LOCAL_NED frames it takes
    velocity_timeout: float  # s a velocity target lasts
    booting_state: int  # HEARTBEAT.system_status while not ready
    idle_disarm_text: str  # why it disarms when armed on the ground without a take-off
    #: Repeated every 30 s while the estimator is not ready (None: says nothing)
    prearm_text: str | None = None
    #: Takes off in this mode, and switches to ``after_takeoff_mode`` at the altitude (PX4)
    takeoff_mode: str | None = None
    after_takeoff_mode: str | None = None
    #: NAV_TAKEOFF needs this mode (ArduPilot: GUIDED)
    takeoff_needs_mode: str | None = None
    #: Guided flight is offboard control: entered only after a second of setpoints at more
    #: than 2 Hz, left when they stop for COM_OF_LOSS_T (PX4)
    offboard: bool = False
    #: Arms this fraction of the boot time after boot, before it is ready (PX4; None: ready)
    armable_fraction: float | None = None
    #: Once disarmed, back in the pilot's last mode that allows arming and is no take-off
    #: (PX4's user mode intention: OFFBOARD after a LAND or a failsafe landing)
    returns_to_user_mode: bool = False
    #: Its estimator's origin lies this far below the ground, m, and its height estimate rises
    #: this fast, m/s (PX4 SIH: on the ground it reported 0.6 m up after boot, 0.2 m more after
    #: five minutes)
    origin_below_ground: float = 0.0
    height_drift: float = 0.0
    #: ... and rises this much more as a take-off starts, m, for the rest of the flight: the
    #: take-off ends at its altitude by the estimate, this much lower above the ground (PX4 SIH
    #: behind a lossy link: 0.4 m and 1 m while it sat spinning up on the ground)
    takeoff_rise: float = 0.0
    prevents_arming: tuple[str, ...] = ()  # modes it cannot arm in (PX4: LAND, RTL)
    #: Older names of its parameters, each to its name (``--param`` takes either; the vehicle
    #: reports only the new one, as the real autopilot does)
    param_aliases: dict[str, str] = field(default_factory=dict)

    @property
    def param_encoding(self) -> str:
        return self.autopilot.param_encoding

    def positioned(self, t: float, boot_time: float) -> bool:
        """A local position is reported (ArduPilot: once its EKF has an origin)."""
        return self.ready(t, boot_time)

    def ready(self, t: float, boot_time: float) -> bool:
        """The estimator is ready and pre-arm checks pass."""
        return t >= (boot_time or EKF_READY_AFTER)

    def armable(self, t: float, boot_time: float) -> bool:
        return self.ready(t, boot_time)

    def takeoff_altitude(self, param7: float, params: dict[str, float], amsl: float) -> float:
        """NAV_TAKEOFF's altitude above the take-off point, m (NaN: none), for a vehicle
        that estimates it stands ``amsl`` m above mean sea level."""
        return param7

    def stuck_takeoff(self, far: bool, ready: bool) -> bool:
        """A take-off accepted that then does not climb."""
        return False

    def inside_fence(self, params: dict[str, float], n: float, e: float, d: float) -> bool:
        return True

    def counts_gcs_heartbeat(self, source_system: int, params: dict[str, float]) -> bool:
        return True

    def gcs_failsafe(self, params: dict[str, float]) -> tuple[bool, float, str]:
        """(enabled, timeout s, action) of the link-loss failsafe."""
        return False, math.inf, "land"

    def mode_after_disarm(self, name: str) -> bool:
        """A mode the vehicle returns to once disarmed, when the pilot chose it."""
        return name not in self.prevents_arming and name != self.takeoff_mode

    def offboard_loss_action(self, params: dict[str, float]) -> tuple[str, str | None]:
        """The mode taken when offboard setpoints stop, and the mode the heartbeat shows (None:
        that one)."""
        return "land", None


@dataclass(frozen=True)
class ArduPilotSitl(SitlProfile):
    """ArduPilot Copter 4.7: GUIDED, relative take-off altitude, a fence that drops targets
    outside it, GCS failsafe ``FS_GCS_ENABLE`` counting system ``MAV_GCS_SYSID`` only (4.7's name
    of ``SYSID_MYGCS``)."""

    def inside_fence(self, params: dict[str, float], n: float, e: float, d: float) -> bool:
        if not params["FENCE_ENABLE"]:
            return True
        return math.hypot(n, e) <= params["FENCE_RADIUS"] and -d <= params["FENCE_ALT_MAX"]

    def counts_gcs_heartbeat(self, source_system: int, params: dict[str, float]) -> bool:
        return source_system == params.get("MAV_GCS_SYSID", 255)

    def gcs_failsafe(self, params: dict[str, float]) -> tuple[bool, float, str]:
        enable = int(params["FS_GCS_ENABLE"])
        return bool(enable), params["FS_GCS_TIMEOUT"], "rtl" if enable == 1 else "land"


@dataclass(frozen=True)
class Px4Sitl(SitlProfile):
    """PX4 with SIH: OFFBOARD, take-off altitude above mean sea level, a position within a
    second of boot and arming at a quarter of the boot time, before its estimator is ready (a
    take-off then does not climb)."""

    def positioned(self, t: float, boot_time: float) -> bool:
        return t >= EKF_READY_AFTER

    def armable(self, t: float, boot_time: float) -> bool:
        return t >= max(EKF_READY_AFTER, (self.armable_fraction or 1.0) * boot_time)

    def takeoff_altitude(self, param7: float, params: dict[str, float], amsl: float) -> float:
        if math.isfinite(param7):
            return param7 - amsl
        return params["MIS_TAKEOFF_ALT"]

    def stuck_takeoff(self, far: bool, ready: bool) -> bool:
        # PX4 accepts it, stays "ready for takeoff" and disarms after COM_DISARM_PRFLT: a
        # target far away (0, 0 is on the equator) asks for a climb of almost nothing
        return far or not ready

    def inside_fence(self, params: dict[str, float], n: float, e: float, d: float) -> bool:
        hor, ver = params["GF_MAX_HOR_DIST"], params["GF_MAX_VER_DIST"]
        return (not hor or math.hypot(n, e) <= hor) and (not ver or -d <= ver)

    def gcs_failsafe(self, params: dict[str, float]) -> tuple[bool, float, str]:
        enable = int(params["NAV_DLL_ACT"])
        return bool(enable), params["COM_DL_LOSS_T"], {1: "hold", 2: "rtl"}.get(enable, "land")

    def offboard_loss_action(self, params: dict[str, float]) -> tuple[str, str | None]:
        # COM_OBL_RC_ACT: 3 return, 4 land, 5 hold; position, altitude and manual mode (0-2)
        # need RC, so without one PX4 lands, its heartbeat showing that mode (and CRITICAL)
        act = int(params["COM_OBL_RC_ACT"])
        fallback = {0: "posctl", 1: "altctl", 2: "manual"}.get(act)
        if fallback is not None:
            return "land", fallback
        return {3: "rtl", 5: "hold"}.get(act, "land"), None


ARDUPILOT_SITL = ArduPilotSitl(
    key="ardupilot",
    title="ArduPilot Copter",
    autopilot=ARDUPILOT,
    params={
        "SYSID_THISMAV": 1,
        "MAV_GCS_SYSID": 255,
        "FS_GCS_ENABLE": 0,
        "FS_GCS_TIMEOUT": 5.0,
        "FENCE_ENABLE": 0,
        "FENCE_TYPE": 7,
        "FENCE_RADIUS": 300.0,
        "FENCE_ALT_MAX": 100.0,
        "FENCE_ACTION": 1,
        "RNGFND1_TYPE": 10,
        "RNGFND1_MAX_CM": 600,
        "RNGFND1_ORIENT": 25,
        "WPNAV_SPEED": 500.0,
        "WP_YAW_BEHAVIOR": 0,
        "RTL_ALT": 1500,
        "BATT_MONITOR": 4,
        "DISARM_DELAY": 10,
        "LAND_SPEED": 50,
    },
    param_types={
        "SYSID_THISMAV": _I16,
        "MAV_GCS_SYSID": _I16,
        "FS_GCS_ENABLE": _I8,
        "FENCE_ENABLE": _I8,
        "FENCE_TYPE": _I8,
        "FENCE_ACTION": _I8,
        "RNGFND1_TYPE": _I8,
        "RNGFND1_MAX_CM": _I16,
        "RNGFND1_ORIENT": _I8,
        "WP_YAW_BEHAVIOR": _I8,
        "RTL_ALT": _I32,
        "BATT_MONITOR": _I8,
        "DISARM_DELAY": _I8,
        "LAND_SPEED": _I16,
    },
    # ArduPilot Copter SITL waits 40-45 s for its GPS origin (no LOCAL_POSITION_NED until then)
    boot_time=45.0,
    wander=0.05,
    initial_mode="stabilize",
    version=(4, 7),
    frames=(_LOCAL_NED, _LOCAL_OFFSET_NED, _BODY_NED, _BODY_OFFSET_NED),
    velocity_timeout=3.0,
    booting_state=mavlink.MAV_STATE_BOOT,
    idle_disarm_text="auto-disarm",
    prearm_text="PreArm: EKF3 waiting for GPS config data",
    takeoff_needs_mode="guided",
    param_aliases={"SYSID_MYGCS": "MAV_GCS_SYSID"},  # renamed in 4.7
)
PX4_SITL = Px4Sitl(
    key="px4",
    title="PX4",
    autopilot=PX4,
    params={
        "MAV_SYS_ID": 1,
        "NAV_DLL_ACT": 0,
        "COM_DL_LOSS_T": 10,
        "COM_OF_LOSS_T": 1.0,
        "COM_OBL_RC_ACT": 0,
        "GF_ACTION": 1,
        "GF_MAX_HOR_DIST": 0.0,
        "GF_MAX_VER_DIST": 0.0,
        "MPC_XY_VEL_MAX": 12.0,
        "MIS_TAKEOFF_ALT": 2.5,
        "COM_DISARM_PRFLT": 10.0,
        "SENS_EN_SF1XX": 0,
    },
    param_types={
        "MAV_SYS_ID": _I32,
        "NAV_DLL_ACT": _I32,
        "COM_DL_LOSS_T": _I32,
        "COM_OBL_RC_ACT": _I32,
        "GF_ACTION": _I32,
        "SENS_EN_SF1XX": _I32,
    },
    # PX4 SIH reported a position within a second and could arm a few seconds after start
    boot_time=8.0,
    wander=0.3,
    initial_mode="hold",
    version=(1, 15),
    frames=(_LOCAL_NED, _BODY_NED),
    velocity_timeout=math.inf,
    booting_state=mavlink.MAV_STATE_STANDBY,
    idle_disarm_text="auto preflight disarming",
    takeoff_mode="takeoff",
    after_takeoff_mode="hold",
    offboard=True,
    armable_fraction=0.25,
    returns_to_user_mode=True,
    origin_below_ground=0.6,
    height_drift=0.0005,
    prevents_arming=("land", "rtl"),
)
#: The profiles by ``mfrl sitl --autopilot`` name.
PROFILES: dict[str, SitlProfile] = {p.key: p for p in (ARDUPILOT_SITL, PX4_SITL)}
