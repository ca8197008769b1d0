"""``mfrl sitl`` (a MAVLink vehicle in the loop) and ``mfrl fly`` (the real vehicle as top rung).

See docs/flying.md.
"""

from __future__ import annotations

import logging
import signal
import sys
import threading
from dataclasses import replace
from pathlib import Path

import click

from mfrl.config import DEFAULT_SCENE
from mfrl.errors import ConfigError, MfrlError

__all__ = ["fly", "sitl"]


def _params(values: tuple[str, ...]) -> dict[str, float]:
    out = {}
    for item in values:
        name, sep, value = item.partition("=")
        try:
            if not sep:
                raise ValueError
            out[name.strip()] = float(value)
        except ValueError:
            raise ConfigError("--param", f"needs NAME=NUMBER, got {item!r}") from None
    return out


@click.command("sitl")
@click.option(
    "--connect",
    default="udpout:127.0.0.1:14550",
    show_default=True,
    help="The vehicle's side: udpout:HOST:PORT (as PX4 SITL) or tcpin:HOST:PORT (as ArduPilot); "
    "a listening port 0 picks a free port, named on the first line.",
)
@click.option("--scene", default=DEFAULT_SCENE, show_default=True, help="Scene file or name.")
@click.option(
    "--autopilot",
    type=click.Choice(["ardupilot", "px4"]),
    default="ardupilot",
    show_default=True,
    help="Whose MAVLink dialect of modes and rules to speak.",
)
@click.option("--speedup", type=float, default=1.0, show_default=True, help="Simulated s per s.")
@click.option("--loss", type=float, default=0.0, show_default=True, help="Packet loss each way.")
@click.option(
    "--latency", type=float, default=0.0, show_default=True, help="Latency each way, sim. ms."
)
@click.option("--wind", type=float, default=0.0, show_default=True, help="Steady wind, m/s.")
@click.option(
    "--wind-direction", type=float, default=0.0, show_default=True, help="Toward, deg CCW from +x."
)
@click.option("--gusts", type=float, default=0.0, show_default=True, help="Gust peak, m/s.")
@click.option(
    "--turbulence", type=float, default=0.0, show_default=True, help="Dryden W20, m/s (0: none)."
)
@click.option(
    "--heading", type=float, default=0.0, show_default=True, help="Bearing of the scene's +y."
)
@click.option("--level", type=int, help="Obstacle level (default: the scene's highest).")
@click.option("--param", "params", multiple=True, metavar="NAME=VALUE", help="Set a parameter.")
@click.option("--seed", type=int, default=0, show_default=True)
@click.option("--log", "event_log", type=click.Path(path_type=Path), help="Event log (JSONL).")
@click.option("--duration", type=float, help="Stop after this many simulated seconds.")
@click.option(
    "--signing-key-file",
    type=click.Path(path_type=Path),
    help="MAVLink 2 signing key: 64 hex digits or a passphrase.",
)
@click.option(
    "--boot-time",
    type=float,
    help="Simulated s until ready to fly (default: as the real autopilot was measured).",
)
@click.option("--wander", type=float, help="Hover wander, m (default: the real autopilot's).")
def sitl(
    connect,
    scene,
    autopilot,
    speedup,
    loss,
    latency,
    wind,
    wind_direction,
    gusts,
    turbulence,
    heading,
    level,
    params,
    seed,
    event_log,
    duration,
    signing_key_file,
    boot_time,
    wander,
) -> None:
    """A MAVLink multicopter on the MuJoCo physics, for rehearsing `mfrl fly`.

    Runs until Ctrl-C. `kill -USR1 PID` cuts the link (both ways) or restores it.
    """
    from mfrl.config import resolve_scene
    from mfrl.mavlink.address import parse_address
    from mfrl.mavlink.protocol import load_signing_key
    from mfrl.sitl import SitlOptions, SitlVehicle
    from mfrl.world.scene import load_scene
    from mfrl.world.wind import WindParams

    try:
        parse_address(connect, any_port=True)
    except ValueError as e:
        raise ConfigError("--connect", str(e)) from None
    if not 0.0 <= loss < 1.0:
        raise ConfigError("--loss", f"must be in [0, 1), got {loss}")
    if not speedup > 0 or latency < 0:
        raise ConfigError("--speedup" if not speedup > 0 else "--latency", "must be positive")
    sc = load_scene(resolve_scene(scene))
    windp = None
    if wind > 0 or gusts > 0 or turbulence > 0:
        windp = WindParams(
            speed=wind,
            direction_deg=wind_direction,
            gust_amplitude=gusts,
            gust_rate=WindParams.gust_rate if gusts > 0 else 0.0,
            turbulence=turbulence,
            altitude=sc.altitude,
        )
    opts = SitlOptions(
        connect=connect,
        autopilot=autopilot,
        speedup=speedup,
        loss=loss,
        latency_ms=latency,
        heading_deg=heading,
        level=level,
        wind=windp,
        seed=seed,
        params=_params(params),
        event_log=event_log,
        signing_key=load_signing_key(signing_key_file) if signing_key_file else None,
        boot_time=boot_time,
        wander=wander,
    )
    try:
        vehicle = SitlVehicle(sc, opts)
    except ValueError as e:
        raise MfrlError(str(e)) from None
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGUSR1, lambda *_: vehicle.toggle_cut())
        signal.signal(signal.SIGTERM, lambda *_: vehicle.stop())
    click.echo(
        f"mfrl sitl: {vehicle.profile.title}-like quadrotor, system {opts.system_id}, on "
        f"{vehicle.address}; scene {sc.path.name}, start {sc.start[0]:g}, {sc.start[1]:g} = "
        f"local NED origin, heading {heading:g} deg; speed-up {speedup:g}x, loss {loss:g}, "
        f"latency {latency:g} ms",
        err=True,
    )
    try:
        vehicle.run(duration)
    except KeyboardInterrupt:
        vehicle.stop()


