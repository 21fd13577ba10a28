"""The numba kernels of the solver, behind thin wrappers.

Each batch kernel works on columns (one box per column) of contiguous float64 arrays and writes
into preallocated outputs. Its public wrapper of the same name takes any array-likes, makes
them contiguous, allocates the outputs (or writes into the ones given, numpy's ``out``
convention), runs the kernel through :func:`intervalws._numba.call` and returns the outputs,
so that no caller writes ``np.ascontiguousarray``. The raw kernel stays reachable as the
wrapper's ``kernel`` attribute.

Contents:

* the parametric Krawczyk operator (:func:`krawczyk`) and its status codes ``NO_ROOT``,
  ``UNIQUE``, ``UNKNOWN``;
* the affine sheet test (:func:`affine_image`, :func:`affine_residual`,
  :func:`affine_krawczyk`, see :meth:`intervalws.problem.Problem.affine_sheets`);
* batched float solves (:func:`solve_small`) and the enclosure of determinants of interval
  matrices (:func:`interval_det`);
* the modulo-2 pi box tests (:func:`disjoint_mod`, :func:`inside_mod`,
  :func:`shift_inside`) and the two sheet kernels built on them (:func:`distinct_sheets`,
  :func:`covered_by_sheets`). They live here, in one file with every kernel that calls them,
  because numba's disk cache invalidates a kernel only when its own file changes.
"""

import numpy as np

from ._numba import call, kernel, njit, prange
from .interval import i_add, i_div, i_mul, i_sub

__all__ = ["NO_ROOT", "UNIQUE", "UNKNOWN", "SHIFT_TOL", "krawczyk", "affine_image",
           "affine_residual", "affine_krawczyk", "solve_small", "interval_det", "shift_tol",
           "disjoint_mod", "inside_mod", "shift_inside", "distinct_sheets",
           "covered_by_sheets"]

# status of a box U for a parameter box P (Krawczyk, exclusion, Problem.test):
NO_ROOT = 0   # proved: no p in P has a root in U
UNIQUE = 1    # proved: every p in P has exactly one root in U, inside the returned K
UNKNOWN = 2   # nothing proved (every root of U lies in the returned K)


def _columns(*arrays):
    return [np.ascontiguousarray(a, dtype=np.float64) for a in arrays]


def _out(given, shape, dtype=np.float64):
    if given is None:
        return np.empty(shape, dtype=dtype)
    if not (given.flags.c_contiguous and given.flags.writeable and given.shape == shape):
        raise ValueError(f"output arrays must be writeable, C-contiguous and of shape {shape}"
                         f", got shape {given.shape}")
    return given


def _wrapper(kern):
    """Decorator: the wrapper gets the raw kernel as its ``kernel`` attribute."""
    def deco(fn):
        fn.kernel = kern
        return fn
    return deco


# -- dense float linear algebra ---------------------------------------------------------------

@njit
def _pivot(w, col):
    """Partial pivoting of column ``col`` of the work array ``w`` (rows col..): swaps the row
    of the largest magnitude into place and returns that magnitude."""
    m = w.shape[0]
    piv = col
    best = abs(w[col, col])
    for r in range(col + 1, m):
        if abs(w[r, col]) > best:
            best = abs(w[r, col])
            piv = r
    if piv != col:
        for j in range(w.shape[1]):
            t = w[col, j]
            w[col, j] = w[piv, j]
            w[piv, j] = t
    return best


@njit
def _inverse(a, out):
    """Gauss-Jordan inverse with partial pivoting; returns False when (nearly) singular."""
    m = a.shape[0]
    w = np.empty((m, 2 * m))
    for i in range(m):
        for j in range(m):
            w[i, j] = a[i, j]
            w[i, m + j] = 1.0 if i == j else 0.0
    for col in range(m):
        best = _pivot(w, col)
        if not (best > 1e-300) or best != best:
            return False
        d = w[col, col]
        for j in range(2 * m):
            w[col, j] /= d
        for r in range(m):
            if r != col:
                f = w[r, col]
                if f != 0.0:
                    for j in range(2 * m):
                        w[r, j] -= f * w[col, j]
    for i in range(m):
        for j in range(m):
            v = w[i, m + j]
            if v != v or abs(v) == np.inf:
                return False
            out[i, j] = v
    return True


