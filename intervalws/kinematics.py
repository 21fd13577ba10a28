"""The model side of certified continuation: kernels, limits and first roots.

:class:`Kinematics` holds, for one model and one kind of path (``"pose"``: a pose path
followed on one inverse-kinematics branch; ``"joints"``: a joint path on one direct-kinematics
branch), the square system ``E(D, U) = 0`` of the driven coordinates ``D`` and the followed
unknowns ``U`` as a parametric Krawczyk :class:`intervalws.solve.Problem`, with the kernels
that every trajectory of the model shares: det A and det B (:class:`Determinants`), the
numerator of the derivative of det A along a path, and the diagonal of ``dE/dU`` (the
working-mode signs of decoupled legs). :class:`Limits` compares enclosures with joint or
pose limits (angles modulo 2 pi), :func:`leg_roots` gives the float IKP root of one
working mode. :mod:`intervalws.continuation` follows branches with them. Kernels of small
batches run as Python until compiling pays (:class:`LazyKernel`, :func:`run_kernel`; also
``accuracy_bounds.evaluate_kernel``).
"""

from __future__ import annotations

import math

import numpy as np
import sympy
from mpmath.libmp.libhyper import NoConvergence   # what sympy's Poly.nroots raises

from .codegen import IntervalFunction, cache_dir, enclose_constant
from .errors import InputError, ModelError
from .model import DetForm
from .solve import Problem, check_periodic, interval_det
from .solve_kernels import disjoint_mod, inside_mod

__all__ = ["LazyKernel", "kernel_on_disk", "run_kernel", "Kinematics", "kinematics", "Limits",
           "Determinants", "leg_roots", "shift_2pi", "TWO_PI_LO", "TWO_PI_HI"]


def kernel_on_disk(fn):
    """Whether the generated kernel function ``fn`` (``IntervalFunction.fn``) needs no
    compilation: it is in numba's disk cache, or runs as Python anyway
    (``INTERVALWS_PURE_PYTHON``: no ``py_func``)."""
    if not hasattr(fn, "py_func"):
        return True
    pyc = cache_dir() / "__pycache__"
    return any(pyc.glob(f"{fn.__module__}.*.nbi"))


def run_kernel(f, lo, hi, compiled):
    """``f(lo, hi)`` of an :class:`~intervalws.codegen.IntervalFunction` on (n, N) boxes:
    its compiled kernel, or (``compiled`` False) the kernel's Python function, whose scalar
    interval operations are the compiled ones (no compilation; same results)."""
    lo = np.ascontiguousarray(lo, dtype=np.float64)
    hi = np.ascontiguousarray(hi, dtype=np.float64)
    if compiled:
        return f(lo, hi)
    N = lo.shape[1]
    out_lo = np.empty((len(f.exprs), N))
    out_hi = np.empty((len(f.exprs), N))
    flag = np.zeros(N, dtype=np.int64)
    if N:
        f.fn.py_func(lo, hi, out_lo, out_hi, flag)
    return out_lo, out_hi, flag


class LazyKernel:
    """A generated interval kernel run as Python (its scalar interval operations are the
    compiled ones) until it has seen ``threshold`` boxes, then compiled: a trajectory makes
    few, small batches, and compiling a parallel kernel costs 5-30 s. A kernel already in
    numba's disk cache is used compiled at once. Same results either way."""

    def __init__(self, f, threshold=20000):
        self.f = f
        self.exprs = f.exprs
        self.threshold = threshold
        self.seen = 0
        self.compiled = None

    def _use_compiled(self):
        if self.compiled is None:
            self.compiled = kernel_on_disk(self.f.fn)
        return self.compiled or self.seen > self.threshold

    def __call__(self, lo, hi):
        self.seen += np.shape(lo)[1]
        return run_kernel(self.f, lo, hi, self._use_compiled())


