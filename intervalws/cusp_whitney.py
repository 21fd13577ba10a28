"""Cusps of one operation mode certified from approximate points by the Whitney system,
without compiled kernels (``iw.certify_cusps``).

For a model (or one operation mode of it) with DKP unknowns ``X`` (n of them), equations
``F(X, q) = 0`` and ``A = dF/dX``, on a joint slice with two free joints, the determinant-free
Whitney system in ``(free joints, X, v, w)`` is::

    F = 0,   A v = 0,   (w^T A)_i = 0 for i != k,   w^T D^2_X F[v, v] = 0,
    v_k = 1,  w_l = 1   (substituted: v and w normalised by one component each).

It is square (3n equations, 3n unknowns): ``(w^T A)_k = 0`` follows from ``A v = 0`` and
``v_k = 1`` (``w^T A v = 0``). At a root, ``v != 0`` spans ``ker A`` and ``w != 0`` the left
kernel; where ``rank A = n - 1``, ``d(det A)[v] = c w^T D^2F[v, v]`` with ``c != 0``, so the last
equation is the tangency of the kernel to the singular set: the root is a cusp of the joint
projection. ``K(Z)`` inside ``Z`` (below) also proves every Jacobian of the system over ``Z``
nonsingular, and at a root with ``rank A <= n - 2`` it is singular (a second kernel
direction of ``v`` and one of ``w``, with zero ``k``-th and ``l``-th components, change only the
last equation), so a certified root has rank ``n - 1``: a Krawczyk box holding exactly one
root of the system holds exactly one cusp (with its normalised kernels in the box's ``v``, ``w`` ranges), and two
enclosures with disjoint ``(joints, X)`` projections are two cusps.

Unlike the ``S_k`` systems of :mod:`intervalws.cusps` (``det A`` and ``adj A``), this system
holds only the equations of the mode given, so it stays regular where the configuration set
of several modes is singular (two modes crossing: the 4 OM2 cusps of the 3-RPS slice
rho1 = 3 lie on the transition curve, where every ``S_k`` of the leg-angle model vanishes).

Procedure per start point: ``v``, ``w`` from the SVD of ``A`` (float), the normalising
components ``k``, ``l`` the largest; float Newton, then mpmath Newton at ``dps`` digits; then
the Krawczyk test ``K(Z) = m - Y G(m) + (I - Y G'(Z))(Z - m)`` in ``mpmath.iv`` (outward
rounded interval arithmetic at ``dps`` digits; the model's constants enter as exact sympy
numbers printed as interval operations) on the box ``Z`` of radius ``radius (1 + |z|)`` around
the refined point ``m``: ``K(Z)`` inside the interior of ``Z`` proves exactly one root in
``Z``. The reported enclosure is ``K(Z)`` (within ``Z``), rounded outward to floats. Nothing is
compiled: the expressions are lambdified to Python (the float, mpmath and interval forms).

Start points: given (dicts or rows over the joint and pose names, or the undecided boxes
and cusps of a :class:`CuspResult` of the same model and slice, taken at their centres), or
``starts`` random points of the domain (seeded) moved onto the configuration set by
Gauss-Newton with the free joints free, then Newton on the Whitney system. The certified
cusps are cusps; the list is not proven complete (``complete`` is False).
"""

import time

import mpmath
import numpy as np
import sympy
from sympy.printing.pycode import MpmathPrinter

from .cuspboxes import exact_number
from .cusps import CuspResult
from .codegen import enclose_constant
from .errors import InputError

__all__ = ["WhitneySystem", "certify_cusps"]

_IV_FUNCTIONS = ("sqrt", "sin", "cos", "tan", "exp", "log", "pi", "e")


def _iv_namespace():
    ns = {name: getattr(mpmath.iv, name) for name in _IV_FUNCTIONS}
    ns["mpf"] = mpmath.iv.mpf
    return ns


def _lambdify_iv(args, exprs):
    """exprs as a Python function of interval arguments: every number an exact sympy number
    or a named constant (pi, e) is printed as mpf(p)/mpf(q), sqrt(..), pi: mpmath.iv
    operations, outward rounded. Only the mpmath.iv names are in the namespace, so a function
    without an interval form fails (NameError) instead of evaluating at a point."""
    for e in exprs:
        for f in e.atoms(sympy.Function):
            if type(f).__name__ not in _IV_FUNCTIONS:
                raise InputError(f"certify_cusps: no interval form for {type(f).__name__}")
        if e.atoms(sympy.Float):
            raise InputError("certify_cusps: a floating-point constant in the equations; "
                             "give exact numbers")
    printer = MpmathPrinter({"fully_qualified_modules": False, "inline": True,
                             "allow_unknown_functions": False})
    return sympy.lambdify(args, exprs, modules=[_iv_namespace()], printer=printer)


