"""The ground's view of the vehicle clock when the vehicle falls silent (paused, link down)."""

from __future__ import annotations

import pytest

from qball_gcs.io.vehicle_clock import VehicleClock


class FakeWall:
    def __init__(self):
        self.t = 1000.0

    def __call__(self) -> float:
        return self.t


def sped_up_clock(speedup: float = 8.0, seconds: float = 1.0):
    wall = FakeWall()
    clock = VehicleClock(wall=wall)
    vehicle_s = 10.0
    for _ in range(int(seconds * 100)):  # 100 Hz telemetry
        clock.observe(vehicle_s)
        wall.t += 0.01
        vehicle_s += 0.01 * speedup
    return clock, wall, vehicle_s - 0.01 * speedup


def test_rate_and_extrapolation_between_samples():
    clock, wall, last = sped_up_clock()
    assert clock.rate() == pytest.approx(8.0, rel=1e-6)
    assert clock.now() == pytest.approx(last + 0.01 * 8.0, rel=1e-9)
    assert not clock.stale


def test_silent_vehicle_does_not_run_the_clock_ahead():
    clock, wall, last = sped_up_clock()
    wall.t += 3.0  # paused for 3 s: 24 s of simulated time would have been extrapolated
    assert clock.now() <= last + 0.1 * 8.0 + 1e-9
    assert clock.stale


def test_rate_is_not_diluted_by_the_pause_once_samples_return():
    clock, wall, last = sped_up_clock()
    wall.t += 1.0  # shorter than the rate window: pre-pause samples would still count
    vehicle_s = last + 0.01  # the simulation froze with the process
    for _ in range(50):
        clock.observe(vehicle_s)
        wall.t += 0.01
        vehicle_s += 0.08
    assert clock.rate() == pytest.approx(8.0, rel=1e-6)
    assert not clock.stale


def test_never_goes_backwards_and_survives_a_reboot():
    wall = FakeWall()
    clock = VehicleClock(wall=wall)
    assert not clock.started and clock.now() == 0.0
    clock.observe(10.0)
    wall.t += 0.05
    ahead = clock.now()
    clock.observe(10.01)  # a late sample says less time passed than extrapolated
    assert clock.now() >= ahead
    clock.observe(0.5)  # the vehicle rebooted: its clock starts again
    assert clock.rate() == 1.0