class Kinematics:
    """The model side, independent of the trajectory (its kernels are shared by every
    trajectory of the model): ``Problem(E, D, U)`` plus det A, det B, g' numerator, and the
    diagonal of ``dE/dU`` (working-mode signs of decoupled legs).

    Attributes
    ----------
    kind : "pose" or "joints"
    D, U : driven symbols (pose or joints) and followed unknowns (joints or pose, + passive)
    D_names, U_names : their names; ``m`` the number of unknowns
    E : the equations (pose path: the model's equations; joint path: + its constraints)
    problem : :class:`intervalws.solve.Problem` of ``E`` in ``U`` with parameters ``D``, over
        the followed unknowns' limits widened twice their width on each side (a branch may
        leave the limits; that is reported, not forbidden)
    lim, limits : :class:`Limits` of ``U`` and its outward ends ``(lo, hi)``
    dlim : :class:`Limits` of the driven joints of a joint path, else None
    wrap, wrap_centre : indices of the followed angles in which ``E`` is 2 pi-periodic, and
        the middle of every range (the continuation keeps angles near it)
    ext_mv : :class:`Determinants` of (det A, det B) over ``D + U``
    ext_nat : kernel over ``D + U + V`` (``V`` = dD/dt) of (numerator of g', det J, the
        diagonal of dE/dU)
    has_derivative : False when g' is not enclosed (m > 4: roots then stay clusters)
    legs : decoupled pose paths: the equation index of each joint, else None
    """

    def __init__(self, model, kind):
        self.kind = kind
        if kind == "pose":
            self.D = list(model.pose)
            self.U = list(model.joints) + list(model.passive)
            E = list(model.equations)
            names = list(model.joint_names) + list(model.passive_names)
            box = {**dict(model.joint_limits), **{n: model.bounds[n] for n in
                                                    model.passive_names}}
        else:
            self.D = list(model.joints)
            self.U = list(model.pose) + list(model.passive)
            E = list(model.equations) + list(model.constraints)
            names = list(model.pose_names) + list(model.passive_names)
            box = {n: model.bounds[n] for n in names}
        self.U_names = names
        self.D_names = [s.name for s in self.D]
        self.m = len(self.U)
        if len(E) != self.m:
            raise ModelError(model.file, "equations", f"{len(E)} equations for {self.m} "
                             f"unknowns {names}: the {'IKP' if kind == 'pose' else 'DKP'} "
                             "is not square")
        periodic = set(model.periodic)
        self.lim = Limits(names, box, periodic)
        lim_lo, lim_hi = self.lim.lo_out, self.lim.hi_out
        # the tracked branch may leave the limits (that is reported, not forbidden)
        w = lim_hi - lim_lo
        self.limits = (lim_lo, lim_hi)
        self.dlim = None            # joint path: the driven joints have limits too
        if kind == "joints":
            self.dlim = Limits(list(model.joint_names), dict(model.joint_limits), periodic)
        self.problem = Problem(E, self.D, self.U, (lim_lo - 2 * w, lim_hi + 2 * w))
        # angles of the followed unknowns in which the equations are 2 pi-periodic: the
        # continuation brings their values back near the middle of their range (a branch
        # may turn any number of times)
        try:
            self.wrap = check_periodic(E, self.U, [n for n in names if n in periodic])
        except ValueError:
            self.wrap = []
        self.wrap_centre = 0.5 * lim_lo + 0.5 * lim_hi
        J = sympy.Matrix(E).jacobian(self.U)
        JD = sympy.Matrix(E).jacobian(self.D)
        detA, detB = model.det_A, model.det_B
        detJ = detB if kind == "pose" else detA
        self.V = [sympy.Symbol(f"v_traj_{i}") for i in range(len(self.D))]
        Vm = sympy.Matrix(self.V)
        if self.m <= 4:
            gD = sympy.Matrix([[sympy.diff(detA, d) for d in self.D]])
            gU = sympy.Matrix([[sympy.diff(detA, u) for u in self.U]])
            adj = J.adjugate(method="berkowitz")
            hnum = detJ * (gD * Vm)[0, 0] - (gU * adj * (JD * Vm))[0, 0]
            self.has_derivative = True
        else:                     # too big to expand symbolically: roots stay clusters
            hnum = sympy.Integer(0)
            self.has_derivative = False
        self.diag = [J[i, i] for i in range(self.m)]
        self.ext_mv = Determinants([DetForm.of(model.A, detA), DetForm.of(model.B, detB)],
                                   self.D + self.U)
        if not DetForm.of(J, detJ).is_expr:
            # only the sign of g' uses det J, and g' is not enclosed for such systems
            detJ = sympy.Integer(1)
        self.ext_nat = LazyKernel(IntervalFunction([hnum, detJ] + self.diag,
                                              self.D + self.U + self.V, mean_value=False))
        self.legs = None
        if kind == "pose" and model.decoupled:
            # equation index of each joint (the diagonal of J is dF_i/dq_i after reordering)
            self.legs = [model.leg_of_joint[n] for n in model.joint_names]
            if self.legs != list(range(self.m)):
                order = self.legs
                E2 = [E[i] for i in order]
                J2 = sympy.Matrix(E2).jacobian(self.U)
                self.diag = [J2[i, i] for i in range(self.m)]
                self.ext_nat = LazyKernel(IntervalFunction([hnum, detJ] + self.diag,
                                                      self.D + self.U + self.V,
                                                      mean_value=False))
        self.E = E


