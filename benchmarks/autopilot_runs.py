"""A full learning run against a real autopilot SITL, booted cold, in real time, and its figures.

    python benchmarks/autopilot_runs.py px4 --out runs/bench-px4 [--loss 0.2]
    python benchmarks/autopilot_runs.py ardupilot --out runs/bench-ap

starts the SITL (``MFRL_PX4_BIN`` / ``MFRL_ARDUPILOT_BIN``, docs/flying.md), behind a lossy UDP
relay with ``--loss``, and at once ``mfrl run --ladder grid,mujoco,mavlink`` on four_walls with
consent (``allow_arming``). It prints and writes ``OUT/autopilot.json``: converged, the
confirmation flights' success, time per move, arrival error, timeouts, commands retried,
top-rung samples, wall time.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from autopilot_sitl import autopilot, missing

from mfrl.config import Config, EvalConfig, RungConfig
from mfrl.run import execute, prepare
from mfrl.runlog import read_samples


def figures(run_dir: Path, summary: dict) -> dict:
    """The per-run figures of docs/flying.md from the summary and the run log."""
    top = [s for s in read_samples(run_dir / "samples.jsonl") if s.rung == "mavlink"]
    moves = [s for s in top if not s.info.get("blocked")]
    errors = [s.info["arrival_error"] for s in moves if "arrival_error" in s.info]
    times = [s.info["move_s"] for s in moves[1:] if "move_s" in s.info]  # the first: take-off
    ev = summary["eval"]
    return {
        "converged": summary["converged"],
        "samples_per_rung": summary["samples_per_rung"],
        "top_rung_samples": summary["top_rung_samples"],
        "confirmation_flights": ev["episodes"],
        "confirmation_success": ev["success_rate"],
        "confirmation_timeouts": ev.get("timeouts"),
        "simulated_eval": {
            k: summary["eval_simulated"][k] for k in ("rung", "episodes", "success_rate")
        }
        if "eval_simulated" in summary
        else None,
        "moves_flown": len(moves),
        "blocked": len(top) - len(moves),
        "timeouts": sum(bool(s.info.get("timeout")) for s in top),
        "commands_retried": sum(s.info.get("commands_retried", 0) for s in top),
        "move_s_median": round(statistics.median(times), 2) if times else None,
        "move_s_p90": round(statistics.quantiles(times, n=10)[-1], 2) if len(times) > 9 else None,
        "arrival_error_median": round(statistics.median(errors), 3) if errors else None,
        "arrival_error_max": round(max(errors), 3) if errors else None,
        "wall_s": summary["wall_s"],
        "learn_s": summary["learn_s"],
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("autopilot", choices=["px4", "ardupilot"])
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--loss", type=float, default=0.0)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--vehicle-episodes", type=int, default=2)
    a = p.parse_args()
    why = missing(a.autopilot)
    if why:
        sys.exit(f"error: {why}")
    a.out.mkdir(parents=True, exist_ok=True)
    t0 = time.monotonic()
    with autopilot(a.autopilot, a.out / "sitl", loss=a.loss, seed=a.seed) as sitl:
        top = RungConfig(
            connect=sitl.connect,
            allow_arming=True,
            command_retries=10,
            connect_timeout=60.0,
            ready_timeout=300.0,
        )
        cfg = Config(
            scene="four_walls",
            seed=a.seed,
            ladder=["grid", "mujoco", "mavlink"],
            eval=EvalConfig(vehicle_episodes=a.vehicle_episodes),
            rungs=[RungConfig(), RungConfig(), top],
        )
        cfg, run_dir = prepare(cfg, a.out / "run")
        summary = execute(cfg, run_dir, plots=False)
        relay = sitl.relay.counts.__dict__ if sitl.relay is not None else None
    out = {
        "autopilot": a.autopilot,
        "loss": a.loss,
        **figures(run_dir, summary),
        "relay": relay,
        "total_s": round(time.monotonic() - t0, 1),
    }
    (a.out / "autopilot.json").write_text(json.dumps(out, indent=2) + "\n")
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
