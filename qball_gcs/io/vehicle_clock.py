"""The vehicle's clock as seen from the ground: vehicle seconds now, from timed telemetry.

Trajectories are timed on the vehicle's clock (time_boot_ms), so that a simulator running faster
than real time (qball-sitl --speedup N) is flown correctly: the ground follows the vehicle's
seconds, whatever their rate against the wall clock. The rate is estimated over a sliding window.
"""

from __future__ import annotations

import threading
import time
from collections import deque

_WINDOW_S = 2.0  # wall seconds of samples the rate is estimated over
_MIN_SPAN_S = 0.3  # before this much wall time, assume real time
# A silent vehicle (link lost, process paused) stops its clock as far as we can tell: extrapolate
# at most this long past the last sample, and start the rate estimate afresh after a longer gap,
# so a pause neither runs the ground's clock ahead nor drags the rate down once it is over.
_MAX_EXTRAPOLATION_S = 0.1
_GAP_RESET_S = 0.5
_STALE_S = 0.5  # no timed message for this long: the vehicle is silent


class VehicleClock:
    def __init__(self, wall=time.monotonic):
        self._wall = wall
        self._samples: deque[tuple[float, float]] = deque()
        self._lock = threading.Lock()
        self._last_returned = 0.0

    def observe(self, t_vehicle_s: float, wall_s: float | None = None) -> None:
        """A message stamped t_vehicle_s arrived at wall_s (default: now)."""
        wall_s = self._wall() if wall_s is None else wall_s
        with self._lock:
            if self._samples and (
                t_vehicle_s < self._samples[-1][1] - 1.0  # rebooted: its clock started again
                or wall_s - self._samples[-1][0] > _GAP_RESET_S
            ):
                self._samples.clear()
            self._samples.append((wall_s, t_vehicle_s))
            while self._samples and wall_s - self._samples[0][0] > _WINDOW_S:
                self._samples.popleft()

    @property
    def started(self) -> bool:
        return bool(self._samples)

    @property
    def stale(self) -> bool:
        """Nothing timed heard for _STALE_S: the vehicle is silent (paused, or the link is down)."""
        with self._lock:
            return bool(self._samples) and self._wall() - self._samples[-1][0] > _STALE_S

    def rate(self) -> float:
        """Vehicle seconds per wall second (1 on a real vehicle, N under a speed-up)."""
        with self._lock:
            return self._rate_locked()

    def _rate_locked(self) -> float:
        if len(self._samples) < 2:
            return 1.0
        (w0, v0), (w1, v1) = self._samples[0], self._samples[-1]
        if w1 - w0 < _MIN_SPAN_S or v1 <= v0:
            return 1.0
        return (v1 - v0) / (w1 - w0)

    def now(self) -> float:
        """Vehicle seconds now, extrapolated from the last sample; never goes backwards."""
        with self._lock:
            if not self._samples:
                return self._last_returned
            wall_last, vehicle_last = self._samples[-1]
            elapsed = min(self._wall() - wall_last, _MAX_EXTRAPOLATION_S)
            estimate = vehicle_last + elapsed * self._rate_locked()
            self._last_returned = max(self._last_returned, estimate)
            return self._last_returned
