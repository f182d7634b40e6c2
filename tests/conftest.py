"""Shared fixtures: vehicle presets and the location of the shared flight logs.

`../shared` (beside the checkout) holds the reference flight logs and the PX4 and ArduCopter SITL
builds. A clone without it must still pass: every test that reads it is marked `shared` and gets
its paths from `shared_file` / `shared_log`, which skip the test with the reason when the file is
not there (tests/test_suite_without_shared.py runs them from a copy of the tree to check).
"""

from pathlib import Path

import pytest

from qball_gcs.config.vehicle import load_vehicle_config

ROOT = Path(__file__).resolve().parent.parent
SHARED = ROOT.parent / "shared"
SHARED_LOGS = SHARED / "data" / "logs"
BUNDLED = ROOT / "qball_gcs" / "config"  # the presets and missions shipped as package data


def shared_file(*parts: str) -> Path:
    """A file or folder under ../shared, or skip the calling test: it is not beside the tree."""
    path = SHARED.joinpath(*parts)
    if not path.exists():
        pytest.skip(f"needs ../shared/{'/'.join(parts)}, which is not beside this checkout")
    return path


def shared_log(name: str) -> Path:
    """A reference flight log from ../shared/data/logs, or skip the calling test."""
    return shared_file("data", "logs", name)


def pytest_runtest_setup(item):
    """A test marked `shared` is skipped, with the reason, in a checkout without ../shared."""
    if item.get_closest_marker("shared") is not None and not SHARED.is_dir():
        pytest.skip("needs ../shared (reference logs, SITL builds): not beside this checkout")


@pytest.fixture(scope="session")
def qball():
    """Vehicle parameters of the documented Qball-X4 preset."""
    return load_vehicle_config("qball_x4").vehicle


@pytest.fixture(scope="session")
def fig1():
    """Vehicle parameters with K calibrated to the paper's Fig 1(b)."""
    return load_vehicle_config("paper_fig1").vehicle


# --- A synthetic flight log with known content, for the tlog reader, codec and replay tests ---
# Written with qball_gcs's TlogWriter from frames packed by pymavlink, so the expected values are
# what was sent. Vehicle (sysid 1) and ground station (sysid 255), MAVLink 1, 2 and signed 2,
# a message id above 255, and a SERVO_OUTPUT_RAW microsecond counter that wraps mid-log.

SYNTH_T0_UNIX_S = 1_700_000_000.0
SYNTH_BOOT_S = 4290.0  # vehicle boot time at log start: SERVO time_usec wraps 4.97 s later
SYNTH_TICKS = 500  # 50 Hz for 10 s


@pytest.fixture(scope="session")
def synthetic_flight(tmp_path_factory):
    import math
    from types import SimpleNamespace

    from pymavlink.dialects.v20 import ardupilotmega as mavlink

    from qball_gcs.io.logs.tlog import TlogWriter

    vehicle = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    signer = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    signer.signing.secret_key = bytes(range(32))
    signer.signing.sign_outgoing = True
    gcs = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    path = tmp_path_factory.mktemp("synthetic") / "flight.tlog"
    sent = SimpleNamespace(
        path=path, records=[], attitude=[], position=[], servo=[], imu=[], counts={}
    )

    def log(writer, link, message, t_s, v1=False):
        frame = message.pack(link, force_mavlink1=v1)
        writer.write_frame(frame, t_s)
        sent.records.append((t_s, message.get_type(), bytes(frame)))
        sent.counts[message.get_type()] = sent.counts.get(message.get_type(), 0) + 1

    with TlogWriter(path) as writer:
        for tick in range(SYNTH_TICKS):
            t = tick * 0.02
            t_unix = SYNTH_T0_UNIX_S + t
            boot_s = SYNTH_BOOT_S + t
            boot_ms = round(boot_s * 1000)
            if tick % 50 == 0:
                log(writer, vehicle, vehicle.heartbeat_encode(2, 12, 157, 0x60000, 4), t_unix)
                log(writer, gcs, gcs.heartbeat_encode(6, 8, 0, 0, 4), t_unix, v1=True)
                flight = signer.flight_information_encode(boot_ms, 0, 0, 0, 7)
                log(writer, signer, flight, t_unix)
            att = (0.1 * math.sin(t), 0.05 * math.cos(t), 0.3, 0.01, -0.02, 0.03)
            log(writer, vehicle, vehicle.attitude_encode(boot_ms, *att), t_unix)
            sent.attitude.append((boot_ms * 1e-3, *att))
            imu = (0.1, -0.2, -9.8, *att[3:])
            boot_us = round(boot_s * 1e6)
            msg = vehicle.highres_imu_encode(boot_us, *imu, 0, 0, 0, 0, 0, 0, 0, 0x3F)
            log(writer, vehicle, msg, t_unix + 0.001)
            sent.imu.append((boot_us * 1e-6, *imu))
            if tick % 2 == 0:
                pos = (t, -0.5 * t, -1.0, 1.0, -0.5, 0.0)
                msg = signer.local_position_ned_encode(boot_ms, *pos)
                log(writer, signer, msg, t_unix + 0.002)
                sent.position.append((boot_ms * 1e-3, *pos))
                pwm = [1500 + 10 * i + round(100 * math.sin(t)) for i in range(4)] + [0] * 4
                msg = vehicle.servo_output_raw_encode(boot_us % (1 << 32), 0, *pwm)
                log(writer, vehicle, msg, t_unix + 0.003, v1=True)
                sent.servo.append((boot_us * 1e-6, tuple(pwm[:8])))
            if tick == 250:
                cmd = gcs.command_long_encode(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
                log(writer, gcs, cmd, t_unix + 0.004)
    sent.duration_s = sent.records[-1][0] - sent.records[0][0]
    return sent
