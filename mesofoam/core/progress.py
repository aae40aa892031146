"""A small progress bar on stderr (no dependency): ``with Progress("lattice", total) as bar: bar.update(n)``.

On a terminal it redraws one line (``\\r``); elsewhere (CI logs, pipes) it prints a line at every 10 %
so logs stay short. ``Progress(..., enabled=False)`` prints nothing (tests, workers).
"""
from __future__ import annotations

import sys
import time


class Progress:
    def __init__(self, label: str, total: float, unit: str = "", stream=None, enabled: bool = True,
                 width: int = 28):
        self.label, self.total, self.unit, self.width = label, max(float(total), 1e-300), unit, width
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = enabled
        self.done = 0.0
        self.t0 = time.perf_counter()
        self._tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._last_decile = -1
        self._last_draw = 0.0

    def __enter__(self):
        self._draw(force=True)
        return self

    def __exit__(self, *exc):
        self._draw(force=True, end=True)

    def update(self, n: float = 1.0):
        self.done = min(self.total, self.done + n)
        self._draw()

    def set(self, value: float):
        self.done = min(self.total, float(value))
        self._draw()

    def _draw(self, force=False, end=False):
        if not self.enabled:
            return
        frac = self.done / self.total
        now = time.perf_counter()
        el = now - self.t0
        if self._tty:
            if not (force or now - self._last_draw > 0.2):
                return
            self._last_draw = now
            fill = int(round(frac * self.width))
            bar = "#" * fill + "-" * (self.width - fill)
            self.stream.write(f"\r{self.label:>10} [{bar}] {frac:6.1%} {_fmt(self.done)}/{_fmt(self.total)}"
                              f"{self.unit} {el:6.1f} s")
            if end:
                self.stream.write("\n")
        else:
            dec = int(frac * 10)
            if dec == self._last_decile and not end:
                return
            if end and dec == self._last_decile and dec == 10:
                return
            self._last_decile = dec
            self.stream.write(f"{self.label}: {frac:.0%} ({_fmt(self.done)}/{_fmt(self.total)}{self.unit}, "
                              f"{el:.1f} s)\n")
        self.stream.flush()


def _fmt(x: float) -> str:
    return f"{int(x)}" if x < 1e5 else f"{x:.3g}"
