"""Against the real autopilots' SITLs (PX4 with SIH, ArduPilot Copter), in real time, each booted
cold by the test: the preflight checklist, take-off from a cold boot and grid moves with every
setpoint inside the fence, a lossy link, the learner killed in flight, and a full learning run.

Selected with ``pytest -m autopilot``; each needs its binary (``MFRL_PX4_BIN``,
``MFRL_ARDUPILOT_BIN``: docs/flying.md) and is skipped, saying which, without it. Slow: minutes
each, and the full runs up to half an hour.
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import pytest
from autopilot_sitl import autopilot, missing
from test_mavlink_support import REPO, WireTap

from mfrl.config import Config, EvalConfig, RungConfig
from mfrl.mavlink.autopilots import ARDUPILOT, PX4
from mfrl.mavlink.client import IN_AIR, VehicleClient, client_options
from mfrl.mavlink.failsafes import param_name, recommended, set_failsafes
from mfrl.mavlink.preflight import format_checklist, preflight
from mfrl.mavlink.settings import flight_settings
from mfrl.run import execute
from mfrl.run import prepare as prepare_run
from mfrl.rungs.base import ACTION_NAMES
from mfrl.rungs.mavlink import MavlinkRung, prepare
from mfrl.runlog import read_samples
from mfrl.world.scene import load_scene
from scenes import scene_xml

pytestmark = pytest.mark.autopilot
N, S, E, W = (ACTION_NAMES.index(a) for a in "NSEW")
AUTOPILOTS = ["px4", "ardupilot"]
#: 7 x 7 cells of 1 m, start (-2, -2), goal (2, 2): the outer ring lies outside FENCE.
FENCED_SCENE = (
    scene_xml("", half=3.5, custom='\n    <numeric name="mfrl:altitude" data="1.0"/>')
    .replace('pos="-3 -3 0"', 'pos="-2 -2 0"')
    .replace('pos="3 3 0"', 'pos="2 2 0"')
)
FENCE = [-2.5, -2.5, 2.5, 2.5]
#: Generous for a booting autopilot (ArduPilot SITL waits for GPS and its EKF origin).
TIMEOUTS = {"connect_timeout": 60.0, "ready_timeout": 240.0}


def _need(name: str) -> None:
    why = missing(name)
    if why:
        pytest.skip(f"{name} SITL not available: {why}")


def _scene(tmp_path: Path) -> Path:
    path = tmp_path / "fenced.xml"
    path.write_text(FENCED_SCENE)
    return path


def _rung_config(connect: str, **keys) -> RungConfig:
    return RungConfig(connect=connect, fence=FENCE, **{**TIMEOUTS, **keys})


@pytest.mark.timeout(600)
@pytest.mark.parametrize("name", AUTOPILOTS)
def test_preflight_checklist_reads_the_autopilot(name, tmp_path):
    _need(name)
    scene = load_scene(_scene(tmp_path))
    with autopilot(name, tmp_path / name) as sitl:
        rc = _rung_config(sitl.connect, dry_run=True)
        settings = flight_settings(rc, scene, (-2.0, -2.0))
        client = VehicleClient(settings.address, client_options(settings))
        try:
            prepare(client, settings.connect_timeout, settings.ready_timeout, print)
            checks = {c.name: c for c in preflight(client, settings)}
            print("\n" + format_checklist(list(checks.values())))
        finally:
            client.close()
    assert checks["link"].status == "ok"
    assert checks["autopilot"].status == "ok"
    assert ("PX4" if name == "px4" else "ArduPilot") in checks["autopilot"].detail
    assert checks["position estimate"].status != "fail"
    assert checks["take-off point"].status != "fail"
    # integer parameters decoded as integers, not as the float of their bytes (2.8e-45)
    assert "e-4" not in checks["link-loss failsafe"].detail
    assert "e-4" not in checks["geofence"].detail


@pytest.mark.timeout(900)
@pytest.mark.parametrize("name", AUTOPILOTS)
def test_cold_boot_take_off_and_grid_moves_keep_every_setpoint_in_the_fence(name, tmp_path):
    _need(name)
    scene = load_scene(_scene(tmp_path))
    with autopilot(name, tmp_path / name) as sitl:
        # the learner starts within seconds of the autopilot: it waits for it to be ready
        rung = MavlinkRung(scene, _rung_config(sitl.connect, allow_arming=True))
        tap = WireTap(rung.client.conn)
        booted = time.monotonic() - sitl.started
        try:
            plan = [(N, (-2, -1)), (N, (-2, 0)), (E, (-1, 0)), (E, (0, 0)), (S, (0, -1))]
            plan += [(W, (-1, -1)), (W, (-2, -1)), (S, (-2, -2))]
            results = [rung.step(a) for a, _ in plan]
            blocked = rung.step(W)  # (-3, -2): inside the arena, outside the fence
            anchor, fence = rung.anchor, rung.fence
        finally:
            rung.close()
    print(f"\n{name}: ready to fly {booted:.0f} s after start")
    for tr, (_, target) in zip(results, plan, strict=True):
        print(f"  -> {target}: error {tr.info['arrival_error']:.2f} m, {tr.info['move_s']:.1f} s")
        assert rung.grid.cell_of(tr.next_state) == rung.grid.cell_of(target), tr
    timeouts = sum(tr.info["timeout"] for tr in results)
    assert timeouts <= 1, [tr.info for tr in results]
    assert blocked.info["blocked_by"] == "fence"
    setpoints = tap.of_type("SET_POSITION_TARGET_LOCAL_NED")
    assert len(setpoints) > 50
    for _, m in setpoints:  # the property the loopback tests check, against the real thing
        x, y, alt = anchor.to_scene(m.x, m.y, m.z)
        assert fence.contains(x, y, alt), (x, y, alt)


@pytest.mark.timeout(900)
@pytest.mark.parametrize("name", AUTOPILOTS)
def test_arming_mode_changes_and_take_off_survive_20_percent_loss(name, tmp_path):
    _need(name)
    scene = load_scene(_scene(tmp_path))
    with autopilot(name, tmp_path / name, loss=0.2, seed=1) as sitl:
        rc = _rung_config(sitl.connect, allow_arming=True, command_retries=10)
        rung = MavlinkRung(scene, rc)
        try:
            results = [rung.step(a) for a in (N, E, S, W)]
            retried = rung.client.commands_retried
        finally:
            rung.close()
        counts = sitl.relay.counts
    print(f"\n{name}: relay {counts}; commands retried {retried}")
    assert counts.up_lost > 0 and counts.down_lost > 0
    assert rung.grid.cell_of(results[-1].next_state) == rung.grid.cell_of((-2.0, -2.0))


LEARNER = """
import sys, time
from mfrl.config import RungConfig
from mfrl.rungs.mavlink import MavlinkRung
from mfrl.world.scene import load_scene
rung = MavlinkRung(load_scene(sys.argv[1]), RungConfig(connect=sys.argv[2], allow_arming=True,
    fence={fence}, connect_timeout=60, ready_timeout=240))
