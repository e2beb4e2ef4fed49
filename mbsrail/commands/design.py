"""``mbsrail design FILE [--scheduler tcp://HOST:PORT] [--workers N] [--resume] [--out DIR]
[--set KEY=VALUE] [--serial] [--no-verify] [--quiet]``

Runs a design file (``scenes/designs/*.yaml``) in its mode - optimise, pareto or sensitivity -
with the evaluations on Dask (a LocalCluster, one single-threaded worker per core, or
``--scheduler``), writes ``logs/designs/<name>-<timestamp>/`` (or ``--out``): ``journal.jsonl``
(every evaluation, appended and fsynced as it finishes), ``journal.parquet`` / ``.csv``,
``best.yaml`` (the chosen design as a ready-to-run scene), the figures and ``summary.json``.

Exit codes: 0 done; 2 invalid input, or no feasible design in the whole box (the least-violating
design is reported); 3 failed (every evaluation failed, or the cluster could not be used);
130 interrupted (continue with ``--resume``: nothing journalled is evaluated again).
"""
from __future__ import annotations

import argparse
import contextlib
import json
import math
import re
import sys
import time
import warnings
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import yaml

from mbsrail.commands import kit
from mbsrail.commands.folder import OutputFolder
from mbsrail.outputs.run_folder import atomic_write, atomic_write_text, json_safe, write_report
from mbsrail.scene.schema import apply_overrides, dump_scene, read_yaml, scene_from_dict

if TYPE_CHECKING:
    from mbsrail.design.execute import DaskExecutor, SerialExecutor

META = "design.json"
ROOT = "logs/designs"
FILES = (META, "design.yaml", "journal.jsonl", "journal.parquet", "journal.csv", "best.yaml", "front.png",
         "parallel.png", "convergence.png", "sensitivity.png")
MAX_EVALUATIONS = 1.0e6  # a million evaluations: hours even on the frequency engine's milliseconds


def build_parser(prog: str) -> argparse.ArgumentParser:
    p = kit.parser(prog, "Suspension design: optimisation, Pareto fronts and global sensitivity of a design "
                   "file, on Dask.", "scenes/designs/lateral.yaml --set optimiser.generations=5 --workers 2",
                   scene=None, overrides="override a design key: optimiser.generations=5, engine=reference, "
                                         "set.track.speed_kmh=160",
                   out=f"output folder (default {ROOT}/<name>-<timestamp>)", quiet="no progress bar and no report",
                   scheduler=True)
    p.add_argument("design", type=Path, help="design file, e.g. scenes/designs/lateral.yaml")
    p.add_argument("--serial", action="store_true", help="evaluate in this process, without Dask")
    p.add_argument("--resume", action="store_true",
                   help="continue an interrupted run: the --out folder, else the latest one of this design")
    p.add_argument("--no-verify", action="store_true", help="skip the time-domain verification")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    return p


def _latest(name: str, root: str = ROOT) -> Path | None:
    c = sorted(p for p in Path(root).glob(f"{name}-*")
               if (p / META).is_file() and re.fullmatch(rf"{re.escape(name)}-\d{{8}}-\d{{6}}(-\d+)?", p.name))
    return c[-1] if c else None


def evaluations(loaded) -> tuple[float, str]:
    """The number of evaluations a design asks for, and the keys that set it."""
    d = loaded.design
    if d.mode == "sensitivity":
        s, n_var = d.sensitivity, len(loaded.keys)
        n = 0.0
        if s.method in ("sobol", "both"):
            n += s.n * (n_var + 2.0)
        if s.method in ("morris", "both"):
            n += s.trajectories * (n_var + 1.0)
        return n, "sensitivity.n x (variables + 2) + sensitivity.trajectories x (variables + 1)"
    return float(d.optimiser.population) * d.optimiser.generations, "optimiser.population x optimiser.generations"


def check_work(loaded) -> None:
    n, keys = evaluations(loaded)
    kit.refuse_work(keys.split(" ")[0], n, MAX_EVALUATIONS, "evaluations", f"{keys}; lower them")


