"""Study files (``scenes/studies/*.yaml``): a strict schema, validated like scenes, and its
expansion into (point, realisation) tasks.

A study names a base scene, fixed overrides (``set``), one or more swept keys (a list of
values, a linear range by ``num`` or ``step``, or a logarithmic range; several keys form a grid,
or are zipped), the track realisations (``seeds``), the engine, an optional per-point integrator
step rule and what to report. Every error is a :class:`StudyError` naming the file and key.
"""
from __future__ import annotations

import hashlib
import itertools
import json
import math
import re
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal, cast

from pydantic import BaseModel, Field, ValidationError, field_validator, model_validator

from mbsrail.core.channels import FLOOR_POINTS
from mbsrail.errors import InputError
from mbsrail.scene.schema import (
    Int,
    Pos,
    Real,
    Scene,
    SceneError,
    Strict,
    accepted_keys,
    apply_overrides,
    cap_lines,
    is_pydantic_tag,
    parse_override,
    read_yaml,
    scene_dict,
    scene_from_dict,
    scene_hash,
)
from mbsrail.scene.yamlio import clip, clip_repr

SEED_KEY = "track.irregularity.seed"


class StudyError(InputError):
    """Invalid study input (an input error: exit code 2). The message names the file and the key."""




class Range(Strict):
    """``{start, stop, num}`` (linear or log, both ends included) or ``{start, stop, step}`` (linear)."""

    start: Real
    stop: Real
    num: Annotated[Int, Field(ge=2, le=100000)] | None = None
    step: Pos | None = None
    scale: Literal["linear", "log"] = "linear"

    @model_validator(mode="after")
    def _check(self) -> Range:
        if (self.num is None) == (self.step is None):
            raise ValueError("give exactly one of 'num' (number of values) or 'step' (linear spacing)")
        if self.scale == "log":
            if self.step is not None:
                raise ValueError("a logarithmic range takes 'num', not 'step'")
            if self.start <= 0 or self.stop <= 0:
                raise ValueError(f"a logarithmic range needs start and stop > 0 (got {self.start}, {self.stop})")
        if self.stop <= self.start:
            raise ValueError(f"stop ({self.stop}) must be above start ({self.start})")
        return self

    def values(self) -> list[float]:
        if self.step is not None:
            n = int(math.floor((self.stop - self.start) / self.step * (1 + 1e-12) + 1e-9)) + 1
            return [_tidy(self.start + i * self.step) for i in range(n)]
        assert self.num is not None  # _check: exactly one of num, step
        if self.scale == "log":
            a, b = math.log10(self.start), math.log10(self.stop)
            return [_tidy(10 ** (a + (b - a) * i / (self.num - 1))) for i in range(self.num)]
        return [_tidy(self.start + (self.stop - self.start) * i / (self.num - 1)) for i in range(self.num)]


def _tidy(x: float) -> float:
    """Round away float noise (20 + 3*20 = 80.00000000000001) to 12 significant digits."""
    return float(f"{x:.12g}")


SweepValues = Annotated[list[Any], Field(min_length=1)]


class StepRule(Strict):
    """Per-point RK4 step: the largest h = (1/output_rate)/n with h <= ``max`` and
    h <= ``safety`` x the RK4 stability limit of the point's linearised model."""

    auto: Literal[True] = True
    max: Pos = Field(0.0025, description="accuracy cap [s]")
    safety: Annotated[Pos, Field(le=1)] = Field(0.8, description="fraction of the RK4 stability limit")


class Report(Strict):
    points: list[Literal["centre", "front", "rear"]] = Field(
        default_factory=lambda: cast('list[Literal["centre", "front", "rear"]]', list(FLOOR_POINTS)), min_length=1)
    confidence: Annotated[Real, Field(gt=0.5, lt=1)] = 0.95
    minimum: bool = Field(True, description="locate the RMS minimum along each swept key")
    figure: bool = True
    csv: bool = True
    blocks: Annotated[Int, Field(ge=2, le=50)] = Field(
        4, description="time blocks of one run for the within-run CI (used when a point has one realisation)"
    )
    x_scale: Literal["auto", "linear", "log"] = Field("auto", description="auto: log for log ranges")
    bootstrap: Annotated[Int, Field(ge=100, le=100000)] = Field(2000, description="resamples for minimum CIs")
    stability: list[Literal["critical_speed", "min_damping"]] = Field(
        default_factory=list, description="per point also the linear critical speed [km/h] and the least damping "
        "ratio at the study's speed (mbsrail.stability.locus.point_stability); the figure then shows comfort and "
        "critical speed together")


