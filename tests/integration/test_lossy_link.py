"""`connect` against qball-sitl through a lossy UDP relay (tests/integration/lossy_relay.py),
at 2.5x (diagnosis runs up to 3x): a healthy Fig 1(a) over a bad radio raises no alarm and
arrives; a fault injected over a fair radio is found. The 20-flight goal is in lockstep
(tests/sitl/test_lossy_radio.py)."""

from __future__ import annotations

import pytest

from integration.lossy_relay import LossyRelay
from integration.ports import free_udp_port
from integration.sitl_runner import sitl_process
from integration.test_connect_sitl import gcs_process
from qball_gcs.core.fdd.settings import FddSettings
from sitl.channel import ChannelSpec

SPEEDUP = 2.5  # diagnosis follows up to 3x; the fault (31.5 s) must find it airborne
BAD_RADIO = ChannelSpec(loss=0.25, latency_s=0.15, jitter_s=0.05, duplicate=0.01)
FAIR_RADIO = ChannelSpec(loss=0.10, latency_s=0.05, jitter_s=0.02, duplicate=0.01)
ALARMS = ("fault_detected", "fault_identified", "model_mismatch", "decision")


def _fly(tmp_path, spec, seed, sitl_args, gcs_args):
    gcs_port = free_udp_port()
    with LossyRelay(gcs_port, spec, seed=seed) as relay:
        out = ["--out", f"udpout:127.0.0.1:{relay.vehicle_port}", "--speedup", f"{SPEEDUP:g}"]
        with sitl_process([*out, *sitl_args]):
            cmd = ["connect", f"udp:127.0.0.1:{gcs_port}", "--json-events", "--timeout", "30",
                   "--log-dir", str(tmp_path), *gcs_args]  # fmt: skip
            with gcs_process(cmd) as gcs:
                code, stderr = gcs.finish(timeout_s=240)
    return code, stderr, gcs


@pytest.mark.parametrize("seed", [1])
def test_a_healthy_flight_over_a_bad_radio_raises_no_alarm(tmp_path, seed):
    """At 25 % loss each way a command and its acknowledgement both arrive in 56 % of tries:
    connect's 6 tries (io/vehicle.py) still fail one in 140 commands (exit 2, "no
    acknowledgement" before take-off). Such a flight is flown again, once; none may alarm."""
    for attempt in range(2):
        log_dir = tmp_path / f"flight{attempt}"
        code, stderr, gcs = _fly(log_dir, BAD_RADIO, seed + 10 * attempt, [],
                                 ["--mission", "fig1a"])  # fmt: skip
        diagnosis = [e for e in gcs.events if e["event"] in ALARMS or "fdd" in e["event"]]
        assert [e for e in gcs.events if e["event"] in ALARMS] == [], diagnosis
        if not (code == 2 and "no acknowledgement" in stderr):
            break
    assert code == 0, stderr
    assert gcs.named("leg_done")[-1]["error_m"] <= 0.05


def test_a_fault_over_a_fair_radio_is_found(tmp_path):
    """The fault strikes at 31.5 s of vehicle time. Arming and OFFBOARD are acknowledged
    commands, retried over the radio: when they took so many tries that diagnosis had not yet
    judged its model (the first `model_fit.window_s` of estimation, no alarm) as the fault
    struck, the fault was not this test's to find; such a flight is flown again, once."""
    sitl = ["--config", "paper_fig1", "--fault", "2:0.4@31.5"]
    judged_by_s = 31.5 - FddSettings().model_fit.window_s
    for attempt in range(2):
        code, stderr, gcs = _fly(tmp_path / f"flight{attempt}", FAIR_RADIO, 3 + 10 * attempt,
                                 sitl, ["--mission", "fig2"])  # fmt: skip
        started = gcs.named("fdd_started")
        if started and started[0]["t_vehicle_s"] <= judged_by_s:
            break
    assert started and started[0]["t_vehicle_s"] <= judged_by_s, gcs.events
    detected = gcs.named("fault_detected")
    assert detected and detected[0]["rotor"] == 2, gcs.events
    assert 0.0 <= detected[0]["t_vehicle_s"] - 31.5 <= 1.0
    assert code == 0, stderr
