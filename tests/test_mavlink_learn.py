"""GP-MFRL with the vehicle over MAVLink as the top rung, against ``mfrl sitl`` (a subprocess)."""

from __future__ import annotations

import time

import pytest
from test_mavlink_support import UDP_ANY, SitlProcess, fly_config, small_scene

from mfrl.run import execute, prepare
from mfrl.runlog import read_samples

pytestmark = pytest.mark.timeout(600)


def _learn(tmp_path, *sitl_args: str, sitl_connect: str | None = None, **top):
    scene = small_scene(tmp_path)
    options = {} if sitl_connect is None else {"connect": sitl_connect}
    with SitlProcess(scene, tmp_path / "sitl.jsonl", *sitl_args, **options) as sitl:
        cfg, run_dir = prepare(fly_config(scene, sitl.peer, **top), tmp_path / "run")
        t0 = time.monotonic()
        summary = execute(cfg, run_dir, plots=False)
        wall = time.monotonic() - t0
    events = sitl.events()  # after the SITL stopped: complete
    samples = list(read_samples(run_dir / "samples.jsonl"))
    print(
        f"\n{sitl_args or 'clean link'}: {wall:.1f} s wall, samples per rung "
        f"{summary['samples_per_rung']}, eval {summary['eval']['success_rate']}"
    )
    return summary, samples, events


def _flew(events: list[dict]) -> None:
    kinds = [e["event"] for e in events if e["event"] != "link"]  # link: the closing counts
    assert "armed" in kinds and "takeoff_complete" in kinds
    assert "crash" not in kinds
    assert kinds.index("armed") < kinds.index("takeoff_complete") < kinds.index("landed")
    assert kinds[-1] == "disarmed" or kinds[-2:] == ["landed", "disarmed"]  # landed at the end


def test_gp_mfrl_learns_on_the_vehicle_and_its_policy_reaches_the_goal(tmp_path):
    summary, samples, events = _learn(tmp_path, "--heading", "30", heading_deg=30.0)
    assert summary["converged"]
    assert summary["samples_per_rung"][2] >= 10  # the agent climbed to the vehicle and learned
    assert summary["eval"]["success_rate"] == 1.0  # greedy policy flown on the vehicle
    assert summary["eval"]["rung"] == "mavlink" and summary["eval"]["episodes"] == 2
    assert summary["eval_simulated"]["rung"] == "mujoco"  # eval.episodes roll-outs, simulated
    top = [s for s in samples if s.rung == "mavlink"]
    assert any(s.done and s.reward == 50.0 for s in top)  # reached the goal in flight
    assert all(not s.info["dry_run"] and not s.info["crashed"] for s in top)
    assert all(len(s.info["ranges"]) == 9 for s in top)
    _flew(events)


def test_learning_completes_with_20_percent_packet_loss_each_way(tmp_path):
    summary, _, events = _learn(
        tmp_path,
        "--loss",
        "0.2",
        "--latency",
        "100",
        sitl_connect=UDP_ANY,
        command_retries=10,
        # 20x speed-up: 0.3 wall s is 6 s of vehicle time, inside the 10 s the vehicle waits
        # armed on the ground for a take-off (1 s wall would be 20 s, a disarm per lost command)
        command_timeout=0.3,
    )
    assert summary["converged"]
    assert summary["eval"]["success_rate"] == 1.0
    assert summary["samples_per_rung"][2] >= 10
    (link,) = [e for e in events if e["event"] == "link"]
    assert link["dropped_in"] > 0 and link["dropped_out"] > 0  # the link did lose packets
    _flew(events)
