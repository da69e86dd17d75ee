"""Progress of a long job as plain lines (rate, elapsed time, ETA): readable on a terminal and in a log file."""

from __future__ import annotations

import sys
import time
from typing import TextIO


def duration(seconds: float) -> str:
    """``95`` -> ``"1m35s"``, ``4000`` -> ``"1h06m40s"``."""
    seconds = max(0, round(seconds))
    hours, rest = divmod(seconds, 3600)
    minutes, secs = divmod(rest, 60)
    if hours:
        return f"{hours}h{minutes:02d}m{secs:02d}s"
    return f"{minutes}m{secs:02d}s" if minutes else f"{secs}s"


class Progress:
    """Prints ``label  37% 1,234/3,000 unit | 812 unit/s | 1m07s elapsed | ETA 2m10s | extra`` at
    most every ``interval`` seconds (and always at the end)."""

    def __init__(
        self, total: int, label: str, unit: str = "steps", interval: float = 10.0, stream: TextIO | None = None
    ):
        self.total, self.label, self.unit, self.interval = int(total), label, unit, float(interval)
        self.stream = stream if stream is not None else sys.stdout
        self.start = time.monotonic()
        self._last = -float("inf")
        self._last_done = -1

    def elapsed(self) -> float:
        return time.monotonic() - self.start

    def update(self, done: int, extra: str = "", force: bool = False) -> bool:
        """Print a line if ``interval`` seconds have passed (or ``force``, or all is done); return whether it did."""
        now = time.monotonic()
        due = force or done >= self.total or now - self._last >= self.interval
        if not due or done == self._last_done:
            return False
        self._last, self._last_done = now, done
        elapsed = now - self.start
        rate = done / elapsed if elapsed > 0 else 0.0
        eta = (self.total - done) / rate if rate > 0 else float("nan")
        parts = [
            f"{self.label} {100 * done / max(self.total, 1):3.0f}% {done:,}/{self.total:,} {self.unit}",
            f"{rate:,.0f} {self.unit}/s",
            f"{duration(elapsed)} elapsed",
            f"ETA {duration(eta) if eta == eta else '?'}",
        ]
        if extra:
            parts.append(extra)
        print(" | ".join(parts), file=self.stream, flush=True)
        return True