class WhitneySystem:
    """The Whitney cusp systems of one model (or operation mode) on a joint slice.

    ``square(k, l)`` is ``(unknowns, G)`` for the normalisation ``v_k = 1``, ``w_l = 1``;
    ``functions(k, l, kind)`` its numpy, mpmath or mpmath.iv form (values, Jacobian)."""

    def __init__(self, model, slice, mode=None):
        self.base = model
        model = model.operation_mode(mode) if mode is not None else model
        self.model, self.mode = model, mode
        slice = dict(slice or {})
        for name in slice:
            if name not in model.joint_names:
                raise InputError(f"slice: {name!r} is not an actuated joint of {model.name}")
        self.fixed = {q: exact_number(v, f"slice[{q}]") for q, v in slice.items()}
        self.free = [q for q in model.joints if q.name not in self.fixed]
        if len(self.free) != 2:
            raise InputError(f"certify_cusps: the slice leaves {len(self.free)} free joints; "
                             "cusp points need exactly 2")
        subs = {q: self.fixed[q.name] for q in model.joints if q.name in self.fixed}
        self.X = list(model.dkp_unknowns)
        self.F = [sympy.expand(e.xreplace(subs)) for e in model.F]
        n = self.n = len(self.X)
        if len(self.F) != n:
            raise InputError(f"{model.name}: {len(self.F)} equations in {n} DKP unknowns; "
                             "certify_cusps needs a square model (choose an operation mode)")
        self.A = sympy.Matrix(self.F).jacobian(self.X)
        self.v = sympy.symbols(f"_v0:{n}")
        self.w = sympy.symbols(f"_w0:{n}")
        self.Av = list(self.A * sympy.Matrix(self.v))
        self.wA = list(sympy.Matrix(self.w).T * self.A)
        hess = [sympy.hessian(e, self.X) for e in self.F]
        vv = sympy.Matrix(self.v)
        self.tangency = sympy.expand(sum(
            (self.w[i] * (vv.T * hess[i] * vv)[0, 0] for i in range(n)), sympy.S.Zero))
        self.names = [q.name for q in self.free] + [x.name for x in self.X]
        self._cache = {}

    def full(self, kind):
        """(G, G') of the unnormalised system in (free joints, X, v, w): rows F, A v,
        w^T A, w^T D^2F[v, v] (3n + 1); lambdified once per kind ('numpy', 'mpmath',
        'iv'), G' as a flat row-major list."""
        if kind not in self._cache:
            U = self.free + self.X + list(self.v) + list(self.w)
            G = self.F + self.Av + self.wA + [self.tangency]
            jac = [e for row in sympy.Matrix(G).jacobian(U).tolist() for e in row]
            lam = _lambdify_iv if kind == "iv" else (
                lambda a, e: sympy.lambdify(a, e, kind))
            self._cache[kind] = (lam(U, G), lam(U, jac))
        return self._cache[kind]

    def functions(self, k, l, kind, rows=None):
        """(G, G') of the square system v_k = w_l = 1 (3n unknowns: free joints, X, v
        without v_k, w without w_l; equations F, A v, (w^T A)_i for i != k, the tangency),
        as functions of the 3n unknowns; ``rows`` = 2n: the fold system F, A v in
        (free joints, X, v without v_k)."""
        n, fG, fJ = self.n, *self.full(kind)
        one = 1 if kind == "numpy" else (mpmath.iv.mpf(1) if kind == "iv" else mpmath.mpf(1))
        width = 2 + 3 * n
        cols = [j for j in range(width) if j not in (2 + n + k, 2 + 2 * n + l)]
        keep = [i for i in range(3 * n + 1) if i != 2 * n + k]
        if rows is not None:
            cols, keep = cols[:2 + 2 * n - 1], list(range(rows))

        def expand(z):
            u = list(z[:2 + n + k]) + [one] + list(z[2 + n + k:2 + 2 * n - 1])
            rest = list(z[2 + 2 * n - 1:]) if rows is None else [0] * (n - 1)
            return u + rest[:l] + [one] + rest[l:]

        def G(*z):
            g = fG(*expand(z))
            return [g[i] for i in keep]

        def J(*z):
            j = fJ(*expand(z))
            return [j[i * width + c] for i in keep for c in cols]
        return G, J

    def config_functions(self):
        """numpy (F, dF/d(free, X), A) in (free joints, X)."""
        if "config" not in self._cache:
            U = self.free + self.X
            JF = sympy.Matrix(self.F).jacobian(U)
            self._cache["config"] = (
                sympy.lambdify(U, self.F, "numpy"),
                sympy.lambdify(U, [e for r in JF.tolist() for e in r], "numpy"),
                sympy.lambdify(U, [e for r in self.A.tolist() for e in r], "numpy"))
        return self._cache["config"]


