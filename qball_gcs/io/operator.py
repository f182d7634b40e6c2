"""What qball-gcs tells the operator's ground station over MAVLink: STATUSTEXT lines (chunked as
MAVLink 2 allows when longer than a message holds) and the rotor-loss estimate as
NAMED_VALUE_FLOAT `w1`..`w4` and `w1_sd`..`w4_sd` at 10 Hz, which QGroundControl's MAVLink
Inspector and MAVProxy's graphs plot live. Sent on the vehicle's link, so they go to the vehicle
(which may route them on) and, through the link's mirror, to every forward.
"""

from __future__ import annotations

import itertools
import threading

TEXT_BYTES = 50  # STATUSTEXT.text
MAX_TEXT_BYTES = 4 * TEXT_BYTES  # longer lines are cut: a status line, not a report
NAMED_VALUE_HZ = 10.0


def text_chunks(text: str, chunk_id: int) -> list[tuple[int, int, bytes]]:
    """(id, chunk_seq, text bytes) for each STATUSTEXT of a line: one with id 0 when it fits,
    else chunks of 50 bytes under `chunk_id` (1..65535), ended by a shorter (maybe empty) one,
    since a receiver takes a full 50-byte chunk to mean that more follows."""
    data = text.encode("ascii", errors="replace")
    if len(data) > MAX_TEXT_BYTES:
        data = data[: MAX_TEXT_BYTES - 3] + b"..."
    if len(data) <= TEXT_BYTES:
        return [(0, 0, data)]
    pieces = [data[i : i + TEXT_BYTES] for i in range(0, len(data), TEXT_BYTES)]
    if len(pieces[-1]) == TEXT_BYTES:
        pieces.append(b"")
    return [(chunk_id, seq, piece) for seq, piece in enumerate(pieces)]


def named_values(estimate) -> list[tuple[bytes, float]]:
    """(name, value) pairs of one estimate (core/ukf_values.Estimate: loss, loss_sigma)."""
    pairs = []
    for i, (w, sigma) in enumerate(zip(estimate.loss, estimate.loss_sigma, strict=True), 1):
        pairs += [(f"w{i}".encode(), float(w)), (f"w{i}_sd".encode(), float(sigma))]
    return pairs


class StatusTexts:
    """Send STATUSTEXT lines on a link (io/link.py Link)."""

    def __init__(self, link):
        self.link = link
        self._ids = itertools.cycle(range(1, 65536))
        self._lock = threading.Lock()
        self.sent = 0

    def say(self, severity: int, text: str) -> None:
        with self._lock:  # the chunks of one line stay together and share one id
            for chunk_id, seq, piece in text_chunks(text, next(self._ids)):
                self.link.send(self.link.mav.statustext_encode(severity, piece, chunk_id, seq))
            self.sent += 1


class NamedValueStream:
    """A thread sending the newest rotor-loss estimate at `rate_hz` wall time, stamped with its
    own vehicle time (time_boot_ms): estimates(), e.g. FaultSupervisor.latest_estimate, returns
    an Estimate or None while diagnosis does not run; one already sent is not sent again."""

    def __init__(self, link, estimates, rate_hz: float = NAMED_VALUE_HZ):
        self.link = link
        self.estimates = estimates
        self.period_s = 1.0 / rate_hz
        self.sent = 0  # estimates sent (each as eight messages)
        self._last_t_s: float | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="named-values", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)

    def send_newest(self) -> bool:
        """Send the newest estimate if there is a new one; whether one went out."""
        estimate = self.estimates()
        if estimate is None or estimate.t_s == self._last_t_s:
            return False
        self._last_t_s = estimate.t_s
        time_boot_ms = max(0, round(estimate.t_s * 1000.0)) & 0xFFFFFFFF
        for name, value in named_values(estimate):
            self.link.send(self.link.mav.named_value_float_encode(time_boot_ms, name, value))
        self.sent += 1
        return True

    def _run(self) -> None:
        while not self._stop.wait(self.period_s):
            self.send_newest()


class OperatorFeed:
    """Both, on one link: `say` a line now; `follow(estimates)` streams the estimate from then
    until `stop`."""

    def __init__(self, link):
        self.link = link
        self.texts = StatusTexts(link)
        self.values: NamedValueStream | None = None

    def say(self, severity: int, text: str) -> None:
        self.texts.say(severity, text)

    def follow(self, estimates) -> None:
        if self.values is None:
            self.values = NamedValueStream(self.link, estimates)
            self.values.start()

    def stop(self) -> None:
        if self.values is not None:
            self.values.stop()
