"""Shared pieces of the mavlink tests: a small scene, ``mfrl sitl`` as a subprocess or a thread,
and a tap on the wire. Everything stays on loopback.

No test picks a port and hopes it stays free: the side that listens binds port 0 and the other
side connects to the port it got (``mfrl sitl`` prints it on its first line), and a port that
must refuse connections is held bound, without listening, for as long as it is needed."""

from __future__ import annotations

import contextlib
import json
import os
import re
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from mfrl.config import Config, EvalConfig, RungConfig
from mfrl.mavlink.address import Address, parse_address
from mfrl.mavlink.client import ClientOptions, VehicleClient
from mfrl.mavlink.protocol import mavlink
from mfrl.sitl import SitlOptions, SitlVehicle
from mfrl.world.scene import Scene, load_scene
from scenes import scene_xml

REPO = Path(__file__).resolve().parents[1]

#: 5 x 5 cells of 1 m; start (-2, -2), goal (2, 2); a level-0 wall over cells (-1, 0), (0, 0)
#: and a level-1 post in cell (1, 1) (docs/scenes.md).
SMALL_SCENE = scene_xml(
    '\n    <geom name="wall" class="obstacle" pos="-0.5 0 1" size="1.0 0.5 1"/>'
    '\n    <geom name="post" class="level1" pos="1 1 1"/>',
    half=2.5,
    custom='\n    <numeric name="mfrl:altitude" data="1.0"/>'
    '\n    <numeric name="mfrl:rewards" data="50 -1 -20"/>',
    model="small",
)


def small_scene(tmp_path: Path) -> Path:
    path = tmp_path / "small.xml"
    path.write_text(SMALL_SCENE)
    return path


def load_small(tmp_path: Path) -> Scene:
    return load_scene(small_scene(tmp_path))


#: Where a vehicle under test listens: any free port on loopback.
UDP_ANY, TCP_ANY = "udpin:127.0.0.1:0", "tcpin:127.0.0.1:0"


def peer_of(address: Address) -> str:
    """The learner's connection string for a vehicle listening at ``address``."""
    scheme = {"udpin": "udpout", "tcpin": "tcp"}[address.scheme]
    return f"{scheme}:{address.host}:{address.port}"


def listening_client(options: ClientOptions | None = None) -> VehicleClient:
    """A client listening on a free UDP port (``client.address.port``), as a GCS waits for PX4
    SITL: start the vehicle (``udpout:``) after it."""
    return VehicleClient(Address("udpin", host="127.0.0.1", port=0), options)


@contextlib.contextmanager
def refusing_tcp_port() -> Iterator[int]:
    """A loopback TCP port that refuses connections while the block runs (bound, not listening,
    so no one else can take it)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        yield s.getsockname()[1]


def fly_config(scene: Path, connect: str, **top: Any) -> Config:
    """GP-MFRL on grid, mujoco, mavlink, small enough for a test; ``top``: mavlink keys (the
    link-loss timeout is the rung's default, 3 s, so a starved process is not a lost link)."""
    keys = {"allow_arming": True, "connect_timeout": 20.0, **top}
    return Config(
        scene=str(scene),
        ladder=["grid", "mujoco", "mavlink"],
        max_samples=400,
        max_episode_steps=40,
        eval=EvalConfig(episodes=1),
        rungs=[RungConfig(), RungConfig(), RungConfig(connect=connect, **keys)],
    )


class SitlProcess:
    """``mfrl sitl`` in a subprocess (started and stopped by the test), listening on a free port:
    :attr:`address` is where, :attr:`peer` the learner's connection string."""

    def __init__(
        self, scene: Path, log: Path, *args: str, connect: str = TCP_ANY, speedup: float = 20.0
    ):
        self.log = log
        cmd = [sys.executable, "-m", "mfrl.cli", "sitl", "--scene", str(scene)]
        cmd += ["--connect", connect, "--speedup", str(speedup), "--log", str(log), *args]
        self.proc = subprocess.Popen(
            cmd, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
        )
        try:
            self.address = self._bound_address()
        except BaseException:
            self.stop()
            raise
        self.peer = peer_of(self.address)

    def _bound_address(self) -> Address:
        """The address its first line names (blocks until it is printed)."""
        assert self.proc.stdout is not None
        seen = []
        for line in self.proc.stdout:
            seen.append(line)
            m = re.search(r" on ((?:udpin|tcpin):\S+:\d+); ", line)
            if m:
                return parse_address(m.group(1))
        raise RuntimeError(f"mfrl sitl did not start:\n{''.join(seen)}")

    def toggle_cut(self) -> None:
        os.kill(self.proc.pid, signal.SIGUSR1)

    def events(self) -> list[dict]:
        if not self.log.exists():
            return []
        lines = self.log.read_text().splitlines()
        return [json.loads(x) for x in lines if x.endswith("}")]

    def stop(self) -> str:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:  # pragma: no cover
                self.proc.kill()
                self.proc.wait()
        return self.proc.stdout.read() if self.proc.stdout else ""

    def __enter__(self) -> SitlProcess:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


@contextlib.contextmanager
def sitl_thread(scene: Scene, connect: str = UDP_ANY, **options: Any) -> Iterator[SitlVehicle]:
    """``mfrl sitl``'s vehicle served by a thread of the test process (by default listening on a
    free UDP port: connect with ``peer_of(vehicle.address)``)."""
    options.setdefault("speedup", 20.0)
    vehicle = SitlVehicle(scene, SitlOptions(connect=connect, **options))
    vehicle.start()
    try:
        yield vehicle
    finally:
        vehicle.stop()


class WireTap:
    """Every message a pymavlink connection writes, parsed back from the bytes on the wire."""

    def __init__(self, conn: Any):
        self.parser = mavlink.MAVLink(None)
        self.parser.robust_parsing = True
        self.sent: list[tuple[float, Any]] = []
        self._write = conn.write
        conn.write = self._tap

    def _tap(self, buf: Any) -> Any:
        now = time.monotonic()
        for m in self.parser.parse_buffer(bytes(buf)) or []:
            self.sent.append((now, m))
        return self._write(buf)

    def of_type(self, mtype: str) -> list[tuple[float, Any]]:
        return [(t, m) for t, m in self.sent if m.get_type() == mtype]