@kernel
def _solve_small(a, b, x, ok):
    m = b.shape[0]
    for k in prange(b.shape[1]):
        w = np.empty((m, m + 1))
        for i in range(m):
            for j in range(m):
                w[i, j] = a[i * m + j, k]
            w[i, m] = b[i, k]
        good = True
        for col in range(m):
            if not (_pivot(w, col) > 1e-300):
                good = False
                break
            for r in range(col + 1, m):
                f = w[r, col] / w[col, col]
                if f != 0.0:
                    for j in range(col, m + 1):
                        w[r, j] -= f * w[col, j]
        if good:
            for i in range(m - 1, -1, -1):
                acc = w[i, m]
                for j in range(i + 1, m):
                    acc -= w[i, j] * x[j, k]
                x[i, k] = acc / w[i, i]
                if x[i, k] != x[i, k] or abs(x[i, k]) == np.inf:
                    good = False
        ok[k] = good


@_wrapper(_solve_small)
def solve_small(a, b, x=None, ok=None):
    """Batched dense float solves ``a[:, k] x[:, k] = b[:, k]`` (``a`` row-major (m*m, K),
    ``b`` (m, K)) by Gaussian elimination with partial pivoting. Returns ``(x, ok)``;
    ``ok[k]`` is False when the matrix is (nearly) singular or the solution not finite.

    >>> x, ok = solve_small([[2.0], [0.0], [0.0], [4.0]], [[2.0], [2.0]])
    >>> x[:, 0].tolist(), ok.tolist()
    ([1.0, 0.5], [True])
    """
    a, b = _columns(a, b)
    n = b.shape[1]
    x, ok = _out(x, b.shape), _out(ok, (n,), np.bool_)
    call(_solve_small, n, a, b, x, ok)
    return x, ok


# -- Krawczyk ---------------------------------------------------------------------------------

@kernel
def _krawczyk(ulo, uhi, c, fclo, fchi, jlo, jhi, klo, khi, status):
    m = ulo.shape[0]
    nbox = ulo.shape[1]
    for k in prange(nbox):
        a = np.empty((m, m))
        y = np.empty((m, m))
        for i in range(m):
            for j in range(m):
                a[i, j] = 0.5 * jlo[i * m + j, k] + 0.5 * jhi[i * m + j, k]
        ok = _inverse(a, y)
        for i in range(m):
            klo[i, k] = ulo[i, k]
            khi[i, k] = uhi[i, k]
        if not ok:
            status[k] = 2
            continue
        inside = True
        empty = False
        for i in range(m):
            # c_i - sum_j Y_ij Fc_j
            s_lo = c[i, k]
            s_hi = c[i, k]
            for j in range(m):
                p_lo, p_hi = i_mul(y[i, j], y[i, j], fclo[j, k], fchi[j, k])
                s_lo, s_hi = i_sub(s_lo, s_hi, p_lo, p_hi)
            # + sum_j (delta_ij - sum_l Y_il J_lj) (U_j - c_j)
            for j in range(m):
                e_lo = 1.0 if i == j else 0.0
                e_hi = e_lo
                for l in range(m):
                    p_lo, p_hi = i_mul(y[i, l], y[i, l], jlo[l * m + j, k], jhi[l * m + j, k])
                    e_lo, e_hi = i_sub(e_lo, e_hi, p_lo, p_hi)
                d_lo, d_hi = i_sub(ulo[j, k], uhi[j, k], c[j, k], c[j, k])
                p_lo, p_hi = i_mul(e_lo, e_hi, d_lo, d_hi)
                s_lo, s_hi = i_add(s_lo, s_hi, p_lo, p_hi)
            if not (s_lo > ulo[i, k] and s_hi < uhi[i, k]):
                inside = False
            lo_ = max(s_lo, ulo[i, k])
            hi_ = min(s_hi, uhi[i, k])
            if lo_ > hi_:
                empty = True
            else:
                klo[i, k] = lo_
                khi[i, k] = hi_
        if empty:
            status[k] = 0
        elif inside:
            status[k] = 1
        else:
            status[k] = 2


