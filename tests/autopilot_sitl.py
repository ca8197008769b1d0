"""Real autopilot SITLs for the ``autopilot`` tests (and benchmarks/autopilot_runs.py): PX4 with
its SIH simulator and ArduPilot Copter, each started cold in a fresh working folder, on loopback,
and stopped afterwards. Where the binaries are comes from the environment (docs/flying.md):

* ``MFRL_PX4_BIN``: PX4's ``build/px4_sitl_default/bin/px4`` (its ``etc`` folder beside ``bin``,
  or ``MFRL_PX4_ETC``);
* ``MFRL_ARDUPILOT_BIN``: ArduPilot's ``build/sitl/bin/arducopter``, and
  ``MFRL_ARDUPILOT_DEFAULTS``, its ``Tools/autotest/default_params/copter.parm`` (found from the
  binary's checkout if unset).

:func:`missing` says why one cannot run (None if it can).
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import socket
import subprocess
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

from mfrl.mavlink.relay import LossyRelay

#: ArduPilot's SITL home (CMAC), as its own tools start it.
ARDUPILOT_HOME = "-35.363261,149.165230,584,353"


def px4_paths() -> tuple[Path, Path] | None:
    b = os.environ.get("MFRL_PX4_BIN")
    if not b:
        return None
    binary = Path(b)
    etc = Path(os.environ.get("MFRL_PX4_ETC") or binary.parent.parent / "etc")
    return binary, etc


def ardupilot_paths() -> tuple[Path, Path] | None:
    b = os.environ.get("MFRL_ARDUPILOT_BIN")
    if not b:
        return None
    binary = Path(b)
    d = os.environ.get("MFRL_ARDUPILOT_DEFAULTS")
    defaults = Path(d) if d else binary.parents[3] / "Tools/autotest/default_params/copter.parm"
    return binary, defaults


def missing(autopilot: str) -> str | None:
    """Why the SITL of ``autopilot`` (px4, ardupilot) cannot run here; None if it can."""
    if autopilot == "px4":
        paths, var = px4_paths(), "MFRL_PX4_BIN"
    else:
        paths, var = ardupilot_paths(), "MFRL_ARDUPILOT_BIN"
    if paths is None:
        return f"{var} is not set (build the SITL as docs/flying.md says, then set it)"
    for p in paths:
        if not p.exists():
            return f"{p} does not exist ({var})"
    if not os.access(paths[0], os.X_OK):
        return f"{paths[0]} is not executable ({var})"
    return None


def _free(port: int, kind: int) -> bool:
    with socket.socket(socket.AF_INET, kind) as s:
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return False
    return True


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@dataclass
class Sitl:
    """A running SITL: the learner's connection string, its process and its console log."""

    name: str  # px4, ardupilot
    connect: str
    proc: subprocess.Popen
    log: Path
    started: float = field(default_factory=time.monotonic)
    relay: LossyRelay | None = None

    def console(self) -> str:
        return self.log.read_text(errors="replace") if self.log.exists() else ""

    def stop(self) -> None:
        if self.relay is not None:
            self.relay.stop()
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=10)


def _instance(ports: list[int], kind: int) -> int:
    """The first instance number (0-9) whose ``ports`` (offset by it) are free on loopback."""
    for i in range(10):
        if all(_free(p + i * (10 if kind == socket.SOCK_STREAM else 1), kind) for p in ports):
            return i
    raise RuntimeError(f"no free SITL instance on loopback (ports {ports} in use)")


@contextlib.contextmanager
def px4(workdir: Path, *, loss: float = 0.0, seed: int = 0) -> Iterator[Sitl]:
    """PX4 SITL with SIH (quadrotor), booted cold in ``workdir``. Its offboard MAVLink link
    sends to 127.0.0.1:14540+i; the learner listens there (``udpin``), or behind a lossy relay
    when ``loss`` > 0."""
    paths = px4_paths()
    assert paths is not None, missing("px4")
    binary, etc = paths
    workdir.mkdir(parents=True, exist_ok=True)
    i = _instance([14540, 14580, 18570, 14280, 13030, 19450], socket.SOCK_DGRAM)
    env = {**os.environ, "PX4_SIM_MODEL": "sihsim_quadx", "PX4_SIMULATOR": "sihsim"}
    log = workdir / "px4.log"
    relay = None
    port = 14540 + i
    if loss > 0:
        ground = free_udp_port()
        relay = LossyRelay(("127.0.0.1", port), ("127.0.0.1", ground), loss=loss, seed=seed)
        relay.start()
        port = ground
    with open(log, "w") as out:
        proc = subprocess.Popen(
            [str(binary), "-d", "-i", str(i), "-w", str(workdir / "rootfs"), str(etc)],
            cwd=workdir,
            env=env,
            stdin=subprocess.DEVNULL,
            stdout=out,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
    sitl = Sitl("px4", f"udpin:127.0.0.1:{port}", proc, log, relay=relay)
    try:
        yield sitl
    finally:
        sitl.stop()
        shutil.rmtree(workdir / "rootfs", ignore_errors=True)


@contextlib.contextmanager
def ardupilot(
    workdir: Path, *, loss: float = 0.0, seed: int = 0, params: dict[str, float] | None = None
) -> Iterator[Sitl]:
    """ArduPilot Copter SITL (quad, real time), booted cold in ``workdir`` with its copter
    defaults (and ``params``). MAVLink on TCP 5760+10i (the learner connects with ``tcp``), or,
    when ``loss`` > 0, as a UDP client of a lossy relay."""
    paths = ardupilot_paths()
    assert paths is not None, missing("ardupilot")
    binary, defaults = paths
    workdir.mkdir(parents=True, exist_ok=True)
    i = _instance([5760, 5762, 5763], socket.SOCK_STREAM)
    parm = [str(defaults)]
    if params:
        extra = workdir / "extra.parm"
        extra.write_text("".join(f"{k} {v:g}\n" for k, v in params.items()))
        parm.append(str(extra))
    cmd = [str(binary), "--model", "quad", "--speedup", "1", "-I", str(i)]
    cmd += ["--home", ARDUPILOT_HOME, "--defaults", ",".join(parm)]
    relay = None
    connect = f"tcp:127.0.0.1:{5760 + 10 * i}"
    if loss > 0:
        vehicle_side, ground = free_udp_port(), free_udp_port()
        relay = LossyRelay(("127.0.0.1", vehicle_side), ("127.0.0.1", ground), loss=loss, seed=seed)
        relay.start()
        cmd += ["--serial0", f"udpclient:127.0.0.1:{vehicle_side}"]
        connect = f"udpin:127.0.0.1:{ground}"
    log = workdir / "arducopter.log"
    with open(log, "w") as out:
        proc = subprocess.Popen(
            cmd,
            cwd=workdir,
            stdin=subprocess.DEVNULL,
            stdout=out,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
    sitl = Sitl("ardupilot", connect, proc, log, relay=relay)
    try:
        yield sitl
    finally:
        sitl.stop()


@contextlib.contextmanager
def autopilot(name: str, workdir: Path, **kwargs) -> Iterator[Sitl]:
    """:func:`px4` or :func:`ardupilot` by name."""
    cm = px4 if name == "px4" else ardupilot
    with cm(workdir, **kwargs) as sitl:
        yield sitl
