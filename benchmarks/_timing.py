"""Timing helper shared by the benchmark scripts (not a test: nothing is asserted)."""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable


def time_call(fn: Callable[[], object], *, number: int, repeat: int) -> dict[str, float]:
    """Seconds per call of ``fn``: median, min and max over ``repeat`` runs of ``number`` calls."""
    samples = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        samples.append((time.perf_counter() - t0) / number)
    return {
        "median_s": statistics.median(samples),
        "min_s": min(samples),
        "max_s": max(samples),
        "repeat": repeat,
        "number": number,
    }
