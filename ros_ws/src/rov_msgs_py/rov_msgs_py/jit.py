"""numba's ``njit`` when numba imports, else a decorator that leaves the function as Python.

numba is a pinned requirement; the fallback keeps the compiled modules (rov_sim's
``vehicle_jit``, ``wave_kernel`` and ``plant_jit``, rov_control's ``backup_kernel``) importable
and correct, only slow, where it is missing. ``AVAILABLE`` says which.
"""

from __future__ import annotations

from typing import Any

__all__ = ["AVAILABLE", "njit"]

try:  # pragma: no cover - exercised by whichever environment runs the tests
    from numba import njit

    AVAILABLE = True
except ImportError:  # pragma: no cover
    AVAILABLE = False

    def njit(*_a: Any, **_k: Any) -> Any:
        def wrap(f: Any) -> Any:
            return f

        return wrap
