"""Drive MAVProxy through its console (stdin/stdout pipes), waiting on what it prints."""

from __future__ import annotations

import contextlib
import os
import queue
import re
import subprocess
import sys
import threading
import time
from pathlib import Path


class MavproxyProcess:
    """log_dir: MAVProxy logs what it receives there (`log_dir/mav.tlog`, written as it goes)
    and keeps its state files there too; without it, it writes nothing (--no-state)."""

    def __init__(self, master_url: str, log_dir: Path | None = None):
        script = Path(sys.executable).parent / "mavproxy.py"
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        state = ["--no-state"] if log_dir is None else [f"--logfile={log_dir / 'mav.tlog'}"]
        self.log = None if log_dir is None else log_dir / "mav.tlog"
        self.proc = subprocess.Popen(
            [
                sys.executable, str(script), f"--master={master_url}", *state,
                "--default-modules=arm,mode,cmdlong",
            ],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
            text=True, env=env, cwd=log_dir,
        )  # fmt: skip
        self.lines: queue.Queue[str] = queue.Queue()
        self.transcript: list[str] = []
        self._since = 0
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            self.lines.put(line.rstrip("\n"))

    def expect(self, pattern: str, timeout_s: float = 15.0) -> str:
        """Wait for a line matching `pattern`, printed since the last command was sent."""
        regex = re.compile(pattern)
        for line in self.transcript[self._since :]:
            if regex.search(line):
                return line
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            try:
                line = self.lines.get(timeout=0.05)
            except queue.Empty:
                continue
            self.transcript.append(line)
            if regex.search(line):
                return line
        raise AssertionError(f"MAVProxy never printed /{pattern}/:\n" + "\n".join(self.transcript))

    def send(self, command: str) -> None:
        self._since = len(self.transcript)
        self.proc.stdin.write(command + "\n")
        self.proc.stdin.flush()

    def stop(self) -> None:
        """`exit`, then end of input, then SIGTERM, then SIGKILL: whatever ends it first."""
        try:
            if self.proc.poll() is None:
                self.send("exit")
                self.proc.stdin.close()
                self.proc.wait(timeout=1.0)
        except (OSError, subprocess.TimeoutExpired):
            self.proc.terminate()
            with contextlib.suppress(subprocess.TimeoutExpired):
                self.proc.wait(timeout=3.0)
        finally:
            if self.proc.poll() is None:
                self.proc.kill()
                self.proc.wait(timeout=5)
