"""The learner's step cycle against the driver's watchdog, checked once at the learner's start.

The driver (or the twin) stops a relative move that runs ``watchdog_timeout_s`` without a new command
(``uarm.supervisor``). The learner's gap between two moves is its control period, late by up to
``late_step_margin``, plus on two hosts the link's round trip (the move goes out, its result comes back). A gap
that does not fit well inside the watchdog's bound (``FIT`` of it) stops the arm between steps: the learner
warns at start, in one line that says what to change. A warning rather than a refusal: the watchdog's stop is
the safe outcome (the arm stops, the step is reported as stopped short), and a deliberately slow cycle with short
moves never meets it.
"""

from __future__ import annotations

FIT = 0.8
"""The learner's longest planned gap between moves may use this fraction of the watchdog's bound."""


def check_step_deadline(watchdog_timeout_s: float, step_period_s: float, late_step_margin: float,
                        round_trip_s: float = 0.0) -> str | None:
    """A warning line when the step cycle does not fit well inside the watchdog bound, else None."""
    gap = step_period_s * (1.0 + late_step_margin) + round_trip_s
    if gap <= FIT * watchdog_timeout_s:
        return None
    link = f" + the link's round trip {round_trip_s * 1000:.0f} ms" if round_trip_s > 0 else ""
    largest = max((FIT * watchdog_timeout_s - round_trip_s) / (1.0 + late_step_margin), 0.0)
    return (f"the learner's step cycle does not fit the driver's watchdog: step_period_s {step_period_s:g} s late by "
            f"up to late_step_margin {late_step_margin:g}{link} = {gap:.3f} s between moves, over "
            f"{FIT:g} x the watchdog_timeout_s {watchdog_timeout_s:g} s, so the arm may be stopped between steps: "
            f"set learner.step_period_s to at most {largest:.3f} s, or the driver's (twin's) watchdog_timeout_s "
            f"to at least {gap / FIT:.3f} s")
