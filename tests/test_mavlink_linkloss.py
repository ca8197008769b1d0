"""The link is cut in flight: detected, setpoints stop, the vehicle lands when the link returns,
the run log is intact, the error names the command that continues the run, and that command
(``mfrl run --resume RUN_DIR``) finishes it.

Nothing here depends on how fast the machine is: the link comes back only once the loss was
detected, the run resumes only once the vehicle has landed, and what happened is checked in
order from the vehicle's event log, in its own time, once it has stopped.
"""

from __future__ import annotations

import json
import threading
import time

import pytest
from click.testing import CliRunner
from test_mavlink_support import SitlProcess, fly_config, small_scene

import mfrl.run
from mfrl.cli import main
from mfrl.mavlink.errors import LinkLostError
from mfrl.run import SAMPLES_FILE, SUMMARY_FILE
from mfrl.runlog import read_samples

LOSS_TIMEOUT = 3.0  # s, the rung's link_loss_timeout (its default)


@pytest.mark.timeout(600)
def test_link_cut_mid_run_is_detected_lands_the_vehicle_and_the_run_resumes(tmp_path, monkeypatch):
    scene = small_scene(tmp_path)
    run_dir = tmp_path / "run"
    config = tmp_path / "fly.toml"
    seen: dict = {}
    restorer: list[threading.Thread] = []

    def restore_once_lost(sitl: SitlProcess, client) -> None:
        client.wait(lambda: client.link_lost, 300.0, check_link=False)
        seen["restored_at"] = time.monotonic()
        sitl.toggle_cut()

    def cut_in_flight(sitl: SitlProcess, agent) -> None:
        """Cut the link after the third sample on the vehicle; restore it once lost."""
        if seen or agent.d != agent.top or agent.samples_per_rung[agent.top] < 3:
            return
        client = agent.ladder.top.client
        seen["cut_at"] = time.monotonic()
        sitl.toggle_cut()
        restorer.append(threading.Thread(target=restore_once_lost, args=(sitl, client)))
        restorer[0].start()

    real_execute = mfrl.run.execute

    def execute(cfg, run_dir, *, progress=None, plots=True, **options):
        """The CLI's execute, with the cut added to its progress hook and no plots."""

        def hook(agent) -> None:
            if progress is not None:
                progress(agent)
            cut_in_flight(sitl, agent)

        try:
            return real_execute(cfg, run_dir, progress=hook, plots=False, **options)
        except LinkLostError as e:
            seen["error"] = e
            raise

    monkeypatch.setattr(mfrl.run, "execute", execute)
    with SitlProcess(scene, tmp_path / "sitl.jsonl") as sitl:
        config.write_text(fly_config(scene, sitl.peer, link_loss_timeout=LOSS_TIMEOUT).to_toml())
        runner = CliRunner()
        lost = runner.invoke(
            main, ["run", "--config", str(config), "--out", str(run_dir), "--quiet"]
        )
        assert lost.exit_code == 2, lost.output
        restorer[0].join()
        # the message says how to go on, with this run's directory
        (line,) = [x for x in lost.output.splitlines() if x.startswith("error:")]
        assert "lost" in line and "RUN_DIR" not in line
        assert line.endswith(f"continue with `mfrl run --resume {run_dir}`")
        err = seen["error"]
        print(f"\nlink loss detected {err.detected_at - seen['cut_at']:.2f} s after the cut")
        # in order: cut, last setpoint, detection, link back; LAND confirmed after it
        assert err.last_setpoint_at is not None
        assert seen["cut_at"] < err.detected_at <= seen["restored_at"] <= err.returned_at
        assert err.last_setpoint_at <= err.detected_at
        assert err.failsafe == "done"

        # the run log: complete JSON lines only, samples numbered without a gap
        lines = (run_dir / SAMPLES_FILE).read_text().splitlines()
        assert all(json.loads(line) for line in lines)
        logged = list(read_samples(run_dir / SAMPLES_FILE))
        assert [s.i for s in logged] == list(range(len(logged)))
        assert len(logged) == len(lines) > 0

        # the command it named, which waits for the vehicle to land before taking off again
        resumed = runner.invoke(main, ["run", "--resume", str(run_dir), "--quiet"])
        assert resumed.exit_code == 0, resumed.output
    events = sitl.events()  # the vehicle has stopped: its log is complete
    summary = json.loads((run_dir / SUMMARY_FILE).read_text())
    assert summary["resumed_samples"] == len(logged)
    assert summary["total_samples"] > len(logged)
    assert summary["converged"] and summary["eval"]["success_rate"] == 1.0

    kinds = [e["event"] for e in events]
    cut, restored = kinds.index("link_cut"), kinds.index("link_restored")
    assert cut < restored
    after = kinds[restored:]
    rearmed = after.index("armed")  # the resumed run's take-off
    land = after.index("mode")
    assert events[restored + land]["mode"] == "land"  # the failsafe's LAND, the link back
    assert land < after.index("landed") < rearmed  # down before flying again
    # LAND went out after the loss was detected, and TCP keeps order: any setpoint the vehicle
    # got after it would have been sent after the detection (one sent just before it may still
    # arrive once the link is back, before the LAND)
    assert "setpoint" not in after[land:rearmed]
    assert kinds.count("takeoff_complete") >= 2  # the resumed run took off again
    assert "crash" not in kinds
