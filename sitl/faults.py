"""Rotor fault specifications: `ROTOR:W@T_S` on the command line, applied on simulated time.

`2:0.4@31.5` means rotor 2 loses 40 % of its thrust (w = 0.4, thrust scaled by 1 - w) at 31.5 s
of simulated time. w = 1 is a rotor that is off, w = 0 a healthy one.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

N_ROTORS = 4
_SPEC = re.compile(r"^\s*(\d+)\s*:\s*([0-9.eE+-]+)\s*@\s*([0-9.eE+-]+)\s*$")


class FaultSpecError(ValueError):
    """A fault specification a user wrote wrongly; the message says how it should look."""


@dataclass(frozen=True)
class RotorFault:
    rotor: int  # 1..4
    w: float  # loss of effectiveness, 0 (healthy) .. 1 (off)
    t_s: float  # simulated time it starts

    def __post_init__(self):
        if not 1 <= self.rotor <= N_ROTORS:
            raise FaultSpecError(f"rotor {self.rotor}: must be 1..{N_ROTORS}")
        if not 0.0 <= self.w <= 1.0:
            raise FaultSpecError(f"loss {self.w}: must be in 0..1")
        if not (self.t_s >= 0.0 and math.isfinite(self.t_s)):
            raise FaultSpecError(f"time {self.t_s}: must be >= 0 s")


def parse_fault(text: str) -> RotorFault:
    """Parse `ROTOR:W@T_S`, e.g. `2:0.4@31.5`."""
    match = _SPEC.match(text)
    if not match:
        raise FaultSpecError(f"{text!r}: expected ROTOR:W@T_S, e.g. 2:0.4@31.5")
    try:
        rotor, w, t_s = int(match[1]), float(match[2]), float(match[3])
    except ValueError:
        raise FaultSpecError(f"{text!r}: expected ROTOR:W@T_S, e.g. 2:0.4@31.5") from None
    return RotorFault(rotor, w, t_s)


class FaultSchedule:
    """Faults waiting for their time; `due(t_s)` hands out each one once, in time order."""

    def __init__(self, faults: list[RotorFault] | tuple[RotorFault, ...] = ()):
        self._pending = sorted(faults, key=lambda fault: fault.t_s)

    def __len__(self) -> int:
        return len(self._pending)

    def next_t_s(self) -> float:
        return self._pending[0].t_s if self._pending else math.inf

    def due(self, t_s: float) -> list[RotorFault]:
        count = 0
        while count < len(self._pending) and self._pending[count].t_s <= t_s + 1e-9:
            count += 1
        ready, self._pending = self._pending[:count], self._pending[count:]
        return ready
