"""The package's one progress bar: plain text on a stream (stderr by default), no dependency.

On a terminal it redraws one line with carriage returns (at most every ``min_interval`` s, so a
bar over many cheap items costs nothing); on a pipe or a file it prints a new line only every
10% so logs stay short. Used by ``reachable-space evaluate`` and ``reachable-space replay``.
"""
from __future__ import annotations

import math
import sys
import time
from typing import TextIO


def _clock(seconds: float) -> str:
    seconds = max(0, int(round(seconds)))
    hours, rest = divmod(seconds, 3600)
    minutes, secs = divmod(rest, 60)
    return f"{hours}h{minutes:02d}m{secs:02d}s" if hours else f"{minutes}m{secs:02d}s"


class ProgressBar:
    """``bar = ProgressBar(total, "configurations"); bar.update(); ...; bar.close()``."""

    def __init__(self, total: int, unit: str = "items", stream: TextIO | None = None,
                 width: int = 30, label: str = "evaluate", min_interval: float = 0.2) -> None:
        self.total = max(0, int(total))
        self.unit = unit
        self.stream = stream if stream is not None else sys.stderr
        self.width = width
        self.label = label
        self.done = 0
        self._start = time.monotonic()
        self._tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._last_decile = -1
        self.min_interval = min_interval
        self._drawn = -math.inf  # monotonic time of the last redraw on a terminal
        self._render()

    def line(self) -> str:
        """The current bar as text, e.g. ``evaluate [#####-----] 5/10 configurations ...``."""
        frac = self.done / self.total if self.total else 1.0
        filled = int(round(frac * self.width))
        elapsed = time.monotonic() - self._start
        eta = elapsed * (self.total - self.done) / self.done if self.done else None
        tail = f", ~{_clock(eta)} left" if eta is not None and self.done < self.total else ""
        return (f"{self.label} [{'#' * filled}{'-' * (self.width - filled)}] "
                f"{self.done}/{self.total} {self.unit}, {_clock(elapsed)} elapsed{tail}")

    def _render(self, force: bool = False) -> None:
        if self._tty:
            now = time.monotonic()
            if not force and self.done < self.total and now - self._drawn < self.min_interval:
                return
            self._drawn = now
            self.stream.write("\r" + self.line())
            self.stream.flush()
            return
        decile = int(10 * self.done / self.total) if self.total else 10
        if decile != self._last_decile:
            self._last_decile = decile
            self.stream.write(self.line() + "\n")
            self.stream.flush()

    def update(self, count: int = 1) -> None:
        self.done = min(self.total, self.done + count)
        self._render()

    def close(self) -> None:
        if self._tty:
            self._render(force=True)
            self.stream.write("\n")
            self.stream.flush()
