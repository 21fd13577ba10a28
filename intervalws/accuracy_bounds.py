"""Certified pose-error bounds on boxes: the computation behind :mod:`intervalws.accuracy`.

The error model (:class:`JointError`), the kernels of A = dF/dX, B = dF/drho and the
second-order term of the IKP (:class:`ErrorKernels`), the interval linear solver
(:func:`interval_solve`), the pose-error enclosure of a batch of boxes (:func:`pose_error`),
the joint velocities and accelerations along a path (:func:`joint_jet`) and the condition
number enclosure (:func:`condition_enclosure`). What they prove is in the docstring of
:mod:`intervalws.accuracy`. All arrays are batches: one column (or leading index) per box.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import sympy

from .codegen import IntervalFunction, enclose_constant
from .errors import ModelError
from .kinematics import kernel_on_disk, run_kernel
from .parser import parse_expression

__all__ = ["JointError", "ErrorKernels", "error_kernels", "evaluate_kernel", "interval_solve",
           "jacobian_enclosure", "pose_error", "joint_jet", "condition_enclosure", "pose_axes"]

_FILE = "<accuracy>"
_REL = 2.0 ** -51
_TINY = 2.0 ** -971
_INF = math.inf


# --------------------------------------------------------------------------------------
# interval arithmetic on numpy arrays (outward rounding as intervalws.interval: every
# computed bound is moved outward by (|x| + 2^-971) 2^-51 >= 1 ulp; NaN gives the whole line)
# --------------------------------------------------------------------------------------

def _dn(x):
    with np.errstate(invalid="ignore", over="ignore"):
        r = x - (np.abs(x) + _TINY) * _REL
    return np.where(r == r, r, -_INF)


def _up(x):
    with np.errstate(invalid="ignore", over="ignore"):
        r = x + (np.abs(x) + _TINY) * _REL
    return np.where(r == r, r, _INF)


def _add(a, b):
    with np.errstate(invalid="ignore", over="ignore"):
        return _dn(a[0] + b[0]), _up(a[1] + b[1])


def _neg(a):
    return -a[1], -a[0]


def _sub(a, b):
    return _add(a, _neg(b))


def _mul(a, b):
    with np.errstate(invalid="ignore", over="ignore"):
        p = (a[0] * b[0], a[0] * b[1], a[1] * b[0], a[1] * b[1])
    lo = np.minimum(np.minimum(p[0], p[1]), np.minimum(p[2], p[3]))
    hi = np.maximum(np.maximum(p[0], p[1]), np.maximum(p[2], p[3]))
    return _dn(lo), _up(hi)       # a NaN (0 * inf) propagates through min/max: whole line


def _mag(a):
    return np.maximum(np.abs(a[0]), np.abs(a[1]))


def _mig(a):
    return np.where((a[0] <= 0) & (a[1] >= 0), 0.0, np.minimum(np.abs(a[0]), np.abs(a[1])))


def _sqr(a):
    lo = _mig(a)
    hi = _mag(a)
    with np.errstate(over="ignore", invalid="ignore"):
        return np.maximum(_dn(lo * lo), 0.0), _up(hi * hi)


def _abs(a):
    return _mig(a), _mag(a)


def _sqrt(a):
    with np.errstate(invalid="ignore"):
        lo = np.sqrt(np.maximum(a[0], 0.0))
        hi = np.sqrt(np.maximum(a[1], 0.0))
    return np.maximum(_dn(lo), 0.0), _up(hi)


def _div(a, b):
    """a / b; the whole line where b holds 0."""
    zero = (b[0] <= 0) & (b[1] >= 0)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        p = (a[0] / b[0], a[0] / b[1], a[1] / b[0], a[1] / b[1])
    lo = np.minimum(np.minimum(p[0], p[1]), np.minimum(p[2], p[3]))
    hi = np.maximum(np.maximum(p[0], p[1]), np.maximum(p[2], p[3]))
    lo, hi = _dn(lo), _up(hi)
    return np.where(zero, -_INF, lo), np.where(zero, _INF, hi)


def _point_times(c, a):
    """Point c times interval a (same shapes)."""
    with np.errstate(invalid="ignore", over="ignore"):
        p, q = c * a[0], c * a[1]
    return _dn(np.minimum(p, q)), _up(np.maximum(p, q))


def _matmul(M, v):
    """Interval matrix (N, m, n) times interval matrix (N, n, r): (N, m, r)."""
    n = M[0].shape[2]
    acc = None
    for k in range(n):
        t = _mul((M[0][:, :, k:k + 1], M[1][:, :, k:k + 1]),
                 (v[0][:, k:k + 1, :], v[1][:, k:k + 1, :]))
        acc = t if acc is None else _add(acc, t)
    return acc


def _pmatmul(C, M):
    """Point matrix (N, m, m) times interval matrix (N, m, r)."""
    m = C.shape[2]
    acc = None
    for k in range(m):
        t = _point_times(C[:, :, k:k + 1], (M[0][:, k:k + 1, :], M[1][:, k:k + 1, :]))
        acc = t if acc is None else _add(acc, t)
    return acc


def interval_solve(Alo, Ahi, Blo, Bhi):
    """Enclosure of ``{X : A X = B, A ∈ [A], B ∈ [B]}`` (column by column).

    Preconditioned interval Gaussian elimination: with ``C`` the float inverse of mid(A),
    every solution of ``A X = B`` solves ``(C A) X = C B``, and ``C [A]``, ``C [B]`` are
    enclosed with outward rounding; elimination without pivoting on ``C [A]`` (close to the
    identity) fails when a pivot holds 0.

    Parameters
    ----------
    Alo, Ahi : (N, m, m) arrays
    Blo, Bhi : (N, m, r) arrays

    Returns
    -------
    Xlo, Xhi : (N, m, r), ``-inf``/``inf`` where the elimination failed
    ok : (N,) bool

    Examples
    --------
    >>> import numpy as np
    >>> A = np.array([[[2.0, 1.0], [1.0, 3.0]]])
    >>> b = np.array([[[1.0], [2.0]]])
    >>> lo, hi, ok = interval_solve(A, A, b, b)
    >>> bool(ok[0]) and bool(np.all(lo[0, :, 0] <= [0.2, 0.6])) and bool(np.all(hi[0, :, 0] >= [0.2, 0.6]))
    True
    """
    Alo = np.asarray(Alo, float)
    Ahi = np.asarray(Ahi, float)
    Blo = np.asarray(Blo, float)
    Bhi = np.asarray(Bhi, float)
    N, m, _ = Alo.shape
    finite = np.all(np.isfinite(Alo) & np.isfinite(Ahi), axis=(1, 2))
    with np.errstate(invalid="ignore", over="ignore"):
        mid = np.where(finite[:, None, None], 0.5 * Alo + 0.5 * Ahi, 0.0)
    eye = np.broadcast_to(np.eye(m), mid.shape)
    with np.errstate(all="ignore"):
        cond = np.linalg.cond(np.where(finite[:, None, None], mid, eye))
    good = finite & np.isfinite(cond) & (cond < 1e14)
    C = np.linalg.inv(np.where(good[:, None, None], mid, eye))
    M = _pmatmul(C, (Alo, Ahi))
    R = _pmatmul(C, (Blo, Bhi))
    Mlo, Mhi = M[0].copy(), M[1].copy()
    Rlo, Rhi = R[0].copy(), R[1].copy()
    ok = good.copy()
    for k in range(m):
        piv = (Mlo[:, k, k], Mhi[:, k, k])
        ok &= (piv[0] > 0) | (piv[1] < 0)
        for i in range(k + 1, m):
            f = _div((Mlo[:, i, k], Mhi[:, i, k]), piv)
            f2 = (f[0][:, None], f[1][:, None])
            if k + 1 < m:
                t = _mul(f2, (Mlo[:, k, k + 1:], Mhi[:, k, k + 1:]))
                Mlo[:, i, k + 1:], Mhi[:, i, k + 1:] = _sub((Mlo[:, i, k + 1:],
                                                              Mhi[:, i, k + 1:]), t)
            t = _mul(f2, (Rlo[:, k, :], Rhi[:, k, :]))
            Rlo[:, i, :], Rhi[:, i, :] = _sub((Rlo[:, i, :], Rhi[:, i, :]), t)
    Xlo = np.empty_like(Rlo)
    Xhi = np.empty_like(Rhi)
    for k in range(m - 1, -1, -1):
        s = (Rlo[:, k, :], Rhi[:, k, :])
        for j in range(k + 1, m):
            t = _mul((Mlo[:, k, j][:, None], Mhi[:, k, j][:, None]), (Xlo[:, j, :], Xhi[:, j, :]))
            s = _sub(s, t)
        x = _div(s, (Mlo[:, k, k][:, None], Mhi[:, k, k][:, None]))
        Xlo[:, k, :], Xhi[:, k, :] = x
    ok &= np.all(np.isfinite(Xlo) & np.isfinite(Xhi), axis=(1, 2))
    Xlo[~ok] = -_INF
    Xhi[~ok] = _INF
    return Xlo, Xhi, ok


# --------------------------------------------------------------------------------------
# the joint-error model
# --------------------------------------------------------------------------------------

class JointError:
    """Joint-error half-widths ``e_i`` (see the module docstring).

    ``constant`` is the (n,) array of ``e_i`` when the error is a constant box, else None;
    ``k`` is a (3, n) list of sympy coefficients otherwise.

    Examples
    --------
    >>> import intervalws as iw
    >>> m = iw.load_model("orthoglide")
    >>> JointError(m, 1e-5).constant.tolist()
    [1e-05, 1e-05, 1e-05]
    >>> JointError(m, {"k1": "1/250000", "k2": "1/2000000",
    ...                "k3": ["1/8000000", "33/250000000", "1/500000000"]}).constant is None
    True
    """

    def __init__(self, model, spec):
        self.model = model
        self.n = len(model.joints)
        self.names = list(model.joint_names)
        self.vel = [sympy.Symbol(f"{n}_dot") for n in self.names]
        self.acc = [sympy.Symbol(f"{n}_ddot") for n in self.names]
        self.variables = list(model.pose) + list(model.joints) + self.vel + self.acc
        self.constant = None
        self.k = None
        self.spec = spec
        if isinstance(spec, dict):
            bad = [key for key in spec if key not in ("k1", "k2", "k3")]
            if bad:
                raise ModelError(_FILE, f"joint_error.{bad[0]}", "unknown key; the error model "
                                 "is {'k1': ..., 'k2': ..., 'k3': ...} (dRho_i = k1i + "
                                 "k2i rho_i' + k3i rho_i'')")
            self.k = [self._coeffs(spec.get(key, 0), f"joint_error.{key}")
                      for key in ("k1", "k2", "k3")]
            if all(c.is_number for row in self.k[1:] for c in row) and \
                    all(c == 0 for row in self.k[1:] for c in row) and \
                    all(c.is_number for c in self.k[0]):
                self.constant = np.array([enclose_constant(c)[1] for c in self.k[0]])
            else:
                self._f = IntervalFunction([c for row in self.k for c in row], self.variables,
                                           mean_value=False)
        else:
            vals = self._coeffs(spec, "joint_error")
            self.constant = np.array([enclose_constant(c)[1] for c in vals])

    def _coeffs(self, value, field):
        if isinstance(value, (list, tuple, np.ndarray)):
            vals = list(value)
            if len(vals) != self.n:
                raise ModelError(_FILE, field, f"expected one value per joint "
                                 f"({', '.join(self.names)}), got {len(vals)}")
        else:
            vals = [value] * self.n
        out = []
        syms = {s.name: s for s in self.variables}
        syms.update(self.model.parameter_symbols)
        values = {self.model.parameter_symbols[k]: v for k, v in self.model.parameters.items()}
        for i, v in enumerate(vals):
            f = f"{field}[{i}]" if isinstance(value, (list, tuple, np.ndarray)) else field
            if isinstance(v, bool) or v is None:
                raise ModelError(_FILE, f, f"expected a number or an expression, got {v!r}")
            if isinstance(v, str):
                e = parse_expression(v, syms, file=_FILE, field=f)
            elif isinstance(v, (int, float, np.integer, np.floating)):
                if not math.isfinite(float(v)):
                    raise ModelError(_FILE, f, f"value {v} is not finite")
                e = sympy.Integer(int(v)) if isinstance(v, (int, np.integer)) else \
                    sympy.Rational(repr(float(v)))
            elif isinstance(v, sympy.Basic):
                e = v
            else:
                raise ModelError(_FILE, f, f"expected a number or an expression, got "
                                 f"{type(v).__name__}")
            e = sympy.sympify(e).xreplace(values)
            extra = [s for s in e.free_symbols if s not in self.variables]
            if extra:
                raise ModelError(_FILE, f, f"unknown name '{extra[0]}'; allowed: pose, joint "
                                 f"names, <joint>_dot, <joint>_ddot")
            if e.is_number:
                lo, hi = enclose_constant(e)
                if not (math.isfinite(lo) and math.isfinite(hi)):
                    raise ModelError(_FILE, f, f"value {v} is not a finite real number")
                if hi < 0:
                    raise ModelError(_FILE, f, f"negative error coefficient {v}: the "
                                     "coefficients are magnitudes (>= 0)")
                if lo < 0:
                    raise ModelError(_FILE, f, f"error coefficient {v} may be negative")
            out.append(e)
        return out

    def enclose(self, X, Q, Qd, Qdd):
        """Half-widths ``(elo, ehi)`` (n, N) from enclosures (lo, hi) of the pose (d, N),
        joints, velocities and accelerations (n, N)."""
        N = X[0].shape[1]
        if self.constant is not None:
            e = np.repeat(self.constant[:, None], N, axis=1)
            return e.copy(), e.copy()
        lo = np.vstack([X[0], Q[0], Qd[0], Qdd[0]])
        hi = np.vstack([X[1], Q[1], Qd[1], Qdd[1]])
        klo, khi, flag = evaluate_kernel(self._f, lo, hi)
        n = self.n
        if np.any(klo < 0):
            i = int(np.nonzero(np.any(klo < 0, axis=1))[0][0])
            if np.any(khi[i] < 0):
                raise ModelError(_FILE, f"joint_error.k{i // n + 1}[{i % n}]",
                                 "the error coefficient is negative along the motion")
        k = [(_mig(c), _mag(c)) for c in ((klo[j * n:(j + 1) * n], khi[j * n:(j + 1) * n])
                                         for j in range(3))]
        e = k[0]
        e = _add(e, _mul(k[1], _abs(Qd)))
        e = _add(e, _mul(k[2], _abs(Qdd)))
        bad = flag != 0
        e = (np.where(bad, 0.0, np.maximum(e[0], 0.0)), np.where(bad, _INF, e[1]))
        return e


def evaluate_kernel(f, lo, hi):
    """Run a generated kernel: as Python on small batches (no compilation; its scalar
    interval operations are the compiled ones), compiled on large ones (over 4,000 boxes)
    or when it is in numba's disk cache (:func:`intervalws.kinematics.run_kernel`)."""
    return run_kernel(f, lo, hi, np.shape(lo)[1] > 4000 or kernel_on_disk(f.fn))


