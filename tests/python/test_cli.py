"""The `neuronav-sim` command line: help, version, and clear errors for bad input."""

from __future__ import annotations

import queue
import subprocess
import threading
import time

from conftest import BINARY, DEFAULT_SCENARIO, REPO

TIMEOUT_S = 20


def run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [str(BINARY), *args], capture_output=True, text=True, timeout=TIMEOUT_S, stdin=subprocess.DEVNULL
    )


def test_help_and_version():
    r = run("--help")
    assert r.returncode == 0 and "run" in r.stdout
    r = run("run", "--help")
    assert r.returncode == 0
    for flag in ("--scenario", "--config", "--clock", "--gcs-port", "--api-port"):
        assert flag in r.stdout
    r = run("--version")
    assert r.returncode == 0 and r.stdout.startswith("neuronav-sim ")


def test_bad_inputs_fail_with_a_reason(tmp_path):
    r = run("run", "--scenario", str(tmp_path / "missing.toml"))
    assert r.returncode != 0 and "missing.toml" in r.stderr
    bad = tmp_path / "bad.toml"
    bad.write_text("bogus = 1\n")
    r = run("run", "--scenario", str(DEFAULT_SCENARIO), "--config", str(bad))
    assert r.returncode != 0 and "bogus" in r.stderr
    r = run("run", "--scenario", str(DEFAULT_SCENARIO), "--clock", "warp")
    assert r.returncode != 0 and "clock" in r.stderr


def test_shipped_default_config_is_accepted(tmp_path):
    # Parsing is unit-tested in Rust; here the binary must take it (ports overridden to 0
    # so that the run cannot collide with anything) and stop on SIGTERM.
    cfg = REPO / "deploy" / "neuronav-sim.toml"
    proc = subprocess.Popen(
        [str(BINARY), "run", "--scenario", str(DEFAULT_SCENARIO), "--config", str(cfg),
         "--gcs-port", "0", "--api-port", "0", "--gcs-remote", "127.0.0.1:9", "--api-remote", "127.0.0.1:9",
         "--zenoh-listen", "tcp/127.0.0.1:0"],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, text=True,
    )
    lines: queue.Queue = queue.Queue()

    def read() -> None:
        for line in proc.stdout:
            lines.put(line)
        lines.put(None)

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    try:
        out = ""
        deadline = time.monotonic() + TIMEOUT_S
        while "simulation running" not in out:
            left = deadline - time.monotonic()
            assert left > 0, f"no 'simulation running' within {TIMEOUT_S} s:\n{out}"
            try:
                line = lines.get(timeout=left)
            except queue.Empty:
                continue
            assert line is not None, f"the simulator exited before running:\n{out}"
            out += line
        proc.terminate()
        proc.wait(timeout=TIMEOUT_S)
        reader.join(timeout=TIMEOUT_S)
        while not lines.empty():
            out += lines.get() or ""
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=TIMEOUT_S)
    assert proc.returncode == 0, out
    assert "stopped" in out
    assert "zenoh session open" in out, "the shipped config publishes the sensors"