class Study(Strict):
    schema_version: Literal[1] = 1
    name: Annotated[str, Field(pattern=r"^[A-Za-z0-9_.-]+$")]
    description: str = ""
    base: str = Field(description="base scene file, relative to the study file")
    set: dict[str, Any] = Field(default_factory=dict, description="fixed overrides, e.g. simulation.duration: 25")
    sweep: Annotated[dict[str, SweepValues | Range], Field(min_length=1)]
    combine: Literal["grid", "zip"] = "grid"
    seeds: Annotated[Int, Field(ge=1, le=100000)] | Annotated[list[Annotated[Int, Field(ge=0)]], Field(min_length=1)] = 1
    seed_start: Annotated[Int, Field(ge=0)] | None = Field(None, description="first seed; default the base scene's")
    engine: Literal["reference", "exudyn", "frequency"] = Field(
        "reference", description="studies default to the fast reference engine, whatever the base scene names")
    step: Pos | StepRule | None = None
    batch: Annotated[Int, Field(ge=1, le=10000)] | Literal["auto"] = "auto"
    report: Report = Field(default_factory=Report)

    @field_validator("seeds")
    @classmethod
    def _unique(cls, v):
        if isinstance(v, list) and len(set(v)) != len(v):
            raise ValueError("seeds must be distinct")
        return v


# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Task:
    task_id: str
    point: int
    seed: int
    values: dict[str, Any]
    scene: dict[str, Any] | None  # validated, fully resolved scene; None if the point is invalid
    input_hash: str
    error: str = ""  # non-empty: this point's overrides are invalid


@dataclass
class LoadedStudy:
    study: Study
    path: Path
    base_scene: Scene
    keys: list[str]
    scales: dict[str, str]  # key -> linear | log (for figures and minima)
    points: list[dict[str, Any]]
    seeds: list[int]
    tasks: list[Task] = field(default_factory=list)

    @property
    def name(self) -> str:
        return self.study.name

    def spec_hash(self) -> str:
        blob = json.dumps([(t.task_id, t.input_hash) for t in self.tasks]).encode()
        return hashlib.sha256(blob).hexdigest()


_BRANCH_MODELS = {m.__name__: m for m in (Range, StepRule, Report)}


def _is_branch(part: Any) -> bool:
    """A pydantic location part that names a union alternative or validator ('constrained-int',
    'list[...]', 'function-after[_check(), Range]', 'StepRule'), not a key the user wrote."""
    return is_pydantic_tag(part) or (isinstance(part, str) and part in _BRANCH_MODELS)


def _keys_here(loc: tuple) -> list[str] | None:
    """The keys accepted where ``loc`` points: inside the last union alternative that is a model
    (a sweep range, the step rule), else from the top of the study."""
    for i in range(len(loc) - 1, -1, -1):
        model = _BRANCH_MODELS.get(re.findall(r"\w+", str(loc[i]))[-1]) if _is_branch(loc[i]) else None
        if model is not None:
            return accepted_keys(model, tuple(x for x in loc[i + 1:] if not _is_branch(x)))
    return accepted_keys(Study, tuple(x for x in loc if not _is_branch(x)))


def _words(s: dict, defs: dict, plural: bool = False) -> str:
    """A JSON-schema node in words: 'a whole number from 1 to 100000', 'a list of numbers > 0'."""
    if "anyOf" in s:
        return " or ".join(_words(a, defs, plural) for a in s["anyOf"] if a.get("type") != "null")
    if "$ref" in s:
        return f"a mapping {{{', '.join(defs[s['$ref'].rpartition('/')[2]]['properties'])}}}"
    if "const" in s:
        return repr(s["const"])
    if s.get("type") == "array":
        return "a list of " + (_words(s["items"], defs, plural=True) if s.get("items") else "values")
    noun = {"integer": "whole number", "number": "number"}.get(s.get("type", ""), "value") + "s" * plural
    lo, hi = s.get("minimum", s.get("ge")), s.get("maximum", s.get("le"))  # ge/le: bounds after a validator
    if lo is not None and hi is not None:
        bounds = [f"from {lo:g} to {hi:g}"]
    else:
        ops = {"minimum": ">=", "ge": ">=", "exclusiveMinimum": ">", "gt": ">", "maximum": "<=", "le": "<=",
               "exclusiveMaximum": "<", "lt": "<"}
        bounds = [f"{op} {s[k]:g}" for k, op in ops.items() if k in s]
    return " ".join([noun if plural else f"a {noun}", " and ".join(bounds)]).strip()


