"""Engines integrate a :class:`~mbsrail.model.Model` and return a :class:`~mbsrail.results.RunResult`.

``simulate(model, progress=None, on_chunk=None)`` is the one contract; :func:`get_engine` maps
``simulation.engine`` to a module, imported lazily so the reference engine never imports Exudyn.
"""
from __future__ import annotations

import importlib

ENGINES = {"reference": "mbsrail.engines.reference", "exudyn": "mbsrail.engines.exudyn_engine"}


def get_engine(name: str):
    return importlib.import_module(ENGINES[name])
