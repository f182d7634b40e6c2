"""Hours of flight in a few seconds: what connect keeps of a flight stays within a fixed size.

The flight record, the event history and the fault pipeline's trace of estimates are fed hours of
synthetic samples at the live rates; each must hold no more than its budget, still span the whole
flight evenly (the plots show all of it), and the leg's peak pitch must be that of every sample,
not of the decimated ones kept.
"""

import math
import sys

import numpy as np
import pytest

from qball_gcs.core.decimate import DecimatedSeries
from qball_gcs.core.fdd.pipeline import FaultPipeline
from qball_gcs.core.telemetry import AttitudeSample, MotorOutputSample, PositionSample
from qball_gcs.flight.record import FlightRecord
from qball_gcs.shared.events import HISTORY_EVENTS, EventLog

HOURS = 1.5
RATE_HZ = 50.0


def test_series_keeps_an_even_spread_within_its_capacity():
    series = DecimatedSeries(capacity=64)
    for k in range(10_000):
        series.append(k)
    kept = list(series)
    assert len(kept) <= 64 and series.offered == 10_000
    steps = set(np.diff(kept).tolist())
    assert steps == {series.stride}  # evenly spaced in arrival order
    assert kept[0] == 0 and kept[-1] >= 10_000 - series.stride
    short = DecimatedSeries(capacity=64)
    for k in range(50):
        short.append(k)
    assert list(short) == list(range(50))  # a short flight is kept whole


def _flight_samples(hours: float):
    """Position, attitude (a pitch bump of 0.2 rad in one leg only) and motor samples."""
    n = int(hours * 3600.0 * RATE_HZ)
    for k in range(n):
        t_s = k / RATE_HZ
        pitch = 0.2 if 5000.0 <= t_s <= 5000.02 else 0.05 * math.sin(t_s)
        yield PositionSample(t_s, 0.0, 0.0, -0.3, 0.0, 0.0, 0.0)
        yield AttitudeSample(t_s, 0.0, pitch, 0.0, 0.0, 0.0, 0.0)
        if k % 2 == 0:
            yield MotorOutputSample(t_s, (1500.0, 1500.0, 1500.0, 1500.0))


def test_flight_record_stays_bounded_and_peaks_are_exact():
    record = FlightRecord()
    record.track_pitch(4990.0, 5010.0)  # a leg whose window holds the one short bump
    for sample in _flight_samples(HOURS):
        record.listen(sample)
    capacity = record.positions.capacity
    for series in (record.positions, record.attitudes, record.motors):
        assert len(series) <= capacity
        assert series[0].t_vehicle_s == 0.0 and series[-1].t_vehicle_s > HOURS * 3600.0 - 30.0
    assert record.attitudes.offered == int(HOURS * 3600.0 * RATE_HZ)
    # the bump lasts two samples: decimation keeps one sample in hundreds, the peak sees both
    assert not any(abs(a.pitch_rad) > 0.1 for a in record.attitudes)
    assert record.peak_pitch_deg(4990.0, 5010.0) == pytest.approx(math.degrees(0.2))
    # an untracked window is answered from the recent samples only
    end = HOURS * 3600.0
    assert record.peak_pitch_deg(end - 10.0, end) == pytest.approx(
        math.degrees(max(abs(0.05 * math.sin(k / RATE_HZ)) for k in range(
            int((end - 10.0) * RATE_HZ), int(end * RATE_HZ)))), rel=1e-9
    )  # fmt: skip


def test_event_history_keeps_the_latest():
    log = EventLog(quiet=True)
    for k in range(HISTORY_EVENTS * 3):
        log.emit("leg_done", leg=f"leg {k}")
    assert len(log.history) == HISTORY_EVENTS
    assert log.history[-1]["leg"] == f"leg {HISTORY_EVENTS * 3 - 1}"


def test_pipeline_trace_stays_bounded(qball):
    pipeline = FaultPipeline(qball)
    rows = int(HOURS * 3600.0 / pipeline.settings.record_interval_s)
    for k in range(rows):  # what _observe records, one row per record interval
        pipeline._trace.append((k * 0.1, 0.0, 0.0, 0.0, 0.0, 0.01, 0.01, 0.01, 0.01))
    trace = pipeline.estimates()
    assert len(trace.t_vehicle_s) <= pipeline._trace.capacity
    assert trace.t_vehicle_s[0] == 0.0 and trace.t_vehicle_s[-1] > HOURS * 3600.0 - 60.0
    assert sys.getsizeof(pipeline._trace._items) < 100_000 * 8
