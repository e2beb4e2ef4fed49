"""Every script under tools/ still imports against the package (a refactor that moves or renames a
module or constant breaks a benchmark silently otherwise: tools/benchmark.py and profile_rhs.py
did once). Each is loaded as a module, not run: its ``__main__`` guard keeps the work out."""
from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

TOOLS = Path(__file__).resolve().parents[2] / "tools"
SCRIPTS = sorted(p for p in TOOLS.glob("*.py") if p.name != "dev.py")


@pytest.mark.parametrize("path", SCRIPTS, ids=[p.stem for p in SCRIPTS])
def test_tool_imports(path, monkeypatch):
    monkeypatch.syspath_prepend(str(TOOLS))  # the tools import each other (benchmark -> profile_rhs)
    spec = importlib.util.spec_from_file_location(f"_tool_{path.stem}", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, spec.name, module)
    spec.loader.exec_module(module)  # an ImportError or AttributeError here fails the test
