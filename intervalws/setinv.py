"""Certified set inversion: pave ``{X in box : f(X) in Y}`` for any sympy expressions.

This is the job of Codac's ``sivia`` (and of ALIAS / IBEX set inversion), done with the
generated kernels of :mod:`intervalws.codegen`: a whole frontier of boxes per kernel call
(parallel over the cores), then one compiled pass that classifies the boxes and writes the
next frontier. Use it for constraints that are not a robot model's joint limits: a det A
sign on one working mode, a distance to an obstacle, a bound on a transmission index.

What each status proves (``f`` evaluated with outward rounding, natural form intersected with
the mean-value form):

``INSIDE``     every point of the box lies in the domain of ``f`` (every sqrt/log argument in
               its domain on the whole box) and ``f(X)`` lies in ``Y`` for all of them;
``OUTSIDE``    no point of the box does (``f`` is undefined on all of it, or one component's
               enclosure misses its interval);
``UNDECIDED``  the box is no wider than ``eps`` and neither was proved;
``PENDING``    ``max_boxes`` stopped the run before the box was processed; pass the result
               as ``resume=`` to continue.

Bisection follows Codac's rule, so the two tools pave the same boxes: a box is split while
its widest side (in units of ``eps``) exceeds ``eps``, across that side, at ``ratio`` (0.49)
of its width.

>>> import sympy, intervalws as iw
>>> x, y = sympy.symbols("x y")
>>> p = iw.pave_set([x**2 + y**2], [x, y], [(-2, 2), (-2, 2)], [(0, 1)], eps=0.05)
>>> bool(p.volume("inside") <= 3.14159265 <= p.volume("inside") + p.volume("undecided"))
True
"""

import math

import numpy as np
import sympy

from ._numba import njit
from .codegen import IntervalFunction, single_use

__all__ = ["pave_set", "SetPaving"]

OUTSIDE, INSIDE, UNDECIDED, PENDING = 0, 1, 2, 3
_SPLIT = 4
STATUS_NAMES = {"outside": OUTSIDE, "inside": INSIDE, "undecided": UNDECIDED,
                "pending": PENDING}


class SetPaving:
    """Leaf boxes of :func:`pave_set`, as a struct of arrays.

    ``lower``/``upper`` (N, d), ``status`` (N,) int8 (module constants), ``variables``,
    ``eps`` (d,), ``complete`` (False when ``max_boxes`` stopped the run: the ``PENDING``
    boxes are the frontier), ``n_evaluated`` (boxes evaluated, over all runs).
    """

    def __init__(self, variables, lower, upper, status, eps, complete, n_evaluated, spec):
        self.variables = list(variables)
        self.lower = lower
        self.upper = upper
        self.status = status
        self.eps = eps
        self.complete = complete
        self.n_evaluated = n_evaluated
        self._spec = spec

    def __len__(self):
        return self.status.size

    def __repr__(self):
        return (f"SetPaving({len(self)} boxes, inside {self.volume('inside'):.6g}, undecided "
                f"{self.volume('undecided'):.6g}{'' if self.complete else ', incomplete'})")

    def volume(self, status="inside"):
        """Total volume of the boxes with ``status`` (a name or a code)."""
        code = STATUS_NAMES[status] if isinstance(status, str) else int(status)
        sel = self.status == code
        return float(np.prod(self.upper[sel] - self.lower[sel], axis=1).sum())

    def boxes(self, status="inside"):
        """(lower, upper) arrays of the boxes with ``status``."""
        code = STATUS_NAMES[status] if isinstance(status, str) else int(status)
        sel = self.status == code
        return self.lower[sel], self.upper[sel]

    def locate(self, points):
        """Status of the leaf holding each point (rows of ``points``); -1 outside the box.
        A point on a shared face gets the status of one of its boxes; all such boxes are
        sound for it (faces belong to both)."""
        pts = np.atleast_2d(np.asarray(points, dtype=float))
        out = np.full(len(pts), -1, dtype=np.int8)
        for k, p in enumerate(pts):
            hit = np.nonzero(np.all((self.lower <= p) & (p <= self.upper), axis=1))[0]
            if hit.size:
                out[k] = self.status[hit[0]]
        return out