@click.command("fly")
@click.option("--connect", required=True, help="MAVLink connection string (docs/flying.md).")
@click.option("--config", "config_path", type=click.Path(path_type=Path), help="TOML config.")
@click.option("--scene", help="Scene file or name: the map of the flying area.")
@click.option("--ladder", help="Simulated rungs below, comma-separated (mavlink is added on top).")
@click.option("--seed", type=int, help="Random seed.")
@click.option("--out", type=click.Path(path_type=Path), help="Run directory to write.")
@click.option("--dry-run", is_flag=True, help="Send no arming or motion command; print them.")
@click.option(
    "--allow-real-vehicle", is_flag=True, help="Consent to arm and fly the vehicle (not dry)."
)
@click.option(
    "--set-failsafes",
    is_flag=True,
    help="Consent to set the recommended link-loss failsafe parameters (then read back).",
)
@click.option("--quiet", is_flag=True, help="No progress display.")
def fly(
    connect,
    config_path,
    scene,
    ladder,
    seed,
    out,
    dry_run,
    allow_real_vehicle,
    set_failsafes,
    quiet,
):
    """Preflight checklist, then GP-MFRL with the vehicle as the top rung.

    Without --allow-real-vehicle this is a dry run unless the vehicle is on loopback.
    """
    from mfrl.config import load_config
    from mfrl.ladder import resolve_rungs
    from mfrl.mavlink.client import client_options, release, shared_client
    from mfrl.mavlink.errors import LinkLostError
    from mfrl.mavlink.failsafes import recommended
    from mfrl.mavlink.failsafes import set_failsafes as write_failsafes
    from mfrl.mavlink.preflight import FAIL, format_checklist, preflight
    from mfrl.mavlink.settings import flight_settings, with_connect
    from mfrl.progress import LearningProgress
    from mfrl.run import execute, prepare
    from mfrl.rungs.mavlink import check_route
    from mfrl.rungs.mavlink import prepare as prepare_link
    from mfrl.world.scene import load_scene

    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(message)s", stream=sys.stderr)
    cfg = load_config(config_path, scene=scene, ladder=ladder, seed=seed)
    if cfg.ladder[-1] != "mavlink":
        if "mavlink" in cfg.ladder:
            raise ConfigError("ladder", "mavlink must be the top rung")
        cfg = replace(cfg, ladder=[*cfg.ladder, "mavlink"])
    dry: bool | str = True if dry_run else (False if allow_real_vehicle else "auto")
    cfg = with_connect(cfg, connect, allow_arming=allow_real_vehicle and not dry_run, dry_run=dry)
    sc = load_scene(cfg.scene_path())
    top = len(cfg.ladder) - 1
    rc = resolve_rungs(cfg, sc)[top]
    grid = sc.occupancy(rc.cell_size, rc.level)
    start = tuple(float(v) for v in grid.centre(grid.cell_of(sc.start)))
    settings = flight_settings(rc, sc, start)  # type: ignore[arg-type]
    check_route(sc, grid, settings.fence)  # before the link: no flight that cannot reach the goal
    mode = "DRY RUN (no arming, no motion commands)" if settings.dry_run else "LIVE"
    click.echo(f"mfrl fly: {mode} on {settings.address}")
    client = shared_client(settings.address, client_options(settings, click.echo))
    try:
        prepare_link(client, settings.connect_timeout, settings.ready_timeout, click.echo)
        checks = preflight(client, settings)
        click.echo(format_checklist(checks))
        recs = ", ".join(
            f"{r.name} = {r.value:g}" for r in recommended(client.autopilot, settings.gcs_system_id)
        )
        if set_failsafes and settings.dry_run:
            click.echo(f"dry run: would set the link-loss failsafes {recs}")
        elif set_failsafes:
            for line in write_failsafes(client, settings.gcs_system_id):
                click.echo(line)
            checks = preflight(client, settings)
            click.echo(format_checklist([c for c in checks if c.name == "link-loss failsafe"]))
        elif any(c.name == "link-loss failsafe" and c.status != "ok" for c in checks):
            click.echo(f"recommended link-loss failsafes: {recs}; set them with --set-failsafes")
        failed = [c.name for c in checks if c.status == FAIL]
        if failed and not settings.dry_run:
            raise MfrlError(f"preflight failed ({', '.join(failed)}): not flying")
        if not settings.dry_run and not settings.allow_arming:
            raise MfrlError(
                f"{settings.address} is on loopback, so this is not a dry run, but arming needs "
                "your consent: add --allow-real-vehicle (or --dry-run)"
            )
        cfg, run_dir = prepare(cfg, out)
        click.echo(f"run directory: {run_dir}")
        with LearningProgress(cfg.max_samples, cfg.ladder, enabled=not quiet) as bar:
            try:
                summary = execute(cfg, run_dir, progress=bar.on_sample)
            except LinkLostError as e:
                raise e.in_run(run_dir) from None
    finally:
        release(client)
    ev, sim = summary["eval"], summary.get("eval_simulated")
    where = "on the vehicle" if ev.get("rung") == "mavlink" else f"in {ev.get('rung')}"
    also = (
        ""
        if sim is None
        else f" ({ev['episodes']} flights); in {sim['rung']}: "
        + (f"success={sim['success_rate']:.2f} ({sim['episodes']} roll-outs)")
    )
    click.echo(
        f"converged={summary['converged']} samples={summary['samples_per_rung']} "
        f"eval {where}: success={ev['success_rate']:.2f}{also}; summary: {run_dir}/summary.json"
    )
