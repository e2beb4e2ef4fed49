"""The example notebooks of docs/notebooks/: each runs top to bottom in a fresh python3 kernel
without a cell error (each ends in assert cells that check its own result against something
derived independently in the notebook), is stored without outputs, and uses only the public API.

Each notebook is executed once per test session (tools/notebooks.py): by the site build of
tests/project/test_docs.py, which runs first, or else here; the executed copy is kept in
build/docs-notebooks/, where the docs build takes it from instead of executing it again.
"""
from __future__ import annotations

import re
import sys
from pathlib import Path

import nbformat
import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tools"))
import notebooks as nbs  # noqa: E402

# issue 20 item 2: a run and its channels, modes/root locus/critical speed, a study, a design,
# profiles and conicity, frequency against time domain
REQUIRED = ["run_channels", "stability", "study", "design", "profiles", "frequency_vs_time"]
INTERNAL = re.compile(r"^\s*(from\s+mbsrail\.|import\s+mbsrail\.)", re.M)
AXIS_LABEL = re.compile(r"\b(?:xlabel|ylabel|label)\s*=\s*f?\"([^\"]*)\"")


def _code(path: Path) -> list:
    return [c for c in nbformat.read(path, as_version=4).cells if c.cell_type == "code"]


def test_the_example_notebooks_are_stored_without_outputs_and_use_the_public_api():
    assert set(REQUIRED) <= {p.stem for p in nbs.notebooks()}
    for path in nbs.notebooks():
        nbformat.validate(nbformat.read(path, as_version=4))
        code = _code(path)
        assert all(not c.outputs and c.execution_count is None for c in code), f"{path.name}: clear the outputs"
        assert any(re.search(r"^\s*assert ", c.source, re.M) for c in code), f"{path.name} asserts nothing"
        source = "\n".join(c.source for c in code)
        assert not INTERNAL.search(source), f"{path.name} imports an internal module: {INTERNAL.search(source)}"


def test_every_axis_label_of_the_notebooks_has_a_unit():
    for path in nbs.notebooks():
        for c in _code(path):
            for line in c.source.splitlines():
                if "xlabel" in line or "ylabel" in line or "colorbar" in line:
                    labels = AXIS_LABEL.findall(line)
                    assert labels, f"{path.name}: an axis label this check cannot read: {line.strip()}"
                    bad = [text for text in labels if not re.search(r"\[[^\]]+\]", text)]
                    assert not bad, f"{path.name}: axis labels without a [unit]: {bad}"


@pytest.mark.slow
@pytest.mark.parametrize("path", nbs.notebooks(), ids=lambda p: p.stem)
def test_notebook_runs_without_a_cell_error(path):
    # executed in this session: by the site build of tests/project/test_docs.py if it ran first, else here;
    # raises nbclient's CellExecutionError on the first failing cell
    nb, seconds = nbs.executed(path, this_session=True)
    assert nb.metadata["mbsrail"]["session"] == nbs.SESSION
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert all(c.execution_count for c in code)
    assert not [o for c in code for o in c.outputs if o.output_type == "error"]
    ansi = [o["text"][:200] for c in code for o in c.outputs if "\x1b[" in o.get("text", "")]
    assert not ansi, f"terminal escape codes in the outputs (shown as-is on the page): {ansi}"
    figures = [o for c in code for o in c.outputs if "image/png" in o.get("data", {})]
    assert figures or "plt." not in "".join(c.source for c in code), f"{path.name}: no figure was rendered"
    print(f"{path.stem}: {seconds:.1f} s")
