"""What a flight did, for plots and leg reports: telemetry samples and the trajectories flown.

Bounded however long the flight (the session tlog holds every message): the samples are kept
evenly decimated to a fixed budget (core/decimate.py), the trajectories as the most recent
ones, and each leg's peak pitch is taken over every sample as they arrive, not from the kept
ones: a leg asks for its window when it starts (`track_pitch`), and a ring of the latest
attitudes covers the moment between the leg's start and that call.
"""

from __future__ import annotations

import math
import threading
from collections import deque
from dataclasses import dataclass, field

from qball_gcs.core.decimate import DecimatedSeries
from qball_gcs.core.reference import Trajectory
from qball_gcs.core.telemetry import AttitudeSample, MotorOutputSample, PositionSample

MAX_SEGMENTS = 2000  # trajectories kept for the plot (one per leg, hold or re-plan)
RECENT_ATTITUDES = 3000  # full-rate attitudes kept for peaks: a minute at 50 Hz
_MAX_WINDOWS = 64  # tracked peak windows never asked for (an aborted leg) are dropped oldest first


@dataclass
class FlightRecord:
    """Telemetry samples and the trajectories flown, in order (vehicle time), within a budget."""

    positions: DecimatedSeries[PositionSample] = field(default_factory=DecimatedSeries)
    attitudes: DecimatedSeries[AttitudeSample] = field(default_factory=DecimatedSeries)
    motors: DecimatedSeries[MotorOutputSample] = field(default_factory=DecimatedSeries)
    segments: deque[tuple[float, Trajectory]] = field(
        default_factory=lambda: deque(maxlen=MAX_SEGMENTS)
    )  # (t0_vehicle_s, trajectory)
    landing_at_s: float | None = None  # vehicle time the land mode was commanded
    _recent: deque[AttitudeSample] = field(
        default_factory=lambda: deque(maxlen=RECENT_ATTITUDES), repr=False
    )
    _peaks: dict[tuple[float, float], float] = field(default_factory=dict, repr=False)
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False)

    def track_pitch(self, from_s: float, to_s: float) -> None:
        """Take the peak |pitch| over vehicle time [from_s, to_s] from now on, sample by sample."""
        with self._lock:
            if len(self._peaks) >= _MAX_WINDOWS:
                del self._peaks[next(iter(self._peaks))]
            self._peaks[(from_s, to_s)] = self._recent_peak_rad(from_s, to_s)

    def peak_pitch_deg(self, from_s: float, to_s: float) -> float | None:
        """Largest measured |pitch| [deg] with vehicle time in [from_s, to_s], if any sample.

        Exact for a window tracked before it began; otherwise over the recent attitudes only."""
        with self._lock:
            peak = max(self._peaks.pop((from_s, to_s), -1.0), self._recent_peak_rad(from_s, to_s))
        return math.degrees(peak) if peak >= 0.0 else None

    def _recent_peak_rad(self, from_s: float, to_s: float) -> float:
        """-1 when no recent sample is in the window."""
        pitches = [abs(a.pitch_rad) for a in self._recent if from_s <= a.t_vehicle_s <= to_s]
        return max(pitches, default=-1.0)

    def listen(self, sample) -> None:
        if isinstance(sample, PositionSample):
            self.positions.append(sample)
        elif isinstance(sample, AttitudeSample):
            self.attitudes.append(sample)
            with self._lock:
                self._recent.append(sample)
                t_s, pitch = sample.t_vehicle_s, abs(sample.pitch_rad)
                for (from_s, to_s), peak in self._peaks.items():
                    if from_s <= t_s <= to_s and pitch > peak:
                        self._peaks[(from_s, to_s)] = pitch
        elif isinstance(sample, MotorOutputSample):
            self.motors.append(sample)
