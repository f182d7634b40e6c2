"""One campaign flight: its draw turned into a mission, a plant and faults, flown in lockstep
(sitl.fly_mission: the real flight state machine and fault pipeline), and the JSON-able row
that the table keeps. A flight that raises becomes a row with its error, never a lost flight.
"""

from __future__ import annotations

import dataclasses
import math
import time
import traceback
from functools import lru_cache
from pathlib import Path

from qball_gcs.campaign.draw import FlightDraw, draw_flight, random_mission_legs
from qball_gcs.campaign.monitor_record import MaximaRecord, RecordingMonitor
from qball_gcs.campaign.spec import CampaignSpec
from qball_gcs.config.mission import Mission, load_mission
from qball_gcs.config.vehicle import ConfigError, VehicleConfig, load_vehicle_config
from qball_gcs.core.fdd.pipeline import FaultPipeline
from qball_gcs.core.ukf import RotorLossEstimator
from sitl.flight import FlightResult, fly_mission
from sitl.plant.faults import ScheduledFault
from sitl.plant.options import onboard_vehicle
from sitl.plant.sensors import SensorNoise
from sitl.plant.simulation import Simulation


def _path(name: str, base: str | None) -> str:
    """A name relative to the spec's folder when such a file is there, else as given (a
    bundled name, or a path relative to the working directory)."""
    if base is not None and (Path(base) / name).is_file():
        return str(Path(base) / name)
    return name


@lru_cache(maxsize=16)  # a worker flies many flights of few files
def _mission(name: str, base: str | None) -> tuple[Mission, VehicleConfig]:
    return load_mission(_path(name, base))


@lru_cache(maxsize=16)
def _config(name: str, base: str | None) -> VehicleConfig:
    return load_vehicle_config(_path(name, base))


def check_spec(spec: CampaignSpec, base: str | None) -> None:
    """Load every file the spec names, once, so that a bad name fails before any flight."""
    for name in spec.mission.files:
        _mission(name, base)
    for name in (spec.vehicle.estimator, spec.vehicle.plant):
        if name is not None:
            _config(name, base)
    if spec.mission.random is not None and spec.vehicle.estimator is None:
        _config(spec.mission.template().vehicle, base)
    plant = spec.vehicle.plant or spec.vehicle.estimator
    generic = plant is not None and _config(plant, base).plant.model != "qball"
    if generic and spec.disturbances.parameter_mismatch_pct > 0:
        raise ConfigError(
            "disturbances: parameter_mismatch_pct perturbs the Qball-X4 model's [vehicle] "
            f"parameters; the plant {plant!r} simulates its own physics ([plant]), so set it to 0"
        )


def build(spec: CampaignSpec, base: str | None, draw: FlightDraw):
    """The mission, the estimator's config, the plant's config, the faults and the noise."""
    if draw.mission_file is not None:
        mission, estimator = _mission(draw.mission_file, base)
    else:
        mission = spec.mission.template(random_mission_legs(draw))
        estimator = _config(mission.vehicle, base)
    if spec.vehicle.estimator is not None:
        estimator = _config(spec.vehicle.estimator, base)
    plant = _config(spec.vehicle.plant, base) if spec.vehicle.plant is not None else estimator
    if any(factor != 1.0 for factor in draw.mismatch.values()):
        physics = {name: getattr(plant.vehicle, name) * f for name, f in draw.mismatch.items()}
        # validated afresh, not model_copy: that would carry the cached hover PWM along
        vehicle = {**plant.vehicle.model_dump(), **physics}
        plant = VehicleConfig.model_validate({**plant.model_dump(), "vehicle": vehicle})
    if spec.disturbances.windy:
        plant = _with_wind(plant, draw, spec.disturbances.turbulence_w20_m_s)
    faults = []
    if draw.fault is not None:
        rotor, w, onset_s = draw.fault
        faults.append(ScheduledFault(t_s=onset_s, rotor=rotor, w=w))
    base_noise = SensorNoise()
    noise = SensorNoise(**{field.name: getattr(base_noise, field.name) * draw.noise_scale
                           for field in dataclasses.fields(SensorNoise)})  # fmt: skip
    return mission, estimator, plant, faults, noise


def _with_wind(plant: VehicleConfig, draw: FlightDraw, w20_m_s: float) -> VehicleConfig:
    """The plant in this flight's wind (its config's gusts kept): qball-sitl's wind model."""
    table = plant.plant.model_dump()
    table["wind"] = {**table["wind"], "speed_m_s": draw.wind_m_s,
                     "from_deg": draw.wind_from_deg, "turbulence_w20_m_s": w20_m_s}  # fmt: skip
    return VehicleConfig.model_validate({**plant.model_dump(), "plant": table})


