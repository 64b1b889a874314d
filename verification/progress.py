"""A live progress line on stderr: done/total, failures by category, rate, ETA.

On a terminal the line is redrawn in place, and at least every :data:`TICK_S` seconds (its elapsed time goes on),
so one long item never leaves the terminal silent; otherwise (a CI log, a pipe) it is written as plain lines, at
most :data:`LINES_PER_S` a second (the last one always), so a 1,000-landing campaign writes a few dozen lines,
not a thousand. Categories are counted apart (``must failed``, ``should failed``, ``errored``): a "should"
failure never reads as a landing that failed its gate.
"""

from __future__ import annotations

import sys
import threading
import time
from collections.abc import Iterable, Sequence
from typing import TextIO

LINES_PER_S = 2.0
"""Most lines a second when the stream is not a terminal."""
REDRAWS_PER_S = 10.0
"""Most redraws a second on a terminal."""
TICK_S = 1.0
"""Longest time between two redraws on a terminal [s], items finished or not."""
VERDICT_CATEGORIES = ("must failed", "should failed", "errored")
"""The categories of a landing's verdicts (see :func:`verdict_flags`)."""


def verdict_flags(failed_severities: Iterable[str], errored: bool) -> tuple[bool, bool, bool]:
    """A landing's flags for :data:`VERDICT_CATEGORIES` from the severities of its failed requirements."""
    failed = set(failed_severities)
    return "must" in failed, "should" in failed, errored


def stage_line(text: str, stream: TextIO | None = None) -> None:
    """One line on the progress stream saying what the command does now (``writing reports``), so a terminal is
    never silent between the progress bars of two stages."""
    stream = stream if stream is not None else sys.stderr
    stream.write(f"{text}\n")
    stream.flush()


class Progress:
    """Call :meth:`update` once per finished item with one flag per category; :meth:`close` ends the line."""

    def __init__(self, total: int, label: str = "scenarios", stream: TextIO | None = None, width: int = 24,
                 categories: Sequence[str] = VERDICT_CATEGORIES, label_first: bool = False) -> None:  # fmt: skip
        self.total = total
        self.label = label
        self.label_first = label_first
        """The label before the count (``re-simulating 12/40``) rather than after it (``12/40 landings``)."""
        self.stream = stream if stream is not None else sys.stderr
        self.width = width
        self.categories = tuple(categories)
        self.counts = [0] * len(self.categories)
        self.done = 0
        self.start = time.perf_counter()
        self.tty = self.stream.isatty()
        self._last_write = -float("inf")
        self._pending = ""
        self._note = ""
        self._lock = threading.Lock()
        self._closed = threading.Event()
        if self.tty:  # the line at once, then redrawn by a ticker until closed
            self._write(self.line(0.0))
            threading.Thread(target=self._tick, name="slopeland-progress", daemon=True).start()

    def update(self, flags: Sequence[bool], note: str = "") -> None:
        """One more item done; ``flags`` says which categories it falls in (one per category)."""
        with self._lock:
            self.done += 1
            for i, flag in enumerate(flags[: len(self.counts)]):
                self.counts[i] += int(bool(flag))
            self._note = note
            now = time.perf_counter()
            line = self.line(now - self.start, note)
            interval = 1.0 / (REDRAWS_PER_S if self.tty else LINES_PER_S)
            if self.done < self.total and now - self._last_write < interval:
                self._pending = line
                return
            self._write(line)

    def _tick(self) -> None:
        """On a terminal: redraw the line when nothing else did for :data:`TICK_S` seconds."""
        while not self._closed.wait(TICK_S / 4):
            with self._lock:
                now = time.perf_counter()
                if not self._closed.is_set() and now - self._last_write >= TICK_S:
                    self._write(self.line(now - self.start, self._note))

    def line(self, elapsed_s: float, note: str = "") -> str:
        """The progress line after ``elapsed_s`` seconds."""
        rate = self.done / elapsed_s if elapsed_s > 0 else 0.0
        eta = (self.total - self.done) / rate if rate > 0 else 0.0
        filled = int(self.width * self.done / max(1, self.total))
        bar = "#" * filled + "-" * (self.width - filled)
        counts = ", ".join(f"{n} {name}" for name, n in zip(self.categories, self.counts, strict=True))
        count = f"{self.done}/{self.total}"
        what = f"{self.label} {count}" if self.label_first else f"{count} {self.label}"
        text = f"[{bar}] {what}, {counts}, {rate:.1f}/s, {elapsed_s:.0f} s, ETA {eta:.0f} s"
        return text + (f"  {note}" if note else "")

    def _write(self, line: str) -> None:
        self._pending = ""
        self._last_write = time.perf_counter()
        if self.tty:
            self.stream.write("\r" + line[:160].ljust(100))
        else:
            self.stream.write(line + "\n")
        self.stream.flush()

    def close(self) -> None:
        """End the line (once: a second call does nothing)."""
        if self._closed.is_set():
            return
        self._closed.set()
        with self._lock:
            if self._pending:
                self._write(self._pending)
            if self.tty:
                self.stream.write("\n")
                self.stream.flush()