def _expected(field_loc: tuple) -> str:
    """What the study field at ``field_loc`` accepts, in words, from the study's JSON schema."""
    schema = Study.model_json_schema()
    defs, node = schema.get("$defs", {}), schema
    for part in field_loc:
        node = defs.get(node.get("$ref", "").rpartition("/")[2], node)
        node = (node.get("items") if isinstance(part, int) else
                node.get("properties", {}).get(part) or node.get("additionalProperties")) or {}
    return _words(node, defs)


def _format(err: ValidationError, source: str) -> str:
    """One line per wrong key, named as the user wrote it (pydantic's union tags dropped). A value
    that fits none of a union's alternatives gives one line listing them ('seeds: a whole number
    from 1 to 100000 or a list of whole numbers >= 0 (got 0)'); a value that fits one alternative's
    shape (a mapping for a range, a list of seeds) gives that alternative's own errors."""
    entries: list[tuple[tuple | None, str]] = []  # (union field, line); None: an error of its own
    specific: set[tuple] = set()
    for e in err.errors():
        loc = e["loc"]
        n = next((i for i, x in enumerate(loc) if _is_branch(x)), len(loc))
        key = ".".join(str(x) for x in loc if not _is_branch(x)) or "(top level)"
        got = e.get("input")
        got_s = "" if isinstance(got, (dict, list)) else f" (got {clip_repr(got)})"
        if n == len(loc) - 1 and e["type"] != "value_error":  # an alternative that does not fit at all
            entries.append((loc[:n], f"{source}: {key}: {_expected(loc[:n])}{got_s}"))
            continue
        specific.add(loc[:n])
        if e["type"] == "extra_forbidden":
            acc = _keys_here(loc)
            hint = f"; accepted here: {', '.join(acc)}" if acc else ""
            entries.append((None, f"{source}: unknown key '{key}'{hint}"))
        elif e["type"] == "value_error":
            entries.append((None, f"{source}: {key}: {e['msg'].removeprefix('Value error, ')}"))
        else:
            entries.append((None, f"{source}: {key}: {e['msg']}{got_s}"))
    return cap_lines(list(dict.fromkeys(line for f, line in entries if f is None or f not in specific)))


def _list_item(ann: Any) -> Any:
    """The item type if ``ann`` is a list (also inside Optional or Annotated), else None."""
    for a in (ann, *typing.get_args(ann)):
        base = typing.get_args(a)[0] if typing.get_origin(a) is typing.Annotated else a
        if typing.get_origin(base) is list:
            return typing.get_args(base)[0]
    return None


def _descend(cls: Any, part: str) -> Any:
    """The type under ``part`` of a list type ``cls`` (``part`` an index), else None."""
    item = _list_item(cls)
    if item is None or not part.isdigit():
        return None
    return item


def _check_key(key: str, source: str, what: str = "sweep key") -> None:
    """The dotted key must name a scene field (``vehicle.k_yc``), else exit 2 before running.
    ``what`` names where the key was written ('sweep key', or 'set key' for set / --set set.KEY)."""
    key_s = clip(key)
    cls: Any = Scene
    parts = key.split(".")
    for i, part in enumerate(parts):
        fields = getattr(cls, "model_fields", None)
        if fields is None:
            if getattr(cls, "__origin__", None) is dict or cls is dict:  # free-form mapping (simulation.initial)
                return
            item = _descend(cls, part)  # a list entry by its index: track.route.sections.2.radius
            if item is not None:
                cls = item
                continue
            if _list_item(cls) is not None:
                raise StudyError(f"{source}: {what} '{key_s}': '{clip('.'.join(parts[:i]))}' is a list; name an "
                                 f"entry by its index from 0, e.g. '{clip('.'.join(parts[:i]))}.0'")
            raise StudyError(f"{source}: {what} '{key_s}': '{clip('.'.join(parts[:i]))}' is a value, not a section")
        if part not in fields:
            where = ".".join(parts[:i]) or "the top level"
            raise StudyError(f"{source}: {what} '{key_s}': unknown key '{clip(part)}' in {clip(where)}; "
                             f"accepted: {', '.join(sorted(fields))}")
        ann = fields[part].annotation
        sub = next((a for a in getattr(ann, "__args__", (ann,)) if isinstance(a, type) and issubclass(a, BaseModel)), None)
        cls = sub if sub is not None else ann
    if getattr(cls, "model_fields", None) is not None:
        verb = "sweep" if what == "sweep key" else "set"
        raise StudyError(f"{source}: {what} '{key_s}' is a section; {verb} one of its values, "
                         f"e.g. '{key_s}.{next(iter(cls.model_fields))}'")


