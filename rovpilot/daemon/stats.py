"""Per-period loop statistics in constant memory: a day at 50 Hz is 4.3 million periods,
too many to keep every value. Each quantity goes into a histogram with logarithmic bins
(``BINS_PER_DECADE`` per decade from ``LOW`` to ``HIGH`` seconds, so a percentile is known
to about 1 %), with its exact count and maximum. Values are magnitudes (s); no clocks."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

LOW = 1e-7  # s: anything below counts in the first bin
HIGH = 100.0  # s: anything above counts in the last bin
BINS_PER_DECADE = 100
_NBINS = round(math.log10(HIGH / LOW) * BINS_PER_DECADE) + 1


@dataclass
class Histogram:
    """Counts of |value| (s) in logarithmic bins, plus the count and the exact maximum."""

    counts: np.ndarray = field(default_factory=lambda: np.zeros(_NBINS, dtype=np.int64))
    n: int = 0
    max: float = 0.0

    def add(self, value: float) -> None:
        """Count one value (its magnitude)."""
        v = abs(value)
        self.n += 1
        self.max = max(self.max, v)
        k = 0 if v <= LOW else min(int(math.log10(v / LOW) * BINS_PER_DECADE), _NBINS - 1)
        self.counts[k] += 1

    def percentile(self, q: float) -> float:
        """The ``q`` th percentile (0..100): the upper edge of its bin, capped at the
        maximum (so a run of equal values gives that value)."""
        if self.n == 0:
            return math.nan
        rank = q / 100.0 * self.n
        k = int(np.searchsorted(np.cumsum(self.counts), max(rank, 1), side="left"))
        return min(LOW * 10.0 ** ((k + 1) / BINS_PER_DECADE), self.max)


QUANTITIES = ("compute", "jitter", "age", "period", "record", "total", "latency")


@dataclass
class LoopStats:
    """Per-period measurements of the running loop (see the module docstring).
    ``compute``: pending telemetry read and decoded -> override sent; ``record``: the
    recorder's share; ``total``: the two, the whole period's work; ``latency``: newest
    ATTITUDE received -> override sent; ``flight_wall``: wall s the flight took."""

    hist: dict[str, Histogram] = field(
        default_factory=lambda: {name: Histogram() for name in QUANTITIES})
    flight_wall: float = 0.0

    def add(self, name: str, value: float) -> None:
        """One period's ``name`` (s)."""
        self.hist[name].add(value)

    def summary(self) -> dict[str, object]:
        """p50 / p99 / max per quantity (ms), the count of periods, the flight's wall s."""
        out: dict[str, object] = {"periods": self.hist["compute"].n,
                                  "flight_wall_s": self.flight_wall}
        for name, h in self.hist.items():
            if h.n:
                out[name + "_ms"] = {"p50": h.percentile(50) * 1e3,
                                     "p99": h.percentile(99) * 1e3, "max": h.max * 1e3}
        return out
