"""mkdocs hooks: the pages and figures that are generated, not written, on every build.

- ``reference/scene.md`` from the scene schema (tools/gen_scene_reference.py), so the scene
  reference cannot drift from mbsrail/scene/schema.py;
- ``figures/*.png``, drawn by the commands themselves on the shipped scenes (FIGURES), so every
  figure shown is one the current code writes. They are cached in build/docs-figures/ under a hash
  of the package's sources and the scenes, and redrawn when either changes;
- ``notebooks/<name>.md`` and its figures from each example notebook of docs/notebooks/, executed
  (the copy tests/project/test_notebooks.py left for the current sources, else executed here) and converted
  to Markdown (tools/notebooks.py); the .ipynb itself is copied beside the page for download.
"""
from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from mkdocs.structure.files import File

ROOT = Path(__file__).resolve().parent.parent
CACHE = ROOT / "build" / "docs-figures"
sys.path.insert(0, str(ROOT / "tools"))

import notebooks  # noqa: E402
from gen_scene_reference import render  # noqa: E402

# output folder -> the command (arguments of `python -m mbsrail.commands.cli`) and the figures it writes
FIGURES = {
    "ref": (["run", "scenes/ref.yaml", "--set", "simulation.engine=reference", "--quiet"], ["floor_acceleration.png"]),
    "freq": (["run", "scenes/ref.yaml", "--set", "simulation.engine=frequency", "--quiet"], ["psd.png"]),
    "geometry": (["geometry", "scenes/ref_profiles.yaml"], ["profiles.png", "delta_r.png", "contact_angle.png",
                                                            "contact_map.png"]),
    "stability": (["stability", "scenes/ref.yaml", "--locus", "--no-rrd", "--quiet"], ["root_locus.png"]),
    # small versions of the longer commands, so a cold build stays under a minute more (~45 s here)
    "study": (["study", "scenes/studies/speed.yaml", "--set", "engine=frequency", "--workers", "1", "--quiet"],
              ["speed.png"]),
    "pareto": (["design", "scenes/designs/pareto.yaml", "--set", "optimiser.population=12", "--set",
                "optimiser.generations=5", "--serial", "--no-verify", "--quiet"],
               ["front.png", "parallel.png", "convergence.png"]),
    "sensitivity": (["design", "scenes/designs/sensitivity.yaml", "--set", "sensitivity.n=16", "--set",
                     "sensitivity.trajectories=4", "--serial", "--quiet"], ["sensitivity.png"]),
    "ramp": (["stability", "scenes/ref.yaml", "--set", "simulation.engine=reference", "--ramp", "--ramp-from", "290",
              "--ramp-to", "230", "--ramp-rate", "4", "--from", "240", "--to", "270", "--no-rrd", "--quiet"],
             ["ramp_down.png"]),
    "bifurcation": (["stability", "scenes/ref.yaml", "--set", "simulation.engine=reference", "--bifurcation",
                     "--speeds", "6", "--bif-from", "240", "--bif-to", "280", "--no-rrd", "--quiet"],
                    ["bifurcation.png"]),
}


def _sources_hash() -> str:
    h = hashlib.sha256(repr(FIGURES).encode())
    for p in sorted([*(ROOT / "mbsrail").rglob("*.py"), *(ROOT / "scenes").rglob("*.yaml")]):
        h.update(str(p.relative_to(ROOT)).encode())
        h.update(p.read_bytes())
    return h.hexdigest()[:16]


def _figures() -> dict[str, Path]:
    """figure name -> PNG, drawn (once per source hash) by the commands of FIGURES."""
    here = CACHE / _sources_hash()
    if not (here / ".done").exists():
        shutil.rmtree(CACHE, ignore_errors=True)
        here.mkdir(parents=True)
        env = dict(os.environ, MPLBACKEND="Agg", PYTHONPATH=str(ROOT))
        for folder, (args, _) in FIGURES.items():
            cmd = [sys.executable, "-m", "mbsrail.commands.cli", *args, "--out", str(here / folder)]
            proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True)
            if proc.returncode != 0:
                raise RuntimeError(f"docs figures: {' '.join(args)} exited {proc.returncode}:\n{proc.stderr[-2000:]}")
        (here / ".done").write_text("")
    return {name: here / folder / name for folder, (_, names) in FIGURES.items() for name in names}


def on_files(files, config):
    files.append(File.generated(config, "reference/scene.md", content=render()))
    # the figures' commands and the notebooks' kernels are processes of their own: two at a time
    # (the machine's cores), the figures' commands one after the other beside the notebooks
    paths = notebooks.notebooks()
    with ThreadPoolExecutor(max_workers=2) as pool:
        drawn = pool.submit(_figures)
        executed = list(pool.map(lambda path: notebooks.executed(path)[0], paths))
        figures_by_name = drawn.result()
    for name, path in figures_by_name.items():
        files.append(File.generated(config, f"figures/{name}", abs_src_path=str(path)))
    for path, nb in zip(paths, executed):
        page, figures = notebooks.to_markdown(nb, path.stem)
        link = f"[Download the notebook]({path.name}) (it writes its outputs to a temporary folder)."
        title, _, rest = page.partition("\n")
        files.append(File.generated(config, f"notebooks/{path.stem}.md", content=f"{title}\n\n{link}\n{rest}"))
        for name, data in figures.items():
            files.append(File.generated(config, f"notebooks/{name}", content=data))
    return files