# --------------------------------------------------------------------------------------
# the model side: A, B, the second-order term of the IKP
# --------------------------------------------------------------------------------------

class ErrorKernels:
    def __init__(self, model):
        if model.passive or model.constraints:
            raise ModelError(model.file, "passive", "accuracy supports models without passive "
                             "joints and constraints (A and B square in the pose and joints)")
        self.model = model
        self.X = list(model.pose)
        self.Q = list(model.joints)
        self.d, self.n = len(self.X), len(self.Q)
        if self.d != self.n or len(model.equations) != self.n:
            raise ModelError(model.file, "equations", f"{len(model.equations)} equations, "
                             f"{self.d} pose coordinates, {self.n} joints: accuracy needs a "
                             "square system")
        self.A = sympy.Matrix(model.equations).jacobian(self.X)
        self.B = sympy.Matrix(model.equations).jacobian(self.Q)
        V = self.X + self.Q
        self.V = V
        self.ab = IntervalFunction(list(self.A) + list(self.B), V, mean_value=True)
        self.Xd = [sympy.Symbol(f"{s.name}_dot") for s in self.X]
        self.Qd = [sympy.Symbol(f"{s.name}_dot") for s in self.Q]
        w = sympy.Matrix(self.Xd + self.Qd)
        h = []
        for e in model.equations:
            H = sympy.hessian(e, V)
            h.append(sympy.expand((w.T * H * w)[0, 0]))
        self.h = IntervalFunction(h, V + self.Xd + self.Qd, mean_value=False)
        self._float = None

    def AB(self, X, Q):
        lo = np.vstack([X[0], Q[0]])
        hi = np.vstack([X[1], Q[1]])
        olo, ohi, flag = evaluate_kernel(self.ab, lo, hi)
        N = lo.shape[1]
        bad = flag != 0
        olo[:, bad], ohi[:, bad] = -_INF, _INF
        m = self.n
        A = (olo[:m * m].T.reshape(N, m, m), ohi[:m * m].T.reshape(N, m, m))
        B = (olo[m * m:].T.reshape(N, m, m), ohi[m * m:].T.reshape(N, m, m))
        return A, B

    def float_AB(self, x, q):
        """Float A, B at points (d, N), (n, N): (N, m, m) each (for tests and sampling)."""
        if self._float is None:
            self._float = sympy.lambdify(self.V, list(self.A) + list(self.B), "numpy")
        vals = self._float(*x, *q)
        N = x.shape[1]
        m = self.n
        arr = np.array([np.broadcast_to(np.asarray(v, float), (N,)) for v in vals])
        return arr[:m * m].T.reshape(N, m, m), arr[m * m:].T.reshape(N, m, m)


