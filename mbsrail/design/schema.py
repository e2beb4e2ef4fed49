"""Design files (``scenes/designs/*.yaml``): a strict schema, validated like studies.

A design names a base scene (plus fixed ``set`` overrides), design variables with bounds and a
scale, objectives, constraints, the evaluation engine, the optimiser's settings and seed and the
mode (``optimise``, ``pareto``, ``sensitivity``). Every error is a :class:`DesignError` (a
:class:`~mbsrail.scene.schema.SceneError`, exit 2) naming the file and key.
"""
from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal

import yaml
from pydantic import Field, ValidationError, model_validator

from mbsrail.design.evaluate import make_evaluator, quantities_of
from mbsrail.design.synthetic import SYNTHETIC
from mbsrail.engines import ENGINES as _E
from mbsrail.errors import InputError
from mbsrail.scene.schema import (
    MAX_CANT,
    MIN_RADIUS,
    SceneError,
    Simulation,
    Strict,  # the scenes' strict base: extra keys forbidden, frozen
    accepted_keys,
    apply_overrides,
    is_pydantic_tag,
    read_yaml,
    scene_dict,
    scene_from_dict,
)
from mbsrail.studies.schema import StudyError, _check_key

ENGINES = ("frequency", "reference", "exudyn")


class DesignError(InputError):
    """Invalid design input (an input error: exit code 2). The message names the file and the key."""


class Variable(Strict):
    low: float
    high: float
    scale: Literal["lin", "log"] = "lin"

    @model_validator(mode="after")
    def _check(self) -> Variable:
        if not (math.isfinite(self.low) and math.isfinite(self.high)):
            raise ValueError("low and high must be finite numbers")
        if self.high <= self.low:
            raise ValueError(f"bounds reversed or empty: high ({self.high:g}) must be above low ({self.low:g})")
        if self.scale == "log" and self.low <= 0:
            raise ValueError(f"a log scale needs low > 0 (got low = {self.low:g})")
        return self

    def to_value(self, u: float) -> float:
        """Physical value of the unit-cube coordinate u in [0, 1]."""
        if self.scale == "log":
            a, b = math.log(self.low), math.log(self.high)
            return float(min(max(math.exp(a + (b - a) * u), self.low), self.high))
        return float(self.low + (self.high - self.low) * u)

    def to_unit(self, x: float) -> float:
        if self.scale == "log":
            return (math.log(x) - math.log(self.low)) / (math.log(self.high) - math.log(self.low))
        return (x - self.low) / (self.high - self.low)


class Objective(Strict):
    """One quantity (``quantity``) or a weighted sum (``weights``: quantity -> weight)."""

    name: Annotated[str, Field(pattern=r"^[A-Za-z0-9_.-]+$")] | None = None
    quantity: str | None = None
    weights: dict[str, float] | None = None
    sense: Literal["min", "max"] = "min"

    @model_validator(mode="after")
    def _check(self) -> Objective:
        if (self.quantity is None) == (self.weights is None):
            raise ValueError("give exactly one of 'quantity' (one quantity) or 'weights' (a weighted sum)")
        if self.weights is not None and not self.weights:
            raise ValueError("weights: give at least one quantity")
        return self

    @property
    def label(self) -> str:
        if self.name:
            return self.name
        if self.quantity is not None:
            return self.quantity
        assert self.weights is not None  # the validator: exactly one of quantity, weights
        return "+".join(f"{w:g}*{q}" for q, w in self.weights.items())

    def terms(self) -> dict[str, float]:
        if self.quantity is not None:
            return {self.quantity: 1.0}
        assert self.weights is not None  # the validator: exactly one of quantity, weights
        return dict(self.weights)


class Limit(Strict):
    """A constraint on one quantity: ``min`` <= quantity and/or quantity <= ``max``."""

    quantity: str
    min: float | None = None
    max: float | None = None

    @model_validator(mode="after")
    def _check(self) -> Limit:
        if self.min is None and self.max is None:
            raise ValueError("give 'min' and/or 'max'")
        return self


class Stability(Strict):
    margin: Annotated[float, Field(gt=0)] | None = Field(
        1.1, description="linear critical speed >= margin x service speed; null: no constraint")
    min_damping: Annotated[float, Field(ge=0, lt=1)] | None = Field(
        0.05, description="least damping ratio at the service speed; null: no constraint")
    speed_kmh: Annotated[float, Field(gt=0, le=600)] | None = Field(None, description="service speed; null: the base scene's")
    v_min_kmh: Annotated[float, Field(gt=0)] = Field(20.0, description="lowest speed of the critical-speed search")
    v_max_kmh: Annotated[float, Field(gt=0, le=600)] = Field(600.0, description="highest speed searched; above: 'above v_max'")
    scan_kmh: Annotated[float, Field(gt=0)] = Field(40.0, description="bracketing step of the search")
    tol_kmh: Annotated[float, Field(gt=0)] = Field(0.5, description="tolerance of the critical speed (bisection)")