def _field_type(key: str) -> Any:
    """The annotation of the scene field a (valid, see :func:`_check_key`) dotted key names; the
    value type for a key inside a free-form mapping (``simulation.initial.wheelset1/y``)."""
    cls: Any = Scene
    ann: Any = None
    for part in key.split("."):
        fields = getattr(cls, "model_fields", None)
        if fields is None:
            item = _descend(cls, part)
            if item is not None:
                cls = ann = item
                continue
            args = typing.get_args(cls)
            return args[1] if len(args) == 2 else None
        ann = fields[part].annotation
        sub = next((a for a in getattr(ann, "__args__", (ann,)) if isinstance(a, type) and issubclass(a, BaseModel)), None)
        cls = sub if sub is not None else ann
    return ann


def _alternatives(ann: Any) -> list[Any] | None:
    """The plain types / Literal values a field accepts (constraints such as gt=0 dropped: those
    are checked per point, and a point out of range is recorded as invalid). None: not checked."""
    origin = typing.get_origin(ann)
    if origin is Annotated:
        return _alternatives(typing.get_args(ann)[0])
    if origin in (typing.Union, types.UnionType):
        out: list[Any] = []
        for a in typing.get_args(ann):
            alt = _alternatives(a)
            if alt is None:
                return None
            out += alt
        return out
    if origin is Literal:
        return [("literal", v) for v in typing.get_args(ann)]
    if ann in (float, int, bool, str, type(None)):
        return [ann]
    return None


def _fits(v: Any, alt: Any) -> bool:
    if isinstance(alt, tuple):
        return v == alt[1] and type(v) is type(alt[1])
    if alt is float:
        return isinstance(v, (int, float)) and not isinstance(v, bool)
    if alt is int:
        return (isinstance(v, int) and not isinstance(v, bool)) or (isinstance(v, float) and v.is_integer())
    if alt is type(None):
        return v is None
    return isinstance(v, alt)


def _type_words(alts: list[Any]) -> str:
    names = {float: "a number", int: "a whole number", bool: "true or false", str: "a text", type(None): "null"}
    words = [names[a] for a in alts if not isinstance(a, tuple)]
    lits = [repr(a[1]) for a in alts if isinstance(a, tuple)]
    if lits:
        words.append(("one of " if len(lits) > 1 else "") + ", ".join(lits))
    return " or ".join(dict.fromkeys(words))


def _check_sweep_values(key: str, values: list[Any], source: str) -> None:
    """Every swept value must have the type of the swept key (issue 9: a string among numbers
    ran, then broke the results table). Out-of-range values of the right type are left to the
    point's validation, which records that point as invalid."""
    alts = _alternatives(_field_type(key))
    if alts is None:
        return
    for i, v in enumerate(values):
        if not any(_fits(v, a) for a in alts):
            shown = repr(v)
            shown = shown if len(shown) <= 60 else shown[:57] + "..."
            raise StudyError(f"{source}: sweep.{key}: value {i + 1} ({shown}) is not {_type_words(alts)}; "
                             f"every value of '{key}' must be {_type_words(alts)}")


def _fmt_value(v: Any) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)


