"""A run's progress as a person reads it.

On a terminal (stderr is a TTY) one line, redrawn at most twice a second:

    pour    1200/4000 particles  30 % | 12 s, ETA 28 s | 3.41 M particle-steps/s

Otherwise (a log file, a pipe, a batch job) the same text as a plain line every ``LINE_EVERY`` seconds
and at each change of phase, so that a log shows the run is alive and how far it got.  ``--quiet``
turns both off.

A run goes through phases (the pile: ``pour`` counted in particles inserted, then ``settle`` counted in
simulated seconds up to ``settle.max_time``); each phase has its own total.  The ETA is the phase's
remaining amount at the rate measured since the phase (or this process) began; where the total is an
upper bound (the settle phase may end early) it is printed as ``ETA <= ...``.
"""

from __future__ import annotations

import math
import sys
import time

LINE_EVERY = 10.0  # seconds between plain progress lines (no terminal)
REDRAW_EVERY = 0.5  # seconds between redraws of the terminal line


def duration(s, digits: int = 3) -> str:
    """A duration as people write it: below a minute to ``digits`` significant digits (1.44 s, 0.0125 s),
    then minutes and seconds (2 min 05 s), then hours and minutes (1 h 07 min); '?' for none, nan or inf."""
    if not isinstance(s, (int, float)) or isinstance(s, bool) or s != s or abs(s) == float("inf"):
        return "?"
    s = max(0.0, float(s))
    short = f"{s:.{digits}g}"
    if float(short) < 60:
        return f"{short} s"
    whole = int(round(s))
    if whole < 3600:
        return f"{whole // 60} min {whole % 60:02d} s"
    return f"{whole // 3600} h {whole % 3600 // 60:02d} min"


def _duration(s: float) -> str:
    """An ETA or elapsed time: whole seconds below a minute."""
    return duration(round(s) if isinstance(s, (int, float)) and math.isfinite(s) else s)


def _amount(v: float, unit: str) -> str:
    return f"{v:.0f}" if unit in ("particles", "steps") else f"{v:.3g}"


class Progress:
    """``Progress(enabled)``; ``phase(name, total, unit, done, bound)`` starts a phase; ``update(done,
    rate_text)`` reports where it is; ``close()`` ends the line.  ``stream``/``tty`` default to stderr and
    whether it is a terminal."""

    def __init__(self, enabled: bool = True, stream=None, tty: bool | None = None, line_every: float = LINE_EVERY):
        self.enabled = enabled
        self.stream = stream or sys.stderr
        self.tty = self.stream.isatty() if tty is None else tty
        self.line_every = line_every
        self.t_start = time.perf_counter()
        self.name, self.total, self.unit, self.bound = "", None, "", False
        self._done0 = 0.0
        self._t0 = self.t_start
        self._last_draw = -1e9
        self._width = 0
        self.lines = 0  # plain lines printed (tests)

    def phase(self, name: str, total: float | None, unit: str, done: float = 0.0, bound: bool = False):
        self.name, self.total, self.unit, self.bound = name, total, unit, bound
        self._done0, self._t0 = done, time.perf_counter()
        self._last_draw = -1e9  # a new phase is shown at once

    def text(self, done: float, rate_text: str = "") -> str:
        now = time.perf_counter()
        head = f"{self.name:7s} {_amount(done, self.unit)}"
        if self.total:
            frac = min(1.0, done / self.total)
            head += f"/{_amount(self.total, self.unit)} {self.unit} {100 * frac:3.0f} %"
            rate = (done - self._done0) / max(now - self._t0, 1e-9)
            eta = (self.total - done) / rate if rate > 0 else float("nan")
            when = f"ETA {'<= ' if self.bound else ''}{_duration(eta)}"
        else:
            head += f" {self.unit}"
            when = ""
        parts = [head, f"{_duration(now - self.t_start)}" + (f", {when}" if when else "")]
        if rate_text:
            parts.append(rate_text)
        return " | ".join(parts)

    def update(self, done: float, rate_text: str = ""):
        if not self.enabled:
            return
        now = time.perf_counter()
        every = REDRAW_EVERY if self.tty else self.line_every
        if now - self._last_draw < every:
            return
        self._last_draw = now
        line = self.text(done, rate_text)
        if self.tty:
            pad = max(0, self._width - len(line))
            self.stream.write("\r" + line + " " * pad)
            self._width = len(line)
        else:
            self.stream.write("rollsim: " + line + "\n")
            self.lines += 1
        self.stream.flush()

    def close(self):
        if self.enabled and self.tty and self._width:
            self.stream.write("\r" + " " * self._width + "\r")
            self.stream.flush()
        self._width = 0
