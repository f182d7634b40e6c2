"""qball-sitl's ArduPilot style says which output drives which motor as ArduCopter does
(FRAME_CLASS, FRAME_TYPE, SERVOn_FUNCTION), and what it says is checked against the plant's own
physics: a thrust loss on an output turns the vehicle the way ArduCopter's motor table says that
motor would. Parameter types are ArduCopter 4.7's."""

from __future__ import annotations

import math

import pytest
from lockstep_vehicle import LockstepVehicle
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from qball_gcs.config.plant import GenericXSpec, PlantSpec
from sitl.plant.options import onboard_vehicle
from sitl.vehicle.modes import Style

INT8, INT16, INT32, REAL32 = 2, 4, 6, 9
# AP_MotorsMatrix quad tables: motor -> (angle from the nose, clockwise [deg], yaw factor; +1 is
# a counter-clockwise propeller, whose thrust yaws the body clockwise).
PLUS = {1: (90, 1), 2: (-90, 1), 3: (0, -1), 4: (180, -1)}
QUAD_X = {1: (45, 1), 2: (-135, 1), 3: (-45, -1), 4: (135, -1)}


def _param(v: LockstepVehicle, name: str):
    v.send(mavlink.MAVLink_param_request_read_message(1, 1, name.encode(), -1))
    v.run(0.01)
    values = [m for m in v.sent("PARAM_VALUE") if m.param_id == name]
    return (values[-1].param_value, values[-1].param_type) if values else None


def _frame(v: LockstepVehicle) -> tuple[int, int, list[int]]:
    frame_class, frame_type = (int(_param(v, n)[0]) for n in ("FRAME_CLASS", "FRAME_TYPE"))
    motors = [int(_param(v, f"SERVO{k}_FUNCTION")[0]) - 32 for k in range(1, 5)]
    return frame_class, frame_type, motors


def _turn_after_a_loss(v: LockstepVehicle, output: int) -> tuple[float, float, float]:
    """Body rates (FRD) 40 ms after output `output` loses half its thrust in a hover, less
    those before."""
    before = v.sim.sensors().body_rates_frd_rad_s
    v.sim.set_rotor_loss(output, 0.5)
    v.run(0.04)
    after = v.sim.sensors().body_rates_frd_rad_s
    v.sim.set_rotor_loss(output, 0.0)
    v.run(3.0)
    return tuple(a - b for a, b in zip(after, before, strict=True))


def _hovering(vehicle_params, plant=None, altitude_m: float = 1.0) -> LockstepVehicle:
    v = LockstepVehicle(vehicle_params, Style.ARDUPILOT, plant=plant)
    assert v.command(176, 1, 4) == 0 and v.command(400, 1) == 0
    assert v.command(22, 0, 0, 0, 0, 0, 0, altitude_m) == 0
    v.run(8.0)
    return v


@pytest.mark.parametrize("plant, frame_type, table", [
    (None, 0, PLUS),
    (PlantSpec(model="generic_x"), 1, QUAD_X),
    (PlantSpec(model="generic_x", generic_x=GenericXSpec(frame="plus")), 0, PLUS),
])  # fmt: skip
def test_the_frame_it_reports_is_the_frame_it_flies(qball, plant, frame_type, table):
    params = qball if plant is None else onboard_vehicle(qball, plant)
    v = _hovering(params, plant)
    frame_class, reported_type, motors = _frame(v)
    assert (frame_class, reported_type) == (1, frame_type)
    assert sorted(motors) == [1, 2, 3, 4]
    for output, motor in enumerate(motors, start=1):
        angle_deg, yaw_factor = table[motor]
        roll, pitch, yaw = _turn_after_a_loss(v, output)
        # Less thrust on the right rolls right; in front, pitches nose down; less of a
        # counter-clockwise propeller's torque yaws the body counter-clockwise.
        expected = (math.sin(math.radians(angle_deg)), -math.cos(math.radians(angle_deg)),
                    -yaw_factor)  # fmt: skip
        for axis, (rate, sign) in enumerate(zip((roll, pitch, yaw), expected, strict=True)):
            if abs(sign) > 0.5:
                assert rate * sign > 0, (output, motor, axis, (roll, pitch, yaw))


def test_the_qball_outputs_drive_arducopter_motors_4_3_2_1(qball):
    v = LockstepVehicle(qball, Style.ARDUPILOT)
    assert _frame(v) == (1, 0, [4, 3, 2, 1])  # the paper's aft, front, left, right rotors
    assert _param(v, "FRAME_CLASS") == (1.0, INT8) and _param(v, "SERVO1_FUNCTION") == (36, INT16)
    v.send(mavlink.MAVLink_param_set_message(1, 1, b"SERVO1_FUNCTION", 33.0, INT16))
    v.run(0.02)
    assert _param(v, "SERVO1_FUNCTION")[0] == 36.0  # the plant cannot be rewired
    assert "SERVO1_FUNCTION is read only" in v.texts()
    assert _param(LockstepVehicle(qball, Style.PX4), "FRAME_CLASS") is None  # ArduPilot's


@pytest.mark.parametrize("name, value, kind", [
    ("FS_GCS_ENABLE", 0, INT8), ("DISARM_DELAY", 10, INT8), ("FS_OPTIONS", 16, INT32),
    ("RTL_ALT", 1500, INT32), ("SYSID_MYGCS", 255, INT16), ("SIM_ENGINE_FAIL", 0, INT32),
    ("SIM_ENGINE_MUL", 0.0, REAL32), ("GUID_TIMEOUT", 3.0, REAL32),
    ("WPNAV_SPEED_UP", 250.0, REAL32), ("WPNAV_SPEED_DN", 150.0, REAL32),
])  # fmt: skip
def test_parameter_types_and_defaults_as_arducopter_reports_them(qball, name, value, kind):
    assert _param(LockstepVehicle(qball, Style.ARDUPILOT), name) == (pytest.approx(value), kind)


@pytest.mark.parametrize("thrust, climb_m_s", [(0.2, -0.9), (0.8, 1.5)])
def test_attitude_thrust_is_a_climb_rate_at_wpnav_speeds(qball, thrust, climb_m_s):
    """ArduCopter 4.7 climbed at 1.57 m/s for thrust 0.8 and sank at 0.9 m/s for 0.2:
    (thrust - 0.5) x 2 x WPNAV_SPEED_UP (250 cm/s) or WPNAV_SPEED_DN (150 cm/s)."""
    v = _hovering(qball, altitude_m=3.0)
    q = (1.0, 0.0, 0.0, 0.0)
    for _ in range(30):
        v.send(mavlink.MAVLink_set_attitude_target_message(0, 1, 1, 0x07, q, 0, 0, 0, thrust))
        v.run(0.05)
    climb = -v.sim.sensors().velocity_ned_m_s[2]
    assert climb == pytest.approx(climb_m_s, abs=0.25)


def test_the_esc_range_is_the_vehicles(qball):
    v = LockstepVehicle(qball, Style.ARDUPILOT)
    low, high = qball.esc.pwm_us_at_zero, qball.esc.pwm_us_at_saturation
    assert _param(v, "MOT_PWM_MIN") == (low, INT16) and _param(v, "MOT_PWM_MAX") == (high, INT16)
    v.run(0.5)
    assert v.command(511, mavlink.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW, 1e5) == 0
    v.run(0.5)
    assert v.latest("SERVO_OUTPUT_RAW").servo1_raw == pytest.approx(low, abs=1)  # disarmed