def _pairs(name, value, n, allow_inf):
    try:
        arr = np.array([[float(a), float(b)] for a, b in value], dtype=float)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{name} must be a list of (lo, hi) pairs: {e}") from None
    if arr.shape != (n, 2):
        raise ValueError(f"{name} must hold {n} (lo, hi) pairs, got {len(arr)}")
    if np.isnan(arr).any():
        raise ValueError(f"{name} has a NaN bound: {value}")
    if not allow_inf and not np.isfinite(arr).all():
        raise ValueError(f"{name} must have finite bounds: {value}")
    bad = np.nonzero(arr[:, 0] > arr[:, 1])[0]
    if bad.size:
        raise ValueError(f"{name}[{bad[0]}] has lo > hi: {tuple(arr[bad[0]])}")
    return arr


def pave_set(exprs, variables, box, y, eps, *, ratio=0.49, max_boxes=None, resume=None):
    """Pave ``{X in box : exprs(X) in y}``; returns a :class:`SetPaving`.

    Parameters
    ----------
    exprs : sympy expressions (or strings) in ``variables``
    variables : sympy symbols (or names), the coordinates of the paved box, in order
    box : (lo, hi) per variable, finite
    y : (lo, hi) per expression; ``-inf`` / ``inf`` for one-sided constraints
    eps : positive number, or one per variable: boxes no wider than eps are not split
    ratio : where a box is bisected (fraction of its widest side, in (0, 1))
    max_boxes : stop after evaluating about this many boxes (result marked incomplete)
    resume : an incomplete result of the same call, to continue
    """
    variables = [sympy.Symbol(v) if isinstance(v, str) else v for v in variables]
    exprs = [sympy.sympify(e) for e in exprs]
    d = len(variables)
    if d == 0 or not exprs:
        raise ValueError("pave_set needs at least one variable and one expression")
    b = _pairs("box", box, d, allow_inf=False)
    yy = _pairs("y", y, len(exprs), allow_inf=True)
    ev = np.broadcast_to(np.asarray(eps, dtype=float), (d,)).copy() \
        if np.ndim(eps) == 0 or len(eps) == d else None
    if ev is None:
        raise ValueError(f"eps must be a number or one per variable ({d})")
    if not np.all(ev > 0) or not np.all(np.isfinite(ev)):
        raise ValueError(f"eps must be positive and finite, got {eps}")
    if not 0.0 < ratio < 1.0:
        raise ValueError(f"ratio must lie in (0, 1), got {ratio}")
    if max_boxes is not None and max_boxes < 1:
        raise ValueError(f"max_boxes must be >= 1, got {max_boxes}")
    spec = (tuple(map(str, variables)), tuple(exprs), b.tobytes(),
            yy.tobytes(), ev.tobytes(), float(ratio))
    fn = _function(exprs, variables)
    ylo, yhi = yy[:, 0].copy(), yy[:, 1].copy()
    k = len(exprs)
    ws = _Buffers(d, k)
    n_eval = 0
    if resume is not None:
        if not isinstance(resume, SetPaving) or resume._spec != spec:
            raise ValueError("resume= takes an incomplete SetPaving of the same pave_set call")
        pend = resume.status == PENDING
        ws.add_leaves(resume.lower[~pend], resume.upper[~pend], resume.status[~pend])
        flo, fhi = ws.frontier(resume.lower[pend].T, resume.upper[pend].T)
        n_eval = resume.n_evaluated
    else:
        flo, fhi = ws.frontier(b[:, :1], b[:, 1:])
    budget = math.inf if max_boxes is None else n_eval + max_boxes
    while flo.shape[1]:
        n = flo.shape[1]
        if n_eval >= budget:
            ws.add_leaves(flo.T, fhi.T, np.full(n, PENDING, dtype=np.int8))
            break
        out = ws.outputs(n)
        fn(flo, fhi, out=out)
        n_eval += n
        ws.reserve(n)
        nleaf, nsplit = _classify_split(flo, fhi, out[0], out[1], out[2], ylo, yhi, ev,
                                        float(ratio), ws.leaf_lo, ws.leaf_hi, ws.leaf_st,
                                        ws.nleaf, ws.next_lo, ws.next_hi, *ws.scratch(n))
        ws.nleaf += nleaf
        flo, fhi = ws.swap(2 * nsplit)
    lower, upper, status = ws.leaves()
    return SetPaving([str(v) for v in variables], lower, upper, status, ev,
                     not (status == PENDING).any(), n_eval, spec)


