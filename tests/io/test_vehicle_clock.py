"""The vehicle clock follows the vehicle's seconds at whatever rate they run against the wall."""

import pytest

from qball_gcs.io.vehicle_clock import VehicleClock


class FakeWall:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


@pytest.mark.parametrize("rate", [1.0, 5.0, 20.0])
def test_rate_and_extrapolation(rate):
    wall = FakeWall()
    clock = VehicleClock(wall)
    for k in range(100):  # 50 Hz telemetry for 2 wall seconds
        clock.observe(3.0 + k * 0.02 * rate, wall.t)
        wall.t += 0.02
    assert clock.rate() == pytest.approx(rate, rel=1e-9)
    last = 3.0 + 99 * 0.02 * rate
    wall.t += 0.1  # 0.12 s after the last sample
    assert clock.now() == pytest.approx(last + 0.12 * rate, rel=1e-9)


def test_never_goes_backwards_and_survives_a_reboot():
    wall = FakeWall()
    clock = VehicleClock(wall)
    assert not clock.started and clock.now() == 0.0
    clock.observe(10.0, wall.t)
    wall.t += 0.5
    ahead = clock.now()
    clock.observe(10.1, wall.t)  # a late sample says less time passed than extrapolated
    assert clock.now() >= ahead
    clock.observe(0.5, wall.t)  # vehicle rebooted
    assert clock.rate() == 1.0
