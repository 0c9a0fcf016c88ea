"""Make numba's TBB threading layer loadable from a pip-installed ``tbb``.

numba's threaded kernels (``parallel=True``) prefer Intel TBB, whose work stealing keeps
its speed when another process holds a core; its OpenMP layer's barrier collapses then
(benchmarks/bench_env.py: N = 1024 plant steps ran ~4x faster with TBB than with OpenMP
on a loaded 2-core machine).  pip puts ``libtbb.so.12`` in ``<prefix>/lib``, which the
dynamic loader does not search inside a virtual environment, so numba silently falls back
to OpenMP.  Loading the library once, globally, before numba picks its layer fixes that.
Without the ``tbb`` package (or off Linux) this does nothing.
"""

from __future__ import annotations

import ctypes
import glob
import os
import sys


def preload_tbb() -> bool:
    """Load ``libtbb.so.12`` from the environment's lib directory; True if loaded."""
    if not sys.platform.startswith("linux"):
        return False
    for prefix in dict.fromkeys((sys.prefix, sys.base_prefix)):
        for path in sorted(glob.glob(os.path.join(prefix, "lib", "libtbb.so.12*"))):
            try:
                ctypes.CDLL(path, mode=ctypes.RTLD_GLOBAL)
                return True
            except OSError:
                continue
    return False


TBB_PRELOADED = preload_tbb()
