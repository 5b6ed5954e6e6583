"""MAVProxy 1.8.75 smoke test: connects to the GCS link, reads the mode, fetches and sets
parameters, arms and disarms, driven through its console like a user would."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
import threading
import time
from pathlib import Path

import MAVProxy  # noqa: F401  (pinned in requirements.txt: a broken install is a failure, not a skip)

MAVPROXY = Path(sys.executable).with_name("mavproxy.py")


class Console:
    """A MAVProxy process whose console we type into and whose output we watch."""

    def __init__(self, port: int, cwd: Path):
        exe = str(MAVPROXY) if MAVPROXY.exists() else shutil.which("mavproxy.py")
        assert exe, "mavproxy.py not found next to the Python interpreter or on PATH"
        self.proc = subprocess.Popen(
            [sys.executable, exe, f"--master=udpin:127.0.0.1:{port}", "--default-modules=param,mode,link,cmdlong,arm"],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            cwd=cwd,
            text=True,
            bufsize=1,
        )
        self.out = ""
        self.lock = threading.Lock()
        self.reader = threading.Thread(target=self._read, daemon=True)
        self.reader.start()

    def _read(self):
        for line in self.proc.stdout:
            with self.lock:
                self.out += line

    def send(self, cmd: str):
        self.proc.stdin.write(cmd + "\n")
        self.proc.stdin.flush()

    def expect(self, pattern: str, timeout: float, since: int = 0) -> re.Match:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            with self.lock:
                m = re.search(pattern, self.out[since:])
            if m:
                return m
            if self.proc.poll() is not None:
                break
            time.sleep(0.1)
        raise AssertionError(f"MAVProxy output lacks {pattern!r} after {timeout} s:\n{self.out[-3000:]}")

    def mark(self) -> int:
        with self.lock:
            return len(self.out)

    def close(self):
        if self.proc.poll() is None:
            try:
                self.send("exit")
                self.proc.wait(timeout=5)
            except (BrokenPipeError, subprocess.TimeoutExpired):
                self.proc.kill()
                self.proc.wait(timeout=5)


def test_mavproxy_connects_reads_mode_and_parameters(sim, tmp_path):
    con = Console(sim.gcs_port, tmp_path)
    try:
        con.expect(r"Detected vehicle 1:1", timeout=15)
        con.expect(r"Mode LOITER", timeout=10)
        # MAVProxy tries MAVFTP first, then falls back to PARAM_REQUEST_LIST.
        n = int(con.expect(r"Received (\d+) parameters", timeout=40).group(1))
        assert n >= 4
        mark = con.mark()
        con.send("param show MIS_TAKEOFF_ALT")
        con.expect(r"MIS_TAKEOFF_ALT\s+1\.5", timeout=5, since=mark)
        con.send("param set MIS_TAKEOFF_ALT 2.5")
        # `param show` prints MAVProxy's cache, updated when the PARAM_VALUE echo arrives.
        for attempt in range(10):
            mark = con.mark()
            con.send("param show MIS_TAKEOFF_ALT")
            try:
                con.expect(r"MIS_TAKEOFF_ALT\s+2\.5", timeout=1, since=mark)
                break
            except AssertionError:
                if attempt == 9:
                    raise
        mark = con.mark()
        con.send("arm throttle")
        con.expect(r"\bARMED", timeout=5, since=mark)  # not the "ARMED" in "DISARMED"
        mark = con.mark()
        con.send("disarm")
        con.expect(r"DISARMED", timeout=5, since=mark)
    finally:
        con.close()
    assert sim.alive()