def warm_up(spec: CampaignSpec, base: str | None) -> None:
    """Load what the spec's flights run on, once per worker process, before its first flight:
    the modules, and the compiled plant and filter (numba's cached machine code, about a
    quarter of a second; the first flight would pay it otherwise)."""
    _, estimator, plant, _, noise = build(spec, base, draw_flight(spec, spec.seed))
    sim = Simulation(onboard_vehicle(plant.vehicle, plant.plant), noise=noise, plant=plant.plant)
    sim.advance(0.02)
    readings = sim.sensors()
    filter_ = RotorLossEstimator(estimator.vehicle, estimator.fdd.ukf)
    filter_.input_pwm(0.0, readings.motor_pwm_cmd)
    zeros = (0.0, 0.0, 0.0)
    filter_.update_stacked(0.02, xyz_m=zeros, euler_rad=zeros, rates_rad_s=zeros,
                           specific_force_m_s2=(0.0, 0.0, 9.8))  # fmt: skip


def run_flight(spec: CampaignSpec, base: str | None, seed: int) -> dict:
    """Fly the campaign's flight `seed`; its row (errors included, with their traceback)."""
    started, cpu_started = time.perf_counter(), time.process_time()
    try:
        row = _fly(spec, base, seed)
    except Exception as exc:  # noqa: BLE001 - any failure of one flight is data, not a crash
        row = {
            "seed": seed, "ok": False, "error": f"{type(exc).__name__}: {exc}",
            "traceback": traceback.format_exc(limit=-6),
        }  # fmt: skip
    row["wall_s"] = round(time.perf_counter() - started, 4)
    row["cpu_s"] = round(time.process_time() - cpu_started, 4)  # this process's, all threads
    return row


def _fly(spec: CampaignSpec, base: str | None, seed: int) -> dict:
    draw = draw_flight(spec, seed)
    mission, estimator, plant, faults, noise = build(spec, base, draw)
    tuning = estimator.fdd.monitor
    record = MaximaRecord(ceiling=max(spec.roc.thresholds_s[1], tuning.threshold_s))
    pipeline = FaultPipeline(estimator.vehicle, settings=estimator.fdd,
                             monitor_cls=lambda t: RecordingMonitor(t, record))  # fmt: skip
    result = fly_mission(mission, estimator, plant=plant, faults=faults, seed=seed, noise=noise,
                         pipeline=pipeline)  # fmt: skip
    return flight_row(seed, draw, result, record, tuning, diagnosis=mission.faults.enabled)


def monitored_intervals(result: FlightResult) -> list[list[float]]:
    """[start, end] of each run of the fault pipeline (fdd_started .. fdd_stopped)."""
    spans, start = [], None
    for event in result.events:
        if event["event"] == "fdd_started" and start is None:
            start = event["t_vehicle_s"]
        elif event["event"] == "fdd_stopped" and start is not None:
            spans.append([start, event["t_vehicle_s"]])
            start = None
    if start is not None:
        spans.append([start, result.t_end_s])
    return spans


def flight_row(seed, draw, result, record, tuning, *, diagnosis: bool) -> dict:
    spans = monitored_intervals(result)
    fault = draw.as_dict()["fault"]
    if fault is not None:
        fault["monitored"] = any(a <= fault["onset_s"] < b for a, b in spans)
    return {
        "seed": seed, "ok": True, "error": None,
        "flight_s": round(result.t_end_s, 3), "draw": draw.as_dict(), "fault": fault,
        "outcome": result.outcome.value, "reason": result.reason, "diagnosis": diagnosis,
        "detections": [{"rotor": e["rotor"], "t_s": e["t_vehicle_s"]}
                       for e in result.named("fault_detected")],
        "identified": [{"rotor": e["rotor"], "w": e["w"], "sigma": e["sigma"],
                        "t_s": e["t_vehicle_s"]} for e in result.named("fault_identified")],
        "model_mismatch": bool(result.named("model_mismatch")),
        # diagnosis stood aside: not a quadrotor, or (where the pipeline checks) a model misfit
        "not_applicable": [e.get("reason") or e.get("vehicle_type")
                           for e in result.named("fdd_not_applicable")],
        "decisions": [e["decision"] for e in result.named("decision")],
        "replanned": len(result.named("replanned")),
        "monitored": spans, "threshold_s": tuning.threshold_s, "drift": tuning.drift,
        "maxima": record.as_lists(),
        "leg_errors_m": [None if leg.error_m is None or not math.isfinite(leg.error_m)
                         else round(leg.error_m, 4) for leg in result.legs],
    }  # fmt: skip
