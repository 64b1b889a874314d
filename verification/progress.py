"""A live progress line on stderr: done/total, failed, rate, ETA (redrawn in place on a terminal)."""

from __future__ import annotations

import sys
import time
from typing import TextIO


class Progress:
    """Call :meth:`update` once per finished item; :meth:`close` ends the line."""

    def __init__(self, total: int, label: str = "scenarios", stream: TextIO | None = None, width: int = 24) -> None:
        self.total = total
        self.label = label
        self.stream = stream if stream is not None else sys.stderr
        self.width = width
        self.done = 0
        self.failed = 0
        self.start = time.perf_counter()
        self.tty = self.stream.isatty()

    def update(self, failed: bool = False, note: str = "") -> None:
        self.done += 1
        self.failed += int(failed)
        elapsed = time.perf_counter() - self.start
        rate = self.done / elapsed if elapsed > 0 else 0.0
        eta = (self.total - self.done) / rate if rate > 0 else 0.0
        filled = int(self.width * self.done / max(1, self.total))
        bar = "#" * filled + "-" * (self.width - filled)
        line = f"[{bar}] {self.done}/{self.total} {self.label}, {self.failed} failed, {rate:.1f}/s, ETA {eta:.0f} s" + (
            f"  {note}" if note else ""
        )
        if self.tty:
            self.stream.write("\r" + line[:160].ljust(100))
        else:
            self.stream.write(line + "\n")
        self.stream.flush()

    def close(self) -> None:
        if self.tty:
            self.stream.write("\n")
            self.stream.flush()
