"""One BLAS thread while the step loop runs.

The step loop works on matrices of a few dozen rows; OpenBLAS's threads cost
more than they save there, and far more on a loaded machine
(``benchmarks/identification.py``).  NumPy's bundled OpenBLAS exports its
thread switch; where it is not found this is a no-op.
"""

from __future__ import annotations

import contextlib
import ctypes
import glob
import os
from typing import Iterator

import numpy as np

_NAMES = (("scipy_openblas_set_num_threads64_", "scipy_openblas_get_num_threads64_"),
          ("openblas_set_num_threads64_", "openblas_get_num_threads64_"),
          ("openblas_set_num_threads", "openblas_get_num_threads"))


def _switch():
    root = os.path.dirname(np.__file__)
    for path in glob.glob(os.path.join(root, os.pardir, "numpy.libs", "*openblas*")):
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for set_name, get_name in _NAMES:
            if hasattr(lib, set_name) and hasattr(lib, get_name):
                return getattr(lib, set_name), getattr(lib, get_name)
    return None


_SWITCH = _switch()


@contextlib.contextmanager
def single_threaded_blas() -> Iterator[None]:
    """Run the block with one OpenBLAS thread (restored afterwards)."""
    if _SWITCH is None:
        yield
        return
    set_threads, get_threads = _SWITCH
    before = int(get_threads())
    set_threads(1)
    try:
        yield
    finally:
        set_threads(before)
