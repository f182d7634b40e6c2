"""The simulated Qball-X4: plant, ground, onboard controller and sensors behind one class.

MAVLink conventions at this boundary (world NED, body FRD, yaw clockwise from north); the paper's
frame inside (x forward, y left, z up), converted through qball_gcs/core/frames.py. Time is
simulated: it moves only in `advance`, in fixed physics steps, so a run is deterministic for a
seed whatever the sizes of the `advance` calls.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from qball_gcs.config.plant import PlantSpec
from qball_gcs.core import frames
from qball_gcs.core import model as qmodel
from qball_gcs.core.params import VehicleParams
from sitl.plant import control_law as law
from sitl.plant import controller as ctl
from sitl.plant import dynamics
from sitl.plant import generic_x as gx
from sitl.plant import lockstep as ls
from sitl.plant import lockstep_aero as la
from sitl.plant.faults import FaultSchedule, ScheduledFault
from sitl.plant.sensors import (
    N_NORMALS,
    NormalStream,
    SensorNoise,
    SensorReadings,
    readings_of,
    specific_force_body,
    specific_force_floats,
)

_NOISE_ROWS = 2048  # control updates per refill of the controller's noise buffer
_AIR_NOISE_ROWS = 8192  # physics steps per refill of the wind and vibration noise buffer
_LAND_FLOOR_M = -0.3  # the land setpoint keeps going this far below the ground: a firm touchdown
_POSITION_FAMILY = ("position", "velocity", "land")
# the controller mode of each request (the rest fly the position controller)
_MODES = {"idle": law.MODE_IDLE, "attitude": law.MODE_ATTITUDE, "motors": law.MODE_DIRECT}


@dataclass(frozen=True)
class AppliedFault:
    """A scheduled fault as it took effect: rotor 1..4, loss w, simulated time."""

    rotor: int
    w: float
    t_s: float


class Simulation:
    """A quadrotor that starts disarmed, at rest on the ground at the origin.

    The plant is the Qball-X4 model of `params` (default), or what `plant` (a config's [plant]
    table) selects: the generic X quadrotor, whose `params` must then be
    `lockstep_aero.onboard_params(plant.generic_x)`, and the wind on either.
    """

    def __init__(
        self,
        params: VehicleParams,
        *,
        physics_hz: float = 1000.0,
        seed: int = 0,
        noise: SensorNoise | None = None,
        control_hz: float | None = None,
        land_speed_m_s: float = 0.4,
        touchdown_s: float = 0.5,
        weights: ctl.LqrWeights | None = None,
        limits: ctl.ControllerLimits | None = None,
        plant: PlantSpec | None = None,
    ) -> None:
        """noise None means the default SensorNoise(); SensorNoise.none() gives ideal sensors.

        control_hz (default physics_hz) must divide physics_hz; the command is held in between.
        """
        if not (math.isfinite(physics_hz) and physics_hz >= 100.0):
            raise ValueError(f"physics_hz must be >= 100, got {physics_hz}")
        control_hz = physics_hz if control_hz is None else control_hz
        decimation = round(physics_hz / control_hz) if control_hz > 0 else 0
        if decimation < 1 or abs(decimation * control_hz - physics_hz) > 1e-6 * physics_hz:
            raise ValueError(f"control_hz {control_hz} must divide physics_hz {physics_hz}")
        if not land_speed_m_s > 0:
            raise ValueError("land_speed_m_s must be > 0")
        self.params = params
        self.plant = PlantSpec() if plant is None else plant
        self._generic = self.plant.model == "generic_x"
        # In still air the Qball flies without wind, vibration and drag (lockstep_aero.AF_AIR_ON)
        self._aero = self._generic or self.plant.wind.enabled
        self.physics_hz = float(physics_hz)
        self.control_hz = float(control_hz)
        self.noise = SensorNoise() if noise is None else noise
        self._land_speed_m_s = float(land_speed_m_s)
        self._dt_s = 1.0 / self.physics_hz
        self._decimation = decimation
        if weights is None:
            generic = self._generic
            weights = la.onboard_weights(self.plant.generic_x) if generic else ctl.LqrWeights()
        self._gains = ctl.design_gains(params, weights, limits or ctl.ControllerLimits())
        self._fixed = ls.pack_fixed(
            qmodel.model_constants(params), self._gains, self.noise.state_std(),
            la.pack_air_fixed(self.plant, self._dt_s), self._dt_s, decimation,
        )  # fmt: skip
        # Named views into the one work vector the compiled loop mutates, and the fixed one.
        self._work = np.zeros(ls.N_WORK)
        self._state = self._work[ls.W_STATE : ls.W_SP]
        self._sp = self._work[ls.W_SP : ls.W_MEM]
        self._mem = self._work[ls.W_MEM : ls.W_STATUS]
        self._status = self._work[ls.W_STATUS : ls.W_PWM]
        self._pwm_cmd = self._work[ls.W_PWM : ls.W_LOSS]
        self._loss = self._work[ls.W_LOSS : ls.W_AIR]
        self._air = self._work[ls.W_AIR : ls.N_WORK]
        self._air_fixed = self._fixed[ls.F_AIR : ls.N_FIXED]
        self._status[ls.ST_ON_GROUND] = 1.0
        self._status[ls.ST_TOUCHDOWN_S] = touchdown_s
        control_seed, sensor_seed, air_seed = np.random.SeedSequence(seed).spawn(3)
        self._control_rng = np.random.default_rng(control_seed)
        self._sensor_rng = np.random.default_rng(sensor_seed)
        self._sensor_normals = NormalStream(self._sensor_rng)  # the readings' only draws
        self._air_rng = np.random.default_rng(air_seed)
        self._noise_buf = np.empty((0, ls.N_NOISE))
        self._air_noise = np.empty((0, la.N_AIR_NOISE))
        self._gconsts = self._air_fixed[la.AF_GX : la.AF_GUSTS]
        self._hover_speed = gx.hover_command(self.plant.generic_x) if self._generic else 1.0
        self._time_target_s = 0.0
        self._armed = False
        self._request = "idle"  # what the vehicle does once armed
        self._schedule = FaultSchedule()
        self._fault_step = math.inf  # physics step of the next scheduled fault
        self._step = 0  # physics steps taken
        self._applied: list[AppliedFault] = []

    # --- time -----------------------------------------------------------------------------
    @property
    def t_s(self) -> float:
        """Simulated seconds since start (a whole number of physics steps)."""
        return self._step * self._dt_s

    def advance(self, dt_s: float, *then_s: float) -> None:
        """Run physics and controller for dt_s simulated seconds (whole steps, no drift), and
        then for each of then_s: in one call, the steps of one advance() each."""
        for duration_s in (dt_s, *then_s):
            if not 0.0 <= duration_s < math.inf:  # also refuses NaN
                raise ValueError(f"dt_s must be finite and >= 0, got {duration_s}")
            self._time_target_s += duration_s  # summed as one call each would
        target_step = math.floor(self._time_target_s * self.physics_hz + 1e-6)
        while self._step < target_step:
            stop = min(target_step, self._fault_step)
            self._run(stop - self._step)
            if stop == self._fault_step:
                self._apply_due_faults()
        if self._request == "land" and self._armed and self._status[ls.ST_MODE] == law.MODE_OFF:
            # Land mode disarmed itself on touchdown inside the compiled loop.
            self._armed = False
            self._request = "idle"

    def _run(self, n_steps: int) -> None:
        while n_steps > 0:
            done = ls.run_steps(self._work, self._fixed, self._noise_buf, self._air_noise, n_steps)
            self._step += done  # mirrors status[ST_STEP] without reading numpy scalars
            n_steps -= done
            if n_steps <= 0:
                break
            if self._status[ls.ST_NOISE] >= self._noise_buf.shape[0]:
                self._noise_buf = self._control_rng.standard_normal((_NOISE_ROWS, ls.N_NOISE))
                self._status[ls.ST_NOISE] = 0.0
            if self._aero and self._air[la.A_NOISE_ROW] >= self._air_noise.shape[0]:
                self._air_noise = self._air_rng.standard_normal((_AIR_NOISE_ROWS, la.N_AIR_NOISE))
                self._air[la.A_NOISE_ROW] = 0.0

    # --- faults ---------------------------------------------------------------------------
    def set_rotor_loss(self, rotor: int, w: float) -> None:
        """Rotor `rotor` (1..4) keeps (1 - w) of its thrust from now on."""
        fault = ScheduledFault(t_s=self.t_s, rotor=int(rotor), w=float(w))  # validates
        self._loss[fault.rotor - 1] = fault.w

    @property
    def rotor_loss(self) -> tuple[float, float, float, float]:
        return tuple(float(w) for w in self._loss)

    def schedule_faults(self, faults: FaultSchedule | Iterable[ScheduledFault]) -> None:
        """Add faults to apply at their simulated times (exactly, at the physics step)."""
        extra = faults.faults if isinstance(faults, FaultSchedule) else tuple(faults)
        self._schedule = FaultSchedule.of(self._schedule.faults + extra)
        self._apply_due_faults()

    def take_applied_faults(self) -> list[AppliedFault]:
        """Scheduled faults that took effect since the last call, in order."""
        applied, self._applied = self._applied, []
        return applied

    def _step_of(self, t_s: float) -> int:
        """The first physics step at or after t_s."""
        return math.ceil(t_s * self.physics_hz - 1e-6)

    def _apply_due_faults(self) -> None:
        step = self._step
        due = [f for f in self._schedule.faults if self._step_of(f.t_s) <= step]
        if due:
            rest = tuple(f for f in self._schedule.faults if self._step_of(f.t_s) > step)
            self._schedule = FaultSchedule(rest)
            for fault in due:
                self._loss[fault.rotor - 1] = fault.w
                self._applied.append(AppliedFault(fault.rotor, fault.w, self.t_s))
        upcoming = self._schedule.faults
        self._fault_step = self._step_of(upcoming[0].t_s) if upcoming else math.inf

    # --- arming and modes -----------------------------------------------------------------
    @property
    def armed(self) -> bool:
        return self._armed

    @property
    def landed(self) -> bool:
        """On the ground and at rest."""
        return self._status[ls.ST_ON_GROUND] != 0.0

    @property
    def mode(self) -> str:
        """'disarmed', 'idle' (armed, on the ground), 'position', 'velocity', 'attitude', 'land',
        'motors' (open loop)."""
        return self._request if self._armed else "disarmed"

    def arm(self) -> None:
        if self._armed:
            return
        self._armed = True
        self._enter(self._request)

    def disarm(self) -> None:
        self._armed = False
        self._status[ls.ST_MODE] = law.MODE_OFF
        self._status[ls.ST_DISARM_ON_TOUCHDOWN] = 0.0
        if self._request == "land":
            self._request = "idle"

    def _enter(self, request: str) -> None:
        """Switch the controller to `request`, resetting integrators across controller families."""
        previous = int(self._status[ls.ST_MODE])
        self._request = request
        self._status[ls.ST_DISARM_ON_TOUCHDOWN] = 1.0 if request == "land" else 0.0
        if not self._armed:
            return
        mode = _MODES.get(request, law.MODE_POSITION)
        if mode != previous:
            self._mem[: law.MEM_MOTOR] = 0.0
            # The reference model starts from where the vehicle is, as it is moving.
            self._mem[law.MEM_REF : law.MEM_REF + 6] = self._state[qmodel.IX : qmodel.IVZ + 1]
        self._status[ls.ST_MODE] = mode

    def _yaw_or_current(self, yaw_rad: float | None) -> float:
        if yaw_rad is not None:
            return frames.euler_paper_from_ned(0.0, 0.0, float(yaw_rad))[2]
        if self._request in _POSITION_FAMILY:
            return float(self._sp[law.SP_PSI])
        return float(self._state[qmodel.IPSI])

    # --- commands (NED) -------------------------------------------------------------------
    def command_position(
        self,
        position_ned_m: Sequence[float],
        velocity_ned_m_s: Sequence[float] | None = None,
        accel_ned_m_s2: Sequence[float] | None = None,
        yaw_rad: float | None = None,
    ) -> None:
        """Track a position with optional velocity and acceleration feed-forward (NED, yaw NED)."""
        psi = self._yaw_or_current(yaw_rad)
        pos = frames.paper_from_ned(*_vec3(position_ned_m, "position"))
        vel = (0.0, 0.0, 0.0) if velocity_ned_m_s is None else _vec3(velocity_ned_m_s, "velocity")
        acc = (0.0, 0.0, 0.0) if accel_ned_m_s2 is None else _vec3(accel_ned_m_s2, "accel")
        reference = (*pos, *frames.paper_from_ned(*vel), *frames.paper_from_ned(*acc), psi)
        # Only a bare position is smoothed; a setpoint with velocity is a trajectory already.
        self._track(reference, smooth=velocity_ned_m_s is None and accel_ned_m_s2 is None)

    def command_paper(
        self, position: Sequence[float], velocity: Sequence[float], accel: Sequence[float]
    ) -> None:
        """command_position with all three given, in the paper frame, each (x, y, z, yaw) as a
        Trajectory gives them (the yaw rate and acceleration are not used): the lockstep
        flight's setpoint stream, without the NED round trip (sign flips both ways: the same
        floats)."""
        (x, y, z, psi), (vx, vy, vz, _), (ax, ay, az, _) = position, velocity, accel
        reference = (x, y, z, vx, vy, vz, ax, ay, az, psi)
        if not all(map(math.isfinite, reference[:9])):  # refused as command_position does
            self.command_position((x, -y, -z), (vx, -vy, -vz), (ax, -ay, -az), -psi)
        self._track(reference, smooth=False)

    def _track(self, reference: tuple[float, ...], *, smooth: bool) -> None:
        """Fly the position controller to x, y, z, vx, vy, vz, ax, ay, az, psi (paper frame)."""
        sp = self._sp
        sp[law.SP_X : law.SP_PSI + 1] = reference  # they lie next to each other: one numpy call
        sp[law.SP_INTEGRATE] = 0.0
        sp[law.SP_SMOOTH] = 1.0 if smooth else 0.0
        self._enter("position")

    def command_velocity(
        self, velocity_ned_m_s: Sequence[float], yaw_rad: float | None = None
    ) -> None:
        """Fly a velocity (NED): the position setpoint moves with it from where the vehicle is."""
        psi = self._yaw_or_current(yaw_rad)
        self._hold_here(psi)
        self._sp[law.SP_VX : law.SP_VZ + 1] = frames.paper_from_ned(
            *_vec3(velocity_ned_m_s, "velocity")
        )
        self._sp[law.SP_INTEGRATE] = 1.0
        self._sp[law.SP_Z_FLOOR] = -math.inf
        self._enter("velocity")

    def command_attitude(
        self, roll_rad: float, pitch_rad: float, yaw_rad: float, thrust_normalised: float
    ) -> None:
        """Hold an attitude (NED Euler angles) with collective thrust 0..1 of the maximum."""
        values = (roll_rad, pitch_rad, yaw_rad, thrust_normalised)
        if not all(math.isfinite(v) for v in values):
            raise ValueError(f"attitude setpoint must be finite, got {values}")
        phi, theta, psi = frames.euler_paper_from_ned(roll_rad, pitch_rad, yaw_rad)
        thrust = min(max(float(thrust_normalised), 0.0), 1.0)
        max_thrust_n = 4.0 * self.params.thrust_gain_n * self.params.pwm_saturation
        sp = self._sp
        sp[law.SP_PHI], sp[law.SP_THETA], sp[law.SP_PSI] = phi, theta, psi
        sp[law.SP_THRUST] = thrust * max_thrust_n
        self._enter("attitude")

    def command_motors(self, pwm: Sequence[float]) -> None:
        """Open loop: drive the four rotors with these PWM commands (clipped to [0, saturation]).

        Rotors as in the paper's mixer (eq 2): 1 and 2 on the pitch axis (1 aft, 2 forward),
        3 and 4 on the roll axis (3 left, 4 right).
        """
        values = tuple(float(v) for v in pwm)
        if len(values) != 4 or not all(math.isfinite(v) for v in values):
            raise ValueError(f"motor PWM must be four finite numbers, got {pwm!r}")
        self._sp[law.SP_MOTOR : law.SP_MOTOR + 4] = values
        self._enter("motors")

    def command_hold(self) -> None:
        """Hold the current position and yaw (on the ground: stay idle)."""
        if self.landed:
            self._enter("idle")
            return
        self._hold_here(float(self._state[qmodel.IPSI]))
        self._enter("position")

    def command_land(self) -> None:
        """Descend at land_speed_m_s where it is and disarm after touchdown."""
        self._hold_here(self._yaw_or_current(None))
        self._sp[law.SP_VZ] = -self._land_speed_m_s
        self._sp[law.SP_INTEGRATE] = 1.0
        self._sp[law.SP_Z_FLOOR] = _LAND_FLOOR_M
        self._enter("land")

    def _hold_here(self, psi_rad: float) -> None:
        sp = self._sp
        sp[law.SP_X : law.SP_Z + 1] = self._state[qmodel.IX : qmodel.IZ + 1]
        sp[law.SP_VX : law.SP_AZ + 1] = 0.0
        sp[law.SP_PSI] = psi_rad
        sp[law.SP_INTEGRATE] = 0.0
        sp[law.SP_SMOOTH] = 0.0

    # --- readings -------------------------------------------------------------------------
    def sensors(self) -> SensorReadings:
        """Noisy readings now (NED / FRD); draws from the sensor noise stream only.

        On the generic plant the motor commands are ESC throttles 0..1 and the motors its rotor
        speeds (fractions of full speed), both in the autopilot's output order; the IMU also
        reads the vibration, scaled by the rotors' mean speed over their hover speed.
        """
        if not self._aero:
            state = self._state.tolist()
            force = specific_force_floats(state, self._loss.tolist(), self.params, self.landed)
            return self._read(state, self._pwm_cmd.tolist(), force)
        wind_now = self._air[la.A_WIND : la.A_WIND + 3]
        state = self._state.copy()
        if self.landed:
            force = specific_force_body(state, self._loss, self.params, True)
        elif self._generic:
            force = gx.specific_force(state, self._loss, wind_now, self._gconsts)
        else:
            force = specific_force_body(state, self._loss, self.params, False)
            drag = np.empty(3)
            dynamics.qball_drag_body(state, wind_now, self._air_fixed[la.AF_QBALL_DRAG :], drag)
            force = force + drag / self.params.mass_kg
        if not self._generic:
            return self._read(state.tolist(), self._pwm_cmd.tolist(), force.tolist())
        spin = float(np.mean(state[qmodel.IMOTOR :])) / self._hover_speed
        vib = self._air[la.A_VIB_OUT : la.A_VIB_OUT + 6] * spin
        state[qmodel.IP : qmodel.IR + 1] += vib[3:]
        cmd = self._air[la.A_CMD : la.A_CMD + 4]
        return self._read(state.tolist(), cmd.tolist(), (force + vib[:3]).tolist())

    def _read(self, state: list, pwm_cmd: list, force: list | tuple) -> SensorReadings:
        normals = self._sensor_normals.take(N_NORMALS)
        return readings_of(self.t_s, state, pwm_cmd, force, self.noise, normals)

    @property
    def wind_ned_m_s(self) -> tuple[float, float, float]:
        """The wind at the vehicle now (NED) [m/s]."""
        return tuple(float(v) for v in frames.ned_from_paper(*self._air[la.A_WIND : la.A_WIND + 3]))

    @property
    def true_state(self) -> np.ndarray:
        """A copy of the 16-state vector, paper frame (see qball_gcs/core/model.py)."""
        return self._state.copy()

    def set_true_state(self, state: Sequence[float]) -> None:
        """Place the vehicle in a given 16-state (paper frame), e.g. on a trajectory, for tests.

        The controller's motor-lag estimate is set to the motors given; integrators are cleared.
        """
        values = np.asarray(state, dtype=np.float64)
        if values.shape != (qmodel.N_STATE,) or not np.all(np.isfinite(values)):
            raise ValueError(f"state must be {qmodel.N_STATE} finite numbers")
        if values[qmodel.IZ] < 0.0:
            raise ValueError("state is below the ground (z < 0)")
        self._state[:] = values
        self._mem[: law.MEM_MOTOR] = 0.0
        motors = values[qmodel.IMOTOR :]
        if self._generic:  # the controller's lag copy is in its own mixer's units
            motors = la.virtual_of_rotor_speeds(motors, self._gconsts, self._gains.consts)
            self._air[la.A_CMD : la.A_CMD + 4] = values[qmodel.IMOTOR :]
            self._air[la.A_YAW_REF] = values[qmodel.IPSI]
        self._mem[law.MEM_MOTOR : law.MEM_MOTOR + 4] = motors
        self._mem[law.MEM_REF : law.MEM_REF + 6] = values[qmodel.IX : qmodel.IVZ + 1]
        self._status[ls.ST_ON_GROUND] = 0.0
        self._status[ls.ST_GROUND_S] = 0.0


def _vec3(values: Sequence[float], what: str) -> tuple[float, float, float]:
    out = tuple(map(float, values))
    if len(out) != 3 or not all(map(math.isfinite, out)):
        raise ValueError(f"{what} must be three finite numbers, got {values!r}")
    return out
