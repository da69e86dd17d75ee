"""Shared timing helpers for the benchmark scripts (not part of the package)."""

from __future__ import annotations

import time
from collections.abc import Callable


def best_rate(run: Callable[[int], None], steps: int, repeats: int = 3) -> float:
    """Best steps/s of ``repeats`` runs of ``run(steps)`` (best-of filters scheduler noise)."""
    best = 0.0
    for _ in range(repeats):
        start = time.perf_counter()
        run(steps)
        best = max(best, steps / (time.perf_counter() - start))
    return best


def row(name: str, rate: float, reference: float | None = None) -> str:
    ratio = f"{rate / reference:6.2f}x" if reference else ""
    return f"{name:<48} {rate:>14,.0f} steps/s  {ratio}"
