"""The project's one numba entry point.

``njit`` honours ``numba.config.DISABLE_JIT`` at decoration time, so the benchmark can import the
very same physics as plain Python (the baseline a user would otherwise write) in one process.
"""
from __future__ import annotations

import sys

import numba


def _init_target_without_scipy_linalg() -> None:
    """Initialise numba's CPU target (what its first compile or cache load does) while
    ``scipy.linalg`` cannot be imported.

    numba's ``np.arraymath`` probes for BLAS at import by importing ``scipy.linalg`` (0.2 s, a
    fifth of a reference run's command); the probe only chooses the np.correlate/np.convolve
    kernel, which mbsrail does not use, and np.dot/np.linalg in compiled code still import
    scipy.linalg when they are compiled. A process that already imported it is left alone."""
    if "scipy.linalg" in sys.modules or numba.config.DISABLE_JIT:
        return
    from numba.core.registry import cpu_target  # lazy: numba 670 ms at import (tools/import_costs.py)

    sys.modules["scipy.linalg"] = None  # type: ignore[assignment]  # import raises ImportError
    try:
        cpu_target.target_context.refresh()
    except Exception:  # a different numba: its own first call does the work
        pass
    finally:
        del sys.modules["scipy.linalg"]


_init_target_without_scipy_linalg()


def njit(func=None, *, inline: str = "never"):
    """``numba.njit`` with on-disk caching (a second process loads instead of compiling).
    ``@njit(inline="always")``: numba inlines the function into its callers' IR (a stage of a
    hot kernel kept callable on its own, without the cost of a call and its tuple return)."""
    if func is None:
        return lambda f: njit(f, inline=inline)
    if numba.config.DISABLE_JIT:
        return func
    return numba.njit(cache=True, error_model="numpy", inline=inline)(func)
