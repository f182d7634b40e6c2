"""sitl.vehicle.samples, the lockstep flight's telemetry: the same samples as qball-sitl's MAVLink
builders decoded by qball-gcs's codec (to the bit), and as a packed and parsed MAVLink frame
(to float32 rounding), over the readings of a flight with a climb, a leg and noisy sensors."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from qball_gcs.config.vehicle import load_vehicle_config
from qball_gcs.core.params import EscMapping
from qball_gcs.io.codec import TelemetryCodec
from sitl.plant.options import onboard_vehicle
from sitl.plant.simulation import Simulation
from sitl.vehicle import samples, telemetry

STREAMS = ("local_position_ned", "attitude", "highres_imu", "servo_output_raw")


@pytest.fixture(scope="module")
def flight():
    """(vehicle params, readings every 20 ms): take-off, a 1 m leg north-west, a hold."""
    config = load_vehicle_config("paper_fig1")
    sim = Simulation(onboard_vehicle(config.vehicle, config.plant), seed=5)
    sim.arm()
    readings = []
    for k in range(600):
        target = (0.0, 0.0, -0.5) if k < 200 else (1.0, -0.7, -0.5)
        sim.command_position(target, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.3)
        sim.advance(0.02)
        readings.append(sim.sensors())
    return sim.params, readings


def test_each_stream_equals_build_and_decode_to_the_bit(flight):
    params, readings = flight
    context = telemetry.TelemetryContext(params, None, None)
    codec, built = TelemetryCodec(), samples.DirectTelemetry(params)  # one per flight, as flown
    for reading in readings:
        for name in STREAMS:
            decoded = codec.decode(getattr(telemetry, name)(context, reading))
            direct = getattr(built, name)(reading)
            assert type(direct) is type(decoded)
            # dataclass equality is float ==; compare the bits too (-0.0 against 0.0)
            assert direct == decoded, name
            assert repr(dataclasses.astuple(direct)) == repr(dataclasses.astuple(decoded))
    assert readings[-1].position_ned_m[0] == pytest.approx(1.0, abs=0.05)  # it did fly the leg


def test_each_stream_is_a_packed_frame_within_float32(flight):
    params, readings = flight
    context = telemetry.TelemetryContext(params, None, None)
    wire, codec = mavlink.MAVLink(None, 1, 1), TelemetryCodec()
    built = samples.DirectTelemetry(params)
    for reading in readings[::7]:
        for name in STREAMS:
            frame = getattr(telemetry, name)(context, reading).pack(wire)
            parsed = codec.decode(wire.decode(bytearray(frame)))
            direct = getattr(built, name)(reading)
            for ours, theirs in zip(dataclasses.astuple(direct), dataclasses.astuple(parsed),
                                    strict=True):  # fmt: skip
                if isinstance(ours, tuple):
                    assert ours == theirs  # whole microseconds
                elif isinstance(ours, float):  # a float32 field, or a stamp in whole ms / us
                    assert np.float32(ours) == np.float32(theirs), name
                else:
                    assert ours == theirs


def test_motor_outputs_follow_a_nonlinear_esc_to_the_bit(flight):
    params, readings = flight
    params = params.model_copy(update={"esc": EscMapping(thrust_exponent=0.744533)})
    context = telemetry.TelemetryContext(params, None, None)
    codec, built = TelemetryCodec(), samples.DirectTelemetry(params)
    for reading in readings[::5]:
        decoded = codec.decode(telemetry.servo_output_raw(context, reading))
        assert built.servo_output_raw(reading) == decoded