def _batch(values, N):
    return np.array([np.broadcast_to(np.asarray(e, float), (N,)) for e in values])


def _to_manifold(system, Z, iters=30):
    """Gauss-Newton (minimum-norm steps, vectorised) of the points Z (N, 2 + n) onto F = 0
    with the free joints free; returns the rows that reach |F| < 1e-10."""
    fF, fJ, _ = system.config_functions()
    return _gauss_newton(fF, fJ, Z, iters)


def _to_fold(system, P, iters=30):
    """Gauss-Newton (minimum-norm, vectorised) of configurations P (N, 2 + n) onto the fold
    set F = 0, A v = 0 (v from the SVD of A, normalised by its largest component); returns
    the rows (free joints, X) that reach it."""
    out = []
    groups = {}
    for p in P:
        k, _, z = _initial(system, p)
        groups.setdefault(k, []).append(z[:2 + 2 * system.n - 1])
    for k, zs in groups.items():
        fG, fJ = system.functions(k, 0, "numpy", rows=2 * system.n)
        out.extend(_gauss_newton(fG, fJ, np.array(zs), iters)[:, :2 + system.n])
    return np.array(out).reshape(-1, 2 + system.n)


def _gauss_newton(fG, fJ, Z, iters, tol=1e-10):
    """Damped minimum-norm Newton steps (pinv, at most 0.5 per coordinate) on the rows
    of Z (vectorised); the rows that reach |G| < tol."""
    N, d = Z.shape
    x = Z.T.copy()
    with np.errstate(all="ignore"):
        for _ in range(iters):
            r = _batch(fG(*x), N).T
            J = _batch(fJ(*x), N).T.reshape(N, r.shape[1], d)
            ok = np.isfinite(J).all(axis=(1, 2)) & np.isfinite(r).all(axis=1)
            J[~ok], r[~ok] = 0.0, 0.0
            step = np.einsum("nij,nj->ni", np.linalg.pinv(J), r)
            big = np.abs(step).max(axis=1, keepdims=True)
            x = x - (step * np.minimum(1.0, 0.5 / np.maximum(big, 1e-300))).T
        r = _batch(fG(*x), N)
    good = np.isfinite(x).all(axis=0) & (np.abs(r).max(axis=0) < tol)
    return x[:, good].T


def _initial(system, point):
    """(k, l, z0) for a point (free joints, X): v, w from the SVD of A, normalised by their
    largest components."""
    A = np.array(system.config_functions()[2](*point), float).reshape(system.n, system.n)
    U, _, Vt = np.linalg.svd(A)
    v, w = Vt[-1], U[:, -1]
    k, l = int(np.argmax(np.abs(v))), int(np.argmax(np.abs(w)))
    v, w = v / v[k], w / w[l]
    return k, l, np.concatenate([point, np.delete(v, k), np.delete(w, l)])


def _float_newton(system, k, l, Z, iters=40):
    """Damped float Newton on the Whitney system (k, l) from the rows of Z (vectorised);
    returns the rows with residual < 1e-9."""
    fG, fJ = system.functions(k, l, "numpy")
    return _gauss_newton(fG, fJ, Z, iters, tol=1e-9)


def _mp_newton(system, k, l, z, dps):
    """mpmath Newton at dps digits; the refined point or None."""
    fG, fJ = system.functions(k, l, "mpmath")
    d = len(z)
    with mpmath.workdps(dps):
        x = mpmath.matrix([mpmath.mpf(float(c)) for c in z])
        tiny = mpmath.mpf(10) ** (-(dps - 8))
        try:
            for _ in range(60):
                r = mpmath.matrix(fG(*x))
                if mpmath.norm(r, mpmath.inf) < tiny:
                    return [x[i] for i in range(d)]
                x = x - mpmath.lu_solve(_square(fJ(*x), d), r)
        except (ZeroDivisionError, ValueError):
            return None
    return None