class Packaging(Strict):
    enabled: bool = True
    a_q: Annotated[float, Field(gt=0)] = Field(1.0, description="steady lateral acceleration [m/s2] (~150 mm cant deficiency)")
    clearance: Annotated[float, Field(gt=0)] = Field(0.060, description="lateral bump-stop clearance [m] (Table 1: 0.050)")


class SigmaY(Strict):
    enabled: bool = Field(True, description="Prud'homme: max sum Y <= 10 kN + 2 Q0/3 (when the run reports it)")


class Optimiser(Strict):
    algorithm: Literal["auto", "de", "ga", "nsga2"] = Field("auto", description="auto: de (optimise), nsga2 (pareto)")
    population: Annotated[int, Field(ge=4, le=10000)] = 24
    generations: Annotated[int, Field(ge=1, le=100000)] = 40
    seed: Annotated[int, Field(ge=0)] = 1


class Sensitivity(Strict):
    method: Literal["sobol", "morris", "both"] = "both"
    n: Annotated[int, Field(ge=8, le=1 << 20)] = Field(1024, description="Saltelli base sample N (a power of 2)")
    trajectories: Annotated[int, Field(ge=2, le=10000)] = Field(20, description="Morris trajectories")
    levels: Annotated[int, Field(ge=2, le=64)] = Field(4, description="Morris grid levels (even)")
    seed: Annotated[int, Field(ge=0)] = 1

    @model_validator(mode="after")
    def _check(self) -> Sensitivity:
        if self.n & (self.n - 1):
            raise ValueError(f"n must be a power of 2 for the Sobol' sequence (got {self.n})")
        if self.levels % 2:
            raise ValueError(f"levels must be even (got {self.levels})")
        return self


class Verify(Strict):
    enabled: bool = True
    engine: Literal["reference", "exudyn"] = "reference"
    realisations: Annotated[int, Field(ge=2, le=1000)] = 5
    front_points: Annotated[int, Field(ge=0, le=100)] = 5
    confidence: Annotated[float, Field(gt=0.5, lt=1)] = 0.95


class CurveCase(Strict):
    """A steady curving case (``mbsrail curving``'s quasi-static state) whose quantities a design
    can optimise or constrain as ``<name>.<quantity>``."""

    radius: Annotated[float, Field(ge=MIN_RADIUS, le=1e6)] = Field(description="curve radius [m]")
    cant: Annotated[float, Field(ge=0.0, le=MAX_CANT)] = Field(0.0, description="cant [m]")
    speed_kmh: Annotated[float, Field(gt=0.0, le=600.0)] = Field(description="speed [km/h]")
    direction: Literal["left", "right"] = "left"


class Design(Strict):
    schema_version: Literal[1] = 1
    name: Annotated[str, Field(pattern=r"^[A-Za-z0-9_.-]+$")]
    description: str = ""
    mode: Literal["optimise", "pareto", "sensitivity"]
    base: str | None = Field(None, description="base scene file, relative to the design file (scene evaluator)")
    evaluator: str = Field("scene", description="'scene' (the vehicle model) or 'synthetic.<name>' (machinery tests)")
    set: dict[str, Any] = Field(default_factory=dict, description="fixed scene overrides")
    engine: Literal["frequency", "reference", "exudyn"] = Field(
        "frequency", description="evaluation engine: 'frequency' (the stationary response, milliseconds) or a "
        "time-domain engine ('reference', 'exudyn': one realisation per design)")
    variables: Annotated[dict[str, Variable], Field(min_length=1)]
    objectives: Annotated[list[Objective], Field(min_length=1)]
    constraints: list[Limit] = Field(default_factory=list)
    stability: Stability = Field(default_factory=Stability)
    packaging: Packaging = Field(default_factory=Packaging)
    sigma_y: SigmaY = Field(default_factory=SigmaY)
    optimiser: Optimiser = Field(default_factory=Optimiser)
    sensitivity: Sensitivity = Field(default_factory=Sensitivity)
    verify: Verify = Field(default_factory=Verify)
    curves: dict[Annotated[str, Field(pattern=r"^[A-Za-z][A-Za-z0-9_]*$", max_length=40)], CurveCase] = Field(
        default_factory=dict, description="named steady curving cases; their quantities are '<name>.tgamma_max', "
        "'<name>.aoa_max', '<name>.yq_max', '<name>.sum_y_max', '<name>.flange_force_max'")
    batch: Annotated[int, Field(ge=1, le=100000)] | Literal["auto"] = Field("auto", description="evaluations per Dask task")


# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Constraint:
    """g(quantities) <= 0 feasible; ``scale`` normalises the violation."""

    name: str
    quantity: str
    kind: Literal["min", "max"]
    bound: float

    def violation(self, value: float | None) -> float:
        """Relative amount by which ``value`` misses the bound (<= 0: met); NaN when unknown."""
        if value is None or not math.isfinite(value):
            return math.nan
        s = max(abs(self.bound), 1e-12)
        return (self.bound - value) / s if self.kind == "min" else (value - self.bound) / s

    def describe(self) -> str:
        return f"{self.quantity} {'>=' if self.kind == 'min' else '<='} {self.bound:g}"


@dataclass
class LoadedDesign:
    design: Design
    path: Path
    engine: str  # the engine actually used (after the frequency fallback)
    engine_note: str
    base_scene: dict | None  # resolved base scene (with set), None for synthetic evaluators
    service_speed_kmh: float | None
    variables: dict[str, Variable]
    constraints: list[Constraint] = field(default_factory=list)
    reference_values: dict[str, float] | None = None  # the base scene's values of the variables

    @property
    def name(self) -> str:
        return self.design.name

    @property
    def keys(self) -> list[str]:
        return list(self.variables)

    def spec_hash(self) -> str:
        blob = json.dumps([self.design.model_dump(mode="json"), self.engine, self.base_scene], sort_keys=True,
                          default=str).encode()
        return hashlib.sha256(blob).hexdigest()

    def make_evaluator(self):
        return make_evaluator(self)


def frequency_available() -> bool:
    ann = Simulation.model_fields["engine"].annotation
    return "frequency" in _E and "frequency" in getattr(ann, "__args__", ())


def load_design(path: str | Path, overrides: list[str] | None = None) -> LoadedDesign:
    """Read and validate a design file; ``overrides`` (``key=value``) change design keys, e.g.
    ``optimiser.generations=5`` or ``engine=reference``."""
    path = Path(path)
    source = str(path)
    try:
        data = read_yaml(path)
    except SceneError as exc:
        raise DesignError(str(exc).replace("scene file", "design file")) from None
    if not isinstance(data, dict):
        raise DesignError(f"{source}: a design must be a YAML mapping")
    if overrides:
        data = _apply_overrides(data, overrides)
    try:
        design = Design.model_validate(data)
    except ValidationError as err:
        raise DesignError(_format(err, source)) from None


    try:
        known = quantities_of(design.evaluator, tuple(design.curves))
    except KeyError:

        raise DesignError(f"{source}: evaluator: unknown evaluator '{design.evaluator}'; accepted: scene, "
                          + ", ".join(f"synthetic.{k}" for k in SYNTHETIC)) from None
    for i, c in enumerate(design.constraints):
        if c.quantity not in known:
            raise DesignError(f"{source}: constraints[{i}].quantity: unknown quantity '{c.quantity}'; "
                              f"accepted: {', '.join(known)}")
    for i, o in enumerate(design.objectives):
        for q in o.terms():
            if q not in known:
                key = "quantity" if o.quantity is not None else f"weights.{q}"
                raise DesignError(f"{source}: objectives[{i}].{key}: unknown quantity '{q}'; accepted: {', '.join(known)}")
    n_obj = len(design.objectives)
    if design.mode == "optimise" and n_obj != 1:
        raise DesignError(f"{source}: objectives: mode 'optimise' takes one objective (use 'weights' for a weighted "
                          f"sum), got {n_obj}")
    if design.mode == "pareto" and n_obj < 2:
        raise DesignError(f"{source}: objectives: mode 'pareto' needs at least two objectives, got {n_obj}")

    constraints = [Constraint(f"constraints[{i}]", c.quantity, k, float(getattr(c, k)))
                   for i, c in enumerate(design.constraints) for k in ("min", "max") if getattr(c, k) is not None]
    engine, note = (design.engine if design.evaluator == "scene" else design.evaluator), ""
    base_scene = None
    speed = None
    ref_values = None
    if design.evaluator == "scene":
        if design.base is None:
            raise DesignError(f"{source}: base: the scene evaluator needs a base scene file")
        base_path = (path.resolve().parent / design.base).resolve()
        if not base_path.is_file():
            raise DesignError(f"{source}: base: scene file '{design.base}' not found (looked at {base_path})")
        try:
            base_raw = read_yaml(base_path)
        except SceneError as exc:
            raise DesignError(f"{source}: base: {exc}") from None
        for key in list(design.set) + list(design.variables):
            if key.split(".")[0] in {"name", "schema_version"}:
                raise DesignError(f"{source}: '{key}' cannot be set by a design")
            try:
                _check_key(key, source)
            except StudyError as exc:
                where = "variables" if key in design.variables else "set"
                raise DesignError(str(exc).replace("sweep key", f"{where} key")) from None
        if engine == "frequency" and not frequency_available():
            engine = "reference"
            note = ("the frequency-domain engine is not installed yet: evaluating with the reference engine "
                    "(time domain, one realisation per design; slower)")
        fixed = dict(design.set)
        fixed["simulation.engine"] = engine
        fixed.setdefault("output.mcap", False)
        fixed.setdefault("output.figure", False)
        try:
            sc = scene_from_dict(apply_overrides(base_raw, fixed), source=f"{source} (base {design.base} + set)",
                                 base_dir=base_path.parent)
        except SceneError as exc:
            raise DesignError(str(exc)) from None
        base_scene = scene_dict(sc)
        base_scene["name"] = design.name
        speed = design.stability.speed_kmh or sc.track.speed_kmh
        ref_values = {}
        for key in design.variables:
            node: Any = base_scene
            for part in key.split("."):
                node = node[part]
            if not isinstance(node, (int, float)) or isinstance(node, bool):
                raise DesignError(f"{source}: variables.{key}: not a numeric scene key (base value {node!r})")
            ref_values[key] = float(node)
        # each bound must give a valid scene (e.g. a stiffness below 0 is caught here, not mid-run)
        for key, var in design.variables.items():
            for end in (var.low, var.high):
                try:
                    scene_from_dict(apply_overrides(base_scene, {key: end}), source=f"{source}: variables.{key}")
                except SceneError as exc:
                    raise DesignError(str(exc)) from None
        if design.stability.margin is not None:
            constraints.append(Constraint("stability.margin", "critical_speed_kmh", "min",
                                          design.stability.margin * speed))
        if design.stability.min_damping is not None:
            constraints.append(Constraint("stability.min_damping", "min_damping_ratio", "min",
                                          design.stability.min_damping))
        if design.packaging.enabled:
            constraints.append(Constraint("packaging.clearance", "packaging_deflection_m", "max",
                                          design.packaging.clearance))
        if design.sigma_y.enabled:
            constraints.append(Constraint("sigma_y", "sigma_y_ratio", "max", 1.0))
    return LoadedDesign(design=design, path=path, engine=engine, engine_note=note, base_scene=base_scene,
                        service_speed_kmh=speed, variables=dict(design.variables), constraints=constraints,
                        reference_values=ref_values)