@_wrapper(_krawczyk)
def krawczyk(ulo, uhi, c, fclo, fchi, jlo, jhi, klo=None, khi=None, status=None):
    """Parametric Krawczyk operator over a batch of boxes (columns).

    ``ulo, uhi, c``: (m, K) boxes and their centres; ``fclo, fchi``: (m, K) enclosure of
    ``G(P, c)``; ``jlo, jhi``: (m*m, K) enclosure of ``dG/dU(P, U)`` (row-major). Returns
    ``(klo, khi, status)``: ``K ∩ U`` and a status per box, ``NO_ROOT`` (no root in U),
    ``UNIQUE`` (exactly one root in U for every parameter, ``K ⊂ int U``) or ``UNKNOWN``.

    >>> klo, khi, st = krawczyk([[0.0]], [[2.0]], [[1.0]], [[0.0]], [[0.0]], [[1.0]], [[1.0]])
    >>> st.tolist() == [UNIQUE], klo[0, 0] <= 1.0 <= khi[0, 0]
    (True, True)
    """
    ulo, uhi, c, fclo, fchi, jlo, jhi = _columns(ulo, uhi, c, fclo, fchi, jlo, jhi)
    n = ulo.shape[1]
    klo, khi = _out(klo, ulo.shape), _out(khi, ulo.shape)
    status = _out(status, (n,), np.int64)
    call(_krawczyk, n, ulo, uhi, c, fclo, fchi, jlo, jhi, klo, khi, status)
    return klo, khi, status


# -- the affine sheet test --------------------------------------------------------------------

@kernel
def _affine_image(plo, phi, pm, c, z, elo, ehi, vlo, vhi):
    m = c.shape[0]
    dp = plo.shape[0]
    for k in prange(c.shape[1]):
        for i in range(m):
            s_lo, s_hi = i_add(c[i, k], c[i, k], elo[i, k], ehi[i, k])
            for j in range(dp):
                d_lo, d_hi = i_sub(plo[j, k], phi[j, k], pm[j, k], pm[j, k])
                zz = z[i * dp + j, k]
                p_lo, p_hi = i_mul(zz, zz, d_lo, d_hi)
                s_lo, s_hi = i_add(s_lo, s_hi, p_lo, p_hi)
            vlo[i, k] = s_lo
            vhi[i, k] = s_hi


@_wrapper(_affine_image)
def affine_image(plo, phi, pm, c, z, elo, ehi, vlo=None, vhi=None):
    """``V = c + Z (P - pm) + E`` per column: the box hull of the affine map of the
    parameter box ``P`` (``z`` row-major (m*dp, K); ``c``, ``pm`` float points). Returns
    ``(vlo, vhi)``."""
    plo, phi, pm, c, z, elo, ehi = _columns(plo, phi, pm, c, z, elo, ehi)
    vlo, vhi = _out(vlo, c.shape), _out(vhi, c.shape)
    call(_affine_image, c.shape[1], plo, phi, pm, c, z, elo, ehi, vlo, vhi)
    return vlo, vhi


