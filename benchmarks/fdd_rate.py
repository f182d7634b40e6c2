"""Fault-diagnosis throughput on replayed telemetry, as a multiple of real time, against what a
user would write instead, measured in the same run.

    python benchmarks/fdd_rate.py [FLIGHT_SECONDS]

The telemetry: a closed-loop Qball-X4 flight (the test harness's plant and hover controller) at
100 Hz, rotor 2 losing 40 % half-way, written as a pymavlink tlog (LOCAL_POSITION_NED, ATTITUDE,
HIGHRES_IMU, SERVO_OUTPUT_RAW at 100 Hz each, HEARTBEAT at 1 Hz), then read back. Variants:

  replay FDD path   qball_gcs: read + decode the tlog and run FaultPipeline (what `qball-gcs
                    replay --config` does, minus printing)
  pipeline          FaultPipeline alone on the decoded samples: one stacked filter update per
                    vehicle time, all 41 sigma points through the model in one compiled call,
                    measurements at 50 Hz (the default min_update_interval_s), inputs at 100 Hz
  pipeline 100 Hz   the same with every measurement used (min_update_interval_s = 0)
  no stacking       100 Hz, one filter update per stream (3 per tick instead of 1)
  numba f(x)        100 Hz, no stacking, and filterpy's own per-sigma-point loop over a
                    compiled f(x), stock sigma points and cross-covariance
  numpy f(x)        the same with the model written in numpy (the plain alternative; run on
                    the first 2 s of the flight only, it is that slow)

Every variant must run FDD from the start of the flight and report the same fault (rotor 2)
where it sees the fault at all, or the comparison means nothing. Rates are flight seconds per
CPU second of this process.
"""

from __future__ import annotations

import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from filterpy.kalman import MerweScaledSigmaPoints, UnscentedKalmanFilter, unscented_transform

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))  # the closed-loop harness lives with the tests
sys.path.insert(0, str(ROOT / "benchmarks"))

from ukf_rate import make_fx_model, make_fx_numpy  # noqa: E402

from qball_gcs.config.vehicle import load_vehicle_config  # noqa: E402
from qball_gcs.core import model  # noqa: E402
from qball_gcs.core.fdd.pipeline import FaultPipeline  # noqa: E402
from qball_gcs.core.fdd.settings import FddSettings  # noqa: E402
from qball_gcs.core.ukf import N_FILTER, RotorLossEstimator, measurement_rows  # noqa: E402
from qball_gcs.replay.pipeline import iter_telemetry, open_log  # noqa: E402
from tests.core.closed_loop import Scenario, flyable_vehicle, simulate  # noqa: E402
from tests.fdd_telemetry import telemetry_samples, write_tlog  # noqa: E402

BOOT_S = 30.0


class SeparateUpdates(FaultPipeline):
    """FaultPipeline with one filter update per stream instead of one per vehicle time."""

    def _update_group(self, events):
        group, self._group = self._group, {}
        est = self._estimator
        if est is None:
            return
        t = self._group_t_s
        for kind, values in group.items():
            if kind == "position":
                used = est.update_position(t, values[:3])
            elif kind == "attitude":
                used = est.update_attitude(t, values[:3])
            else:
                used = est.update_imu(t, values[:3], values[3:])
            if used:
                self._observe(est, events)


class StockFilter:
    """The estimator's filter interface (core/unscented.py's SigmaPointFilter) on filterpy's
    own classes: stock Merwe points, unscented transform, and UnscentedKalmanFilter.update
    with its per-sigma-point h(x) loop and cross-covariance."""

    def __init__(self, tuning):
        points = MerweScaledSigmaPoints(
            N_FILTER, alpha=tuning.alpha, beta=tuning.beta, kappa=tuning.kappa
        )
        self.kf = UnscentedKalmanFilter(
            dim_x=N_FILTER, dim_z=3, dt=0.01, hx=None, fx=None, points=points
        )
        self.sigmas_f = None
        self.nis = math.nan

    x = property(lambda self: self.kf.x, lambda self, v: setattr(self.kf, "x", v))
    P = property(lambda self: self.kf.P, lambda self, v: setattr(self.kf, "P", v))

    def draw(self):
        return self.kf.points_fn.sigma_points(self.kf.x, self.kf.P)

    def predict(self, propagated, Q):
        self.kf.x, self.kf.P = unscented_transform(propagated, self.kf.Wm, self.kf.Wc, Q)
        self.sigmas_f = self.draw()

    def update(self, z, R, rows):
        kf, row = self.kf, iter(rows)
        kf.sigmas_f = self.sigmas_f
        kf.update(z, R=R, hx=lambda _sigma: next(row))
        if not np.all(np.isfinite(kf.x)):
            raise np.linalg.LinAlgError("non-finite state after update")
        kf.P = 0.5 * (kf.P + kf.P.T)
        self.nis = float(kf.y @ kf.SI @ kf.y)