_KIN = {}


def error_kernels(model):
    key = (model.name, tuple(map(str, model.equations)), tuple(model.pose_names),
           tuple(model.joint_names))
    if key not in _KIN:
        _KIN[key] = ErrorKernels(model)
    return _KIN[key]


# --------------------------------------------------------------------------------------
# pose-error enclosures over a batch of boxes
# --------------------------------------------------------------------------------------

def _vec(a):
    """(k, N) interval -> (N, k, 1)."""
    return a[0].T[:, :, None], a[1].T[:, :, None]


def _unvec(a):
    return a[0][:, :, 0].T, a[1][:, :, 0].T


def jacobian_enclosure(kin, X, Q, AB=None):
    """[J] ⊇ {-A^-1 B} over the boxes: (N, d, n) lo, hi and ok."""
    A, B = kin.AB(X, Q) if AB is None else AB
    Jlo, Jhi, ok = interval_solve(A[0], A[1], -B[1], -B[0])
    return (Jlo, Jhi), ok


def _norm_vertices(J, e, axes):
    """max over the vertices v of [-e, e] of sup |[J] v| (rows ``axes``): (N,)."""
    N, d, n = J[0].shape
    best = np.zeros(N)
    Jl, Jh = J[0][:, axes, :], J[1][:, axes, :]
    if n > 12:                      # too many vertices: the per-axis bound
        w = np.einsum("Nij,jN->Ni", np.maximum(np.abs(Jl), np.abs(Jh)), e)
        return _up(np.sqrt(np.sum(w * w, axis=1)))
    for signs in itertools.product((1.0, -1.0), repeat=n - 1):
        s = np.array((1.0,) + signs)          # v and -v give the same norm
        v = s[:, None] * e                     # (n, N)
        y = None
        for k in range(n):
            t = _point_times(v[k][:, None], (Jl[:, :, k], Jh[:, :, k]))
            y = t if y is None else _add(y, t)
        m = _mag(y)
        with np.errstate(over="ignore", invalid="ignore"):
            nrm = _up(np.sqrt(_up(np.sum(_up(m * m), axis=1)) * (1 + 4 * len(axes) * _REL)))
        best = np.maximum(best, nrm)
    return best


