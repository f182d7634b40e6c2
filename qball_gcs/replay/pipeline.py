"""Replay a recorded log: summarise it, and feed its telemetry to the fault pipeline.

Both formats end up as the same thing: time-ordered `(t_log_s, sample)` pairs of core telemetry
samples (`iter_telemetry`). The fault pipeline plugs in at one seam, `summarise(..., pipeline=)`:
a callable that takes those pairs and returns its events (JSON-able dicts, as in live flight).
Without a pipeline, `events` is empty and only the messages the summary needs are decoded.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from qball_gcs.core.telemetry import TelemetrySample
from qball_gcs.io import codec as mav_codec
from qball_gcs.io.logs import ulog as px4_ulog
from qball_gcs.io.logs.logfile import LogError, read_log_bytes, sniff_format
from qball_gcs.io.logs.tlog import TlogFile
from qball_gcs.io.logs.tlog_stream import TlogStream, open_tlog
from qball_gcs.io.logs.ulog import UlogFile, read_ulog

TimedSample = tuple[float, TelemetrySample]
# The seam for the estimator / fault monitor: telemetry in, events out.
Pipeline = Callable[[Iterator[TimedSample]], list[dict]]
FDD_KINDS = ("motor_outputs", "position", "attitude", "imu")
VEHICLE_PARAMETERS = "vehicle_parameters"


@dataclass(frozen=True)
class LoggedVehicle:
    """Who flew: the autopilot's system and component id, and names from its heartbeat."""

    sysid: int | None
    compid: int | None
    autopilot: str | None
    vehicle_type: str | None


def open_log(path: str | Path, progress: Callable[[int, int], None] | None = None):
    """A TlogStream (streamed, bounded memory) or a UlogFile, by content. Raises LogError with a
    one-line reason. (`read_tlog` still reads a whole tlog into memory: a TlogFile.)"""
    path = Path(path)
    head = read_log_bytes(path, limit=16)
    if sniff_format(path, head) == "ulog":
        return read_ulog(path)
    return open_tlog(path, progress=progress)


def tlog_vehicle(log: TlogFile | TlogStream) -> LoggedVehicle:
    """The autopilot that sent the most heartbeats (ground stations and peripherals excluded).

    Heartbeats are counted per sender; only the first one of each sender is decoded, to read
    its autopilot and type.
    """
    best: tuple[int, object] | None = None
    for count, beat in log.heartbeat_senders().values():
        if mav_codec.is_vehicle_heartbeat(beat) and (best is None or count > best[0]):
            best = (count, beat)
    if best is None:
        return LoggedVehicle(None, None, None, None)
    beat = best[1]
    return LoggedVehicle(
        beat.get_srcSystem(),
        beat.get_srcComponent(),
        mav_codec.enum_name("MAV_AUTOPILOT", beat.autopilot),
        mav_codec.enum_name("MAV_TYPE", beat.type),
    )


def iter_telemetry(
    log,
    from_s: float | None = None,
    to_s: float | None = None,
    vehicle: LoggedVehicle | None = None,
) -> Iterator[TimedSample]:
    """(t_log_s, sample) in log order: t_log_s is Unix time for a tlog, boot time for a ULog."""
    if isinstance(log, UlogFile):
        yield from log.iter_samples(from_s, to_s)
        return
    vehicle = vehicle or tlog_vehicle(log)
    codec = mav_codec.TelemetryCodec()
    sender = None if vehicle.sysid is None else (vehicle.sysid, vehicle.compid)
    if isinstance(log, TlogStream):
        messages = log.iter_messages(mav_codec.MESSAGE_TYPES, from_s, to_s, sender)
    else:
        messages = log.iter_messages(mav_codec.MESSAGE_TYPES, log.window_mask(from_s, to_s), sender)
    for t_log_s, message in messages:
        sample = codec.decode(message)
        if sample is not None:
            yield t_log_s, sample


def missing_for_fdd(streams: dict[str, int], sources: dict, autopilot: str | None) -> list[str]:
    """Sample kinds FDD needs that no stream provides, named by the streams that would."""
    missing = []
    for kind in FDD_KINDS:
        names = [n for n in sources[kind] if not (n == "RAW_IMU" and autopilot != "ardupilotmega")]
        if not any(streams.get(name) for name in names):
            missing.append("|".join(names))
    return missing


