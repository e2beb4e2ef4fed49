"""The design machinery: evaluations in batches (in-process or on Dask), the journal and its
cache, and the three modes (optimise, pareto, sensitivity).

Determinism and resume. The optimisers ask for whole generations in the unit cube; a batch is
evaluated (in any order, on any number of workers) and told back in the order asked, so the
designs depend only on the seed. Every finished evaluation is appended to ``journal.jsonl``
(fsynced) keyed by the exact unit-cube coordinates (``float.hex``); ``--resume`` replays the same
seeded optimiser and takes every journalled evaluation from that cache, so it evaluates only what
the interrupted run had not finished and ends with the same designs.
"""
from __future__ import annotations

import json
import math
import os
import socket
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, cast

import numpy as np

from mbsrail.design.evaluate import Evaluator, safe_evaluate
from mbsrail.design.schema import DesignError, LoadedDesign

JOURNAL = "journal.jsonl"
BIG = 1e12  # objective of a failed design: worse than any real one, still finite for the optimiser


def design_key(u: np.ndarray | list[float], tag: str = "") -> str:
    return (tag + ":" if tag else "") + ",".join(float(x).hex() for x in u)


def _eval_chunk(evaluator: Evaluator, chunk: list[tuple[str, dict]]) -> list[tuple[str, dict]]:
    """One Dask task: evaluate designs in a row (never raises for a bad design)."""
    who = f"{socket.gethostname()}:{os.getpid()}"
    out = []
    for key, values in chunk:
        r = safe_evaluate(evaluator, values)
        r["worker"] = who
        out.append((key, r))
    return out


class SerialExecutor:
    """Evaluations in this process (tests, and a 1-worker baseline without Dask)."""

    n_workers = 1

    def run(self, evaluator, items, on_done: Callable[[list], None], flush_s: float = 0.2) -> None:
        # journal (one fsync) about every flush_s: an fsync per cheap evaluation would dominate
        done, t0 = [], time.perf_counter()
        try:
            for it in items:
                done += _eval_chunk(evaluator, [it])
                if time.perf_counter() - t0 >= flush_s:
                    on_done(done)
                    done, t0 = [], time.perf_counter()
        finally:  # an interrupt still journals what finished
            if done:
                on_done(done)


class DaskExecutor:
    """Evaluations on a Dask client, chunked so the per-task cost (~ms) stays small."""

    def __init__(self, client, batch: int | str = "auto"):
        self.client = client
        self.batch = batch
        self.n_workers = max(1, len(client.scheduler_info().get("workers", {})))
        self._scattered: dict[int, Any] = {}
        self.eval_s: float | None = None  # mean seconds per evaluation seen so far (sizes chunks)

    def run(self, evaluator, items, on_done: Callable[[list], None]) -> None:
        from distributed import as_completed  # lazy: distributed 1.1 s at import (tools/import_costs.py)

        if not items:
            return
        held = self._scattered.get(id(evaluator))
        if held is None or held[0] is not evaluator:  # (the object is kept, so its id cannot be reused)
            held = self._scattered[id(evaluator)] = (evaluator, self.client.scatter(evaluator, broadcast=True, hash=False))
        ev = held[1]
        if self.batch == "auto":
            per = self.eval_s or 0.05
            size = max(1, min(int(0.2 / max(per, 1e-6)), math.ceil(len(items) / (4 * self.n_workers))))
        else:
            size = int(self.batch)
        chunks = [items[i:i + size] for i in range(0, len(items), size)]
        futs = [self.client.submit(_eval_chunk, ev, c, pure=False, retries=2) for c in chunks]
        pending = dict(zip(futs, chunks))
        t0 = time.perf_counter()
        try:
            for fut in as_completed(futs):
                chunk = pending.pop(fut)
                if fut.status == "finished":
                    res = fut.result()
                else:
                    try:
                        msg = f"{type(fut.exception()).__name__}: {fut.exception()}"
                    except Exception as e:  # noqa: BLE001
                        msg = f"task {fut.status}: {e}"
                    res = [(k, {"status": "failed", "reason": f"lost on the cluster after retries: {msg}"})
                           for k, _ in chunk]
                fut.release()
                on_done(res)
        except BaseException:
            self.client.cancel(list(pending), force=True)
            raise
        n = len(items)
        self.eval_s = (time.perf_counter() - t0) * self.n_workers / n