TWO_PI_LO = 2.0 * math.pi                        # the double below 2 pi
TWO_PI_HI = float(np.nextafter(TWO_PI_LO, np.inf))  # the double above it


def shift_2pi(lo, hi, k):
    """Outward enclosure of ``[lo, hi] - 2 pi k`` (arrays, integer k as floats)."""
    s1, s2 = k * TWO_PI_LO, k * TWO_PI_HI
    slo = np.nextafter(np.minimum(s1, s2), -np.inf)
    shi = np.nextafter(np.maximum(s1, s2), np.inf)
    return np.nextafter(lo - shi, -np.inf), np.nextafter(hi - slo, np.inf)


class Limits:
    """Limits of named coordinates, each end enclosed (a periodic coordinate is an angle:
    its value is compared with its limits modulo 2 pi, and a range of exactly one turn
    accepts every value).

    ``test(lo, hi)`` on (n, N) enclosures gives ``inside`` (N,), proved within the limits at
    every point, and ``outside`` (N,), proved outside them at every point (modulo 2 pi by
    the solver's box test: shifted ends move by ``shift_tol``, huge, infinite or NaN bounds
    of an angle are never proven anything)."""

    def __init__(self, names, box, periodic=()):
        enc_lo = [enclose_constant(box[n][0]) for n in names]
        enc_hi = [enclose_constant(box[n][1]) for n in names]
        self.lo_out = np.array([float(e[0]) for e in enc_lo])   # below the lower limit
        self.lo_in = np.array([float(e[1]) for e in enc_lo])    # above it
        self.hi_in = np.array([float(e[0]) for e in enc_hi])
        self.hi_out = np.array([float(e[1]) for e in enc_hi])
        self.periodic = np.array([n in set(periodic) for n in names], bool)
        full = []
        for n, per in zip(names, self.periodic):
            if not per:
                full.append(False)
                continue
            d = sympy.sympify(box[n][1]) - sympy.sympify(box[n][0]) - 2 * sympy.pi
            full.append(bool(d == 0) or enclose_constant(d)[0] >= 0)
        self.full = np.array(full, bool)

    def test(self, lo, hi):
        """``(inside, outside)`` of (n, N) enclosures, by the project's one modulo-2 pi box
        test (:func:`intervalws.solve_kernels.inside_mod` against the inner ends of the
        limits, :func:`~intervalws.solve_kernels.disjoint_mod` against the outer ends; a
        periodic coordinate has period 2 pi, any other 0). A coordinate whose range is a
        whole turn is inside at every finite point and never outside: its box is the whole
        line, compared without period."""
        # rows are boxes; the four arrays as full-sized C copies (numpy warns when numba
        # types the views that broadcasting them would make)
        lo = np.array(np.asarray(lo, float).T, order="C")
        hi = np.array(np.asarray(hi, float).T, order="C")
        period = np.where(self.periodic & ~self.full, 2 * np.pi, 0.0)

        def ends(a, b):
            return (np.broadcast_to(np.where(self.full, -np.inf, a), lo.shape).copy(),
                    np.broadcast_to(np.where(self.full, np.inf, b), lo.shape).copy())
        inside = inside_mod(lo, hi, *ends(self.lo_in, self.hi_in), period)
        outside = disjoint_mod(lo, hi, *ends(self.lo_out, self.hi_out), period)
        return inside, outside


