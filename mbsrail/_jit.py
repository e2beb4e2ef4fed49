"""The project's one numba entry point.

``njit`` honours ``numba.config.DISABLE_JIT`` at decoration time, so the benchmark can import the
very same physics as plain Python (the baseline a user would otherwise write) in one process.
"""
from __future__ import annotations

import numba


def njit(func):
    """``numba.njit`` with on-disk caching (a second process loads instead of compiling)."""
    if numba.config.DISABLE_JIT:
        return func
    return numba.njit(cache=True, error_model="numpy")(func)