def _format(err: ValidationError, source: str) -> str:
    """One line per wrong key, as the user wrote it: 'FILE: variables.vehicle.k_yc: ...'."""
    lines = []
    for e in err.errors():
        loc = tuple(x for x in e["loc"] if not is_pydantic_tag(x))
        key = ".".join(str(x) for x in loc) or "(top level)"
        got = e.get("input")
        got_s = "" if isinstance(got, (dict, list)) else f" (got {got!r})"
        if e["type"] == "extra_forbidden":
            acc = accepted_keys(Design, loc)
            lines.append(f"{source}: unknown key '{key}'" + (f"; accepted here: {', '.join(acc)}" if acc else ""))
        elif e["type"] == "value_error":
            lines.append(f"{source}: {key}: {e['msg'].removeprefix('Value error, ')}")
        else:
            lines.append(f"{source}: {key}: {e['msg']}{got_s}")
    return "\n".join(dict.fromkeys(lines))


def _apply_overrides(data: dict, overrides: list[str]) -> dict:
    """``--set`` for design files: ``optimiser.generations=5``, ``set.simulation.duration=10``
    (after ``set.`` one scene key), ``engine=reference``."""

    out = json.loads(json.dumps(data, default=str))
    for text in overrides:
        if "=" not in text:
            raise DesignError(f"--set {text!r}: expected KEY=VALUE, e.g. optimiser.generations=5")
        key, _, raw = text.partition("=")
        try:
            value = yaml.safe_load(raw) if raw.strip() else None
        except yaml.YAMLError as exc:
            raise DesignError(f"--set {text!r}: value is not valid YAML ({exc})") from None
        key = key.strip()
        if key.startswith("set."):
            out["set"] = {**(out.get("set") or {}), key[4:]: value}
            continue
        node = out
        parts = key.split(".")
        for p in parts[:-1]:
            node = node.setdefault(p, {})
            if not isinstance(node, dict):
                raise DesignError(f"--set {text!r}: '{p}' is a value, not a section")
        node[parts[-1]] = value
    return out
