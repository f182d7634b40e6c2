"""A simulated flight recorded straight to a tlog, without sockets: hundreds of times real time.

The vehicle takes off to a height and flies the Fig 1(a) leg back and forth (1.5 m south and
back, a leg every `leg_s`, the heading turned by `yaw_step_deg` on every other pair of legs),
and every tick the tlog gets what qball-sitl would send, built by its own telemetry code:
LOCAL_POSITION_NED, ATTITUDE, HIGHRES_IMU and SERVO_OUTPUT_RAW (microseconds, in the plant's
motor order) at 1 / tick_s, HEARTBEAT (PX4, armed, OFFBOARD) at 1 Hz. For fault
diagnosis and identification runs (`qball-gcs replay`, `qball-gcs identify`) that need long or
many flights; the loopback tests fly the same vehicle over MAVLink.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from qball_gcs.io.logs.tlog import TlogWriter
from sitl.plant.simulation import Simulation
from sitl.vehicle import telemetry

T0_UNIX_S = 1_750_000_000.0  # the log's wall clock at simulated time 0
STREAMS = (
    telemetry.local_position_ned,
    telemetry.attitude,
    telemetry.highres_imu,
    telemetry.servo_output_raw,
)


@dataclass(frozen=True)
class FlightPattern:
    height_m: float = 1.0
    climb_s: float = 6.0  # hover after take-off before the first leg
    leg_north_m: float = -1.5
    leg_s: float = 8.0
    tick_s: float = 0.02  # 50 Hz streams
    yaw_step_deg: float = 0.0  # legs alternate the heading between 0 and this


def record_flight(
    path: Path, sim: Simulation, duration_s: float, pattern: FlightPattern = FlightPattern()
) -> float:
    """Arm `sim`, fly the pattern for duration_s simulated seconds into a tlog at `path`.

    `sim` comes configured (plant, wind, scheduled faults, seed); its `params` are what the
    telemetry reports through (SERVO_OUTPUT_RAW microseconds). A file already at `path` is
    replaced (the tlog writer itself appends). Returns the simulated end time.
    """
    Path(path).unlink(missing_ok=True)
    ctx = telemetry.TelemetryContext(sim.params, autopilot=None, rules=None)
    link = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    sim.arm()
    sim.command_position((0.0, 0.0, -pattern.height_m))
    end_s = sim.t_s + duration_s
    ticks_per_s = round(1.0 / pattern.tick_s)
    tick = legs = 0
    with TlogWriter(path) as writer:
        while sim.t_s < end_s - 1e-9:
            sim.advance(pattern.tick_s)
            t_s = sim.t_s
            if t_s >= pattern.climb_s + legs * pattern.leg_s:
                north = pattern.leg_north_m if legs % 2 == 0 else 0.0
                yaw = math.radians(pattern.yaw_step_deg) if legs % 4 in (1, 2) else 0.0
                sim.command_position((north, 0.0, -pattern.height_m), yaw_rad=yaw)
                legs += 1
            readings = sim.sensors()
            if tick % ticks_per_s == 0:
                beat = link.heartbeat_encode(2, 12, 128 | 1, 0x60000, 4, 3)
                writer.write_frame(beat.pack(link), T0_UNIX_S + t_s)
            for build in STREAMS:
                writer.write_frame(build(ctx, readings).pack(link), T0_UNIX_S + t_s)
            tick += 1
    return sim.t_s