class Determinants:
    """Determinants over boxes of ``variables``, one row per :class:`intervalws.model.DetForm`,
    called like an :class:`IntervalFunction`. A determinant that is one expression is
    enclosed by its mean-value form; an unevaluated one (``("det", entries)``: large systems
    such as the 6x6 A of a 3-RPS operation mode) by interval Gaussian elimination on the
    enclosures of the matrix entries (:func:`intervalws.solve.interval_det`, as the maps
    do), the entries enclosed by their mean-value forms. A determinant whose entries have no
    finite enclosure is ``[-inf, inf]``."""

    def __init__(self, forms, variables):
        self.rows = []               # per determinant: (kind, first, stop) of its inputs
        exprs, entries = [], []
        for form in forms:
            into = exprs if form.is_expr else entries
            self.rows.append((form.kind, len(into), len(into) + len(form.exprs)))
            into += form.exprs
        self.f = (LazyKernel(IntervalFunction(exprs, variables, mean_value=True))
                  if exprs else None)
        self.e = (LazyKernel(IntervalFunction(entries, variables, mean_value=True))
                  if entries else None)
        self.exprs = [None] * len(self.rows)

    def __call__(self, lo, hi):
        N = np.shape(lo)[1]
        out_lo = np.empty((len(self.rows), N))
        out_hi = np.empty((len(self.rows), N))
        flag = np.zeros(N, dtype=np.int64)
        if self.f is not None:
            flo, fhi, ff = self.f(lo, hi)
            flag |= ff
        if self.e is not None:
            elo, ehi, fe = self.e(lo, hi)
            flag |= fe
        for r, (kind, a, b) in enumerate(self.rows):
            if kind == "expr":
                out_lo[r], out_hi[r] = flo[a], fhi[a]
                continue
            dlo, dhi = np.empty(N), np.empty(N)
            if N:
                dlo, dhi = interval_det(elo[a:b], ehi[a:b])
            nan = ~(np.isfinite(dlo) & np.isfinite(dhi))
            dlo[nan], dhi[nan] = -np.inf, np.inf
            out_lo[r], out_hi[r] = dlo, dhi
        return out_lo, out_hi, flag


_KIN_CACHE = {}


def kinematics(model, kind):
    """The :class:`Kinematics` of ``model`` for a ``"pose"`` or a ``"joints"`` path, built
    once per model (kernels are shared by every trajectory of the model)."""
    key = (kind, model.name, tuple(map(str, model.equations)), tuple(map(str, model.constraints)),
           tuple(model.pose_names), tuple(model.joint_names), tuple(model.passive_names),
           tuple((k, str(v)) for k, v in model.joint_limits.items()),
           tuple((k, str(v)) for k, v in model.bounds.items()), tuple(sorted(model.periodic)))
    if key not in _KIN_CACHE:
        _KIN_CACHE[key] = Kinematics(model, kind)
    return _KIN_CACHE[key]


# --------------------------------------------------------------------------------------
# initial roots
# --------------------------------------------------------------------------------------

def leg_roots(kin, d0, wm):
    """Float IKP solution at pose d0 on working mode ``wm`` (decoupled legs)."""
    pb = kin.problem
    u0 = np.empty(kin.m)
    subs = dict(zip(kin.D, [sympy.Float(float(v), 30) for v in d0]))
    for j, q in enumerate(kin.U):
        i = kin.legs[j]
        e = sympy.expand(kin.E[i].xreplace(subs))
        de = sympy.diff(e, q)
        roots = []
        try:
            poly = sympy.Poly(e, q)
            for r in poly.nroots(n=20, maxsteps=200):
                if abs(sympy.im(r)) < 1e-12 * (1 + abs(sympy.re(r))):
                    roots.append(float(sympy.re(r)))
        except (sympy.PolynomialError, NoConvergence):
            f = sympy.lambdify(q, e, "math")
            if j in kin.wrap:       # an angle: its roots modulo 2 pi, one turn
                c = kin.wrap_centre[j]
                grid = np.linspace(c - np.pi, c + np.pi, 4001)
            else:
                grid = np.linspace(pb.domain_lo[j], pb.domain_hi[j], 4001)
            with np.errstate(all="ignore"):
                vals = np.array([f(g) for g in grid], float)
            for k in np.nonzero(np.sign(vals[:-1]) * np.sign(vals[1:]) < 0)[0]:
                lo, hi = grid[k], grid[k + 1]
                for _ in range(80):
                    mid = 0.5 * (lo + hi)
                    if np.sign(f(mid)) == np.sign(f(lo)):
                        lo = mid
                    else:
                        hi = mid
                roots.append(0.5 * (lo + hi))
            if j in kin.wrap:       # the two ends of the turn are one angle
                roots = [r for i, r in enumerate(roots)
                         if not any(abs(abs(r - r2) - 2 * np.pi) < 1e-9 for r2 in roots[:i])]
        good = [r for r in roots if np.sign(float(de.xreplace({q: r}))) == wm[j]]
        if not good:
            raise InputError(f"working mode {tuple(wm)}: leg of {q.name} has no solution "
                             f"with sign(dF/d{q.name}) = {wm[j]:+d} at the start pose")
        if len(good) > 1:
            raise InputError(f"working mode {tuple(wm)}: leg of {q.name} has "
                             f"{len(good)} solutions with that sign at the start pose; "
                             f"give start= instead")
        u0[j] = good[0]
    return u0