@kernel
def _affine_residual(h0lo, h0hi, jplo, jphi, julo, juhi, z, plo, phi, pm, y, rlo, rhi):
    m = h0lo.shape[0]
    dp = plo.shape[0]
    for k in prange(h0lo.shape[1]):
        h_lo = np.empty(m)
        h_hi = np.empty(m)
        for i in range(m):
            s_lo = h0lo[i, k]
            s_hi = h0hi[i, k]
            for j in range(dp):
                # M_ij = JP_ij + sum_l JU_il Z_lj
                e_lo = jplo[i * dp + j, k]
                e_hi = jphi[i * dp + j, k]
                for l in range(m):
                    zz = z[l * dp + j, k]
                    p_lo, p_hi = i_mul(julo[i * m + l, k], juhi[i * m + l, k], zz, zz)
                    e_lo, e_hi = i_add(e_lo, e_hi, p_lo, p_hi)
                d_lo, d_hi = i_sub(plo[j, k], phi[j, k], pm[j, k], pm[j, k])
                p_lo, p_hi = i_mul(e_lo, e_hi, d_lo, d_hi)
                s_lo, s_hi = i_add(s_lo, s_hi, p_lo, p_hi)
            h_lo[i] = s_lo
            h_hi[i] = s_hi
        for i in range(m):
            s_lo = 0.0
            s_hi = 0.0
            for j in range(m):
                yy = y[i * m + j, k]
                p_lo, p_hi = i_mul(yy, yy, h_lo[j], h_hi[j])
                s_lo, s_hi = i_add(s_lo, s_hi, p_lo, p_hi)
            rlo[i, k] = s_lo
            rhi[i, k] = s_hi


@_wrapper(_affine_residual)
def affine_residual(h0lo, h0hi, jplo, jphi, julo, juhi, z, plo, phi, pm, y, rlo=None,
                    rhi=None):
    """``R = Y (h0 + (JP + JU Z)(P - pm))``: an enclosure of ``Y G(p, c + Z (p - pm))``
    for every ``p`` in ``P`` (mean-value form in ``p``; ``JP``, ``JU`` enclose the
    Jacobians over ``P x V``, ``h0`` encloses ``G(pm, c)``). Returns ``(rlo, rhi)``."""
    args = _columns(h0lo, h0hi, jplo, jphi, julo, juhi, z, plo, phi, pm, y)
    shape = args[0].shape
    rlo, rhi = _out(rlo, shape), _out(rhi, shape)
    call(_affine_residual, shape[1], *args, rlo, rhi)
    return rlo, rhi


@kernel
def _affine_krawczyk(rlo, rhi, y, jlo, jhi, r, klo, khi, ok):
    m = rlo.shape[0]
    for k in prange(rlo.shape[1]):
        good = True
        for i in range(m):
            s_lo, s_hi = -rhi[i, k], -rlo[i, k]
            for j in range(m):
                e_lo = 1.0 if i == j else 0.0
                e_hi = e_lo
                for l in range(m):
                    yy = y[i * m + l, k]
                    p_lo, p_hi = i_mul(yy, yy, jlo[l * m + j, k], jhi[l * m + j, k])
                    e_lo, e_hi = i_sub(e_lo, e_hi, p_lo, p_hi)
                p_lo, p_hi = i_mul(e_lo, e_hi, -r[j, k], r[j, k])
                s_lo, s_hi = i_add(s_lo, s_hi, p_lo, p_hi)
            klo[i, k] = s_lo
            khi[i, k] = s_hi
            if not (s_lo > -r[i, k] and s_hi < r[i, k]):
                good = False
        ok[k] = good