def _gauss_step(kin, X, Q, e, r, axes):
    """One test of the theorem with D = [-r, r]: [J'] by interval Gauss over
    (X + D, Q + E). Returns (per-axis bound, norm bound of the proved ones, proved, finite)."""
    n = kin.n
    E = (-e, e)
    J2, ok2 = jacobian_enclosure(kin, _add(X, (-r, r)), _add(Q, E))
    with np.errstate(invalid="ignore", over="ignore"):
        b2 = _up(np.einsum("Nij,jN->iN", _mag(J2), e) * (1 + 4 * n * _REL))
    inside = ok2 & np.all(b2 < r, axis=0)
    bn = _norm_vertices((J2[0][inside], J2[1][inside]), e[:, inside], axes)
    return b2, bn, inside, ok2 & np.all(np.isfinite(b2), axis=0)


def _krawczyk_step(kin, X, Q, e, r, axes):
    """The same test in Krawczyk form (Rump's theorem): with C = mid([A'])^-1, every
    continued solution dX in D satisfies dX = -C B' dRho + (I - C A') dX, so it lies in
    K = -C [B'] E + (I - C [A']) D; K ⊂ int D proves that C and every A' in [A'] are regular
    (Rump), and the theorem of the module docstring follows with K in place of [J'] E. The
    norm: |dX| <= max over vertices v of sup |-C [B'] v| + |(I - C [A']) D| (convex in dRho)."""
    n, d = kin.n, kin.d
    E = (-e, e)
    A, B = kin.AB(_add(X, (-r, r)), _add(Q, E))
    N = A[0].shape[0]
    fin = np.all(np.isfinite(A[0]) & np.isfinite(A[1]) & np.isfinite(B[0]) &
                 np.isfinite(B[1]), axis=(1, 2))
    with np.errstate(invalid="ignore", over="ignore"):
        mid = np.where(fin[:, None, None], 0.5 * A[0] + 0.5 * A[1], np.eye(d))
    with np.errstate(all="ignore"):
        cond = np.linalg.cond(mid)
    fin &= np.isfinite(cond) & (cond < 1e14)
    C = np.linalg.inv(np.where(fin[:, None, None], mid, np.eye(d)))
    CA = _pmatmul(C, A)
    eye = np.broadcast_to(np.eye(d), CA[0].shape)
    IR = _sub((eye, eye), CA)
    CB = _pmatmul(C, B)
    with np.errstate(invalid="ignore", over="ignore"):
        R = _up(np.einsum("Nij,jN->iN", _mag(IR), r) * (1 + 4 * d * _REL))
        z = _up(np.einsum("Nij,jN->iN", _mag(CB), e) * (1 + 4 * n * _REL))
        b2 = _up(z + R)
    b2[:, ~fin] = _INF
    inside = fin & np.all(b2 < r, axis=0)
    # the norm over the proved ones
    Rin = R[:, inside]
    CBl, CBh = CB[0][inside][:, axes, :], CB[1][inside][:, axes, :]
    ein = e[:, inside]
    best = np.zeros(int(inside.sum()))
    for signs in itertools.product((1.0, -1.0), repeat=n - 1):
        sv = np.array((1.0,) + signs)
        v = sv[:, None] * ein
        y = None
        for k in range(n):
            t = _point_times(v[k][:, None], (CBl[:, :, k], CBh[:, :, k]))
            y = t if y is None else _add(y, t)
        m = _up(_mag(y) + Rin[axes].T)
        with np.errstate(over="ignore", invalid="ignore"):
            nrm = _up(np.sqrt(_up(np.sum(_up(m * m), axis=1)) * (1 + 4 * len(axes) * _REL)))
        best = np.maximum(best, nrm)
    return b2, best, inside, fin & np.all(np.isfinite(b2), axis=0)


