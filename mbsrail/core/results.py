"""What an engine returns: the :class:`RunResult` (time, named channels, status) and :class:`Status`.

Channel names live in :mod:`mbsrail.core.channels`, the statistics in :mod:`mbsrail.analyses.metrics`."""
from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np


class Status(StrEnum):
    """How a run ended. ``failed`` covers diverged and derailed (the simulation itself failed)."""

    OK = "ok"
    DIVERGED = "diverged"
    DERAILED = "derailed"
    INTERRUPTED = "interrupted"
    FAILED = "failed"


@dataclass
class RunResult:
    t: np.ndarray
    channels: dict[str, np.ndarray]
    status: Status = Status.OK
    message: str = ""
    wall_time_s: float = 0.0
    engine: str = "reference"
    info: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.status == "ok"
