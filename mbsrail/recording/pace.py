"""Pacing a stream of simulated samples to wall time, for a person watching the live view.

The simulation runs many times faster than real time; :class:`Pacer` holds each piece of a
chunk back until the wall clock has caught up with its simulated time divided by the pace
(``pace`` simulated seconds per wall second: 1 real time, 0.25 slow motion). It lives in the
live sink, not in the engine driver, so the engines and every other sink never see a clock: the
computed samples are the same with or without it, only the moment they are shown changes.
"""
from __future__ import annotations

import argparse
import bisect
import math
import time
from collections.abc import Callable, Iterator, Sequence

PACE_MIN, PACE_MAX = 1e-3, 1e3  # 1000x slow motion (1 s lasts 17 min) to 1000x real time
SLICE_WALL_S = 0.1  # a chunk is shown in pieces of this much wall time, so the view moves smoothly
POLL_S = 0.1  # an interruption ends a wait within this


def pace_value(text: str) -> float:
    """argparse type of ``--pace``: a finite number from PACE_MIN to PACE_MAX."""
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and PACE_MIN <= value <= PACE_MAX):
        raise argparse.ArgumentTypeError(
            f"invalid value {text!r}: give a positive finite number from {PACE_MIN:g} to {PACE_MAX:g} "
            "(simulated seconds per wall second: 1 real time, 0.25 slow motion)")
    return value


class Pacer:
    """Splits chunks of sample times into pieces, each returned once the wall clock has reached
    ``w0 + (t_last - t0) / pace`` (``t0``, ``w0``: the first sample and the wall time it came).
    Once ``should_stop()`` is true it no longer waits, so Ctrl-C is not held up by the pacing."""

    def __init__(self, pace: float, should_stop: Callable[[], bool] | None = None,
                 clock: Callable[[], float] = time.monotonic, sleep: Callable[[float], None] = time.sleep) -> None:
        if not (math.isfinite(pace) and pace > 0):
            raise ValueError(f"pace must be a positive finite number (got {pace})")
        self.pace = pace
        self.should_stop = should_stop or (lambda: False)
        self.clock, self.sleep = clock, sleep
        self.t0: float | None = None
        self.w0 = 0.0
        self.stopped = False

    def wait_until(self, t: float) -> None:
        """Return once the wall clock has reached simulated time ``t`` (or at once if stopped)."""
        if self.t0 is None:
            self.t0, self.w0 = t, self.clock()
        target = self.w0 + (t - self.t0) / self.pace
        while not self.stopped:
            if self.should_stop():
                self.stopped = True
                return
            left = target - self.clock()
            if left <= 0:
                return
            self.sleep(min(left, POLL_S))

    def pieces(self, t: Sequence[float]) -> Iterator[slice]:
        """Index slices of ``t`` (increasing times), each yielded when its last sample is due.
        (bisect, not numpy: the command line imports this module before it needs numpy.)"""
        if self.t0 is None and len(t):  # the stream's first sample is shown at once
            self.t0, self.w0 = float(t[0]), self.clock()
        step = SLICE_WALL_S * self.pace
        lo = 0
        while lo < len(t):
            hi = bisect.bisect_left(t, t[lo] + step, lo=lo + 1)
            self.wait_until(float(t[hi - 1]))
            yield slice(lo, hi)
            lo = hi