def pose_error(kin, X, Q, e, axes=None, AB=None):
    """Both error measures over boxes.

    Parameters
    ----------
    kin : the model side (``error_kernels(model)``)
    X, Q : (lo, hi) enclosures of the pose (d, N) and the joints (n, N) (the nominal
        configurations: every pair ``(X0, rho0)`` with ``F = 0`` in the box is covered)
    e : (lo, hi) of the joint-error half-widths (n, N)
    axes : indices of the pose coordinates in the norm (default all)

    Returns
    -------
    dict: ``rss`` (lo, hi) (d, N) per axis and ``rss_norm`` (lo, hi) (N,); ``linear`` (d, N)
    and ``linear_norm`` (N,) upper bounds of the linearized worst case; ``bound`` (d, N) and
    ``bound_norm`` (N,) certified upper bounds of the true error (``inf`` where not proved);
    ``ok`` (N,) where the bound is finite.
    """
    d, n = kin.d, kin.n
    axes = list(range(d)) if axes is None else list(axes)
    N = X[0].shape[1]
    AB = kin.AB(X, Q) if AB is None else AB
    J, okJ = jacobian_enclosure(kin, X, Q, AB)
    # (a) seed 001: dx_j^2 = sum_i J_ji^2 e_i^2
    e2 = _sqr((e[0].T[:, None, :], e[1].T[:, None, :]))          # (N, 1, n)
    terms = _mul(_sqr(J), e2)                                   # (N, d, n)
    s = (terms[0][:, :, 0], terms[1][:, :, 0])
    for k in range(1, n):
        s = _add(s, (terms[0][:, :, k], terms[1][:, :, k]))
    rss = _sqrt((s[0].T, s[1].T))                               # (d, N)
    tot = (s[0][:, axes[0]], s[1][:, axes[0]])
    for j in axes[1:]:
        tot = _add(tot, (s[0][:, j], s[1][:, j]))
    rss_norm = _sqrt(tot)
    # (b) linear worst case and the certified bound with the second-order remainder
    ehi = e[1]
    magJ = _mag(J)
    with np.errstate(invalid="ignore", over="ignore"):
        lin = _up(np.einsum("Nij,jN->iN", magJ, ehi) * (1 + 4 * n * _REL))
    lin[:, ~okJ] = _INF
    lin_norm = _norm_vertices(J, ehi, axes)
    lin_norm[~okJ] = _INF
    bound = np.full((d, N), _INF)
    bound_norm = np.full(N, _INF)
    ok = np.zeros(N, bool)
    todo = np.nonzero(okJ & np.all(np.isfinite(ehi), axis=0))[0]
    r0 = 1.5 * lin[:, todo] + 1e-300
    for method in (_gauss_step, _krawczyk_step):     # the second where the first fails
        idx, r = todo, r0
        for _ in range(5):
            if idx.size == 0:
                break
            Xs = (X[0][:, idx], X[1][:, idx])
            Qs = (Q[0][:, idx], Q[1][:, idx])
            b2, bn, inside, fine = method(kin, Xs, Qs, ehi[:, idx], r, axes)
            g = idx[inside]
            bound[:, g] = b2[:, inside]
            bound_norm[g] = bn
            ok[g] = True
            keep = ~inside & fine
            idx = idx[keep]
            r = 1.5 * np.maximum(b2[:, keep], r[:, keep]) + 1e-300
        left = ~ok[todo]
        todo, r0 = todo[left], r0[:, left]
    return dict(rss=rss, rss_norm=rss_norm, linear=lin, linear_norm=lin_norm, bound=bound,
                bound_norm=bound_norm, ok=ok, J=J, okJ=okJ)