@_wrapper(_affine_krawczyk)
def affine_krawczyk(rlo, rhi, y, jlo, jhi, r, klo=None, khi=None, ok=None):
    """``K = -R + (I - Y J)[-r, r]`` per column and ``ok`` = ``K ⊂ int [-r, r]``; returns
    ``(klo, khi, ok)``.

    With ``R`` enclosing ``Y H(p, 0)`` and ``J`` the Jacobian of ``e -> H(p, e)`` over
    ``[-r, r]``, this is Krawczyk's test of ``H(p, .)`` at the centre 0 of ``[-r, r]``: ``ok``
    proves exactly one zero in ``[-r, r]``, inside ``K``, for every ``p``. With ``R = 0`` it
    tests the regularity of every matrix of ``J``: ``|I - Y A| r < r`` componentwise."""
    rlo, rhi, y, jlo, jhi, r = _columns(rlo, rhi, y, jlo, jhi, r)
    n = rlo.shape[1]
    klo, khi = _out(klo, rlo.shape), _out(khi, rlo.shape)
    ok = _out(ok, (n,), np.bool_)
    call(_affine_krawczyk, n, rlo, rhi, y, jlo, jhi, r, klo, khi, ok)
    return klo, khi, ok


# -- determinants of interval matrices --------------------------------------------------------

@njit
def _ival_det_inplace(alo, ahi, m):
    """Interval Gaussian elimination (pivot: largest mignitude); returns (lo, hi) of det."""
    dlo, dhi = 1.0, 1.0
    sign = 1.0
    for col in range(m):
        piv = -1
        best = 0.0
        for r in range(col, m):
            mig = 0.0 if alo[r, col] <= 0.0 <= ahi[r, col] else min(abs(alo[r, col]),
                                                                     abs(ahi[r, col]))
            if mig > best:
                best = mig
                piv = r
        if piv < 0:
            return -np.inf, np.inf
        if piv != col:
            sign = -sign
            for j in range(m):
                t = alo[col, j]
                alo[col, j] = alo[piv, j]
                alo[piv, j] = t
                t = ahi[col, j]
                ahi[col, j] = ahi[piv, j]
                ahi[piv, j] = t
        plo, phi = alo[col, col], ahi[col, col]
        dlo, dhi = i_mul(dlo, dhi, plo, phi)
        for r in range(col + 1, m):
            f_lo, f_hi = i_div(alo[r, col], ahi[r, col], plo, phi)
            for j in range(col + 1, m):
                p_lo, p_hi = i_mul(f_lo, f_hi, alo[col, j], ahi[col, j])
                alo[r, j], ahi[r, j] = i_sub(alo[r, j], ahi[r, j], p_lo, p_hi)
    if sign < 0:
        return -dhi, -dlo
    return dlo, dhi


@kernel
def _interval_det(alo, ahi, dlo, dhi):
    mm = alo.shape[0]
    m = int(round(mm ** 0.5))
    for k in prange(alo.shape[1]):
        a = np.empty((m, m))
        y = np.empty((m, m))
        for i in range(m):
            for j in range(m):
                a[i, j] = 0.5 * alo[i * m + j, k] + 0.5 * ahi[i * m + j, k]
        if not _inverse(a, y):
            dlo[k], dhi[k] = -np.inf, np.inf
            continue
        ylo = np.empty((m, m))
        yhi = np.empty((m, m))
        blo = np.empty((m, m))
        bhi = np.empty((m, m))
        for i in range(m):
            for j in range(m):
                ylo[i, j] = y[i, j]
                yhi[i, j] = y[i, j]
                s_lo, s_hi = 0.0, 0.0
                for l in range(m):
                    p_lo, p_hi = i_mul(y[i, l], y[i, l], alo[l * m + j, k], ahi[l * m + j, k])
                    s_lo, s_hi = i_add(s_lo, s_hi, p_lo, p_hi)
                blo[i, j] = s_lo
                bhi[i, j] = s_hi
        n_lo, n_hi = _ival_det_inplace(blo, bhi, m)
        d_lo, d_hi = _ival_det_inplace(ylo, yhi, m)
        dlo[k], dhi[k] = i_div(n_lo, n_hi, d_lo, d_hi)


