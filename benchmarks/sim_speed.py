"""Simulation speed of the vehicle wrapper versus bare ``mujoco.mj_step``.

Usage: ``python benchmarks/sim_speed.py [--json] [--seconds S] [--rounds R] [--ranges-every N]``

World: the quadrotor scene plus 20 box obstacles in two rings around the origin. Three loops run
in the same process on the same compiled model, interleaved, ``rounds`` times each; the best
round of each counts (other processes on the machine only ever slow a round down):

* ``bare``: ``mj_step`` as the model was compiled (its sensor stage, nine rangefinders, on);
* ``bare_lazy``: ``mj_step`` with the sensor stage off, as :class:`~mfrl.vehicle.Quadrotor`
  steps it (it evaluates the sensors only when they are read);
* ``wrapper``: :class:`~mfrl.vehicle.Quadrotor` + :class:`~mfrl.vehicle.FlightController` flying
  a square of waypoints in a 2 m/s wind, with drag, ground effect, rangefinder noise, and the
  nine ranges read every ``ranges_every`` control periods (default 1: at 100 Hz).

Speeds are simulated seconds per CPU second (``time.process_time``). Targets: wrapper / bare
>= 0.5 and wrapper >= 150x real time.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import mujoco

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from mfrl.vehicle import DEFAULT_MODEL, FlightController, Quadrotor

WAYPOINTS = ((1.0, 0.0), (1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0))


def build_model() -> mujoco.MjModel:
    """The quadrotor scene with 20 boxes: 10 at 2.8 m and 10 at 4.2 m from the origin."""
    spec = mujoco.MjSpec.from_file(str(DEFAULT_MODEL))
    for i in range(20):
        a = 2.0 * math.pi * i / 20.0
        r = 2.8 if i % 2 == 0 else 4.2
        spec.worldbody.add_geom(
            name=f"box_{i}",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[0.3, 0.3, 0.4 + 0.05 * i],
            pos=[r * math.cos(a), r * math.sin(a), 0.4 + 0.05 * i],
            rgba=[0.6, 0.5, 0.4, 1.0],
        )
    return spec.compile()


def bare_round(quad: Quadrotor, seconds: float, sensors: bool) -> float:
    """CPU seconds of bare ``mj_step`` for ``seconds``, hovering at balanced hover thrust."""
    m, d = quad.model, quad.data
    quad.reset((0.0, 0.0, 1.0))
    d.xfrc_applied[:] = 0.0
    saved = m.opt.disableflags
    if sensors:
        m.opt.disableflags = saved & ~int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
    n = round(seconds / m.opt.timestep)
    t0 = time.process_time()
    mujoco.mj_step(m, d, n)
    cpu = time.process_time() - t0
    m.opt.disableflags = saved
    return cpu


def wrapper_round(quad: Quadrotor, ctrl: FlightController, seconds: float, every: int) -> float:
    """CPU seconds of the wrapper's control loop flying the waypoint square for ``seconds``."""
    quad.reset((0.0, 0.0, 1.0))
    ctrl.reset(quad)
    periods = round(seconds / ctrl.dt)
    leg = max(1, round(2.0 / ctrl.dt))
    n = ctrl.substeps
    update, step, ranges = ctrl.update, quad.step, quad.ranges
    t0 = time.process_time()
    for k in range(periods):
        if k % leg == 0:
            x, y = WAYPOINTS[(k // leg) % len(WAYPOINTS)]
            ctrl.set_position(x, y, 1.0)
        step(update(quad), n)
        if k % every == 0:
            ranges()
    cpu = time.process_time() - t0
    if quad.crashed():
        raise RuntimeError("the benchmark flight crashed")
    return cpu


def run(seconds: float = 20.0, rounds: int = 5, ranges_every: int = 1) -> dict:
    quad = Quadrotor(build_model(), range_noise=0.025, range_dropout=0.01, seed=0)
    quad.wind = (2.0, 0.0, 0.0)
    ctrl = FlightController(quad)
    best = {"bare": math.inf, "bare_lazy": math.inf, "wrapper": math.inf}
    bare_round(quad, 1.0, True)  # warm up
    wrapper_round(quad, ctrl, 1.0, ranges_every)
    for _ in range(rounds):
        best["bare"] = min(best["bare"], bare_round(quad, seconds, True))
        best["bare_lazy"] = min(best["bare_lazy"], bare_round(quad, seconds, False))
        best["wrapper"] = min(best["wrapper"], wrapper_round(quad, ctrl, seconds, ranges_every))
    speed = {k: seconds / v for k, v in best.items()}
    steps = seconds / quad.dt
    return {
        "physics_dt": quad.dt,
        "control_dt": ctrl.dt,
        "ranges_read_hz": 1.0 / (ctrl.dt * ranges_every),
        "geoms": quad.model.ngeom,
        "simulated_seconds_per_round": seconds,
        "rounds": rounds,
        "speed_bare": speed["bare"],
        "speed_bare_lazy": speed["bare_lazy"],
        "speed_wrapper": speed["wrapper"],
        "us_per_step_bare": 1e6 * best["bare"] / steps,
        "us_per_step_bare_lazy": 1e6 * best["bare_lazy"] / steps,
        "us_per_step_wrapper": 1e6 * best["wrapper"] / steps,
        "ratio_wrapper_vs_bare": speed["wrapper"] / speed["bare"],
        "ratio_wrapper_vs_bare_lazy": speed["wrapper"] / speed["bare_lazy"],
        "realtime_factor_wrapper": speed["wrapper"],
        "meets_targets": speed["wrapper"] / speed["bare"] >= 0.5 and speed["wrapper"] >= 150.0,
    }


def rung_scene(path: Path) -> Path:
    """four_walls plus 16 pillars: a scene with 20 obstacles, written to ``path``."""
    xml = (Path(__file__).resolve().parents[1] / "scenes" / "four_walls.xml").read_text()
    pillars = "".join(
        f'    <geom name="pillar_{i}" class="level0" pos="{x} {y} 1" size="0.3 0.3 1"/>\n'
        for i, (x, y) in enumerate(
            (x, y) for x in (-3.0, 1.0, 5.0, 9.0) for y in (-8.0, -5.0, -2.0, 8.0)
        )
    )
    path.write_text(xml.replace("  </worldbody>", pillars + "  </worldbody>"))
    return path


def rung_round(rounds: int, actions: int) -> dict:
    """The mujoco-wind rung's own loop (moves, safety layer, wind, turbulence, ranges) against
    bare ``mj_step`` on the same compiled model, both in simulated seconds per CPU second."""
    import tempfile

    from mfrl.rungs.mujoco import MujocoWindRung
    from mfrl.world.scene import load_scene

    with tempfile.TemporaryDirectory() as tmp:
        scene = load_scene(rung_scene(Path(tmp) / "twenty.xml"))
        rung = MujocoWindRung(scene, level=1, seed=0)
    n_obstacles = len(scene.obstacles_at(1))
    moves = [2, 2, 0, 0, 3, 3, 1, 1]  # E E N N W W S S: a loop that keeps clear of the walls
    best_rung, best_bare = math.inf, math.inf
    for _ in range(rounds):
        rung.reset(position=(-2.0, -4.0))
        t_sim, t = rung.quad.time, time.process_time()
        for k in range(actions):
            rung.step(moves[k % len(moves)])
        cpu = time.process_time() - t
        best_rung = min(best_rung, cpu / (rung.quad.time - t_sim))
        m, d = rung.model, rung.quad.data
        steps = round(5.0 / m.opt.timestep)
        t = time.process_time()
        for _ in range(steps):
            mujoco.mj_step(m, d)
        best_bare = min(best_bare, (time.process_time() - t) / 5.0)
    rung.close()
    return {
        "rung_obstacles": n_obstacles,
        "rung_speed": 1.0 / best_rung,
        "rung_bare_speed": 1.0 / best_bare,
        "rung_ms_per_action": 1e3 * best_rung * rung.dt,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--seconds", type=float, default=20.0, help="simulated seconds per round")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--ranges-every", type=int, default=1, help="control periods per read")
    args = parser.parse_args(argv)
    r = run(args.seconds, args.rounds, args.ranges_every)
    r.update(rung_round(args.rounds, 40))
    # Contract keys: the mujoco-wind rung's loop against bare mj_step on its own model.
    r["ratio_vs_bare"] = r["rung_speed"] / r["rung_bare_speed"]
    r["real_time_factor"] = r["rung_speed"]
    r["physics_step"] = r["physics_dt"]
    r["controller_rate_hz"] = 1.0 / r["control_dt"]
    if args.json:
        print(json.dumps(r, indent=2))
        return 0
    print(
        f"physics dt {r['physics_dt'] * 1e3:.1f} ms, control {1 / r['control_dt']:.0f} Hz, "
        f"ranges read at {r['ranges_read_hz']:.0f} Hz, {r['geoms']} geoms"
    )
    for key, label in (
        ("bare", "bare mj_step (sensors on, as compiled)"),
        ("bare_lazy", "bare mj_step (sensor stage off)"),
        ("wrapper", "Quadrotor + FlightController"),
    ):
        print(
            f"  {label:40s} {r['speed_' + key]:8.1f} sim s / CPU s  "
            f"({r['us_per_step_' + key]:.2f} us / physics step)"
        )
    print(f"ratio wrapper / bare:            {r['ratio_wrapper_vs_bare']:.2f}   (target >= 0.5)")
    print(f"ratio wrapper / bare, lazy:      {r['ratio_wrapper_vs_bare_lazy']:.2f}")
    print(f"wrapper real-time factor:        {r['realtime_factor_wrapper']:.0f}x (target >= 150x)")
    print(
        f"mujoco-wind rung loop, {r['rung_obstacles']} obstacles: "
        f"{r['rung_speed']:.0f} sim s / CPU s"
        f" vs bare {r['rung_bare_speed']:.0f} (ratio {r['ratio_vs_bare']:.2f}),"
        f" {r['rung_ms_per_action']:.1f} ms per action"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
