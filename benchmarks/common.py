"""Shared timing helpers for the benchmark scripts (not part of the package)."""

from __future__ import annotations

import time
from collections.abc import Callable

#: The clocks a benchmark can time with: elapsed time, or this process's CPU time (steadier when
#: other jobs share the machine; the timed code is single-threaded).
CLOCKS: dict[str, Callable[[], float]] = {"wall": time.perf_counter, "cpu": time.process_time}


def best_rate(
    run: Callable[[int], None], steps: int, repeats: int = 3, clock: Callable[[], float] = time.perf_counter
) -> float:
    """Best steps/s of ``repeats`` runs of ``run(steps)`` (best-of filters scheduler noise)."""
    best = 0.0
    for _ in range(repeats):
        start = clock()
        run(steps)
        best = max(best, steps / (clock() - start))
    return best


def row(name: str, rate: float, reference: float | None = None) -> str:
    ratio = f"{rate / reference:6.2f}x" if reference else ""
    return f"{name:<48} {rate:>14,.0f} steps/s  {ratio}"