def open_dir(loaded, out: Path | None, resume: bool, overwrite: bool = False) -> OutputFolder:
    """The design's folder, locked: a new one, or (``resume``) the earlier run's, checked to be
    this design's. A folder holding other output is refused unless ``overwrite``."""
    from mbsrail.design.execute import (  # lazy: numba's compiled model, after the input checks
        JOURNAL,
        read_journal,
    )
    from mbsrail.design.schema import (  # lazy: numba's compiled model, after the input checks
        DesignError,
    )

    if resume:
        d = out if out is not None else _latest(loaded.name)
        if d is None or not (d / META).is_file():
            raise DesignError(f"--resume: no earlier run of design '{loaded.name}' found at "
                              f"{d if d is not None else ROOT + '/' + loaded.name + '-*'}")
        try:
            meta = json.loads((d / META).read_text())
            if not isinstance(meta, dict):
                raise ValueError("not a JSON object")
        except (ValueError, OSError) as exc:
            raise DesignError(f"--resume: {d / META} is not a design record ({type(exc).__name__}: "
                              f"{str(exc)[:120]}); start a new folder") from None
        if meta.get("spec_hash") != loaded.spec_hash():
            raise DesignError(f"--resume: {d} was run with a different design definition; start a new folder")
        read_journal(d / JOURNAL)  # a corrupt journal is refused before anything is written
        return OutputFolder(d, loaded.name, "design", (), overwrite=False, resuming=True)
    try:
        return OutputFolder(out, loaded.name, "design", FILES, overwrite, root=ROOT)
    except kit.InputError as exc:
        if out is not None and (Path(out) / META).is_file():
            raise DesignError(f"{exc}; or pass --resume to continue it") from None
        raise


def prepare_dir(loaded, out: Path | None, resume: bool) -> Path:
    """The folder only (for callers in this process that hold no lock): see :func:`open_dir`."""
    folder = open_dir(loaded, out, resume)
    folder.close()
    return folder.path


def _write_meta(d: Path, loaded, status: str, extra: dict | None = None) -> None:
    meta = {"design": loaded.name, "design_file": str(loaded.path), "spec_hash": loaded.spec_hash(),
            "mode": loaded.design.mode, "engine": loaded.engine, "engine_note": loaded.engine_note,
            "status": status, "definition": loaded.design.model_dump(mode="json"), **(extra or {})}
    atomic_write_text(d / META, json.dumps(meta, indent=2, default=str))
    atomic_write_text(d / "design.yaml", yaml.safe_dump(loaded.design.model_dump(mode="json"), sort_keys=False))


def journal_frame(book):
    import pandas as pd  # lazy: pandas 480 ms at import (tools/import_costs.py)

    lo = book.loaded
    recs = []
    for r in book.rows():
        rec = {"key": r["key"], "phase": r["phase"], "batch": r["batch"]}
        rec.update({k: r["values"].get(k) for k in lo.keys})
        if "track.irregularity.seed" in r:
            rec["seed"] = r["track.irregularity.seed"]
        for o, v in zip(lo.design.objectives, r["objectives"]):
            rec[f"objective:{o.label}"] = v
        for q in book_quantities(book):
            rec[q] = r.get(q)
        for c, v in zip(lo.constraints, r["violations"]):
            rec[f"violation:{c.name}"] = v
        rec.update(violation=r["violation"], feasible=r["feasible"], status=r["status"], reason=r.get("reason", ""),
                   notes=r.get("notes", ""), critical_point=r.get("critical_point"), eval_time_s=r.get("eval_time_s"),
                   worker=r.get("worker", ""))
        recs.append(rec)
    return pd.DataFrame(recs)


def book_quantities(book) -> tuple[str, ...]:
    from mbsrail.design.evaluate import (  # lazy: numba's compiled model, after the input checks
        quantities_of,
    )
    return quantities_of(book.loaded.design.evaluator, tuple(book.loaded.design.curves))


