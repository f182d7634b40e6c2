"""The shared real PX4 (v1.15.2 SITL, SIH physics) for tests: found, started, always stopped.

`../shared/px4-sitl/run.sh N` binds loopback only; instance N listens on 14580+N (offboard /
API link, sending to 14540+N) and 18570+N (GCS link, sending to PX4_GCS_PORT). An instance is
picked whose ports are all free, so a stray PX4 or another test cannot answer in its place, and
that no other test process holds (a lock file per instance: tests run in parallel workers).
"""

from __future__ import annotations

import fcntl
import functools
import os
import signal
import socket
import subprocess
import tempfile
import threading
import time
from contextlib import contextmanager, suppress
from pathlib import Path

import pytest

from integration.ports import free_udp_port

PX4_SITL = Path(__file__).resolve().parents[3] / "shared" / "px4-sitl"
RUN_SH = PX4_SITL / "run.sh"
_INSTANCES = range(9, 0, -1)  # from the top: instance 0 is the one people start by hand


def require_px4() -> Path:
    if not RUN_SH.is_file():
        pytest.skip(f"the shared PX4 SITL is not here ({PX4_SITL}): nothing to fly against")
    return RUN_SH


def _free(port: int) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        try:
            sock.bind(("127.0.0.1", port))
        except OSError:
            return False
    return True


def _pick_instance():
    """(instance, its lock file held open): the first whose lock no other test process holds
    and whose ports are free. The lock is released when the file is closed."""
    for n in _INSTANCES:
        lock = open(Path(tempfile.gettempdir()) / f"qball-gcs-tests-px4-{n}.lock", "w")  # noqa: SIM115
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            lock.close()
            continue
        if all(_free(p) for p in (14540 + n, 14580 + n, 18570 + n)):
            return n, lock
        lock.close()
    pytest.skip("every PX4 SITL instance's ports are taken")


class Px4:
    """One running PX4 instance: its ports, and a clean stop."""

    def __init__(self, instance: int, gcs_port: int, proc: subprocess.Popen, log: Path):
        self.instance, self.gcs_port, self.proc, self.log = instance, gcs_port, proc, log

    @property
    def offboard_url(self) -> str:
        """Where a companion listens: PX4 sends its onboard link there."""
        return f"udp:127.0.0.1:{14540 + self.instance}"

    @property
    def gcs_link_port(self) -> int:
        """Where PX4 listens for a ground station."""
        return 18570 + self.instance

    def autopilot_pids(self) -> list[int]:
        """The px4 process(es) run.sh started (its children), by parent pid."""
        out = subprocess.run(
            ["ps", "-o", "pid=", "--ppid", str(self.proc.pid)], capture_output=True, text=True
        ).stdout
        return [int(pid) for pid in out.split()]

    def stop(self) -> None:
        """SIGTERM to run.sh (it stops px4 and removes its work folder), then make sure."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            with suppress(subprocess.TimeoutExpired):
                self.proc.wait(timeout=15)
        # run.sh and px4 share the session started for them: nothing may outlive it.
        with suppress(ProcessLookupError):
            os.killpg(self.proc.pid, signal.SIGKILL)
        self.proc.wait(timeout=5)


@contextmanager
def running_px4(
    tmp_path: Path, *, fast_align: bool, speed: float = 1.0, gcs_port: int = 0,
    params: dict[str, float] | None = None,
):  # fmt: skip
    require_px4()
    instance, lock = _pick_instance()
    with lock:
        yield from _started_px4(tmp_path, instance, speed, fast_align, gcs_port, params)


def _started_px4(tmp_path, instance, speed, fast_align, gcs_port, params):
    gcs_port = gcs_port or free_udp_port()
    env = {
        **os.environ,
        "PX4_SIM_SPEED_FACTOR": f"{speed:g}",
        "PX4_FAST_ALIGN": "1" if fast_align else "0",
        "PX4_GCS_PORT": str(gcs_port),
    }
    if params:
        extra = tmp_path / "px4-params.txt"
        extra.write_text("".join(f"param set {k} {v:g}\n" for k, v in params.items()))
        env["PX4_EXTRA_PARAMS"] = str(extra)
    log = tmp_path / f"px4-{instance}.log"
    with log.open("w") as out:
        proc = subprocess.Popen(
            [str(RUN_SH), str(instance)], stdout=out, stderr=subprocess.STDOUT, env=env,
            stdin=subprocess.DEVNULL, start_new_session=True,
        )  # fmt: skip
    px4 = Px4(instance, gcs_port, proc, log)
    try:
        time.sleep(0.5)
        if proc.poll() is not None:
            pytest.fail(f"PX4 SITL exited at once: {log.read_text()[-2000:]}")
        yield px4
    finally:
        px4.stop()


class UdpRelay:
    """PX4's offboard link passed through a loopback relay that can drop everything: a radio
    link lost while the vehicle flies on (its offboard failsafe then acts, as in the field).

    It takes PX4's place-to-send (14540+N) and forwards to a companion listening on
    `companion_port`; what the companion sends back goes to PX4's 14580+N.
    """

    def __init__(self, px4: Px4, companion_port: int):
        self.px4_addr = ("127.0.0.1", 14580 + px4.instance)
        self.companion_addr = ("127.0.0.1", companion_port)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 14540 + px4.instance))
        self.sock.settimeout(0.1)
        self.dropping = threading.Event()
        self.dropped = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                data, source = self.sock.recvfrom(65536)
            except (TimeoutError, OSError):
                continue
            if self.dropping.is_set():
                self.dropped += 1
                continue
            to = self.companion_addr if source == self.px4_addr else self.px4_addr
            with suppress(OSError):
                self.sock.sendto(data, to)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2)
        self.sock.close()


def second_flight_on_failure(test):
    """Run a PX4 flight test again, with a fresh PX4 and folder, if its first flight fails.

    PX4 SIH v1.15 adds about ten times the IMU noise its EKF2 assumes: single flights vary (hover
    wander 0.2-0.5 m, home moving by cm to dm after arming), and two of three full-suite runs on
    a loaded machine had one PX4 flight outside its bounds. Both flights failing fails the test,
    with both reasons."""

    @functools.wraps(test)
    def run(tmp_path):
        first_path, second_path = tmp_path / "first", tmp_path / "second"
        first_path.mkdir()
        second_path.mkdir()
        try:
            return test(first_path)
        except AssertionError as first:
            try:
                return test(second_path)
            except AssertionError as second:
                raise AssertionError(
                    f"failed on two PX4 flights:\n first: {first}\n second: {second}"
                ) from second

    return run