@_wrapper(_interval_det)
def interval_det(alo, ahi, dlo=None, dhi=None):
    """det of interval matrices given row-major in columns (m*m, K): preconditioned by the
    inverse Y of the midpoint matrix, det A = det(Y A) / det(Y), both by interval Gaussian
    elimination (sound; tight when the boxes are small). Returns ``(dlo, dhi)``, (K,) each.

    >>> lo, hi = interval_det([[2.0], [0.0], [0.0], [3.0]], [[2.0], [0.0], [0.0], [3.0]])
    >>> bool(lo[0] <= 6.0 <= hi[0])
    True
    """
    alo, ahi = _columns(alo, ahi)
    n = alo.shape[1]
    dlo, dhi = _out(dlo, (n,)), _out(dhi, (n,))
    call(_interval_det, n, alo, ahi, dlo, dhi)
    return dlo, dhi


# -- boxes modulo 2 pi ------------------------------------------------------------------------
# A periodic coordinate of period T (exactly 2 pi) is a circle: two intervals A and B meet
# modulo T when A ∩ (B + k T) is not empty for some integer k; A lies in B modulo T when
# A ⊂ B + k T for some k. Boxes are products, so both questions are asked coordinate by
# coordinate, each coordinate with its own k. In floats, T is the double nearest 2 pi and
# ``b + k T`` is rounded: each shifted bound is therefore moved by ``shift_tol`` in the
# direction that keeps the answer proven:
#   * "disjoint" (a proof that two sheets hold distinct solutions) is answered only when the
#     gap to every shift of B exceeds the tolerance: the tolerance makes disjointness harder;
#   * "inside" (a proof that the roots of A are the solution of sheet B) is answered only
#     when A lies inside every shift of B shrunk by the tolerance: it makes containment
#     harder;
#   * the opposite questions ("may meet", "not proven inside") are the negations, so they
#     err on the other side, as a candidate test must.
# With period 0 (a coordinate that is not an angle) only k = 0 exists and no rounding occurs:
# the comparisons are exact.

# the absolute slack on shifted bounds: float 2 pi and the float sums are within 1e-15 of the
# exact values for magnitudes below 1e6 (and shift_tol grows with larger magnitudes)
SHIFT_TOL = 1e-9
# bounds beyond this magnitude are not compared modulo the period (answers stay unproven)
_HUGE = 2.0 ** 50


@njit
def shift_tol(x, s):
    """The slack on ``x + s`` (``s`` = k times the float period): at least the rounding error
    of ``fl(fl(x + s) -+ tol)`` against the exact ``x + 2 pi k``. That error is below
    ``2 u |x| + 4 u |s| + u tol`` (``u = 2**-53``: the float period is within ``u 2 pi``
    of 2 pi, and three roundings follow), so ``8 u (|x| + |s|)`` bounds it; ``SHIFT_TOL``
    dominates for magnitudes up to about 1e6. Works on floats and on arrays."""
    return np.maximum(SHIFT_TOL, 2.0 ** -50 * (np.abs(x) + np.abs(s)))


@njit
def _comparable(alo, ahi, blo, bhi):
    """Bounds that the modulo test may compare: finite and not huge."""
    for v in (alo, ahi, blo, bhi):
        if not abs(v) < _HUGE:
            return False
    return True


@njit
def _apart(alo, ahi, blo, bhi, t):
    """Proved: ``[alo, ahi]`` and ``[blo, bhi] + k t`` are disjoint for every integer k (for
    ``t == 0``: k = 0 only)."""
    if not (ahi < blo or alo > bhi):
        return False
    if t == 0.0:
        return True
    # an interval as wide as the period covers the circle
    if not (_comparable(alo, ahi, blo, bhi) and ahi - alo < t and bhi - blo < t):
        return False
    # B + k t can meet A only for (alo - bhi) / t <= k <= (ahi - blo) / t: outside
    # [kmin, kmax] the gap is about one period at least (far more than any rounding)
    kmin = np.floor((alo - bhi) / t)
    kmax = np.ceil((ahi - blo) / t)
    k = kmin
    while k <= kmax:
        if k != 0.0:
            s = k * t
            if not (ahi < blo + s - shift_tol(blo, s) or alo > bhi + s + shift_tol(bhi, s)):
                return False
        k += 1.0
    return True