def load_study(path: str | Path, overrides: list[str] | None = None, seeds: int | None = None) -> LoadedStudy:
    """Read, validate and expand a study file. ``overrides`` (``key=value``) change study keys,
    e.g. ``seeds=5`` or ``set.simulation.duration=10``; ``seeds`` replaces the number of seeds."""
    path = Path(path)
    source = str(path)
    try:
        data = read_yaml(path, "study file")
    except SceneError as exc:
        raise StudyError(str(exc)) from None
    if not isinstance(data, dict):
        raise StudyError(f"{source}: a study must be a YAML mapping")
    if overrides:
        data = _apply_study_overrides(data, overrides)
    if seeds is not None:
        data["seeds"] = seeds
    try:
        study = Study.model_validate(data)
    except ValidationError as err:
        raise StudyError(_format(err, source)) from None

    try:
        base_path = (path.resolve().parent / study.base).resolve()
        base_path.is_dir()
    except OSError as exc:  # e.g. a name too long for the file system
        raise StudyError(f"{source}: base: '{clip(study.base)}': {exc.strerror or exc}") from None
    if base_path.is_dir():
        raise StudyError(f"{source}: base: '{clip(study.base)}' is a directory, not a scene file")
    if not base_path.is_file():
        raise StudyError(f"{source}: base: scene file '{clip(study.base)}' not found (looked at {clip(str(base_path))})")
    try:
        base_raw = read_yaml(base_path)
    except SceneError as exc:
        raise StudyError(f"{source}: base: {exc}") from None
    if not isinstance(base_raw, dict):
        raise StudyError(f"{source}: base: scene file {base_path} must be a YAML mapping, "
                         f"got {type(base_raw).__name__}")
    fixed = dict(study.set)
    if study.engine is not None:
        fixed["simulation.engine"] = study.engine
    if isinstance(study.step, float):
        fixed["simulation.step"] = study.step
    for key in list(fixed) + list(study.sweep):
        if key.split(".")[0] in {"name", "schema_version"}:
            raise StudyError(f"{source}: '{key}' cannot be overridden by a study")
        _check_key(key, source, "sweep key" if key in study.sweep else "set key")
    if SEED_KEY in study.sweep or SEED_KEY in fixed:
        raise StudyError(f"{source}: the seed is not swept or set directly: use 'seeds' (number or list) "
                         f"and 'seed_start'")
    try:
        base = scene_from_dict(apply_overrides(base_raw, fixed), source=f"{source} (base {study.base} + set)",
                               base_dir=base_path.parent)
    except SceneError as exc:
        raise StudyError(str(exc)) from None

    keys = list(study.sweep)
    axes: list[list[Any]] = []
    scales: dict[str, str] = {}
    for k in keys:
        spec = study.sweep[k]
        if isinstance(spec, Range):
            axes.append(spec.values())
            scales[k] = spec.scale
        else:
            axes.append(list(spec))
        _check_sweep_values(k, axes[-1], source)
        if not isinstance(spec, Range):
            num = [v for v in spec if isinstance(v, (int, float)) and not isinstance(v, bool)]
            pos = len(num) == len(spec) and len(num) >= 3 and min(num) > 0
            scales[k] = "log" if pos and max(num) / min(num) >= 20 else "linear"
        if study.report.x_scale != "auto":
            scales[k] = study.report.x_scale
    if study.combine == "zip":
        n = {len(a) for a in axes}
        if len(n) != 1:
            raise StudyError(f"{source}: combine: zip needs equally long sweeps (got {[len(a) for a in axes]})")
        combos = list(zip(*axes))
    else:
        combos = list(itertools.product(*axes))
    if len(combos) * (study.seeds if isinstance(study.seeds, int) else len(study.seeds)) > 1_000_000:
        raise StudyError(f"{source}: more than a million runs; split the study")
    points = [dict(zip(keys, c)) for c in combos]
    if isinstance(study.seeds, list):
        seed_list = list(study.seeds)
    else:
        s0 = study.seed_start if study.seed_start is not None else base.track.irregularity.seed
        seed_list = list(range(s0, s0 + study.seeds))

    loaded = LoadedStudy(study=study, path=path, base_scene=base, keys=keys, scales=scales, points=points,
                         seeds=seed_list)
    base_dict = scene_dict(base)
    base_dict["name"] = study.name
    for i, values in enumerate(points):
        label = ", ".join(f"{k} = {_fmt_value(v)}" for k, v in values.items())
        point_source = f"{source}: point {i} ({label})"
        try:
            point_dict = apply_overrides(base_dict, dict(values))
            point_scene = scene_from_dict(point_dict, source=point_source)
            error = ""
        except SceneError as exc:
            point_scene, error = None, str(exc)
        for seed in seed_list:
            tid = f"p{i:05d}-s{seed}"
            if point_scene is None:
                h = hashlib.sha256(json.dumps([error, seed], default=str).encode()).hexdigest()
                loaded.tasks.append(Task(tid, i, seed, values, None, h, error))
                continue
            irr = point_scene.track.irregularity.model_copy(update={"seed": seed})
            sc = point_scene.model_copy(update={"track": point_scene.track.model_copy(update={"irregularity": irr})})
            loaded.tasks.append(Task(tid, i, seed, values, scene_dict(sc), scene_hash(sc)))
    return loaded


def _apply_study_overrides(data: dict, overrides: list[str]) -> dict:
    """``--set`` for study files: ``seeds=3``, ``set.simulation.duration=10`` (the part after
    ``set.`` is one scene key), ``report.figure=false``."""
    out = dict(data)
    for text in overrides:
        path, value = parse_override(text, StudyError, "seeds=3 or set.simulation.duration=10")
        key = ".".join(path)
        if key.startswith("set."):
            out["set"] = {**(out.get("set") or {}), key[4:]: value}
        elif key.startswith("report."):
            out["report"] = {**(out.get("report") or {}), key[7:]: value}
        else:
            out[key] = value
    return out
