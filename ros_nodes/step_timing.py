"""How long the robot's steps take: late steps warned about as they happen (at a bounded rate) and counted, and
the run's p50 / p95 step durations and median control period for its summary. Plain Python: no ROS here.

A step is late when its period (from the previous step's start in the same episode) exceeds ``step_period_s``
by ``margin`` (a fraction); without a control period (``step_period_s`` 0) when the step itself takes longer
than ``TIMEOUT_FRACTION`` of ``step_timeout_s`` (it came close to failing as a timeout).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np

TIMEOUT_FRACTION = 0.5


class StepTiming:
    def __init__(self, margin: float = 0.25, warn_every_s: float = 10.0,
                 warn: Callable[[str], None] | None = None, clock: Callable[[], float] = time.monotonic) -> None:
        if not margin >= 0:
            raise ValueError(f"late_step_margin must be >= 0, got {margin}")
        self.margin = margin
        self.warn_every_s = warn_every_s
        self.warn = warn or (lambda line: None)
        self.clock = clock
        self.durations: list[float] = []
        self.periods: list[float] = []
        self.late = 0
        self._last_start: float | None = None
        self._last_warning: float | None = None
        self._late_since_warning = 0

    def restart(self) -> None:
        """A reset, a pause or a released stop: the next step has no period."""
        self._last_start = None

    def record(self, start: float, end: float, step_period_s: float, step_timeout_s: float) -> bool:
        """One completed step (monotonic start and end); True if it was late."""
        duration = end - start
        period = None if self._last_start is None else start - self._last_start
        self._last_start = start
        self.durations.append(duration)
        if period is not None:
            self.periods.append(period)
        if step_period_s > 0:
            limit = step_period_s * (1.0 + self.margin)
            late = period is not None and period > limit
            what = f"period {period:.3f} s > {limit:.3f} s (step_period_s {step_period_s} + {self.margin:.0%})" \
                if late else ""
        else:
            limit = TIMEOUT_FRACTION * step_timeout_s
            late = duration > limit
            what = f"took {duration:.3f} s > {limit:.3f} s ({TIMEOUT_FRACTION:.0%} of step_timeout_s)" if late else ""
        if late:
            self.late += 1
            self._late_since_warning += 1
            now = self.clock()
            if self._last_warning is None or now - self._last_warning >= self.warn_every_s:
                count = self._late_since_warning
                self.warn(f"late step: {what}" + (f"; {count} late steps since the last warning" if count > 1 else "")
                          + f" ({self.late} in all)")
                self._last_warning, self._late_since_warning = now, 0
        return late

    def summary(self) -> dict[str, Any]:
        """late_steps, step_p50_s, step_p95_s, step_period_median_s (None before any step / period)."""
        d = np.asarray(self.durations)
        return {"late_steps": self.late,
                "step_p50_s": round(float(np.percentile(d, 50)), 4) if len(d) else None,
                "step_p95_s": round(float(np.percentile(d, 95)), 4) if len(d) else None,
                "step_period_median_s": round(float(np.median(self.periods)), 4) if self.periods else None}