@njit
def _within(alo, ahi, blo, bhi, t):
    """Proved: ``[alo, ahi] ⊂ [blo, bhi] + k t`` for some integer k (for ``t == 0``: k = 0)."""
    if alo >= blo and ahi <= bhi:
        return True
    if t == 0.0 or not _comparable(alo, ahi, blo, bhi):
        return False
    # B + k t can hold A only for (ahi - bhi) / t <= k <= (alo - blo) / t: outside
    # [kmin, kmax] A sticks out of it by about one period at least (for a B wider than
    # several periods only the first few shifts are tried: the answer may stay unproven)
    kmin = np.floor((ahi - bhi) / t)
    kmax = min(np.ceil((alo - blo) / t), kmin + 8.0)
    k = kmin
    while k <= kmax:
        if k != 0.0:
            s = k * t
            if alo >= blo + s + shift_tol(blo, s) and ahi <= bhi + s - shift_tol(bhi, s):
                return True
        k += 1.0
    return False


@njit
def _disjoint_rows(alo, ahi, blo, bhi, period, out):
    for r in range(alo.shape[0]):
        res = False
        for i in range(alo.shape[1]):
            if _apart(alo[r, i], ahi[r, i], blo[r, i], bhi[r, i], period[i]):
                res = True
                break
        out[r] = res


@njit
def _inside_rows(alo, ahi, blo, bhi, period, out):
    for r in range(alo.shape[0]):
        res = True
        for i in range(alo.shape[1]):
            if not _within(alo[r, i], ahi[r, i], blo[r, i], bhi[r, i], period[i]):
                res = False
                break
        out[r] = res


def _rows(alo, ahi, blo, bhi, period):
    arrs = np.broadcast_arrays(*(np.asarray(a, dtype=np.float64)
                                 for a in (alo, ahi, blo, bhi)))
    one = arrs[0].ndim == 1
    # copies, not views: numba types a broadcast view as a writeable array, which numpy
    # warns about (FutureWarning) for a single box
    arrs = [np.array(np.atleast_2d(a), order="C") for a in arrs]
    m = arrs[0].shape[1]
    period = np.array(np.broadcast_to(np.asarray(period, dtype=np.float64), (m,)), order="C")
    return arrs, period, one


def disjoint_mod(alo, ahi, blo, bhi, period):
    """Boxes A and B proved disjoint modulo the periods: some coordinate ``i`` separates
    ``A_i`` from ``B_i + k period[i]`` for every integer k (period 0: k = 0).

    ``alo, ahi, blo, bhi``: (m,) or (K, m) arrays (rows are boxes, broadcast against each
    other); ``period``: (m,), 2 pi for angles and 0 otherwise. Returns a bool, or a (K,) bool
    array. Sound: True only when proved (shifted bounds are compared with the slack
    :func:`shift_tol`); False also when the boxes are merely too close to tell.

    >>> import numpy as np
    >>> t = [2 * np.pi]
    >>> bool(disjoint_mod([3.0], [3.1], [-3.3], [-3.2], t))   # [-3.3, -3.2] + 2 pi
    False
    >>> bool(disjoint_mod([3.0], [3.1], [-3.0], [-2.9], t))
    True
    """
    (alo, ahi, blo, bhi), period, one = _rows(alo, ahi, blo, bhi, period)
    out = np.empty(alo.shape[0], dtype=np.bool_)
    _disjoint_rows(alo, ahi, blo, bhi, period, out)
    return bool(out[0]) if one else out