def pose_axes(model, axes):
    names = list(model.pose_names)
    if axes is None:
        return list(range(len(names)))
    bad = [a for a in axes if a not in names]
    if bad:
        raise ModelError(_FILE, "axes", f"unknown pose coordinate '{bad[0]}'; the model's are "
                         f"({', '.join(names)})")
    return [names.index(a) for a in axes]


def joint_jet(kin, X, Xd, Xdd, Q, AB):
    """rho' and rho'' over the boxes (implicit differentiation of F(X(t), rho(t)) = 0)."""
    A, B = AB
    r = _matmul(A, _vec(Xd))
    Qd_lo, Qd_hi, ok1 = interval_solve(B[0], B[1], -r[1], -r[0])
    Qd = _unvec((Qd_lo, Qd_hi))
    lo = np.vstack([X[0], Q[0], Xd[0], Qd[0]])
    hi = np.vstack([X[1], Q[1], Xd[1], Qd[1]])
    hlo, hhi, flag = evaluate_kernel(kin.h, lo, hi)
    hlo[:, flag != 0], hhi[:, flag != 0] = -_INF, _INF
    r2 = _add(_matmul(A, _vec(Xdd)), _vec((hlo, hhi)))
    Qdd_lo, Qdd_hi, ok2 = interval_solve(B[0], B[1], -r2[1], -r2[0])
    return Qd, _unvec((Qdd_lo, Qdd_hi)), ok1 & ok2