_FUNCTIONS = {}


def _function(exprs, variables):
    """The generated kernel of (exprs, variables), built once per process (sympy printing
    costs more than paving a small set)."""
    key = (tuple(exprs), tuple(variables))     # sympy hashes and compares structurally
    if key not in _FUNCTIONS:
        # the mean-value form only where a variable occurs twice (elsewhere the natural
        # form is already the exact range)
        _FUNCTIONS[key] = IntervalFunction(exprs, variables,
                                           mean_value=[not single_use(e) for e in exprs])
    return _FUNCTIONS[key]


class _Buffers:
    """Flat arrays reused from one frontier to the next, grown by doubling. Fresh large
    arrays cost a page fault per 4 KiB page when first written, which on this kind of
    machine is most of the cost of a classification pass."""

    def __init__(self, d, k):
        self.d, self.k = d, k
        self.cur_lo = self.cur_hi = self.next_lo = self.next_hi = np.empty(0)
        self.out_lo = self.out_hi = np.empty(0)
        self.flag = np.empty(0, np.int64)
        self.leaf_lo = self.leaf_hi = np.empty(0)
        self.leaf_st = np.empty(0, np.int8)
        self.nleaf = 0
        self._scratch = None

    @staticmethod
    def _grow(a, size, keep=0):
        if a.size >= size:
            return a
        b = np.empty(max(size, 2 * a.size), a.dtype)
        b[:keep] = a[:keep]
        return b

    def frontier(self, lo, hi):
        n = lo.shape[1]
        self.cur_lo = self._grow(self.cur_lo, self.d * n)
        self.cur_hi = self._grow(self.cur_hi, self.d * n)
        flo = self.cur_lo[:self.d * n].reshape(self.d, n)
        fhi = self.cur_hi[:self.d * n].reshape(self.d, n)
        flo[:] = lo
        fhi[:] = hi
        return flo, fhi

    def outputs(self, n):
        self.out_lo = self._grow(self.out_lo, self.k * n)
        self.out_hi = self._grow(self.out_hi, self.k * n)
        self.flag = self._grow(self.flag, n)
        return (self.out_lo[:self.k * n].reshape(self.k, n),
                self.out_hi[:self.k * n].reshape(self.k, n), self.flag[:n])

    def scratch(self, n):
        """Work arrays of _classify_split for n boxes (reused)."""
        if self._scratch is None or self._scratch[0].size < n + 1:
            m = max(n + 1, 2 * (0 if self._scratch is None else self._scratch[0].size))
            self._scratch = (np.empty(m, np.bool_), np.empty(m, np.bool_), np.empty(m),
                             np.empty(m, np.int64), np.empty(m, np.int8),
                             np.empty(m, np.int64), np.empty(m, np.int64))
        return self._scratch

    def reserve(self, n):
        """Room for n more leaves and 2 n children."""
        d, m = self.d, self.nleaf
        self.leaf_lo = self._grow(self.leaf_lo, d * (m + n), d * m)
        self.leaf_hi = self._grow(self.leaf_hi, d * (m + n), d * m)
        self.leaf_st = self._grow(self.leaf_st, m + n, m)
        self.next_lo = self._grow(self.next_lo, 2 * d * n)
        self.next_hi = self._grow(self.next_hi, 2 * d * n)

    def swap(self, n):
        self.cur_lo, self.next_lo = self.next_lo, self.cur_lo
        self.cur_hi, self.next_hi = self.next_hi, self.cur_hi
        return (self.cur_lo[:self.d * n].reshape(self.d, n),
                self.cur_hi[:self.d * n].reshape(self.d, n))

    def add_leaves(self, lo, hi, st):
        n = st.size
        self.reserve(n)
        d, m = self.d, self.nleaf
        self.leaf_lo[d * m:d * (m + n)] = np.ascontiguousarray(lo).ravel()
        self.leaf_hi[d * m:d * (m + n)] = np.ascontiguousarray(hi).ravel()
        self.leaf_st[m:m + n] = st
        self.nleaf += n

    def leaves(self):
        d, m = self.d, self.nleaf
        return (self.leaf_lo[:d * m].reshape(m, d).copy(),
                self.leaf_hi[:d * m].reshape(m, d).copy(), self.leaf_st[:m].copy())