def per_point_estimator(fx_factory):
    """A RotorLossEstimator whose filter is stock filterpy: f(x) called per sigma point."""

    class PerPoint(RotorLossEstimator):
        def __init__(self, params, tuning, **kwargs):
            super().__init__(params, tuning, **kwargs)
            x, P = self._ukf.x, self._ukf.P
            self._ukf = StockFilter(self.tuning)
            self._ukf.x, self._ukf.P = x, P
            self._fx = fx_factory(params)

        def _predict_points(self, seg_dt_s, seg_pwm, q):
            self._ukf.predict(self._propagate(self._ukf.draw(), seg_dt_s, seg_pwm), q)
            return not self._constrain()

        def _predict_update_points(self, chunk, z, r, columns):
            if chunk is not None:
                self._sigmas_fresh = self._predict_points(*chunk)
            self._update_points(z, r, columns)

        def _update_points(self, z, r, columns):
            if not self._sigmas_fresh:
                self._ukf.sigmas_f = self._ukf.draw()
            rows = measurement_rows(self._ukf.sigmas_f, columns, self._thrust_per_kg)
            self._ukf.update(z, r, rows)
            self._constrain()

        def _propagate(self, sigmas, seg_dt_s, seg_pwm):
            max_step = self.tuning.max_rk4_step_s
            for i, x in enumerate(sigmas):
                for seg_dt, pwm in zip(seg_dt_s, seg_pwm, strict=True):
                    n = max(1, math.ceil(seg_dt / max_step - 1e-9))
                    for _ in range(n):
                        x = self._fx(x, seg_dt / n, pwm)
                sigmas[i] = x
            return sigmas

    return PerPoint


def cpu_seconds(work) -> tuple[float, object]:
    start = time.process_time()
    result = work()
    return time.process_time() - start, result


def rotors(events) -> list[int]:
    return [e["rotor"] for e in events if e["event"] == "fault_detected"]


def main() -> None:
    flight_s = float(sys.argv[1]) if len(sys.argv) > 1 else 30.0
    vehicle = flyable_vehicle(load_vehicle_config("qball_x4").vehicle)
    fault_t = flight_s / 2
    run = simulate(vehicle, Scenario(flight_s, fault_rotor=2, fault_w=0.4, fault_t_s=fault_t))
    samples = telemetry_samples(run, vehicle, boot_s=BOOT_S)
    # the flight starts in the air: no climb above the lowest height seen to wait for
    in_air = FddSettings(airborne_min_height_m=0.0)
    with tempfile.TemporaryDirectory() as folder:
        tlog = Path(folder) / "flight.tlog"
        write_tlog(tlog, samples, boot_s=BOOT_S)
        FaultPipeline(vehicle, settings=in_air).feed_all(
            samples[:400]
        )  # warm-up: JIT caches, imports

        def replay():
            pipeline = FaultPipeline(vehicle, settings=in_air)
            events = [e for _, s in iter_telemetry(open_log(tlog)) for e in pipeline.feed(s)]
            return events + pipeline.flush()

        every = in_air.model_copy(update={"min_update_interval_s": 0.0})

        def pipeline_run(settings):
            return FaultPipeline(vehicle, settings=settings).feed_all(decoded)

        decoded = [s for _, s in iter_telemetry(open_log(tlog))]
        short = [s for s in decoded if s.t_vehicle_s is None or s.t_vehicle_s < BOOT_S + 2.0]
        variants = [
            ("replay FDD path", flight_s, replay),
            (
                "pipeline",
                flight_s,
                lambda: FaultPipeline(vehicle, settings=in_air).feed_all(decoded),
            ),
            (
                "pipeline 100 Hz",
                flight_s,
                lambda: FaultPipeline(vehicle, settings=every).feed_all(decoded),
            ),
            (
                "no stacking",
                flight_s,
                lambda: SeparateUpdates(vehicle, settings=every).feed_all(decoded),
            ),
            (
                "numba f(x)",
                flight_s,
                lambda: SeparateUpdates(
                    vehicle,
                    settings=every,
                    estimator_cls=per_point_estimator(lambda p: make_fx_model(p, model.rk4_step)),
                ).feed_all(decoded),
            ),
            (
                "numpy f(x)",
                2.0,
                lambda: SeparateUpdates(
                    vehicle, settings=every, estimator_cls=per_point_estimator(make_fx_numpy)
                ).feed_all(short),
            ),
        ]
        print(
            f"FDD on a {flight_s:.0f} s replayed flight at 100 Hz ({len(decoded):,} samples), "
            "rotor 2 at 40 % from the middle; flight seconds per CPU second"
        )
        results = {}
        for name, seconds, work in variants:
            cpu, events = cpu_seconds(work)
            found = rotors(events)
            starts = [e["t_vehicle_s"] for e in events if e["event"] == "fdd_started"]
            if len(starts) != 1 or abs(starts[0] - BOOT_S) > 0.1:  # the same work, all of it
                raise SystemExit(f"{name}: FDD started at {starts}, not with the flight")
            if seconds == flight_s and found != [2]:
                raise SystemExit(f"{name}: detected {found}, not rotor 2: not comparable")
            results[name] = seconds / cpu
            print(f"  {name:16s} x{seconds / cpu:8.2f} real time   ({cpu:6.2f} CPU s)  {found}")
        base = results["numpy f(x)"]
        print(f"ratio replay FDD path / numpy f(x): {results['replay FDD path'] / base:.0f}")
        print(f"ratio pipeline / no stacking: {results['pipeline'] / results['no stacking']:.2f}")
        print(
            f"ratio 100 Hz / no stacking: {results['pipeline 100 Hz'] / results['no stacking']:.2f}"
        )
        print(f"ratio pipeline / numba f(x): {results['pipeline'] / results['numba f(x)']:.2f}")


if __name__ == "__main__":
    np.seterr(all="ignore")
    main()