def _square(entries, d):
    M = mpmath.matrix(d, d)
    for i in range(d):
        for j in range(d):
            M[i, j] = entries[i * d + j]
    return M


def krawczyk(system, k, l, point, dps=40, radius=1e-12):
    """Krawczyk test of the Whitney system (k, l) on the box of radius ``radius (1 + |z|)``
    around ``point`` (mpmath numbers), in mpmath.iv at dps digits. Returns the list of
    intervals K(Z) ∩ Z when K(Z) lies inside the interior of Z (exactly one root in Z),
    else None."""
    fG, fJ = system.functions(k, l, "iv")
    pJ = system.functions(k, l, "mpmath")[1]
    d = len(point)
    iv = mpmath.iv
    saved = iv.prec
    try:
        with mpmath.workdps(dps):
            iv.dps = dps
            return _krawczyk_box(fG, fJ, pJ, point, d, radius)
    finally:
        iv.prec = saved


def _krawczyk_box(fG, fJ, pJ, point, d, radius):
    iv = mpmath.iv
    m = [mpmath.mpf(c) for c in point]
    try:
        Y = _square(pJ(*m), d) ** -1
    except ZeroDivisionError:
        return None
    r = [mpmath.mpf(radius) * (1 + abs(c)) for c in m]
    Z = [iv.mpf([c - e, c + e]) for c, e in zip(m, r)]
    Gm = fG(*[iv.mpf(c) for c in m])
    JZ = fJ(*Z)
    K = []
    for i in range(d):
        acc = iv.mpf(m[i])
        for j in range(d):
            acc -= iv.mpf(Y[i, j]) * Gm[j]
        for j in range(d):
            s = iv.mpf(1 if i == j else 0)
            for t in range(d):
                s -= iv.mpf(Y[i, t]) * JZ[t * d + j]
            acc += s * (Z[j] - iv.mpf(m[j]))
        if not (acc.a > Z[i].a and acc.b < Z[i].b):
            return None
        K.append(acc)
    return K


def _domain(system, box):
    """(lo, hi) float arrays of the free joints and X: box, else joint limits and bounds."""
    box = dict(box or {})
    model = system.model
    for name in box:
        if name not in system.names:
            raise InputError(f"box: {name!r} is not a free joint or DKP unknown of "
                             f"{model.name}")
    lo, hi = [], []
    for name in system.names:
        if name in box:
            a, b = (exact_number(c, f"box[{name!r}]") for c in box[name])
        else:
            a, b = (model.joint_limits if name in model.joint_limits else model.bounds)[name]
        lo.append(enclose_constant(a)[0])
        hi.append(enclose_constant(b)[1])
        if not lo[-1] <= hi[-1]:
            raise InputError(f"box[{name!r}]: the interval is empty")
    return np.array(lo), np.array(hi)


def _start_points(system, points):
    """Rows (free joints, X) of the given points: dicts, rows, or a CuspResult."""
    if isinstance(points, CuspResult):
        rows = []
        for lo_, hi_, names in ((points.undecided_lower, points.undecided_upper,
                                 points.search_variables),
                                (points.lower, points.upper, points.variables)):
            missing = [n for n in system.names if n not in names]
            if missing and names is points.variables:
                raise InputError(f"points: the CuspResult has no {', '.join(missing)} "
                                 f"(it is not a result of {system.model.name})")
            if missing:
                continue        # undecided boxes without the eliminated unknowns: unused
            idx = [list(names).index(n) for n in system.names]
            rows.extend((0.5 * lo_ + 0.5 * hi_)[:, idx])
        return np.array(rows, float).reshape(-1, len(system.names))
    rows = []
    for p in points:
        if isinstance(p, dict):
            missing = [n for n in system.names if n not in p]
            if missing:
                raise InputError(f"points: a point without {', '.join(missing)}")
            rows.append([float(p[n]) for n in system.names])
        else:
            rows.append([float(c) for c in p])
            if len(rows[-1]) != len(system.names):
                raise InputError(f"points: a row of {len(rows[-1])} values; expected "
                                 f"{len(system.names)} ({', '.join(system.names)})")
    return np.array(rows, float).reshape(-1, len(system.names))


