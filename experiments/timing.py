"""Wall-clock timing for the benchmark scripts: one warm-up call, then the median of repeats."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np


def median_seconds(fn: Callable[[], Any], repeats: int = 7) -> tuple[float, list[float]]:
    """Median wall time of ``fn()`` over ``repeats`` calls after one warm-up, and all times."""
    if repeats < 1:
        raise ValueError(f"repeats must be >= 1, got {repeats}")
    fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times)), times