def condition_enclosure(kin, X, Q):
    """Certified enclosure (lo, hi) (N,) of Angeles' Frobenius condition number
    ``kappa_F(J) = (1/n) |J|_F |J^-1|_F`` of ``J = -A^-1 B`` over the boxes (1 at an isotropic
    posture, >= 1, inf near a singularity); ``J^-1 = -B^-1 A``."""
    A, B = kin.AB(X, Q)
    J, okJ = jacobian_enclosure(kin, X, Q, (A, B))
    Ilo, Ihi, okI = interval_solve(B[0], B[1], -A[1], -A[0])
    n = kin.n

    def fro2(M):
        s2 = _sqr(M)
        N = s2[0].shape[0]
        acc = (np.zeros(N), np.zeros(N))
        for i in range(n):
            for j in range(n):
                acc = _add(acc, (s2[0][:, i, j], s2[1][:, i, j]))
        return acc
    p = _mul(fro2(J), fro2((Ilo, Ihi)))
    k = _sqrt(p)
    lo = _dn(k[0] / n)
    hi = _up(k[1] / n)
    bad = ~(okJ & okI)
    lo = np.where(bad, 1.0, np.maximum(lo, 1.0))     # kappa_F >= 1 always
    hi = np.where(bad, _INF, hi)
    return lo, hi
