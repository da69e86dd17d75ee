"""Progress of long jobs (evaluation, reports, rendering, training loops): count, rate and ETA.

On a terminal the progress is a tqdm bar redrawn in place; anywhere else (a log file, a pipe, CI)
it is plain lines, one every ``interval`` seconds and one when the job ends, never joined by
``\\r``::

    CICRL/XLand-NS-v0: 1,234/6,400 episodes (19%) · 12/256 lifetimes · 520 episodes/s · 0:02 elapsed · ETA 0:10

Use it in a loop of your own::

    from cicrl_bench.progress import Progress, track

    with Progress(total_timesteps, "training", unit="steps") as bar:
        while not done:
            ...
            bar.update(num_envs)          # steps taken since the last call
            bar.note(f"return {mean_return:.2f}")

    for batch in track(batches, "batches"):  # any iterable; ``total`` from len() when it has one
        ...

Jobs split over threads or processes of this machine report to one bar through a
:class:`Relay`: ``relay.reporter(tag)`` is a picklable callable that sends counts from wherever it
is called, and the bar's owner applies what :meth:`Relay.drain` returns. A reporter that cannot
reach its relay (a worker on another machine) goes quiet instead of failing the job.
"""

from __future__ import annotations

import contextlib
import math
import os
import queue
import sys
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from multiprocessing import AuthenticationError
from multiprocessing.connection import Client, Listener
from types import TracebackType
from typing import IO, Any, TypeVar

from ._checks import check_float, check_optional_int, check_str

T = TypeVar("T")

#: Seconds between two plain progress lines (off a terminal).
DEFAULT_INTERVAL = 10.0


def format_duration(seconds: float) -> str:
    """``H:MM:SS`` (or ``M:SS`` under an hour) of a non-negative number of seconds."""
    if not math.isfinite(seconds):
        return "?"
    total = round(max(0.0, seconds))
    hours, rest = divmod(total, 3600)
    minutes, secs = divmod(rest, 60)
    return f"{hours}:{minutes:02d}:{secs:02d}" if hours else f"{minutes}:{secs:02d}"


def _is_terminal(stream: IO[str]) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError, OSError):
        return False


class Progress:
    """Progress of a job of ``total`` units (``None``: unknown) on ``stream`` (default stderr).

    ``update(n)`` counts ``n`` more units done; ``note(text)`` sets a short status shown beside the
    count; ``close()`` (or leaving a ``with`` block) writes the final state. ``enabled=False``
    makes every call a no-op, so callers need no branches. Off a terminal a line is written at
    most every ``interval`` seconds (default :data:`DEFAULT_INTERVAL`; ``0``: at every update).
    ``clock`` is the time source.
    """

    def __init__(
        self,
        total: int | None,
        desc: str,
        unit: str = "it",
        *,
        stream: IO[str] | None = None,
        interval: float | None = None,
        enabled: bool = True,
        clock: Callable[[], float] = time.monotonic,
    ):
        self.total = check_optional_int("total", total, minimum=0)
        self.desc = check_str("desc", desc)
        self.unit = check_str("unit", unit)
        self.interval = check_float("interval", DEFAULT_INTERVAL if interval is None else interval, minimum=0.0)
        self.enabled = bool(enabled)
        self.stream = stream if stream is not None else sys.stderr
        self.done = 0
        self._note = ""
        self._clock = clock
        self._start = clock()
        self._last_line = self._start
        self._closed = False
        self._bar: Any = None
        if self.enabled and _is_terminal(self.stream):
            self._bar = _tqdm_bar(self.total, self.desc, self.unit, self.stream)

    # -- reporting -------------------------------------------------------------------------------
    def update(self, n: int = 1) -> None:
        """Count ``n`` more units done."""
        if not self.enabled or self._closed or n == 0:
            return
        self.done += int(n)
        if self._bar is not None:
            self._bar.update(int(n))
            return
        now = self._clock()
        if now - self._last_line >= self.interval:
            self._write(now)

    def note(self, text: str) -> None:
        """Show ``text`` (e.g. ``"12/256 lifetimes"``) beside the count from now on."""
        if not self.enabled or self._closed:
            return
        self._note = str(text)
        if self._bar is not None:
            self._bar.set_postfix_str(self._note, refresh=False)

    def close(self) -> None:
        """Write the final state (once)."""
        if not self.enabled or self._closed:
            return
        self._closed = True
        if self._bar is not None:
            self._bar.close()
        else:
            self._write(self._clock())

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, kind: type[BaseException] | None, value: BaseException | None, tb: TracebackType | None) -> None:
        self.close()

    # -- plain lines -----------------------------------------------------------------------------
    def line(self, now: float | None = None) -> str:
        """The plain progress line for the state at time ``now`` (default: the clock's now)."""
        now = self._clock() if now is None else now
        elapsed = max(0.0, now - self._start)
        rate = self.done / elapsed if elapsed > 0 else math.nan
        parts = [
            f"{self.desc}: {self.done:,}" + (f"/{self.total:,}" if self.total is not None else "") + f" {self.unit}"
        ]
        if self.total:
            parts[0] += f" ({100 * self.done / self.total:.0f}%)"
        if self._note:
            parts.append(self._note)
        parts.append(f"{rate:,.1f} {self.unit}/s" if math.isfinite(rate) else f"? {self.unit}/s")
        parts.append(f"{format_duration(elapsed)} elapsed")
        if self.total is not None and self.done < self.total:
            eta = (self.total - self.done) / rate if math.isfinite(rate) and rate > 0 else math.inf
            parts.append(f"ETA {format_duration(eta)}")
        return " · ".join(parts)

    def _write(self, now: float) -> None:
        self._last_line = now
        try:
            if self.stream is sys.stderr:  # keep the order of lines when both streams go to one log
                sys.stdout.flush()
            self.stream.write(self.line(now) + "\n")
            self.stream.flush()
        except (OSError, ValueError):  # a closed or broken stream must not stop the job
            self.enabled = False


