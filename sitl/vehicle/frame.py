"""The plant's motors as ArduCopter describes them: FRAME_CLASS, FRAME_TYPE, SERVOn_FUNCTION,
and the ESC pulse range MOT_PWM_MIN / MOT_PWM_MAX.

A client reads these to know which output drives which motor (ArduPilot's AP_MotorsMatrix
tables: quad + motor 1 right, 2 left, 3 front, 4 back; quad X 1 front right, 2 back left,
3 front left, 4 back right; 1 and 2 counter-clockwise). qball-sitl's outputs are its plant's
rotors: the Qball-X4 is a + frame numbered as the paper's mixer (1 aft, 2 front, 3 left, 4
right; 1 and 2 clockwise seen from above, as ArduCopter's 3 and 4), so its outputs 1..4 drive
ArduCopter motors 4, 3, 2, 1, which SERVO1..4_FUNCTION say (motor k is function 32 + k) as on
a vehicle wired so; the generic plant's rotors are in ArduCopter's order already. SIM_ENGINE_FAIL
bits are outputs (bit 0 = SERVO1), as in ArduPilot's SITL.
"""

from __future__ import annotations

from dataclasses import dataclass

FRAME_CLASS_QUAD = 1
FRAME_TYPE_PLUS, FRAME_TYPE_X = 0, 1
MOTOR1_FUNCTION = 33  # SERVOn_FUNCTION of motor k is 32 + k


@dataclass(frozen=True)
class ArduCopterFrame:
    frame_type: int
    output_motors: tuple[int, int, int, int]  # the ArduCopter motor each output 1..4 drives

    def params(self) -> dict[str, float]:
        """The parameters that say so."""
        values = {"FRAME_CLASS": FRAME_CLASS_QUAD, "FRAME_TYPE": self.frame_type}
        for output, motor in enumerate(self.output_motors, start=1):
            values[f"SERVO{output}_FUNCTION"] = MOTOR1_FUNCTION - 1 + motor
        return values


def esc_params(vehicle) -> dict[str, float]:
    """MOT_PWM_MIN / MAX: the pulse widths [us] of zero and full throttle (VehicleParams.esc)."""
    esc = vehicle.esc
    return {
        "MOT_PWM_MIN": round(esc.pwm_us_at_zero),
        "MOT_PWM_MAX": round(esc.pwm_us_at_saturation),
    }


def plant_frame(plant) -> ArduCopterFrame:
    """The frame of a config's [plant] (qball_gcs.config.plant.PlantSpec)."""
    if plant.model == "generic_x":
        frame_type = FRAME_TYPE_X if plant.generic_x.frame == "x" else FRAME_TYPE_PLUS
        return ArduCopterFrame(frame_type, (1, 2, 3, 4))
    return ArduCopterFrame(FRAME_TYPE_PLUS, (4, 3, 2, 1))