rung.step(0)
print("airborne", flush=True)
while True:
    time.sleep(1)
"""


@pytest.mark.timeout(900)
@pytest.mark.parametrize("name", AUTOPILOTS)
def test_killed_learner_leaves_the_vehicle_to_its_failsafe_which_lands_it(name, tmp_path):
    _need(name)
    scene_path = _scene(tmp_path)
    scene = load_scene(scene_path)
    recs = recommended(PX4 if name == "px4" else ARDUPILOT)
    # ArduPilot boots with them too, so the test stands where parameters cannot be written yet
    boot = {"params": {r.name: r.value for r in recs}} if name == "ardupilot" else {}
    with autopilot(name, tmp_path / name, **boot) as sitl:
        # mfrl fly --set-failsafes: the recommended link-loss settings, read back
        settings = flight_settings(_rung_config(sitl.connect, allow_arming=True), scene, (-2, -2))
        client = VehicleClient(settings.address, client_options(settings))
        try:
            prepare(client, settings.connect_timeout, settings.ready_timeout, print)
            if hasattr(client, "set_param"):
                print("\n" + "\n".join(set_failsafes(client)))
                for rec in recs:
                    assert client.get_param(param_name(client, rec.name)) == rec.value
        finally:
            client.close()
        script = LEARNER.format(fence=FENCE)
        learner = subprocess.Popen(
            [sys.executable, "-c", script, str(scene_path), sitl.connect],
            cwd=REPO,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
        )
        try:
            lines = []
            for line in learner.stdout:  # bounded by the test's timeout
                lines.append(line)
                if line.startswith("airborne"):
                    break
            assert learner.poll() is None, "".join(lines)
            os.kill(learner.pid, signal.SIGKILL)  # no landing by mfrl: only the autopilot acts
            learner.wait(timeout=10)
            killed = time.monotonic()
            # another system id: our heartbeats (255, SYSID_MYGCS) would stop the GCS failsafe
            watcher = VehicleClient(
                settings.address, replace(client_options(settings), gcs_system=254)
            )
            try:
                assert watcher.wait(lambda: watcher.heartbeat is not None, 30, check_link=False)
                assert watcher.armed, "the vehicle should still be flying when mfrl dies"
                modes, states = set(), set()

                def landed() -> bool:
                    modes.add(watcher.mode)
                    states.add(watcher.landed_state)
                    return not watcher.armed

                assert watcher.wait(landed, 120, check_link=False), watcher.describe_state()
                took = time.monotonic() - killed
            finally:
                watcher.close()
        finally:
            if learner.poll() is None:
                learner.kill()
    print(
        f"{name}: modes after the kill {sorted(modes)}; disarmed on the ground {took:.0f} s later"
    )
    # nobody but the autopilot acted: airborne when watched, then down and disarmed (PX4 lands
    # under a failsafe while its heartbeat shows the mode it fell back to, POSCTL)
    assert IN_AIR in states or "land" in modes, (modes, states)


@pytest.mark.timeout(600)
@pytest.mark.parametrize("name", AUTOPILOTS)
def test_fly_set_failsafes_sets_them_and_reads_them_back(name, tmp_path):
    """``mfrl fly --set-failsafes`` end to end: on loopback without consent to arm it sets the
    recommended link-loss parameters, reads each back, shows the checklist item, and stops
    before flying."""
    _need(name)
    scene_path = _scene(tmp_path)
    config = tmp_path / "fly.toml"
    timeouts = "".join(f"{k} = {v}\n" for k, v in TIMEOUTS.items())
    config.write_text(
        f'ladder = ["grid", "mavlink"]\n[[rungs]]\n[[rungs]]\nfence = {FENCE}\n{timeouts}'
    )
    with autopilot(name, tmp_path / name) as sitl:
        cmd = [sys.executable, "-m", "mfrl.cli", "fly", "--connect", sitl.connect]
        cmd += ["--config", str(config), "--scene", str(scene_path), "--set-failsafes"]
        done = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=480)
        out = done.stdout + done.stderr
        settings = flight_settings(_rung_config(sitl.connect), load_scene(scene_path), (-2, -2))
        client = VehicleClient(settings.address, client_options(settings))
        try:
            client.wait_heartbeat()
            recs = recommended(client.autopilot)
            values = {rec.name: client.get_param(param_name(client, rec.name)) for rec in recs}
        finally:
            client.close()
    print(out)
    assert done.returncode == 2 and "arming needs your consent" in out, out
    for rec in recs:
        assert values[rec.name] == rec.value, (rec, values)
        assert f" = {rec.value:g} (was " in out, out
    assert "[ OK ] link-loss failsafe" in out, out


@pytest.mark.timeout(2700)
@pytest.mark.parametrize("name", AUTOPILOTS)
@pytest.mark.parametrize("loss", [0.0])
def test_full_learning_run_on_four_walls_from_a_cold_boot(name, loss, tmp_path):
    _need(name)
    with autopilot(name, tmp_path / name, loss=loss) as sitl:
        top = RungConfig(connect=sitl.connect, allow_arming=True, command_retries=10, **TIMEOUTS)
        cfg = Config(
            scene="four_walls",
            ladder=["grid", "mujoco", "mavlink"],
            eval=EvalConfig(episodes=20, vehicle_episodes=1),
            rungs=[RungConfig(), RungConfig(), top],
        )
        cfg, run_dir = prepare_run(cfg, tmp_path / "run")
        summary = execute(cfg, run_dir, plots=False)
    ev = summary["eval"]
    print(f"\n{name} loss {loss}: {summary['samples_per_rung']}, eval {ev}, {summary['wall_s']} s")
    assert ev["rung"] == "mavlink" and summary["eval_simulated"]["rung"] == "mujoco"
    assert summary["converged"]
    assert ev["success_rate"] >= 0.9
    top_samples = [s for s in read_samples(run_dir / "samples.jsonl") if s.rung == "mavlink"]
    timeouts = sum(bool(s.info.get("timeout")) for s in top_samples)
    assert top_samples and timeouts <= math.ceil(0.05 * len(top_samples))