def _tqdm_bar(total: int | None, desc: str, unit: str, stream: IO[str]) -> Any:
    try:
        from tqdm import tqdm
    except ImportError:  # a plain-lines fallback keeps the job going without tqdm
        return None
    return tqdm(total=total, desc=desc, unit=f" {unit}", file=stream, dynamic_ncols=True, mininterval=0.2)


def track(
    iterable: Iterable[T], desc: str, *, total: int | None = None, unit: str = "it", **kwargs: Any
) -> Iterator[T]:
    """Yield the items of ``iterable``, counting each on a :class:`Progress` (``kwargs`` go to it).

    ``total`` defaults to ``len(iterable)`` when it has a length.
    """
    if total is None and hasattr(iterable, "__len__"):
        total = len(iterable)  # type: ignore[arg-type]
    with Progress(total, desc, unit, **kwargs) as bar:
        for item in iterable:
            yield item
            bar.update(1)


# -- counts from other threads and processes -----------------------------------------------------
class Relay:
    """A local endpoint that receives tuples sent by :class:`Reporter` objects.

    Reporters connect over a loopback socket with a random key, so they work from threads, process
    pools (any start method) and local Dask workers alike. Messages are queued by a background
    thread; :meth:`drain` returns the ones received so far, in arrival order.
    """

    def __init__(self) -> None:
        self._key = os.urandom(32)
        self._listener = Listener(("127.0.0.1", 0), authkey=self._key)
        self._inbox: queue.SimpleQueue[tuple] = queue.SimpleQueue()
        self._closing = False
        self._thread = threading.Thread(target=self._accept, name="cicrl-progress-relay", daemon=True)
        self._thread.start()

    def reporter(self, tag: Any) -> Reporter:
        """A picklable callable; ``reporter(*values)`` arrives here as ``(tag, *values)``."""
        return Reporter(self._listener.address, self._key, tag)

    def drain(self) -> list[tuple]:
        """Every message received since the last call."""
        out = []
        while True:
            try:
                out.append(self._inbox.get_nowait())
            except queue.Empty:
                return out

    def close(self) -> None:
        """Stop listening (messages still in flight are dropped)."""
        if self._closing:
            return
        self._closing = True
        with contextlib.suppress(OSError):  # wake the accepting thread, which then sees _closing and exits
            Client(self._listener.address, authkey=self._key).close()
        self._thread.join(timeout=5)
        self._listener.close()

    def __enter__(self) -> Relay:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _accept(self) -> None:
        while not self._closing:
            try:
                conn = self._listener.accept()
            except (OSError, EOFError, AuthenticationError):  # a failed handshake, or the listener closed
                continue
            if self._closing:
                conn.close()
                return
            threading.Thread(target=self._read, args=(conn,), daemon=True).start()

    def _read(self, conn: Any) -> None:
        with conn:
            while True:
                try:
                    self._inbox.put(conn.recv())
                except (EOFError, OSError):
                    return


class Reporter:
    """Sends ``(tag, *values)`` to a :class:`Relay`, batching calls made within ``every`` seconds.

    Integer values of calls batched together are summed, so ``reporter(episodes, lifetimes)``
    calls may be merged. Any failure to reach the relay silences the reporter for good: progress
    must never stop the work it reports on.
    """

    every = 0.2

    def __init__(self, address: Any, key: bytes, tag: Any):
        self.address = address
        self.key = key
        self.tag = tag
        self._conn: Any = None
        self._pending: list[int] | None = None
        self._sent_at = -math.inf
        self._dead = False

    def __getstate__(self) -> dict[str, Any]:
        return {"address": self.address, "key": self.key, "tag": self.tag}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__init__(state["address"], state["key"], state["tag"])  # type: ignore[misc]

    def __call__(self, *values: int) -> None:
        if self._dead:
            return
        if self._pending is None:
            self._pending = list(values)
        else:
            self._pending = [a + b for a, b in zip(self._pending, values)]
        now = time.monotonic()
        if now - self._sent_at >= self.every:
            self._sent_at = now
            self._flush()

    def close(self) -> None:
        """Send what is pending and disconnect."""
        self._flush()
        if self._conn is not None:
            with contextlib.suppress(OSError):
                self._conn.close()
            self._conn = None

    def _flush(self) -> None:
        if self._dead or self._pending is None:
            return
        message, self._pending = (self.tag, *self._pending), None
        try:
            if self._conn is None:
                self._conn = Client(self.address, authkey=self.key)
            self._conn.send(message)
        except Exception:  # unreachable relay (another machine), refused key, closed socket
            self._dead = True
            self._conn = None