@njit
def _classify_split(flo, fhi, olo, ohi, flag, ylo, yhi, eps, ratio, leaf_lo, leaf_hi, leaf_st,
                    m0, next_lo, next_hi, ins, outs, best, kdim, st, idx, sidx):
    """One pass over an evaluated frontier (d, n): appends the leaves (boxes proved inside or
    outside, undecided boxes no wider than eps) to the flat row-major leaf arrays from leaf
    ``m0`` on, and writes the next frontier (the other boxes, bisected: all first halves,
    then all second halves) into the flat arrays next_lo/next_hi as a (d, 2 * nsplit)
    array. Returns (number of leaves, nsplit). Written as separate simple loops without
    branches on the data, which LLVM vectorizes."""
    d, n = flo.shape
    k = ylo.size
    for i in range(n):
        ins[i] = flag[i] == 0
        outs[i] = flag[i] == 2
        best[i] = -1.0
        kdim[i] = 0
    for r in range(k):
        a = ylo[r]
        b = yhi[r]
        for i in range(n):
            lo = olo[r, i]
            hi = ohi[r, i]
            ins[i] &= (lo >= a) & (hi <= b)
            outs[i] |= (hi < a) | (lo > b)
    # the widest side in units of eps (the first on ties); split while it exceeds eps
    for j in range(d):
        e = eps[j]
        for i in range(n):
            w = (fhi[j, i] - flo[j, i]) / e
            gt = w > best[i]
            kdim[i] = j if gt else kdim[i]
            best[i] = w if gt else best[i]
    a = 0
    c = 0
    for i in range(n):
        s = np.int8(UNDECIDED)
        s = np.int8(_SPLIT) if best[i] > 1.0 else s
        s = np.int8(INSIDE) if ins[i] else s
        s = np.int8(OUTSIDE) if outs[i] else s
        st[i] = s
        sp = s == _SPLIT
        idx[a] = i
        sidx[c] = i
        a += 1 - sp
        c += sp
    for t in range(a):
        i = idx[t]
        leaf_st[m0 + t] = st[i]
        for j in range(d):
            leaf_lo[(m0 + t) * d + j] = flo[j, i]
            leaf_hi[(m0 + t) * d + j] = fhi[j, i]
    w2 = 2 * c
    for j in range(d):
        for t in range(c):
            i = sidx[t]
            x0 = flo[j, i]
            x1 = fhi[j, i]
            mid = x0 + ratio * (x1 - x0)
            here = kdim[i] == j
            next_lo[j * w2 + t] = x0
            next_hi[j * w2 + t] = mid if here else x1
            next_lo[j * w2 + c + t] = mid if here else x0
            next_hi[j * w2 + c + t] = x1
    return a, c