def read_journal(path: Path) -> dict[str, dict]:
    """The journalled evaluations by key (none if there is no journal). A line cut short by a
    hard kill is skipped (evaluated again), and so is an evaluation lost on the cluster; a line
    that is JSON but no evaluation record is refused (:class:`DesignError`, naming the line)."""
    rows: dict[str, dict] = {}
    if not path.exists():
        return rows
    try:
        text = path.read_text(errors="replace")
    except OSError as exc:
        raise DesignError(f"--resume: cannot read {path}: {exc.strerror or exc}") from None
    for n, line in enumerate(text.splitlines(), 1):
        try:
            row = json.loads(line)
        except json.JSONDecodeError:  # cut short by a hard kill: evaluated again
            continue
        if not isinstance(row, dict) or not isinstance(row.get("key"), str):
            raise DesignError(f"--resume: {path} line {n}: not an evaluation record ({line[:60]!r}); "
                              f"remove that line or start a new folder")
        if row.get("status") != "failed" or not str(row.get("reason", "")).startswith("lost on the cluster"):
            rows[row["key"]] = row
    return rows


@dataclass
class Book:
    """Journal + cache + objectives/constraints bookkeeping + progress of one design run."""

    loaded: LoadedDesign
    out_dir: Path
    executor: Any
    progress: bool = True
    cache: dict[str, dict] = field(default_factory=dict)
    n_new: int = 0
    n_cached: int = 0
    bar: Any = None
    best: dict | None = None
    history: list = field(default_factory=list)  # (evaluation number, best feasible objective)
    seen: set = field(default_factory=set)

    def __post_init__(self):
        self.path = self.out_dir / JOURNAL
        self.cache.update(read_journal(self.path))
        self._fh = open(self.path, "a")

    # -- per-record bookkeeping -------------------------------------------------------------
    def objectives(self, r: dict) -> list[float]:
        out = []
        for o in self.loaded.design.objectives:
            v = sum(w * r.get(q, math.nan) for q, w in o.terms().items())
            out.append(v if v == v else math.nan)
        return out

    def classify(self, r: dict) -> dict:
        """Objectives, violations (relative, > 0 violated), status and reason of one result."""
        r.setdefault("eval_status", r.get("status", "ok"))  # the evaluator's own verdict, kept for re-classifying
        r.setdefault("eval_reason", r.get("reason", ""))
        if r.get("phase") == "verify":  # a time-domain confirmation run: not a design of the search
            r.update(objectives=[], violations=[], violation=0.0, status=r["eval_status"], reason=r["eval_reason"],
                     feasible=False)
            return r
        r["status"], r["reason"] = r["eval_status"], r["eval_reason"]
        unavailable = set(str(r.get("unavailable", "")).split(",")) - {""}
        viol, reasons, notes = [], [], []
        for c in self.loaded.constraints:
            if c.quantity in unavailable:
                viol.append(0.0)
                notes.append(f"{c.name} unavailable ({c.quantity} not reported by the engine)")
                continue
            v = c.violation(r.get(c.quantity))
            if v != v:
                v = 1e3 if r.get("status") == "failed" else 0.0
                if r.get("status") != "failed":
                    notes.append(f"{c.name}: {c.quantity} not computed")
            viol.append(v)
            if v > 0:
                reasons.append(f"{c.name}: {c.quantity} = {r.get(c.quantity):.4g}, needs {c.describe()}")
        objs = self.objectives(r)
        status = r.get("status", "ok")
        if status == "ok" and any(o != o for o in objs):
            status, r["reason"] = "failed", (r.get("reason") or "") + "objective not computed"
        if status == "ok" and reasons:
            status = "infeasible"
        r.update(objectives=objs, violations=viol, violation=float(sum(max(v, 0.0) for v in viol)),
                 status=status, feasible=status == "ok")
        if status == "infeasible":
            r["reason"] = "; ".join(reasons)
        if notes:
            r["notes"] = "; ".join(notes)
        return r

    def _record(self, key: str, u, values: dict, r: dict, phase: str, batch: int) -> dict:
        row = {"key": key, "phase": phase, "batch": batch, "u": [float(x) for x in u], "values": values}
        row.update(r)
        return self.classify(row)

    def _score(self, row: dict) -> float:
        o = row["objectives"][0]
        return -o if self.loaded.design.objectives[0].sense == "max" else o

    def _update_best(self, row: dict) -> None:
        if row["feasible"] and (self.best is None or self._score(row) < self._score(self.best)):
            self.best = row
        self.history.append((len(self.seen), self._score(self.best) if self.best else math.nan))

    # -- batches -----------------------------------------------------------------------------
    def to_values(self, u) -> dict[str, float]:
        return {k: v.to_value(float(x)) for (k, v), x in zip(self.loaded.variables.items(), u)}

    def evaluate(self, U: np.ndarray, phase: str, batch: int, evaluator: Evaluator, tag: str = "",
                 extra: dict | None = None, values: list[dict] | None = None) -> list[dict]:
        """Rows for the unit-cube designs ``U`` (n, d), in order: journalled ones from the cache,
        the rest evaluated (journalled as they finish). ``values``: the designs' own variable
        values (default: from ``U``), ``extra``: further overrides for every design."""
        keys = [design_key(u, tag) for u in U]
        todo: list = []
        rows: dict[str, dict | None] = {}
        for i, (key, u) in enumerate(zip(keys, U)):
            if key in rows:
                if self.bar is not None:
                    self.bar.update(1)
                continue
            if key in self.cache:
                c = self.cache[key]
                row = self.classify(dict(c))
                rows[key] = row
                self.n_cached += key not in self.seen
                self._tick(row, key)
            else:
                vals = dict(values[i]) if values is not None else self.to_values(u)
                vals.update(extra or {})
                rows[key] = None
                todo.append((key, vals, u))
        umap = {k: (u, vals) for k, vals, u in todo}

        def done(results):
            for key, r in results:
                u, vals = umap[key]
                row = self._record(key, u, {k: vals[k] for k in self.loaded.keys}, r, phase, batch)
                row.update({k: v for k, v in vals.items() if k not in self.loaded.variables})
                rows[key] = row
                self.cache[key] = row
                self._fh.write(json.dumps(row, allow_nan=True, default=str) + "\n")
                self.n_new += 1
                self._tick(row, key)
            self._fh.flush()
            os.fsync(self._fh.fileno())

        self.executor.run(evaluator, [(k, vals) for k, vals, _ in todo], done)
        return cast("list[dict]", [rows[k] for k in keys])  # done() has filled every placeholder

    def _tick(self, row: dict, key: str) -> None:
        if key not in self.seen:
            self.seen.add(key)
            if row.get("phase") in ("optimise", "pareto", "sobol", "morris"):
                self._update_best(row)
        if self.bar is not None:
            self.bar.update(1)
            self.bar.set_postfix_str(self.postfix(), refresh=False)

    def postfix(self) -> str:
        if self.best is None:
            return "no feasible design yet"
        o = self.loaded.design.objectives[0]
        vals = ", ".join(f"{k.rsplit('.', 1)[-1]}={v:.3g}" for k, v in self.best["values"].items())
        return f"best {o.label}={self.best['objectives'][0]:.4g} ({vals})"

    def open_bar(self, total: int, desc: str) -> None:
        if self.progress:
            from tqdm import tqdm  # lazy: tqdm 140 ms at import (tools/import_costs.py)

            self.bar = tqdm(total=total, unit="eval", file=sys.stderr, mininterval=0.3, dynamic_ncols=True,
                            desc=desc, bar_format="{desc}: {percentage:3.0f}%|{bar}| {n}/{total} {postfix} "
                            "[{elapsed}<{remaining}]")

    def close_bar(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None

    def close(self) -> None:
        self.close_bar()
        try:
            self._fh.close()
        except Exception:  # noqa: BLE001
            pass

    def rows(self, phases: tuple[str, ...] | None = None) -> list[dict]:
        return [r for r in self.cache.values() if phases is None or r.get("phase") in phases]


# --------------------------------------------------------------------------------------------
# modes


def _problem_arrays(book: Book, rows: list[dict]) -> tuple[np.ndarray, np.ndarray | None]:
    objs = book.loaded.design.objectives
    F = np.array([[(-f if o.sense == "max" else f) if f == f and abs(f) < BIG else BIG
                   for f, o in zip(r["objectives"], objs)] for r in rows], dtype=float)
    m = len(book.loaded.constraints)
    G = np.array([r["violations"] for r in rows], dtype=float).reshape(len(rows), m) if m else None
    failed = np.array([r["status"] == "failed" for r in rows])
    if failed.any():  # a failed design is never feasible, whatever it did compute
        F[failed] = BIG
        if G is not None:
            G[failed] = np.maximum(G[failed], 1e3)
    return F, G


def run_optimiser(book: Book, evaluator: Evaluator) -> dict:
    """optimise (pymoo DE) or pareto (pymoo NSGA-II) by pymoo's ask-and-tell loop."""
    from pymoo.core.evaluator import Evaluator as PymooEvaluator  # lazy: pymoo 950 ms at import (tools/import_costs.py)
    from pymoo.core.problem import Problem  # lazy: pymoo 950 ms at import (tools/import_costs.py)
    from pymoo.problems.static import StaticProblem  # lazy: pymoo 950 ms at import (tools/import_costs.py)

    d = book.loaded.design
    opt = d.optimiser
    n_var = len(book.loaded.variables)
    n_obj = len(d.objectives)
    m = len(book.loaded.constraints)
    problem = Problem(n_var=n_var, n_obj=n_obj, n_ieq_constr=m, xl=np.zeros(n_var), xu=np.ones(n_var))
    algo_name = opt.algorithm if opt.algorithm != "auto" else ("de" if d.mode == "optimise" else "nsga2")
    if algo_name == "de":
        from pymoo.algorithms.soo.nonconvex.de import DE  # lazy: pymoo 950 ms at import (tools/import_costs.py)

        algorithm = DE(pop_size=opt.population, variant="DE/rand/1/bin", CR=0.7, F=0.6)
    elif algo_name == "ga":
        from pymoo.algorithms.soo.nonconvex.ga import GA  # lazy: pymoo 950 ms at import (tools/import_costs.py)

        algorithm = GA(pop_size=opt.population, eliminate_duplicates=True)
    else:
        from pymoo.algorithms.moo.nsga2 import NSGA2  # lazy: pymoo 950 ms at import (tools/import_costs.py)

        algorithm = NSGA2(pop_size=opt.population, eliminate_duplicates=True)
    if n_obj > 1 and algo_name != "nsga2":
        raise ValueError(f"optimiser.algorithm '{algo_name}' is single-objective; use nsga2 for pareto")
    algorithm.setup(problem, termination=("n_gen", opt.generations), seed=opt.seed, verbose=False)
    book.open_bar(opt.population * opt.generations, f"{d.mode} {d.name}")
    gen = 0
    while algorithm.has_next():
        pop = algorithm.ask()
        X = pop.get("X")
        rows = book.evaluate(X, d.mode, gen, evaluator)
        F, G = _problem_arrays(book, rows)
        kw = {"F": F} | ({"G": G} if G is not None else {})
        PymooEvaluator().eval(StaticProblem(problem, **kw), pop)
        algorithm.tell(infills=pop)
        gen += 1
    book.close_bar()
    return {"algorithm": f"pymoo {type(algorithm).__name__}" + (" (DE/rand/1/bin, CR 0.7, F 0.6)"
                                                              if algo_name == "de" else ""),
            "generations": gen, "population": opt.population, "seed": opt.seed}


def run_sensitivity(book: Book, evaluator: Evaluator) -> dict:
    """Sobol' first-order and total indices (Saltelli/Sobol' sampling, SALib) and Morris
    screening; inputs uniform on each variable's scale (log variables: uniform in log)."""
    d = book.loaded.design
    s = d.sensitivity
    keys = book.loaded.keys
    problem = {"num_vars": len(keys), "names": keys, "bounds": [[0.0, 1.0]] * len(keys)}
    outputs = [o.label for o in d.objectives]
    extra_q = []
    for c in book.loaded.constraints:
        if c.quantity not in extra_q and c.quantity not in [o.quantity for o in d.objectives]:
            extra_q.append(c.quantity)
    plans = []
    if s.method in ("sobol", "both"):
        from SALib.sample import sobol as sobol_sample  # lazy: SALib 1.0 s at import (tools/import_costs.py)

        plans.append(("sobol", sobol_sample.sample(problem, s.n, calc_second_order=False, scramble=True, seed=s.seed)))
    if s.method in ("morris", "both"):
        from SALib.sample import morris as morris_sample  # lazy: SALib 1.0 s at import (tools/import_costs.py)

        plans.append(("morris", morris_sample.sample(problem, s.trajectories, num_levels=s.levels, seed=s.seed)))
    book.open_bar(sum(len(X) for _, X in plans), f"sensitivity {d.name}")
    result: dict[str, Any] = {"inputs": "uniform on each variable's scale (log scale: uniform in log)"}
    for method, X in plans:
        rows = book.evaluate(X, method, 0, evaluator)
        F = np.array([r["objectives"] for r in rows], dtype=float)
        Q = {q: np.array([r.get(q, math.nan) for r in rows], dtype=float) for q in extra_q}
        Y = {name: F[:, i] for i, name in enumerate(outputs)} | Q
        out: dict[str, dict[str, Any]] = {}
        for name, y in Y.items():
            y = np.where(np.isfinite(y), y, np.nan)
            bad = int(np.isnan(y).sum())
            if bad == len(y):
                out[name] = {"note": "no successful evaluation"}
                continue
            y_f = np.where(np.isnan(y), np.nanmean(y), y)  # failed designs at the mean: noted below
            if method == "sobol":
                from SALib.analyze import sobol as sobol_an  # lazy: SALib 1.0 s at import (tools/import_costs.py)

                a = sobol_an.analyze(problem, y_f, calc_second_order=False, seed=s.seed)
                out[name] = {"S1": dict(zip(keys, map(float, a["S1"]))), "S1_conf": dict(zip(keys, map(float, a["S1_conf"]))),
                             "ST": dict(zip(keys, map(float, a["ST"]))), "ST_conf": dict(zip(keys, map(float, a["ST_conf"])))}
            else:
                from SALib.analyze import morris as morris_an  # lazy: SALib 1.0 s at import (tools/import_costs.py)

                a = morris_an.analyze(problem, X, y_f, num_levels=s.levels, seed=s.seed)
                out[name] = {"mu_star": dict(zip(keys, map(float, a["mu_star"]))),
                             "sigma": dict(zip(keys, map(float, a["sigma"]))),
                             "mu_star_conf": dict(zip(keys, map(float, a["mu_star_conf"])))}
            if bad:
                out[name]["note"] = f"{bad} of {len(y)} evaluations failed; set to the mean for the indices"
        result[method] = out
        result[f"{method}_evaluations"] = len(X)
    book.close_bar()
    return result


# --------------------------------------------------------------------------------------------


def pareto_rows(book: Book) -> list[dict]:
    """The non-dominated feasible designs among all evaluated (in objective-1 order)."""
    from pymoo.util.nds.non_dominated_sorting import NonDominatedSorting  # lazy: pymoo 950 ms at import (tools/import_costs.py)

    rows = [r for r in book.rows((book.loaded.design.mode,)) if r["feasible"]]
    if not rows:
        return []
    F, _ = _problem_arrays(book, rows)
    front = NonDominatedSorting().do(F, only_non_dominated_front=True)
    out = [rows[i] for i in front]
    out.sort(key=lambda r: r["objectives"][0])
    return out


def least_violating(book: Book) -> dict | None:
    rows = [r for r in book.rows() if r["status"] != "failed"] or book.rows()
    return min(rows, key=lambda r: r["violation"]) if rows else None