def summarise(
    path: str | Path,
    *,
    from_s: float | None = None,
    to_s: float | None = None,
    vehicle_parameters_known: bool = False,
    pipeline: Pipeline | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> dict:
    """The replay summary (stable keys; see the README). Raises LogError for an unusable file.

    Counts, streams and duration cover the [from_s, to_s] window (seconds since the log's first
    record); bad packets and timestamp problems are for the whole file. vehicle_parameters_known:
    the caller has the vehicle's parameters (a --config), so FDD does not miss them.
    """
    log = open_log(path, progress)
    if isinstance(log, UlogFile):
        summary = _ulog_summary(log, from_s, to_s)
        sources = px4_ulog.SOURCES
        vehicle = None
    else:
        vehicle = tlog_vehicle(log)
        summarise_tlog = _stream_summary if isinstance(log, TlogStream) else _tlog_summary
        summary = summarise_tlog(log, from_s, to_s, vehicle)
        sources = mav_codec.SOURCES
    missing = missing_for_fdd(summary["streams"], sources, summary["autopilot"])
    if not vehicle_parameters_known:
        missing.append(VEHICLE_PARAMETERS)
    summary["missing"] = missing
    summary["events"] = (
        [] if pipeline is None else list(pipeline(iter_telemetry(log, from_s, to_s, vehicle)))
    )
    return summary


def _window_info(from_s, to_s) -> dict:
    return {"from_s": from_s, "to_s": to_s}


def _tlog_summary(log: TlogFile, from_s, to_s, vehicle: LoggedVehicle) -> dict:
    """The summary of a tlog held in memory (read_tlog)."""
    window = log.window_mask(from_s, to_s)
    times = log.clock.t_s[window]
    duration_s = float(times[-1] - times[0]) if len(times) else 0.0
    messages = int(np.count_nonzero(window))
    return _tlog_fields(log, vehicle, messages, duration_s, log.stream_counts(window), log.clock,
                        (from_s, to_s))  # fmt: skip


def _stream_summary(log: TlogStream, from_s, to_s, vehicle: LoggedVehicle) -> dict:
    """The summary of a streamed tlog: the same keys and values as _tlog_summary."""
    messages, first_s, last_s, ids = log.window_summary(from_s, to_s)  # one pass over a window
    duration_s = (last_s - first_s) if messages else 0.0
    return _tlog_fields(log, vehicle, messages, duration_s, log.named_counts(ids), log,
                        (from_s, to_s))  # fmt: skip


def _tlog_fields(log, vehicle, messages, duration_s, streams, clock, window) -> dict:
    """clock: what carries absurd, rejected and backwards (a LogClock or a TlogStream)."""
    counts = log.counts
    return {
        "file": str(log.path),
        "format": "tlog",
        "messages": messages,
        "bad_packets": counts.bad_packets,
        "duration_s": round(duration_s, 3),
        "autopilot": vehicle.autopilot,
        "vehicle_type": vehicle.vehicle_type,
        "system_id": vehicle.sysid,
        "streams": streams,
        "skipped": {
            "bad_crc": counts.bad_crc,
            "unknown_id": counts.unknown_id,
            "truncated": counts.truncated,
            "garbage_runs": counts.garbage_runs,
            "garbage_bytes": counts.garbage_bytes,
        },
        "timestamps": {
            "absurd": clock.absurd,
            "rejected": clock.rejected,
            "backwards": clock.backwards,
        },
        "window": _window_info(*window),
    }


def _ulog_summary(log: UlogFile, from_s, to_s) -> dict:
    streams = log.stream_counts(from_s, to_s)
    start = max(0.0, from_s or 0.0)
    end = log.duration_s if to_s is None else min(to_s, log.duration_s)
    return {
        "file": str(log.path),
        "format": "ulog",
        "messages": sum(streams.values()),
        "bad_packets": log.bad_packets,
        "duration_s": round(max(0.0, end - start), 3),
        "autopilot": "px4",
        "vehicle_type": log.vehicle_type,
        "system_id": None,
        "streams": streams,
        "skipped": {"corrupt_sections": log.bad_packets, "dropouts": log.dropouts},
        "timestamps": log.timestamp_counts(),
        "window": _window_info(from_s, to_s),
    }


__all__ = [
    "LogError",
    "Pipeline",
    "TimedSample",
    "LoggedVehicle",
    "iter_telemetry",
    "missing_for_fdd",
    "open_log",
    "summarise",
    "tlog_vehicle",
]
