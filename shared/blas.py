"""numpy's OpenBLAS thread pool, limited at run time (the control services' linear algebra is
batch-1 and small: a second BLAS thread only spins, on a core the control loop needs)."""

from __future__ import annotations

import ctypes
from pathlib import Path

import numpy as np

_BLAS_SET_THREADS = ("scipy_openblas_set_num_threads64_", "scipy_openblas_set_num_threads",
                     "openblas_set_num_threads64_", "openblas_set_num_threads")


def set_blas_threads(threads: int) -> bool:
    """Limit numpy's OpenBLAS to ``threads`` threads (process-wide, like
    ``torch.set_num_threads``); False where numpy's BLAS is not an OpenBLAS found next to it."""
    libs = sorted((Path(np.__file__).parent.parent / "numpy.libs").glob("lib*openblas*.so*"))
    for lib in libs:
        handle = ctypes.CDLL(str(lib))
        for name in _BLAS_SET_THREADS:
            setter = getattr(handle, name, None)
            if setter is not None:
                setter(int(threads))
                return True
    return False
