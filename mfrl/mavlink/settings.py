"""The mavlink rung's settings, resolved from a :class:`~mfrl.config.RungConfig` and the scene."""

from __future__ import annotations

from dataclasses import dataclass, replace

from mfrl.config import Config, RungConfig
from mfrl.errors import ConfigError
from mfrl.mavlink.address import Address, parse_address
from mfrl.mavlink.frames import Anchor
from mfrl.mavlink.safety import Fence
from mfrl.world.scene import Scene

__all__ = ["FlightSettings", "flight_settings", "with_connect"]


@dataclass(frozen=True)
class FlightSettings:
    """Everything the rung needs to fly (see :class:`~mfrl.config.RungConfig` for the keys)."""

    address: Address
    altitude: float
    anchor: Anchor
    fence: Fence
    max_speed: float
    allow_arming: bool
    dry_run: bool
    link_loss_timeout: float
    link_loss_action: str
    link_return_timeout: float
    connect_timeout: float
    ready_timeout: float
    command_timeout: float
    command_retries: int
    setpoint_rate: float
    move_timeout: float
    arrival_tolerance: float | None  # None: per autopilot (mfrl.rungs.mavlink.ARRIVAL)
    arrival_speed: float | None
    gcs_system_id: int
    vehicle_system_id: int
    signing_key_file: str


def flight_settings(rc: RungConfig, scene: Scene, start: tuple[float, float]) -> FlightSettings:
    """Resolve ``auto`` values; ``start`` is the take-off point (the start cell's centre)."""
    address = parse_address(rc.connect)
    altitude = float(scene.altitude if rc.altitude == "auto" else rc.altitude)
    fence_alt = [0.5 * altitude, altitude + 1.0] if rc.fence_alt == "auto" else rc.fence_alt
    box = list(scene.bounds) if rc.fence == "auto" else rc.fence
    fence = Fence(*(float(v) for v in box), float(fence_alt[0]), float(fence_alt[1]))
    if not fence.alt_min <= altitude <= fence.alt_max:
        raise ConfigError("altitude", f"{altitude} m is outside the fence's altitudes {fence}")
    if not fence.contains(*start):
        raise ConfigError("fence", f"the take-off point {start} is outside the fence {fence}")
    dry_run = (not address.is_loopback()) if rc.dry_run == "auto" else bool(rc.dry_run)
    return FlightSettings(
        address=address,
        altitude=altitude,
        anchor=Anchor(start, rc.heading_deg, (rc.anchor_ned[0], rc.anchor_ned[1])),
        fence=fence,
        max_speed=rc.max_speed,
        allow_arming=rc.allow_arming,
        dry_run=dry_run,
        link_loss_timeout=rc.link_loss_timeout,
        link_loss_action=rc.link_loss_action,
        link_return_timeout=rc.link_return_timeout,
        connect_timeout=rc.connect_timeout,
        ready_timeout=rc.ready_timeout,
        command_timeout=rc.command_timeout,
        command_retries=rc.command_retries,
        setpoint_rate=rc.setpoint_rate,
        move_timeout=rc.move_timeout,
        arrival_tolerance=None if rc.arrival_tolerance == "auto" else rc.arrival_tolerance,
        arrival_speed=None if rc.arrival_speed == "auto" else rc.arrival_speed,
        gcs_system_id=rc.gcs_system_id,
        vehicle_system_id=rc.vehicle_system_id,
        signing_key_file=rc.signing_key_file,
    )


def with_connect(cfg: Config, connect: str | None, **changes: object) -> Config:
    """``cfg`` with ``connect`` (and other RungConfig ``changes``) set on every mavlink rung."""
    if connect is None and not changes:
        return cfg
    if connect is not None:
        try:
            parse_address(connect)
        except ValueError as e:
            raise ConfigError("--connect", str(e)) from None
        changes = {"connect": connect, **changes}
    if "mavlink" not in cfg.ladder:
        raise ConfigError("--connect", f"the ladder {','.join(cfg.ladder)} has no mavlink rung")
    rungs = [cfg.rung(i) for i in range(len(cfg.ladder))]
    rungs = [
        replace(rc, **changes) if name == "mavlink" else rc  # type: ignore[arg-type]
        for name, rc in zip(cfg.ladder, rungs, strict=True)
    ]
    return replace(cfg, rungs=rungs)