def _best_scene_yaml(loaded, values: dict) -> str:
    """The chosen design as a ready-to-run scene: the base file, the design's ``set`` and the
    variables (engine: the design's if it is a time-domain one, else the verification engine)."""

    d = loaded.design
    base_path = (loaded.path.resolve().parent / d.base).resolve()
    raw = apply_overrides(read_yaml(base_path), dict(d.set))
    raw = apply_overrides(raw, dict(values))
    raw["name"] = f"{d.name}-best"
    raw["description"] = f"best design of {loaded.path.name} ({d.mode}): " + ", ".join(
        f"{k} = {v:.6g}" for k, v in values.items())
    eng = loaded.engine if loaded.engine != "frequency" else d.verify.engine
    raw = apply_overrides(raw, {"simulation.engine": eng})
    try:
        sc = scene_from_dict(raw, source="best design", base_dir=base_path.parent)
    except Exception:  # noqa: BLE001 - e.g. 'frequency' not valid in a scene yet
        sc = scene_from_dict(apply_overrides(raw, {"simulation.engine": d.verify.engine}), source="best design",
                             base_dir=base_path.parent)
    return dump_scene(sc)


def _row_brief(lo, r: dict | None) -> dict | None:
    from mbsrail.design.evaluate import (  # lazy: numba's compiled model, after the input checks
        quantities_of,
    )
    if r is None:
        return None
    out = {"values": r["values"], "objectives": dict(zip([o.label for o in lo.design.objectives], r["objectives"])),
           "status": r["status"], "reason": r.get("reason", ""), "violation": r["violation"]}

    out["quantities"] = {q: r.get(q) for q in quantities_of(lo.design.evaluator, tuple(lo.design.curves))}
    if r.get("critical_point"):
        out["critical_point"] = r["critical_point"]
    return out


