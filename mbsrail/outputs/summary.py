"""The typed summary of a run: what ``summary.json`` holds (:meth:`Summary.to_dict`)."""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass, field, fields
from typing import Any

from mbsrail.core.results import Status


@dataclass(frozen=True)
class Summary:
    """What a run reports (``summary.json`` is :meth:`to_dict`). Statistics are over the
    samples after ``simulation.transient``; None where the run ended before it."""

    status: Status
    message: str
    scene_name: str
    scene_hash: str
    seed: int
    mbsrail_version: str
    engine: str
    speed_kmh: float
    duration_s: float
    simulated_s: float
    wall_time_s: float
    real_time_factor: float | None
    statistics_window_s: list
    rms_lateral_acceleration: dict[str, float | None]
    critical_point: str | None
    derived: dict[str, Any]
    warnings: list[str]
    engine_info: dict[str, Any]
    comfort: dict[str, Any] | None = None
    max_abs_lateral_acceleration: dict[str, float] | None = None
    max_abs_y_rel: dict[str, float] | None = None
    max_abs_Y_Q: float | None = None
    max_flange_force_N: float | None = None
    max_abs_guidance_force_N: float | None = None
    min_wheel_load_N: float | None = None
    checks: dict[str, Any] | None = None
    extra: dict[str, Any] = field(default_factory=dict)  # analysis-specific additions (e.g. stability)

    def __post_init__(self) -> None:
        object.__setattr__(self, "status", Status(self.status))

    def to_dict(self) -> dict[str, Any]:
        """The JSON-ready mapping of ``summary.json`` (absent optional entries left out)."""
        out: dict[str, Any] = {}
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name == "extra":
                out.update(v)
            elif v is not None or f.name in ("real_time_factor", "critical_point"):
                out[f.name] = str(v) if isinstance(v, Status) else v
        return out

    # read access by key, for code that treats the summary as the JSON it becomes
    def __getitem__(self, key: str) -> Any:
        return self.to_dict()[key]

    def get(self, key: str, default: Any = None) -> Any:
        return self.to_dict().get(key, default)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Summary:
        names = {f.name for f in fields(cls)} - {"extra"}
        known = {k: v for k, v in d.items() if k in names}
        known["status"] = Status(known.get("status", "ok"))
        extra = {k: v for k, v in d.items() if k not in names and k != "files"}
        return cls(**known, extra=extra)

    def replace(self, **changes: Any) -> Summary:
        d = asdict(self)
        d.update(changes)
        return Summary(**d)
