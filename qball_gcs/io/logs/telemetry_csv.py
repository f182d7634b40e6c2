"""Telemetry samples -> one CSV file, one row per sample, columns named with their units.

Columns: t_log_s (seconds since the log's first record), kind, t_vehicle_s, then every field of
every sample kind (NED / FRD, as in core/telemetry.py); a row fills its own kind's columns and
leaves the others empty. Motor outputs spread over pwm1_us .. pwmN_us.
"""

from __future__ import annotations

import csv
import heapq
from collections.abc import Iterable
from dataclasses import fields
from pathlib import Path

import numpy as np

from qball_gcs.core.telemetry import SAMPLE_KINDS, MotorOutputSample, TelemetrySample


def _field_columns(max_outputs: int) -> list[str]:
    columns: list[str] = []
    for sample_type in SAMPLE_KINDS:
        for field in fields(sample_type):
            if field.name == "t_vehicle_s" or field.name in columns:
                continue
            if field.name == "pwm_us":
                columns += [f"pwm{i}_us" for i in range(1, max_outputs + 1)]
            else:
                columns.append(field.name)
    return columns


def _row(t_rel_s: float, sample: TelemetrySample) -> dict:
    row = {"t_log_s": f"{t_rel_s:.6f}", "kind": SAMPLE_KINDS[type(sample)]}
    for field in fields(sample):
        value = getattr(sample, field.name)
        if field.name == "pwm_us":
            row.update({f"pwm{i}_us": v for i, v in enumerate(value, start=1)})
        elif value is not None:
            row[field.name] = value
    return row


ESTIMATE_COLUMNS = [f"w{i}" for i in range(1, 5)] + [f"w{i}_sigma" for i in range(1, 5)]


def write_csv(
    samples: Iterable[tuple[float, TelemetrySample]], path: Path, t0_s: float, estimates=None
) -> int:
    """Write the samples (t_log_s, sample), in time order, to path; returns the number of rows.

    samples is iterated twice (the widest motor output first, then the rows), so a log of any
    size can be streamed from its file: pass a list, or an iterable that reads it again.
    estimates: optional (t_log_s (n,), w (n, 4), sigma (n, 4)) from fault diagnosis, written as
    rows of kind `estimate` (columns w1..w4, w1_sigma..w4_sigma), merged in time order.
    """
    max_outputs = max(
        (len(s.pwm_us) for _, s in samples if isinstance(s, MotorOutputSample)), default=0
    )
    header = ["t_log_s", "kind", "t_vehicle_s", *_field_columns(max_outputs)]
    rows = ((t_log_s, 0, _row(t_log_s - t0_s, sample)) for t_log_s, sample in samples)
    if estimates is not None:
        header += ESTIMATE_COLUMNS
        # both in time order: merged as a stable sort of samples then estimates would order them
        rows = heapq.merge(rows, _estimate_rows(estimates, t0_s), key=lambda r: (r[0], r[1]))
    count = 0
    with Path(path).open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=header, restval="")
        writer.writeheader()
        for _, _, row in rows:
            writer.writerow(row)
            count += 1
    return count


def _estimate_rows(estimates, t0_s: float):
    order = np.argsort(np.asarray(estimates[0]), kind="stable")
    for i in order.tolist():
        t_log_s, w, sigma = (float(estimates[0][i]), estimates[1][i], estimates[2][i])
        row = {"t_log_s": f"{t_log_s - t0_s:.6f}", "kind": "estimate"}
        row.update(zip(ESTIMATE_COLUMNS, [*w.tolist(), *sigma.tolist()], strict=True))
        yield t_log_s, 1, row
