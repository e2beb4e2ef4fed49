"""Suspension design: constrained optimisation, Pareto fronts and global sensitivity over an
evaluation interface (:mod:`.evaluate`), on Dask. The command is :mod:`mbsrail.commands.design`
(``mbsrail design``)."""
from __future__ import annotations
