"""A series of samples kept within a fixed budget however long the flight: evenly decimated.

Plots and reports of a flight want its whole span, not every sample: a companion that runs for
hours must not hold every telemetry message (the session tlog does). The series keeps every
sample until it holds `capacity`, then drops every second one and from then on keeps one sample
in 2, then in 4, ... So a flight of any length is held as at most `capacity` samples, spaced
evenly in arrival order over all of it, and a short flight (the demo's) is kept whole.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Generic, TypeVar

T = TypeVar("T")
DEFAULT_CAPACITY = 8192


class DecimatedSeries(Generic[T]):
    """Append-only, in order; iterates, indexes and slices like a list of what it kept."""

    __slots__ = ("capacity", "stride", "_items", "_seen")

    def __init__(self, capacity: int = DEFAULT_CAPACITY):
        if capacity < 2:
            raise ValueError("capacity must be at least 2")
        self.capacity = capacity
        self.stride = 1  # one sample kept in `stride` offered
        self._items: list[T] = []
        self._seen = 0  # samples offered so far

    def append(self, item: T) -> None:
        keep = self._seen % self.stride == 0
        self._seen += 1
        if not keep:
            return
        if len(self._items) >= self.capacity:
            # Kept samples sit at offered indices k * stride; every second of them is then a
            # multiple of 2 * stride, so the spacing stays even over the whole flight.
            del self._items[1::2]
            self.stride *= 2
            if (self._seen - 1) % self.stride:
                return
        self._items.append(item)

    @property
    def offered(self) -> int:
        """Samples appended so far, kept or not."""
        return self._seen

    def __len__(self) -> int:
        return len(self._items)

    def __iter__(self) -> Iterator[T]:
        return iter(self._items)

    def __getitem__(self, index):
        return self._items[index]
