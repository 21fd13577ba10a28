"""The one place that sets numba options for every kernel of intervalws.

All kernels are compiled with ``cache=True`` and *never* with ``fastmath``: fastmath lets LLVM
reassociate and contract floating-point operations, which would break the outward rounding
that every certified bound relies on.

Set the environment variable ``INTERVALWS_PURE_PYTHON=1`` before importing intervalws to run
every kernel as plain Python (slow, but debuggable; the tests cover that path on small cases).
"""

import os

import numba

__all__ = ["njit", "kernel", "prange", "PURE_PYTHON"]

PURE_PYTHON = os.environ.get("INTERVALWS_PURE_PYTHON", "") not in ("", "0")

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