def run_design(loaded, out_dir: Path, executor, progress: bool = True, verify: bool = True,
               figures: bool = True, guard=contextlib.nullcontext) -> tuple[int, dict]:
    """Run one loaded design into ``out_dir`` on ``executor``; returns (exit code, summary).
    ``guard()``: the context the evaluations run in (the command's: a signal interrupts them at
    once); the tables, ``best.yaml`` and ``summary.json`` (last) are written atomically after it."""
    from mbsrail.design.execute import (  # lazy: numba's compiled model, after the input checks
        JOURNAL as JOURNAL_NAME,
    )
    from mbsrail.design.execute import (  # lazy: numba's compiled model, after the input checks
        Book,
        least_violating,
        pareto_rows,
        run_optimiser,
        run_sensitivity,
    )
    from mbsrail.design.verify import (  # lazy: numba's compiled model, after the input checks
        verify as do_verify,
    )


    d = loaded.design
    book = Book(loaded, out_dir, executor, progress=progress)
    evaluator = loaded.make_evaluator()
    t0 = time.perf_counter()
    summary: dict = {"design": loaded.name, "mode": d.mode, "engine": loaded.engine, "folder": str(out_dir)}
    if loaded.engine_note:
        summary["engine_note"] = loaded.engine_note
    status, code = "done", kit.EXIT_OK
    ref_row = None
    held = contextlib.ExitStack()
    try:
        held.enter_context(guard())
        if loaded.reference_values is not None:  # the reference vehicle, for the figures and the improvement
            # evaluated at its own values (they may lie outside the bounds), keyed by its unit coordinates
            u_ref = np.array([[v.to_unit(loaded.reference_values[k]) for k, v in loaded.variables.items()]])
            ref_row = book.evaluate(u_ref, "reference", -1, evaluator, tag="reference",
                                    extra=dict(loaded.reference_values))[0]
            if ref_row.get("notes"):
                summary["reference_notes"] = ref_row["notes"]
        if d.mode == "sensitivity":
            summary["sensitivity"] = run_sensitivity(book, evaluator)
            summary["optimiser"] = None
        else:
            summary["optimiser"] = run_optimiser(book, evaluator)
    except (KeyboardInterrupt, kit.Interrupted):
        status, code = "interrupted", kit.EXIT_INTERRUPTED
    finally:
        held.close()
        book.close_bar()
    summary["evaluations"] = {"new": book.n_new, "from_journal": book.n_cached, "wall_s": time.perf_counter() - t0,
                              "workers": getattr(executor, "n_workers", 1)}
    phase_rows = book.rows((d.mode,) if d.mode != "sensitivity" else ("sobol", "morris"))
    counts: dict[str, int] = {}
    for r in phase_rows:
        counts[r["status"]] = counts.get(r["status"], 0) + 1
    summary["evaluations"]["by_status"] = counts
    summary["reference"] = _row_brief(loaded, ref_row)
    best = book.best if d.mode == "optimise" else None
    front = pareto_rows(book) if d.mode == "pareto" else []
    if d.mode == "pareto" and front:
        # the chosen design on the front: the best first objective (ride) among the designs at
        # least as good as the reference vehicle in every other objective (e.g. critical speed);
        # without a reference (or none such), the knee nearest the ideal point (normalised)
        F = np.array([[(-f if o.sense == "max" else f) for f, o in zip(r["objectives"], d.objectives)] for r in front])
        pick = None
        if ref_row is not None and ref_row.get("objectives"):
            Fr = np.array([(-f if o.sense == "max" else f) for f, o in zip(ref_row["objectives"], d.objectives)])
            ok = np.flatnonzero(np.all(F[:, 1:] <= Fr[1:], axis=1))
            if ok.size:
                pick = int(ok[np.argmin(F[ok, 0])])
                summary["choice"] = "best first objective among the front designs no worse than the reference in the others"
        if pick is None:
            span = np.where(F.max(0) > F.min(0), F.max(0) - F.min(0), 1.0)
            pick = int(np.argmin(np.linalg.norm((F - F.min(0)) / span, axis=1)))
            summary["choice"] = "the knee of the front (nearest the ideal point, objectives normalised over the front)"
        best = front[pick]
    summary["best"] = _row_brief(loaded, best)
    summary["front"] = [_row_brief(loaded, r) for r in front]
    if status == "done" and d.mode != "sensitivity":
        if best is None:
            lv = least_violating(book)
            summary["least_violating"] = _row_brief(loaded, lv)
            if lv is not None and counts.get("failed", 0) < len(phase_rows):
                status, code = "no feasible design", kit.EXIT_INPUT
                summary["error"] = (f"{loaded.path}: objectives: no feasible design in the whole box after "
                                    f"{len(phase_rows)} evaluations; least violating: {lv.get('reason')} at "
                                    + ", ".join(f"{k} = {v:.4g}" for k, v in lv["values"].items()))
            else:
                status, code = "failed", kit.EXIT_FAILED
                summary["error"] = "every evaluation failed: " + str(lv.get("reason") if lv else "")
    if ref_row is not None and best is not None:
        imp = {}
        for q in ("rms_centre", "rms_front", "rms_rear", "rms_max", "wd_rms_critical"):
            a, b = ref_row.get(q), best.get(q)
            if a and b and math.isfinite(a) and math.isfinite(b):
                imp[q] = 100.0 * (a - b) / a
        summary["improvement_percent"] = imp
    if status == "done" and verify and d.verify.enabled and d.evaluator == "scene" and best is not None:

        picks = [("best", best)]
        if front:
            idx = sorted(set(np.linspace(0, len(front) - 1, min(d.verify.front_points, len(front))).round().astype(int)))
            picks += [(f"front[{i}]", front[i]) for i in idx if front[i] is not best]
        if ref_row is not None:
            picks.append(("reference", ref_row))
        try:
            with guard():
                summary["verification"] = do_verify(book, picks)
        except (KeyboardInterrupt, kit.Interrupted):
            status, code = "interrupted", kit.EXIT_INTERRUPTED
    book.close()
    summary["status"] = status
    # ---- outputs
    frame = journal_frame(book)
    files = {"journal": JOURNAL_NAME, "meta": META, "definition": "design.yaml"}
    atomic_write(out_dir / "journal.parquet", lambda tmp: frame.to_parquet(tmp, index=False))
    atomic_write(out_dir / "journal.csv", lambda tmp: frame.to_csv(tmp, index=False))
    files.update(table="journal.parquet", table_csv="journal.csv")
    if best is not None and d.evaluator == "scene":
        atomic_write_text(out_dir / "best.yaml", _best_scene_yaml(loaded, best["values"]))
        summary["best_scene"] = str(out_dir / "best.yaml")
        files["best_scene"] = "best.yaml"
    summary["history"] = book.history[:: max(1, len(book.history) // 500)]
    if figures and phase_rows:
        summary["figures"] = _figures(loaded, book, out_dir, phase_rows, front, ref_row, best, summary)
    for key, path in (summary.get("figures") or {}).items():
        if key != "error":
            files[f"{key}_png"] = Path(path).name
    _write_meta(out_dir, loaded, status)
    summary.update(command="design", files=files)  # summary.json last: the folder is complete
    write_report(out_dir, summary, files, "design")
    atomic_write_text(out_dir / "summary.json", json.dumps(json_safe(summary), indent=2, default=str))
    return code, summary


def _figures(loaded, book, out_dir: Path, rows, front, ref_row, best, summary) -> dict:
    from mbsrail.design import figures as FG  # lazy: numba's compiled model, after the input checks
    d = loaded.design
    out = {}
    try:
        if d.mode == "sensitivity":
            out["sobol"] = str(FG.sobol_figure(out_dir / "sensitivity.png", summary["sensitivity"], loaded.keys))
        else:
            q = [o.quantity or o.label for o in d.objectives]
            if d.evaluator == "scene":
                # against the critical speed: the first objective that is not the critical speed itself
                k = next((i for i, o in enumerate(d.objectives) if o.quantity != "critical_speed_kmh"), 0)
                yo = d.objectives[k]
                for r in rows + ([ref_row] if ref_row else []):
                    r.setdefault(f"_obj{k}", r["objectives"][k])
                out["front"] = str(FG.front_figure(out_dir / "front.png", rows, front if d.mode == "pareto" else [],
                                                   "critical_speed_kmh", yo.quantity or f"_obj{k}", ref_row, best,
                                                   "linear critical speed [km/h]", FG.with_unit(yo.label),
                                                   y_sense=yo.sense))
            elif len(q) >= 2:
                for r in rows:
                    r["_o0"], r["_o1"] = r["objectives"][0], r["objectives"][1]
                out["front"] = str(FG.front_figure(out_dir / "front.png", rows, front, "_o0", "_o1", None, best,
                                                   d.objectives[0].label, d.objectives[1].label,
                                                   y_sense=d.objectives[1].sense))
            out["parallel"] = str(FG.parallel_figure(out_dir / "parallel.png", rows, loaded.keys, loaded.variables,
                                                     d.objectives[0].label))
            out["convergence"] = str(FG.convergence_figure(out_dir / "convergence.png", book.history,
                                                           d.objectives[0].label, d.optimiser.population))
    except Exception as exc:  # noqa: BLE001 - the tables are what matters
        out["error"] = f"{type(exc).__name__}: {exc}"
    return out


def print_report(loaded, summary: dict) -> None:
    con = kit.console()
    d = loaded.design
    ev = summary["evaluations"]
    con.print(f"design {loaded.name} ({d.mode}, engine {loaded.engine}): {ev['new']} evaluations, "
              f"{ev['from_journal']} taken from the journal, {ev['wall_s']:.1f} s on {ev['workers']} worker(s); "
              + ", ".join(f"{k} {v}" for k, v in ev["by_status"].items()))
    if summary.get("engine_note"):
        con.print(f"note: {summary['engine_note']}")

    def show(title, b):
        if not b:
            return
        vals = ", ".join(f"{k} = {v:.4g}" for k, v in b["values"].items())
        objs = ", ".join(f"{k} = {v:.4g}" for k, v in b["objectives"].items())
        con.print(f"{title}: {vals}\n    {objs}" + (f"  [{b['status']}: {b['reason']}]" if b["status"] != "ok" else ""))
        qs = b.get("quantities", {})
        if "critical_speed_kmh" in qs:
            con.print("    " + ", ".join(f"{q} = {qs[q]:.4g}" for q in qs if qs[q] is not None and qs[q] == qs[q]))

    show("reference vehicle", summary.get("reference"))
    show("best design", summary.get("best"))
    if summary.get("improvement_percent"):
        con.print("improvement over the reference: " + ", ".join(
            f"{k} {v:+.1f} %" for k, v in summary["improvement_percent"].items()))
    if summary.get("front"):
        con.print(f"Pareto front: {len(summary['front'])} non-dominated feasible designs")
    if summary.get("least_violating"):
        show("least-violating design", summary["least_violating"])
    ver = summary.get("verification") or {}
    for v in ver.get("designs", []):
        cells = []
        for q in ("rms_centre", "rms_front", "rms_rear", "wd_rms_critical"):
            c = v["quantities"].get(q, {})
            if c.get("time_domain_mean") is not None and c.get("ci_half") is not None:
                cells.append(f"{q} {c['design']:.4f} vs {c['time_domain_mean']:.4f} ± {c['ci_half']:.4f}"
                             + ("" if c["agree"] else " (!)"))
        con.print(f"verify {v['label']} ({v['realisations']} realisations, {d.verify.engine}): " + "; ".join(cells))
        if v.get("note"):
            con.print(f"    {v['note']}")
    if ver.get("improvement"):
        con.print("time-domain improvement of the best design over the reference (paired realisations): " + ", ".join(
            f"{q} {c['mean']:+.1f} ± {c['ci_half']:.1f} %" for q, c in ver["improvement"].items()))
    for name, sens in (summary.get("sensitivity") or {}).items():
        if name in ("sobol", "morris"):
            for o, ind in sens.items():
                if "ST" in ind:
                    con.print(f"Sobol' {o}: " + ", ".join(f"{k.rsplit('.', 1)[-1]} S1 {ind['S1'][k]:.3f} ST {ind['ST'][k]:.3f}"
                                                          for k in loaded.keys))
                elif "mu_star" in ind:
                    con.print(f"Morris {o}: " + ", ".join(f"{k.rsplit('.', 1)[-1]} mu* {ind['mu_star'][k]:.3g}"
                                                         for k in loaded.keys))
    if summary.get("error"):
        con.print(f"[red]{summary['error']}[/red]")
    con.print(f"folder {summary['folder']}")


def main(argv: list[str] | None = None, prog: str = "mbsrail design") -> int:
    args = build_parser(prog).parse_args(argv)
    return kit.execute("design", lambda work: _main(args, work))


def _main(args, work: kit.Work) -> int:
    from mbsrail.design.execute import (  # lazy: numba's compiled model, after the input checks
        DaskExecutor,
        SerialExecutor,
    )
    from mbsrail.design.schema import (  # lazy: numba's compiled model, after the input checks
        load_design,
    )
    from mbsrail.studies import worker as W  # lazy: numba's compiled model, after the input checks
    from mbsrail.studies.execute import (  # lazy: numba's compiled model, after the input checks
        start_client,
        stop_client,
    )
    loaded = load_design(args.design, args.overrides)
    check_work(loaded)
    folder = open_dir(loaded, args.out, args.resume, args.overwrite)
    work.folder = folder
    out_dir = folder.path
    if loaded.engine_note and not args.quiet:
        print(f"note: {loaded.engine_note}", file=sys.stderr)
    _write_meta(out_dir, loaded, "running")
    client = cluster = None
    try:
        if args.serial:

            executor: SerialExecutor | DaskExecutor = SerialExecutor()
        else:


            warnings.filterwarnings("ignore", message=".*already in use")  # distributed's dashboard port notice
            try:
                with work.stop.interruptible():
                    client, cluster = start_client(args.scheduler, args.workers)
                    if loaded.design.evaluator == "scene":

                        client.run(W.warmup)  # the numba code once per worker, outside every evaluation
            except (ConnectionError, OSError) as exc:
                raise kit.RunFailed(f"could not start or reach the Dask cluster: {exc}") from None
            executor = DaskExecutor(client, loaded.design.batch)
        code, summary = run_design(loaded, out_dir, executor, progress=not args.quiet, verify=not args.no_verify,
                                   figures=not args.no_figures, guard=work.stop.interruptible)
        folder.close()  # run_design wrote summary.json last
    finally:
        if client is not None:

            stop_client(client, cluster)
    if not args.quiet:
        print_report(loaded, summary)
    if code in (kit.EXIT_INPUT, kit.EXIT_FAILED) and summary.get("error"):  # said with --quiet too
        print(f"error: {summary['error']}", file=sys.stderr)
    if code == kit.EXIT_INTERRUPTED:
        print(f"interrupted; continue with --resume --out {out_dir}", file=sys.stderr)
    return code


if __name__ == "__main__":
    from mbsrail.core.process import exit_command

    exit_command(main())
