"""Shared fixtures for the end-to-end tests that fly the real `neuronav-sim` binary.

Each test gets its own simulator process with a temporary run config: the simulator binds
port 0 for its own links and sends first to UDP ports picked free for that test, so tests
never collide with each other or with a PX4 SITL running on the default ports. Every wait
has a timeout, and teardown stops the process (SIGINT, then SIGKILL) no matter what.
"""

from __future__ import annotations

import os
import re
import signal
import socket
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path

import pytest

# pymavlink: speak MAVLink 2 from the first message on, with the common dialect.
os.environ.setdefault("MAVLINK20", "1")
os.environ.setdefault("MAVLINK_DIALECT", "common")

REPO = Path(__file__).resolve().parents[2]
# The release build, or the one in NEURONAV_BIN_DIR (as for the Rust end-to-end tests), or
# exactly NEURONAV_SIM_BIN.
BIN_DIR = Path(os.environ.get("NEURONAV_BIN_DIR", REPO / "target" / "release"))
BINARY = Path(os.environ.get("NEURONAV_SIM_BIN", BIN_DIR / "neuronav-sim"))
DEFAULT_SCENARIO = REPO / "simulator" / "scenarios" / "default.toml"

START_TIMEOUT_S = 10.0
STOP_TIMEOUT_S = 10.0
# Upper bound for any single test (pytest-timeout), so that nothing can hang CI.
TEST_TIMEOUT_S = 180


def pytest_collection_modifyitems(items):
    for item in items:
        if item.get_closest_marker("timeout") is None:
            item.add_marker(pytest.mark.timeout(TEST_TIMEOUT_S))


def free_udp_port() -> int:
    """A UDP port on 127.0.0.1 that nothing is bound to right now."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def free_udp_ports(n: int) -> list[int]:
    """`n` distinct free UDP ports (held open together so that they differ)."""
    socks = []
    try:
        for _ in range(n):
            s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            s.bind(("127.0.0.1", 0))
            socks.append(s)
        return [s.getsockname()[1] for s in socks]
    finally:
        for s in socks:
            s.close()


@dataclass
class SimProcess:
    """A running `neuronav-sim run` and where its links send."""

    proc: subprocess.Popen
    gcs_port: int  # the GCS link sends here: connect pymavlink/MAVProxy with udpin on it
    api_port: int  # the API link sends here: connect MAVSDK with udpin://0.0.0.0:<port>
    config_path: Path
    log_path: Path
    launched_at: float  # time.monotonic() just before the process was started
    returncode: int | None = field(default=None)

    def log_text(self) -> str:
        return self.log_path.read_text(errors="replace") if self.log_path.exists() else ""

    def log_fields(self, message: str) -> list[dict[str, float | str]]:
        """The `key=value` fields of every complete log line with this message, oldest first.

        Numbers are returned as floats, anything else as the text logged.
        """
        text = self.log_text()
        text = text[: text.rfind("\n") + 1]  # a line being written is not complete yet
        pattern = re.compile(rf": {re.escape(message)}(?= |$)")
        records = []
        for line in text.splitlines():
            m = pattern.search(line)
            if m:
                records.append({k: _number_or_text(v) for k, v in re.findall(r"(\w+)=(\S+)", line[m.end():])})
        return records

    def alive(self) -> bool:
        return self.proc.poll() is None

    def stop(self, sig: int = signal.SIGINT) -> int:
        """Stops the simulator like Ctrl-C would and returns its exit code."""
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
            try:
                self.proc.wait(timeout=STOP_TIMEOUT_S)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=STOP_TIMEOUT_S)
        self.returncode = self.proc.returncode
        return self.returncode


def _number_or_text(v: str) -> float | str:
    try:
        return float(v)
    except ValueError:
        return v


def write_config(path: Path, gcs_port: int, api_port: int, clock: str = "realtime", extra: str = "") -> None:
    path.write_text(
        f"""
[mavlink.gcs]
bind = "127.0.0.1:0"
remote = "127.0.0.1:{gcs_port}"

[mavlink.api]
bind = "127.0.0.1:0"
remote = "127.0.0.1:{api_port}"

[clock]
mode = "{clock}"

[log]
counters_interval_s = 1.0
{extra}
"""
    )


def start_sim(tmp_path: Path, scenario: Path = DEFAULT_SCENARIO, clock: str = "realtime", extra: str = "") -> SimProcess:
    if not BINARY.exists():
        raise RuntimeError(
            f"{BINARY} is missing: build it with `cargo build --release -p neuronav-sim --bin neuronav-sim`"
        )
    gcs_port, api_port = free_udp_ports(2)
    cfg = tmp_path / "run.toml"
    write_config(cfg, gcs_port, api_port, clock, extra)
    log_path = tmp_path / "neuronav-sim.log"
    log = open(log_path, "wb")
    env = dict(os.environ, RUST_LOG=os.environ.get("RUST_LOG", "info"))
    launched_at = time.monotonic()
    proc = subprocess.Popen(
        [str(BINARY), "run", "--scenario", str(scenario), "--config", str(cfg)],
        stdout=log,
        stderr=subprocess.STDOUT,
        stdin=subprocess.DEVNULL,
        env=env,
    )
    log.close()
    sim = SimProcess(proc, gcs_port, api_port, cfg, log_path, launched_at)
    deadline = time.monotonic() + START_TIMEOUT_S
    while time.monotonic() < deadline:
        if not sim.alive():
            raise RuntimeError(f"neuronav-sim exited with {proc.returncode}:\n{sim.log_text()}")
        if "simulation running" in sim.log_text():
            return sim
        time.sleep(0.05)
    sim.stop(signal.SIGKILL)
    raise RuntimeError(f"neuronav-sim did not start within {START_TIMEOUT_S} s:\n{sim.log_text()}")


@pytest.fixture
def sim(tmp_path):
    """A real-time simulator on the default scenario, stopped at teardown."""
    s = start_sim(tmp_path)
    try:
        yield s
    finally:
        s.stop()


@pytest.fixture
def sim_factory(tmp_path):
    """Starts simulators with custom clock/config; all are stopped at teardown."""
    started: list[SimProcess] = []

    def make(clock: str = "realtime", extra: str = "", scenario: Path = DEFAULT_SCENARIO) -> SimProcess:
        d = tmp_path / f"sim{len(started)}"
        d.mkdir()
        s = start_sim(d, scenario=scenario, clock=clock, extra=extra)
        started.append(s)
        return s

    try:
        yield make
    finally:
        for s in started:
            s.stop()