def certify_cusps(model, points=None, mode=None, slice=None, box=None, starts=0, seed=0,
                  dps=40, radius=1e-12):
    """Cusps of one operation mode (or a square model) on a 2-D joint slice, certified
    from approximate points with the Whitney system (module docstring); nothing compiled.

    Parameters
    ----------
    model : Model
    points : list of dicts (names -> value) or rows over the free joints and the mode's DKP
        unknowns, or a :class:`CuspResult` of the same model and slice (its undecided boxes
        and cusps, at their centres), optional
    mode : str, optional
        Operation mode of ``model`` whose equations are used.
    slice : dict joint name -> value (two joints left free)
    box : dict name -> (lower, upper), optional: the domain (default joint limits and pose
        box); a cusp is reported when its enclosure meets it, random starts are drawn in it.
    starts : int
        Also start from this many random points of the domain (seed ``seed``), moved onto
        the configuration set first.
    dps, radius : mpmath digits; Krawczyk box radius relative to ``1 + |z|``.

    Returns
    -------
    CuspResult with ``complete`` False; ``columns`` holds (k, l) per cusp, ``starts`` the
    number of start points and ``uncertified`` how many converged without a Krawczyk proof.
    """
    t0 = time.time()
    if not hasattr(model, "joint_names"):
        raise InputError(f"model: expected an intervalws Model, got {type(model).__name__}")
    if not (isinstance(starts, int) and starts >= 0):
        raise InputError(f"starts: expected a nonnegative int, got {starts!r}")
    system = WhitneySystem(model, slice, mode)
    lo, hi = _domain(system, box)
    rows = _start_points(system, points if points is not None else [])
    if starts:
        rng = np.random.default_rng(seed)
        onto = _to_fold(system, _to_manifold(
            system, lo + (hi - lo) * rng.random((starts, len(lo)))))
        rows = np.vstack([rows, onto])
    if not len(rows):
        raise InputError("certify_cusps: no start point (give points= or starts=)")
    groups = {}
    for p in rows:
        k, l, z0 = _initial(system, p)
        groups.setdefault((k, l), []).append(z0)
    nx = 2 + system.n
    found, cols, failed = [], [], 0
    for (k, l), zs in groups.items():
        conv = _float_newton(system, k, l, np.array(zs))
        for z in conv:
            if (any(np.all(np.abs(z[:nx] - f_[0][:nx]) < 1e-6) for f_ in found)
                    or np.any(z[:nx] < lo - 1e-6) or np.any(z[:nx] > hi + 1e-6)):
                continue
            zm = _mp_newton(system, k, l, z, dps)
            K = None if zm is None else krawczyk(system, k, l, zm, dps, radius)
            if K is None:
                failed += 1
                continue
            klo = np.array([np.nextafter(float(c.a), -np.inf) for c in K[:nx]])
            khi = np.array([np.nextafter(float(c.b), np.inf) for c in K[:nx]])
            if np.any(khi < lo) or np.any(klo > hi):
                continue
            if any(np.all((klo <= f_[2]) & (khi >= f_[1])) for f_ in found):
                continue        # the same root from another start
            found.append((z, klo, khi))
            cols.append((k, l))
    return _result(system, found, cols, failed, len(rows), time.time() - t0)


def _result(system, found, cols, failed, nstarts, seconds):
    model = system.model
    variables = tuple(model.joint_names) + tuple(model.pose_names) + tuple(model.passive_names)
    N = len(found)
    lower, upper = np.zeros((N, len(variables))), np.zeros((N, len(variables)))
    for j, name in enumerate(variables):
        if name in system.fixed:
            a, b = enclose_constant(system.fixed[name])
            lower[:, j], upper[:, j] = a, b
        else:
            i = system.names.index(name)
            lower[:, j] = [f[1][i] for f in found]
            upper[:, j] = [f[2][i] for f in found]
    slice = {k: float(v) for k, v in system.fixed.items()}
    name = model.name if system.mode is None else f"{system.base.name}[{system.mode}]"
    res = CuspResult(variables, lower, upper, False, np.zeros((0, len(system.names))),
                     np.zeros((0, len(system.names))), 0, system.names, nstarts, seconds,
                     slice, name, cols)
    res.uncertified = failed
    res.starts = nstarts
    return res
