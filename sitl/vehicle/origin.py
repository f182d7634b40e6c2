"""A local NED origin away from home, as real autopilots have it.

PX4's EKF2 puts its local origin where the estimate started (one run: home at z = +1.98 m, the
vehicle on the ground there); ArduPilot's LOCAL_NED is relative to the EKF origin. The plant
lives in a frame whose ground is z = 0 at the origin; this wrapper shows the autopilot and its
clients that frame shifted by `home_ned_m`, so the vehicle powers on, and home is set, at that
local position. Only positions cross the boundary: velocities and attitudes are the same.
"""

from __future__ import annotations


class ShiftedOrigin:
    """The Simulation, seen from a local frame in which the plant's origin is at home_ned_m."""

    def __init__(self, sim, home_ned_m: tuple[float, float, float]):
        self._sim = sim
        self.home_ned_m = tuple(float(v) for v in home_ned_m)

    def __getattr__(self, name):
        return getattr(self._sim, name)

    def sensors(self):
        readings = self._sim.sensors()
        shifted = tuple(
            float(p) + o for p, o in zip(readings.position_ned_m, self.home_ned_m, strict=True)
        )
        return readings._replace(position_ned_m=shifted)

    def command_position(self, position_ned_m, *args, **kwargs):
        plant = tuple(p - o for p, o in zip(position_ned_m, self.home_ned_m, strict=True))
        return self._sim.command_position(plant, *args, **kwargs)
