"""The study folder and its append-only results journal: the table's columns, the journal's
repair after a crash, resume (which runs are still needed)."""
from __future__ import annotations

import csv
import json
import os
import re
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

import pandas as pd
import yaml

from mbsrail.outputs.run_folder import (
    RunFolderError,
    atomic_write_text,
    lock_run_dir,
    new_run_dir,
)
from mbsrail.studies.schema import FLOOR_POINTS, LoadedStudy, StudyError

JOURNAL, TABLE_PQ, TABLE_CSV = "results.jsonl", "results.parquet", "results.csv"


POINTS_PQ, POINTS_CSV, SUMMARY, META = "points.parquet", "points.csv", "summary.json", "study.json"


def columns(loaded: LoadedStudy) -> list[str]:
    cols = ["task_id", "point", *loaded.keys, "seed", "status", "message", "critical_point"]
    cols += [f"rms_{p}" for p in FLOOR_POINTS] + [f"rms_{p}_se_run" for p in FLOOR_POINTS]
    cols += [f"max_abs_a_{p}" for p in FLOOR_POINTS]
    cols += ["max_abs_Y_Q", "max_flange_force_N", "step_s", "simulated_s", "run_time_s", "task_time_s",
             "engine", "worker", "input_hash", "scene_hash"]
    cols += [STABILITY_COLUMNS[k] for k in loaded.study.report.stability]  # issue 10
    return cols


STABILITY_COLUMNS = {"critical_speed": "critical_speed_kmh", "min_damping": "min_damping"}


def latest_study_dir(name: str, root: Path | str = "logs/studies") -> Path | None:
    cands = sorted(p for p in Path(root).glob(f"{name}-*") if (p / META).is_file()
                   and re.fullmatch(rf"{re.escape(name)}-\d{{8}}-\d{{6}}(-\d+)?", p.name))
    return cands[-1] if cands else None


def needs_run(row: dict | None) -> bool:
    """No journal row yet, or the latest one failed (an exception or a lost worker; not
    ``invalid`` input, nor a physical outcome such as ``diverged`` or ``derailed``)."""
    return row is None or row["status"] == "failed"


def repair_tail(path: Path) -> str:
    """Before appending to the journal: a last line without its newline was cut by a crash
    mid-write (issue 9). Appending after it would glue the next row onto it, losing both. A cut
    line that still parses (only the newline is missing) gets its newline; any other is
    truncated away, and its run is done again. Returns what was done ('' if nothing)."""
    size = path.stat().st_size
    if size == 0:
        return ""
    with open(path, "rb+") as f:
        f.seek(max(0, size - 1))
        if f.read(1) == b"\n":
            return ""
        # find the start of the last line without reading a large journal whole
        start, block = size, 65536
        while start > 0:
            a = max(0, start - block)
            f.seek(a)
            k = f.read(start - a).rfind(b"\n")
            if k >= 0:
                start = a + k + 1
                break
            start = a
        f.seek(start)
        tail = f.read()
        try:
            row = json.loads(tail)
            complete = isinstance(row, dict) and "task_id" in row
        except ValueError:
            complete = False
        if complete:
            f.seek(size)
            f.write(b"\n")
            text = f"{path}: the last row had lost its line end (a crash mid-write); completed it"
        else:
            f.truncate(start)
            text = (f"{path}: removed a partial last line ({len(tail)} bytes, cut by a crash mid-write); "
                    f"that run is done again")
        f.flush()
        os.fsync(f.fileno())
    return text


