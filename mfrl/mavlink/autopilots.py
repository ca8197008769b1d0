"""The autopilot families the rung flies, ArduPilot Copter and PX4, and what differs between them.

Modes are named by what the rung needs (``guided``, ``hold``, ``land``, ``rtl``, ...) and mapped
to each autopilot's own mode through pymavlink's tables (``mavutil.mode_mapping_acm`` for
ArduPilot Copter, ``mavutil.px4_map`` for PX4):

===========  ======================  ==========================================
name         ArduPilot Copter        PX4 (``custom_mode = main << 16 | sub << 24``)
===========  ======================  ==========================================
guided       GUIDED (4)              OFFBOARD (main 6)
hold         LOITER (5)              AUTO.LOITER (main 4, sub 3)
land         LAND (9)                AUTO.LAND (main 4, sub 6)
rtl          RTL (6)                 AUTO.RTL (main 4, sub 5)
===========  ======================  ==========================================

Everything else the ground side does differently per autopilot is an attribute of its
:class:`Autopilot` (no code compares autopilot names): the take-off altitude's datum, whether
guided flight needs a setpoint stream first, the estimator report, the extra telemetry, the
arrival tolerance that fits its hover wander, its default parameter encoding.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from pymavlink import mavutil

from mfrl.mavlink.protocol import mavlink

__all__ = ["ARDUPILOT", "AUTOPILOTS", "PX4", "Autopilot", "autopilot_for"]

#: The two ways an autopilot puts an integer parameter into PARAM_VALUE's float field.
BYTEWISE, C_CAST = "bytewise", "c-cast"


@dataclass(frozen=True)
class Autopilot:
    """One autopilot family as the ground side sees it (the base encodes modes as ArduPilot:
    ``custom_mode`` is the mode number)."""

    name: str
    autopilot_id: int  # HEARTBEAT.autopilot: a MAV_AUTOPILOT_* value
    modes: dict[str, tuple[int, int]]  # our name -> (main, sub); ArduPilot: (number, 0)
    takeoff_amsl: bool  # NAV_TAKEOFF param7 is above mean sea level (PX4), not relative
    guided_needs_stream: bool  # PX4 OFFBOARD: setpoints must stream before and during
    arm_in_guided: bool  # ArduPilot: GUIDED before arming (its NAV_TAKEOFF needs it)
    param_encoding: str  # how it packs integer parameters unless it announces otherwise
    estimator_message: str  # its estimator report (flags: ESTIMATOR_STATUS_FLAGS bits)
    #: the position estimate is only valid once the estimator report says so (ArduPilot)
    needs_estimator_report: bool
    #: SYS_STATUS has the pre-arm bit in ``health`` only, not in ``present`` (PX4)
    prearm_in_health_only: bool
    extra_rates: dict[str, float] = field(default_factory=dict)  # telemetry to ask for, Hz
    #: (arrival distance, m; arrival speed, m/s) that fit its hover wander (docs/flying.md)
    arrival: tuple[float, float] = (0.15, 0.3)
    min_major_version: int = 0  # older firmware gets a preflight warning

    def custom_mode(self, name: str) -> int:
        main, _ = self.modes[name]
        return main

    def set_mode_params(self, name: str) -> tuple[float, float, float]:
        """``MAV_CMD_DO_SET_MODE`` params 1-3."""
        main, sub = self.modes[name]
        return float(mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float(main), float(sub)

    def mode_of(self, main: int, sub: int) -> int:
        """The ``custom_mode`` of ``DO_SET_MODE`` params 2 and 3."""
        return main

    def mode_name(self, custom_mode: int) -> str:
        """Our name of a heartbeat's ``custom_mode`` (or the autopilot's number)."""
        for name in self.modes:
            if self.is_mode(custom_mode, name):
                return name
        return f"mode {custom_mode}"

    def is_mode(self, custom_mode: int, name: str) -> bool:
        return custom_mode == self.custom_mode(name)


@dataclass(frozen=True)
class Px4Autopilot(Autopilot):
    """PX4: ``custom_mode`` packs the main mode in bits 16-23, the sub mode in bits 24-31; a
    mode named without a sub mode (OFFBOARD) matches any sub mode."""

    def custom_mode(self, name: str) -> int:
        main, sub = self.modes[name]
        return self.mode_of(main, sub)

    def mode_of(self, main: int, sub: int) -> int:
        return (main << 16) | (sub << 24)

    def mode_name(self, custom_mode: int) -> str:
        for name in self.modes:
            if self.is_mode(custom_mode, name):
                return name
        return f"mode {(custom_mode >> 16) & 0xFF}.{(custom_mode >> 24) & 0xFF}"

    def is_mode(self, custom_mode: int, name: str) -> bool:
        main, sub = self.modes[name]
        got_main, got_sub = (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF
        return got_main == main and (sub == 0 or got_sub == sub)


def _ardupilot_modes(names: dict[str, str]) -> dict[str, tuple[int, int]]:
    number = {v: k for k, v in mavutil.mode_mapping_acm.items()}
    return {ours: (number[theirs], 0) for ours, theirs in names.items()}


def _px4_modes(names: dict[str, str]) -> dict[str, tuple[int, int]]:
    return {ours: mavutil.px4_map[theirs][1:] for ours, theirs in names.items()}


ARDUPILOT = Autopilot(
    "ArduPilot",
    mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
    _ardupilot_modes(
        {
            "stabilize": "STABILIZE",
            "guided": "GUIDED",
            "hold": "LOITER",
            "rtl": "RTL",
            "land": "LAND",
            "brake": "BRAKE",
        }
    ),
    takeoff_amsl=False,
    guided_needs_stream=False,
    arm_in_guided=True,
    param_encoding=C_CAST,
    estimator_message="EKF_STATUS_REPORT",
    needs_estimator_report=True,
    prearm_in_health_only=False,
    extra_rates={"EKF_STATUS_REPORT": 1.0},
    arrival=(0.15, 0.3),
    min_major_version=4,
)
PX4 = Px4Autopilot(
    "PX4",
    mavlink.MAV_AUTOPILOT_PX4,
    _px4_modes(
        {
            "manual": "MANUAL",
            "altctl": "ALTCTL",
            "posctl": "POSCTL",
            "guided": "OFFBOARD",
            "takeoff": "TAKEOFF",
            "hold": "LOITER",
            "rtl": "RTL",
            "land": "LAND",
        }
    ),
    takeoff_amsl=True,
    guided_needs_stream=True,
    arm_in_guided=False,
    param_encoding=BYTEWISE,
    estimator_message="ESTIMATOR_STATUS",
    needs_estimator_report=False,
    prearm_in_health_only=True,
    extra_rates={"ESTIMATOR_STATUS": 1.0, "HOME_POSITION": 0.5},
    # PX4 SIH wandered up to 1 m at up to 0.9 m/s holding a position setpoint (docs/flying.md)
    arrival=(0.45, 0.8),
)
#: The families the rung flies, by HEARTBEAT.autopilot.
AUTOPILOTS: dict[int, Autopilot] = {ap.autopilot_id: ap for ap in (ARDUPILOT, PX4)}


def autopilot_for(autopilot_id: int) -> Autopilot | None:
    """The family of a heartbeat's ``autopilot`` field, or None if we cannot fly it."""
    return AUTOPILOTS.get(autopilot_id)
