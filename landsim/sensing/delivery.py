"""Delivery of late measurements: a queue that holds each measurement until its
delivery time (the time it was taken plus its latency), then hands them out in
time order.
"""

from __future__ import annotations

import heapq
import math
from typing import Generic, TypeVar

from landsim.validate import non_negative

__all__ = [
    "DeliveryQueue",
]


# --------------------------------------------------------------------------
# Latency
# --------------------------------------------------------------------------
T = TypeVar("T")


class DeliveryQueue(Generic[T]):
    """Holds measurements until their delivery time.

    Items need a ``t_delivered_s`` attribute (GNSS fixes, baro heights, vision
    fixes). :meth:`pop_due` returns, in delivery order (ties in push order),
    every item with ``t_delivered_s <= t_s + tol_s``; the tolerance absorbs
    the rounding of clock times built by summing 1/120 s.
    """

    def __init__(self, *, tol_s: float = 1e-6):
        self.tol_s = non_negative(tol_s, "tol_s")
        self._heap: list[tuple[float, int, T]] = []
        self._n = 0

    def __len__(self) -> int:
        return len(self._heap)

    def push(self, item: T) -> None:
        t = float(item.t_delivered_s)  # type: ignore[attr-defined]
        if not math.isfinite(t):
            raise ValueError(f"t_delivered_s must be finite, got {t!r}")
        heapq.heappush(self._heap, (t, self._n, item))
        self._n += 1

    def pop_due(self, t_s: float) -> list[T]:
        out = []
        limit = float(t_s) + self.tol_s
        while self._heap and self._heap[0][0] <= limit:
            out.append(heapq.heappop(self._heap)[2])
        return out

    def clear(self) -> None:
        self._heap.clear()