class Journal:
    """Append-only JSON-lines table of finished runs (one line per run; a run done again on
    --resume appends a new line, and the latest line of a run is the one that counts)."""

    def __init__(self, directory: Path, cols: list[str]):
        self.path = directory / JOURNAL
        self.csv_path = directory / TABLE_CSV
        self.cols = cols
        self.rows: dict[str, dict] = {}
        if self.path.exists():
            note = repair_tail(self.path)
            if note:
                print(f"resume: {note}", file=sys.stderr)
            bad = 0
            for line in self.path.read_bytes().splitlines():
                try:
                    row = json.loads(line)
                    if not (isinstance(row, dict) and isinstance(row.get("task_id"), str) and "status" in row):
                        raise ValueError("not a journal row")
                    self.rows[row["task_id"]] = row
                except (ValueError, TypeError, KeyError):  # not a row (damaged): that run is redone
                    bad += bool(line.strip())
            if bad:
                print(f"resume: {self.path}: {bad} unreadable line(s) skipped; their runs are done again",
                      file=sys.stderr)
        self._fh = open(self.path, "a")
        self._csv: IO[str] | None = None  # opened at the first append: a refused resume leaves results.csv alone

    def _open_csv(self) -> None:
        self._rewrite_csv()
        self._csv = open(self.csv_path, "a", newline="")
        self._writer = csv.DictWriter(self._csv, fieldnames=self.cols, extrasaction="ignore")

    def _rewrite_csv(self) -> None:
        self.frame().to_csv(self.csv_path, index=False)

    def append(self, rows: list[dict]) -> None:
        if self._csv is None:
            self._open_csv()
        assert self._csv is not None  # _open_csv opened it
        for r in rows:
            if not needs_run(self.rows.get(r["task_id"])):
                continue
            self.rows[r["task_id"]] = r
            self._fh.write(json.dumps(r, allow_nan=True) + "\n")
            self._writer.writerow(r)
        self._fh.flush()
        os.fsync(self._fh.fileno())
        self._csv.flush()

    def frame(self) -> pd.DataFrame:
        df = pd.DataFrame(list(self.rows.values()), columns=self.cols)
        if len(df):
            df = df.sort_values(["point", "seed"], kind="stable").reset_index(drop=True)
        return df

    def close(self) -> None:
        for f in (self._fh, self._csv):
            try:
                if f is not None:
                    f.close()
            except Exception:  # noqa: BLE001
                pass


@dataclass
class StudyRun:
    loaded: LoadedStudy
    out_dir: Path
    journal: Journal
    todo: list = field(default_factory=list)
    done_before: int = 0
    started: float = field(default_factory=time.time)
    outputs: dict = field(default_factory=dict)
    pending: tuple | None = None  # (temporary PNG, final PNG, write errors): a figure a worker draws


def prepare(loaded: LoadedStudy, out_dir: Path | None, resume: bool, root: Path | str = "logs/studies") -> StudyRun:
    """Create or reopen the study folder; with ``resume`` keep every journalled run that still
    matches the study (same task, same resolved scene) and plan only the missing or failed ones."""
    if resume:
        d = out_dir if out_dir is not None else latest_study_dir(loaded.name, root)
        if d is None or not (d / META).is_file():
            where = d if d is not None else f"{root}/{loaded.name}-*"
            raise StudyError(f"--resume: no earlier run of study '{loaded.name}' found at {where}")
    else:
        d = out_dir if out_dir is not None else new_run_dir(loaded.name, root)
        if (d / JOURNAL).exists() and (d / JOURNAL).stat().st_size > 0:
            raise StudyError(f"--out {d}: holds results of an earlier run; pass --resume to continue it, "
                             f"or choose another folder")
    try:
        d.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise StudyError(f"--out {d}: cannot create the study folder: {exc.strerror or exc}") from None
    for name in (JOURNAL, TABLE_CSV, TABLE_PQ, POINTS_PQ, POINTS_CSV, SUMMARY, META):
        if (d / name).is_dir():
            raise StudyError(f"--out {d}: '{name}' there is a directory, where the study writes a file; "
                             f"remove it or choose another folder")
    try:  # one writer per study folder: a second study on it would interleave the journal
        lock_run_dir(d)
    except RunFolderError as exc:
        raise StudyError(str(exc)) from None
    journal = Journal(d, columns(loaded))
    wanted = {t.task_id: t for t in loaded.tasks}
    for tid, row in journal.rows.items():
        t = wanted.get(tid)
        if t is not None and row.get("input_hash") != t.input_hash:
            journal.close()
            raise StudyError(
                f"--resume: {d} was run with a different study definition (run {tid}: the point's scene "
                f"changed); start a new folder instead")
    todo = [t for t in loaded.tasks if needs_run(journal.rows.get(t.task_id))]
    meta = {
        "study": loaded.name, "study_file": str(loaded.path), "spec_hash": loaded.spec_hash(),
        "swept_keys": loaded.keys, "n_points": len(loaded.points), "seeds": loaded.seeds,
        "runs_total": len(loaded.tasks), "status": "running",
        "study_definition": loaded.study.model_dump(mode="json"),
    }
    atomic_write_text(d / META, json.dumps(meta, indent=2, default=str))

    atomic_write_text(d / "study.yaml", yaml.safe_dump(loaded.study.model_dump(mode="json"), sort_keys=False))
    return StudyRun(loaded=loaded, out_dir=d, journal=journal, todo=todo,
                    done_before=len(loaded.tasks) - len(todo))