def inside_mod(alo, ahi, blo, bhi, period):
    """Box A proved inside box B modulo the periods: every ``A_i ⊂ B_i + k_i period[i]``
    for some integers ``k_i`` (period 0: k_i = 0). Arguments and result as in
    :func:`disjoint_mod`; True only when proved.

    >>> import numpy as np
    >>> bool(inside_mod([3.1], [3.2], [-3.2], [-3.0], [2 * np.pi]))
    True
    """
    (alo, ahi, blo, bhi), period, one = _rows(alo, ahi, blo, bhi, period)
    out = np.empty(alo.shape[0], dtype=np.bool_)
    _inside_rows(alo, ahi, blo, bhi, period, out)
    return bool(out[0]) if one else out


def shift_inside(lo, hi, k, period):
    """The box ``[lo, hi]`` shifted by ``k * period`` (integers ``k`` per coordinate, arrays
    broadcast), rounded *inward*: the result lies inside the exact shifted box, so every
    statement proved for all of the exact box (one root at most, a regular Jacobian) holds
    on it, and a root proved inside it lies in the exact box. Coordinates with ``k == 0``
    are returned unchanged."""
    lo, hi = np.asarray(lo, np.float64), np.asarray(hi, np.float64)
    s = np.asarray(k, np.float64) * np.asarray(period, np.float64)
    move = s != 0
    return (np.where(move, lo + s + shift_tol(lo, s), lo),
            np.where(move, hi + s - shift_tol(hi, s), hi))


# -- sheet kernels (on the modulo tests) ------------------------------------------------------

@njit
def _disj(alo, ahi, a, blo, bhi, b, m, period):
    """Columns a and b proved disjoint modulo the periods (see :func:`disjoint_mod`)."""
    for i in range(m):
        if _apart(alo[i, a], ahi[i, a], blo[i, b], bhi[i, b], period[i]):
            return True
    return False


@njit
def distinct_sheets(cand_owner, clo, chi, cklo, ckhi, sh_start, sh_stop, slo, shi, sklo,
                    skhi, accept, period):
    """Accept candidate sheets (in order) when, for every accepted sheet of the same owner,
    K_new ∩ C_old = ∅ and K_old ∩ C_new = ∅ (for periodic unknowns: modulo 2 pi, so that two
    sheets never hold the same solution modulo 2 pi). Existing sheets are given per owner by
    the [sh_start, sh_stop) ranges of the sorted arrays; accepted candidates are checked
    against each other too (candidates must be sorted by owner). Arrays are columns, as the
    solver state keeps them (the caller, ``sheets.add_sheets``, passes contiguous ones)."""
    m = clo.shape[0]
    n = clo.shape[1]
    first = 0
    for c in range(n):
        o = cand_owner[c]
        if c > 0 and cand_owner[c - 1] != o:
            first = c
        ok = True
        for s in range(sh_start[o], sh_stop[o]):
            if not (_disj(cklo, ckhi, c, slo, shi, s, m, period)
                    and _disj(sklo, skhi, s, clo, chi, c, m, period)):
                ok = False
                break
        if ok:
            for c2 in range(first, c):
                if accept[c2]:
                    if not (_disj(cklo, ckhi, c, clo, chi, c2, m, period)
                            and _disj(cklo, ckhi, c2, clo, chi, c, m, period)):
                        ok = False
                        break
        accept[c] = ok


@njit
def covered_by_sheets(pend_owner, plo, phi, sh_start, sh_stop, slo, shi, out, period):
    """Pending boxes (columns) proved inside a sheet's C of their owner (for periodic
    unknowns: modulo 2 pi, see :func:`inside_mod`; a root there is the sheet's solution)."""
    m = plo.shape[0]
    for k in range(plo.shape[1]):
        o = pend_owner[k]
        res = False
        for s in range(sh_start[o], sh_stop[o]):
            inside = True
            for i in range(m):
                if not _within(plo[i, k], phi[i, k], slo[i, s], shi[i, s], period[i]):
                    inside = False
                    break
            if inside:
                res = True
                break
        out[k] = res
