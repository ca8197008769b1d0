"""The keys of a ``mavlink`` rung (docs/flying.md): the link address, timeouts, rates, the
fence and the flight altitude, each checked with one line naming the key."""

from __future__ import annotations

from mfrl.config.limits import BIG, MAX_LENGTH, Range, check_range
from mfrl.config.sections import RungConfig
from mfrl.errors import ConfigError


def validate_mavlink(prefix: str, r: RungConfig) -> None:
    """The mavlink rung's keys (docs/flying.md)."""
    from mfrl.mavlink.address import parse_address  # no pymavlink import

    try:
        parse_address(r.connect)
    except ValueError as e:
        raise ConfigError(f"{prefix}.connect", str(e)) from None
    for key in (
        "max_speed",
        "link_loss_timeout",
        "link_return_timeout",
        "connect_timeout",
        "ready_timeout",
        "command_timeout",
    ):
        check_range(f"{prefix}.{key}", getattr(r, key), Range(0, BIG, low_open=True))
    for key in ("arrival_tolerance", "arrival_speed"):
        check_range(
            f"{prefix}.{key}", getattr(r, key), Range(0, MAX_LENGTH, low_open=True, auto=True)
        )
    if not 2.0 < r.setpoint_rate <= 1000.0:
        raise ConfigError(
            f"{prefix}.setpoint_rate",
            f"must be > 2 Hz (PX4 leaves OFFBOARD) and <= 1000 Hz, got {r.setpoint_rate}",
        )
    check_range(f"{prefix}.move_timeout", r.move_timeout, Range(0, BIG))
    check_range(f"{prefix}.command_retries", r.command_retries, Range(1, 1000, integer=True))
    if r.altitude != "auto" and not (r.altitude > 0 and r.altitude <= MAX_LENGTH):
        raise ConfigError(f"{prefix}.altitude", f'must be > 0 or "auto", got {r.altitude}')
    check_range(f"{prefix}.heading_deg", r.heading_deg, Range(-360, 360))
    length = Range(-MAX_LENGTH, MAX_LENGTH)
    if len(r.anchor_ned) != 2 or not all(v in length for v in r.anchor_ned):
        raise ConfigError(
            f"{prefix}.anchor_ned",
            f"needs [north, east] in m, each in {length}, got {r.anchor_ned}",
        )
    if r.fence != "auto" and (
        len(r.fence) != 4
        or not all(v in length for v in r.fence)
        or not (r.fence[0] < r.fence[2] and r.fence[1] < r.fence[3])
    ):
        raise ConfigError(
            f"{prefix}.fence",
            f'needs [xmin, ymin, xmax, ymax] with min < max or "auto", got {r.fence}',
        )
    if r.fence_alt != "auto" and (
        len(r.fence_alt) != 2
        or not all(v in length for v in r.fence_alt)
        or not 0 <= r.fence_alt[0] < r.fence_alt[1]
    ):
        raise ConfigError(
            f"{prefix}.fence_alt",
            f'needs [min, max] with 0 <= min < max or "auto", got {r.fence_alt}',
        )
    if "\0" in r.signing_key_file:
        raise ConfigError(f"{prefix}.signing_key_file", "must be a file path")
    known = r.fence_alt != "auto" and r.altitude != "auto"
    if known and not r.fence_alt[0] <= r.altitude <= r.fence_alt[1]:  # type: ignore[index]
        raise ConfigError(
            f"{prefix}.altitude",
            f"{r.altitude} m is outside fence_alt {r.fence_alt}: no setpoint could be sent",
        )
    for key, low in (("gcs_system_id", 1), ("vehicle_system_id", 0)):
        v = getattr(r, key)
        check_range(f"{prefix}.{key}", v, Range(low, 255, integer=True))
