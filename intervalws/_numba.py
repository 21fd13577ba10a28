"""The one place that sets numba options for every kernel of intervalws.

All kernels are compiled with ``cache=True`` and *never* with ``fastmath``: fastmath lets LLVM
reassociate and contract floating-point operations, which would break the outward rounding
that every certified bound relies on.

Set the environment variable ``INTERVALWS_PURE_PYTHON=1`` before importing intervalws to run
every kernel as plain Python (slow, but debuggable; the tests cover that path on small cases).

Vector width: on CPUs with AVX-512, LLVM's default tuning for recent Intel server parts
("prefer-256-bit") keeps loops at 4 doubles per instruction. Interval kernels do several
times the arithmetic of a float evaluation on the same data, so they gain from 8-wide
vectors (measured in ``benchmarks/bench_kernels.py``). Unless the user already chose CPU
features (``NUMBA_CPU_FEATURES``/``NUMBA_CPU_NAME``) or sets ``INTERVALWS_VECTOR_WIDTH=256``,
this module asks numba for the host features minus ``prefer-256-bit``. It changes only how
LLVM vectorizes, never the arithmetic (no fastmath, no contraction): every operation still
rounds to nearest and is widened outward. It has no effect when numba compiled something
before intervalws was imported (its target machine is then already set).
"""

import os

import numba

PURE_PYTHON = os.environ.get("INTERVALWS_PURE_PYTHON", "") not in ("", "0")


def _prefer_wide_vectors():
    if os.environ.get("INTERVALWS_VECTOR_WIDTH", "") == "256":
        return
    if os.environ.get("NUMBA_CPU_FEATURES") or os.environ.get("NUMBA_CPU_NAME"):
        return
    cfg = numba.core.config
    if getattr(cfg, "CPU_FEATURES", None) is not None:
        return
    try:
        import llvmlite.binding as ll
        feats = ll.get_host_cpu_features()
    except Exception:          # no feature query on this platform: keep numba's defaults
        return
    if not feats.get("avx512f"):
        return
    cfg.CPU_FEATURES = feats.flatten() + ",-prefer-256-bit"


_prefer_wide_vectors()


# -- cache invalidation across files ----------------------------------------------------------
# numba's on-disk cache invalidates a function when *its own* source file changes, not when a
# function it calls (and has compiled in) changes in another file: after an upgrade of
# interval.py, a cached krawczyk() of solve.py would keep the old interval arithmetic. For
# functions of this package, the cache stamp therefore also holds a hash of the files every
# kernel depends on. (Generated kernels carry that hash in their own source already.)
_PKG = os.path.dirname(os.path.abspath(__file__))
_DEPS = ("interval.py", "_numba.py")


def dependency_hash():
    import hashlib
    h = hashlib.sha256()
    for name in _DEPS:
        with open(os.path.join(_PKG, name), "rb") as f:
            h.update(f.read())
    return h.hexdigest()[:16]


def _install_locator():
    from numba.core import caching

    original = list(caching.CacheImpl._locator_classes)

    class DependencyStampedLocator(caching._CacheLocator):
        """Delegates to numba's own locator; the stamp adds ``dependency_hash()``."""

        def __init__(self, inner):
            self._inner = inner
            self._deps = dependency_hash()

        def ensure_cache_path(self):
            return self._inner.ensure_cache_path()

        def get_cache_path(self):
            return self._inner.get_cache_path()

        def get_source_stamp(self):
            return (self._inner.get_source_stamp(), self._deps)

        def get_disambiguator(self):
            return self._inner.get_disambiguator()

        @classmethod
        def from_function(cls, py_func, py_file):
            if not os.path.abspath(py_file).startswith(_PKG + os.sep):
                return None
            for other in original:
                loc = other.from_function(py_func, py_file)
                if loc is not None:
                    return cls(loc)
            return None

    if not any(c.__name__ == "DependencyStampedLocator" for c in original):
        caching.CacheImpl._locator_classes = [DependencyStampedLocator] + original


if not PURE_PYTHON:
    _install_locator()

__all__ = ["njit", "kernel", "prange", "PURE_PYTHON", "dependency_hash"]


_BASE = dict(cache=True, fastmath=False, nogil=True, error_model="numpy")


def njit(*args, **options):
    """Scalar helper kernels: ``@njit`` or ``@njit(inline="always")``."""
    def wrap(func):
        if PURE_PYTHON:
            return func
        opts = dict(_BASE)
        opts.update(options)
        return numba.njit(**opts)(func)

    if len(args) == 1 and callable(args[0]) and not options:
        return wrap(args[0])
    return wrap


def kernel(func):
    """Batch kernels looping over boxes with ``prange`` (parallel over the cores)."""
    if PURE_PYTHON:
        return func
    opts = dict(_BASE)
    opts["parallel"] = True
    return numba.njit(**opts)(func)


prange = range if PURE_PYTHON else numba.prange


SMALL_BATCH = 8192


def call(fn, n, *args):
    """Call a batch kernel over ``n`` boxes; small batches run on one thread (starting the
    thread pool costs more than it saves below a few thousand boxes, and much more on a
    loaded machine)."""
    if PURE_PYTHON or n >= SMALL_BATCH:
        return fn(*args)
    prev = numba.get_num_threads()
    if prev == 1:
        return fn(*args)
    numba.set_num_threads(1)
    try:
        return fn(*args)
    finally:
        numba.set_num_threads(prev)
