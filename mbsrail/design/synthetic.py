"""Cheap analytic evaluators with known answers, plugged in through the same :class:`Evaluator`
interface as the vehicle model (``evaluator: synthetic.<name>`` in a design file): they test
the machinery (optimiser, journal, resume, Dask) and measure its overhead.
"""
from __future__ import annotations

import math
import time
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from mbsrail.design.evaluate import Evaluator


class Quadratic:
    """f = (x - 3)^2 + (y - 2)^2 subject to g = x + y <= 4 (and y >= 0.5 via a second quantity).

    The unconstrained minimum (3, 2) violates g; the constrained one is the projection of (3, 2)
    onto x + y = 4: (2.5, 1.5), f = 0.5 (Lagrange: grad f = lambda grad g)."""

    quantities: tuple[str, ...] = ("f", "g", "y")
    optimum = {"x": 2.5, "y": 1.5}

    def evaluate(self, values):
        x, y = values["x"], values["y"]
        return {"f": (x - 3.0) ** 2 + (y - 2.0) ** 2, "g": x + y, "y": y}


class Ishigami:
    """f = sin x1 + a sin^2 x2 + b x3^4 sin x1 (a = 7, b = 0.1) on [-pi, pi]^3 (Ishigami & Homma 1990)."""

    quantities: tuple[str, ...] = ("f",)
    a, b = 7.0, 0.1

    def evaluate(self, values):
        x1, x2, x3 = values["x1"], values["x2"], values["x3"]
        return {"f": math.sin(x1) + self.a * math.sin(x2) ** 2 + self.b * x3 ** 4 * math.sin(x1)}


class TradeOff:
    """Two conflicting objectives (Schaffer-like): f1 = x^2 + y^2, f2 = (x - 2)^2 + y^2; with a
    design that fails (x > 1.9: reported as data) and one that raises (x < -1)."""

    quantities: tuple[str, ...] = ("f1", "f2")

    def evaluate(self, values):
        x, y = values["x"], values["y"]
        if x > 1.9:
            return {"status": "failed", "reason": "synthetic failure for x > 1.9"}
        if x < -1.0:
            raise RuntimeError("synthetic exception for x < -1")
        return {"f1": x * x + y * y, "f2": (x - 2.0) ** 2 + y * y}


class Sleepy(Quadratic):
    """:class:`Quadratic` taking 20 ms per evaluation (a stand-in for a real model, for the
    interrupt test and the parallel speed-up)."""

    def evaluate(self, values):
        time.sleep(0.02)
        return super().evaluate(values)


SYNTHETIC: dict[str, type[Evaluator]] = {"quadratic": Quadratic, "ishigami": Ishigami, "tradeoff": TradeOff, "sleepy": Sleepy}
