"""Box operations on the cusp system of :mod:`intervalws.cusps`: the public pieces that the
cusp search (:func:`intervalws.cusps.cusps`) and the characteristic surfaces
(:mod:`intervalws.characteristic`) are built from.

:class:`Evaluator` evaluates the generated kernels of a :class:`~intervalws.cusps.CuspSystem`
on batches of boxes (columns of ``(n, N)`` arrays over the system's unknowns; the fixed
joints are appended as their enclosures). :func:`box_filter` drops the boxes proven free of
cusps (0 outside an enclosure of some ``F_i``, of ``det J`` or of some ``h_k``, or an
eliminated unknown outside its bounds) after contracting the projections ``u^k = p``;
:func:`krawczyk_columns` runs Krawczyk on every column system ``S_k``; :class:`FoundCusps`
keeps the certified cusps (modulo the periods); :func:`refine` and :func:`newton` tighten and
find roots; :func:`search_domain` and :func:`split_scale` set up the search boxes (which
:func:`intervalws.sheets.bisect_widest` splits). What each step proves is in the docstring
of :mod:`intervalws.cusps`.
"""

import itertools
import math

import numpy as np
import sympy

from .codegen import enclose_constant
from .errors import InputError
from .solve import krawczyk

__all__ = ["exact_number", "Evaluator", "contract_projections", "excludes", "box_filter",
           "krawczyk_columns", "adj_nonzero", "FoundCusps", "refine", "newton",
           "search_domain", "split_scale", "TWO_PI"]

TWO_PI = 2 * math.pi


def exact_number(value, what):
    """An exact sympy number for a slice value or box bound (floats by their repr)."""
    if isinstance(value, bool):
        raise InputError(f"{what}: expected a number, got {value!r}")
    if isinstance(value, float):
        if not math.isfinite(value):
            raise InputError(f"{what}: expected a finite number, got {value!r}")
        return sympy.Rational(repr(value))
    try:
        e = sympy.sympify(value, rational=True)
    except (sympy.SympifyError, TypeError, SyntaxError):
        raise InputError(f"{what}: expected a number, got {value!r}") from None
    if e.free_symbols or not e.is_number or not e.is_real:
        raise InputError(f"{what}: expected a real number, got {value!r}")
    return e


class Evaluator:
    """Evaluates the kernels of a system on boxes of its unknowns (parameters appended)."""

    def __init__(self, system):
        self.s = system
        self.k = system.kernels()
        plo, phi = [], []
        for q in system.params:
            lo, hi = enclose_constant(system.fixed[q.name])
            plo.append(lo)
            phi.append(hi)
        self.plo = np.array(plo, dtype=float)
        self.phi = np.array(phi, dtype=float)
        self.pmid = 0.5 * self.plo + 0.5 * self.phi
        self.n = len(system.unknowns)
        self.np = len(system.params)
        self.nel = len(system.eliminated)

    def _stack(self, lo, hi):
        N = lo.shape[1]
        return (np.vstack([np.repeat(self.plo[:, None], N, 1), lo]),
                np.vstack([np.repeat(self.phi[:, None], N, 1), hi]))

    def run(self, name, lo, hi):
        a, b = self._stack(lo, hi)
        return self.k[name](a, b)

    def values(self, lo, hi):
        """Enclosures of (F, det, h) rows (2m+1, N), adj (m*m, N), eliminated (nel, N)."""
        m = self.s.m
        flo, fhi, _ = self.run("F", lo, hi)
        dlo, dhi, _ = self.run("D", lo, hi)
        hlo, hhi, _ = self.run("H", lo, hi)
        rows = (np.vstack([flo[:m], dlo[:1], hlo]), np.vstack([fhi[:m], dhi[:1], hhi]))
        return rows, (dlo[1:], dhi[1:]), (flo[m:m + self.nel], fhi[m:m + self.nel])

    def jacobian(self, lo, hi):
        a, b = self._stack(lo, hi)
        return self.k["JAC"](a, b)[:2]

    def point(self, x):
        N = x.shape[1]
        return self.k["point"](np.vstack([np.repeat(self.pmid[:, None], N, 1), x]))


def _sqrt_dn(x):
    return np.nextafter(np.sqrt(np.maximum(x, 0.0)), 0.0).clip(min=0.0)


def _sqrt_up(x):
    return np.nextafter(np.sqrt(np.maximum(x, 0.0)), np.inf)


def _dn(x):
    return np.nextafter(x, -np.inf)


def _up(x):
    return np.nextafter(x, np.inf)


def _square_roots(ulo, uhi, blo, bhi, dlo, dhi):
    """u with (u + b)^2 = d, b in [blo, bhi], d in [dlo, dhi], intersected with [ulo, uhi]:
    the hull of the two branches u = -b +- sqrt(d) (sums rounded outward); (lo, hi, empty)."""
    slo, shi = _sqrt_dn(dlo), _sqrt_up(dhi)
    p_lo, p_hi = np.maximum(ulo, _dn(slo - bhi)), np.minimum(uhi, _up(shi - blo))
    n_lo, n_hi = np.maximum(ulo, _dn(-shi - bhi)), np.minimum(uhi, _up(-slo - blo))
    p_ok, n_ok = p_lo <= p_hi, n_lo <= n_hi
    nlo = np.where(n_ok, n_lo, p_lo)
    nhi = np.where(p_ok, p_hi, n_hi)
    return nlo, nhi, (dhi < 0) | ~(p_ok | n_ok)


def contract_projections(ev, lo, hi, flo, fhi):
    """Projections ``u^k = p`` (k = 1, 2): intersect u with p (k = 1) or +-sqrt(p); k = 3:
    ``(u + b)^2 = d`` (p = (b, d)), u in -b +- sqrt(d).
    Returns a mask of boxes proven empty; ``lo, hi`` are narrowed in place."""
    s = ev.s
    empty = np.zeros(lo.shape[1], dtype=bool)
    row = s.m + ev.nel
    for ui, k, _ in s.projections:
        plo, phi = flo[row], fhi[row]
        ulo, uhi = lo[ui], hi[ui]
        row += 2 if k == 3 else 1
        if k == 1:
            nlo, nhi = np.maximum(ulo, plo), np.minimum(uhi, phi)
        elif k == 3:
            nlo, nhi, none = _square_roots(ulo, uhi, plo, phi, flo[row - 1], fhi[row - 1])
            empty |= none
        else:
            empty |= phi < 0
            slo, shi = _sqrt_dn(plo), _sqrt_up(phi)
            pos = ulo > -slo          # the negative branch [-shi, -slo] is left of ulo
            neg = uhi < slo           # the positive branch is right of uhi
            nlo = np.where(pos, np.maximum(ulo, slo), np.maximum(ulo, -shi))
            nhi = np.where(neg, np.minimum(uhi, -slo), np.minimum(uhi, shi))
            empty |= pos & neg        # u inside (-slo, slo): no solution
        empty |= ~(nlo <= nhi)
        lo[ui] = np.where(empty, ulo, nlo)
        hi[ui] = np.where(empty, uhi, nhi)
    return empty


def excludes(lo, hi):
    return (lo > 0) | (hi < 0)


def box_filter(ev, lo, hi, contract=True, det=True, tangency=True):
    """The boxes (n, N) not proven free of cusps by the enclosures, contracted by the
    projections: a box goes when 0 is outside F_i, det J or **any** h_k, or an eliminated
    unknown is outside its bounds. Returns (lo, hi, adj_lo, adj_hi) of the kept boxes."""
    s = ev.s
    m = s.m
    lo, hi = lo.copy(), hi.copy()
    for _ in range(2 if contract else 1):
        flo, fhi, flag = ev.run("F", lo, hi)
        out = (flag == 2) | excludes(flo[:m], fhi[:m]).any(axis=0)
        for j, a, b in s.ranges:
            out |= (fhi[m + j] < a) | (flo[m + j] > b)
        if contract:
            out |= contract_projections(ev, lo, hi, flo, fhi)
        lo, hi = lo[:, ~out], hi[:, ~out]
    if not det:
        return lo, hi, None, None
    dlo, dhi, flag = ev.run("D", lo, hi)
    keep = ~((flag == 2) | excludes(dlo[0], dhi[0]))
    lo, hi, dlo, dhi = lo[:, keep], hi[:, keep], dlo[1:, keep], dhi[1:, keep]
    if not tangency:
        return lo, hi, dlo, dhi
    hlo, hhi, flag = ev.run("H", lo, hi)
    keep = ~((flag == 2) | excludes(hlo, hhi).any(axis=0))
    return lo[:, keep], hi[:, keep], dlo[:, keep], dhi[:, keep]


def krawczyk_columns(ev, lo, hi):
    """Krawczyk for every column system ``S_k`` on boxes (n, N): (status (m, N), K boxes)."""
    m, n = ev.s.m, ev.n
    N = lo.shape[1]
    c = 0.5 * lo + 0.5 * hi
    c = np.clip(c, lo, hi)
    (flo, fhi), _, _ = ev.values(c, c)
    jlo, jhi = ev.jacobian(lo, hi)
    status = np.empty((m, N), dtype=np.int64)
    klo = np.empty((m, n, N))
    khi = np.empty((m, n, N))
    base = list(range(m + 1))
    for k in range(m):
        rows = base + [m + 1 + k]
        sel = (np.array(rows)[:, None] * n + np.arange(n)[None, :]).ravel()
        kl = np.empty((n, N))
        kh = np.empty((n, N))
        st = np.empty(N, dtype=np.int64)
        if N:
            krawczyk(np.ascontiguousarray(lo), np.ascontiguousarray(hi),
                     np.ascontiguousarray(c), np.ascontiguousarray(flo[rows]),
                     np.ascontiguousarray(fhi[rows]), np.ascontiguousarray(jlo[sel]),
                     np.ascontiguousarray(jhi[sel]), kl, kh, st)
        status[k], klo[k], khi[k] = st, kl, kh
    return status, klo, khi


def adj_nonzero(ev, alo, ahi):
    """(m, N): column k of adj J provably nonzero on each box."""
    m = ev.s.m
    lo = alo.reshape(m, m, -1)
    hi = ahi.reshape(m, m, -1)
    nz = (lo > 0) | (hi < 0)          # [i, k]
    return nz.any(axis=0)


class FoundCusps:
    """Certified cusps: search box C (unique root), refined enclosure K, column k."""

    def __init__(self, n, period):
        self.C_lo, self.C_hi, self.K_lo, self.K_hi = [], [], [], []
        self.period = period
        per = np.flatnonzero(period > 0)
        shifts = []
        for combo in itertools.product((-1, 0, 1), repeat=len(per)):
            s = np.zeros(n)
            s[per] = np.array(combo, dtype=float) * period[per]
            shifts.append(s)
        self.shifts = np.array(shifts)

    def __len__(self):
        return len(self.C_lo)

    def inside(self, lo, hi):
        """Boxes (n, N) contained in some C (modulo the periods)."""
        N = lo.shape[1]
        out = np.zeros(N, dtype=bool)
        for cl, ch in zip(self.C_lo, self.C_hi):
            for s in self.shifts:
                out |= np.all((lo >= (cl + s)[:, None]) & (hi <= (ch + s)[:, None]), axis=0)
        return out

    def match(self, klo, khi):
        """'dup' when the root in K is a recorded one, 'new' when provably distinct,
        'ambiguous' otherwise."""
        amb = False
        for cl, ch, kl, kh in zip(self.C_lo, self.C_hi, self.K_lo, self.K_hi):
            for s in self.shifts:
                if np.all(klo >= cl + s) and np.all(khi <= ch + s):
                    return "dup"
                if np.any(khi < kl + s) or np.any(klo > kh + s):
                    continue
                amb = True
        return "ambiguous" if amb else "new"

    def add(self, clo, chi, klo, khi):
        self.C_lo.append(clo.copy())
        self.C_hi.append(chi.copy())
        self.K_lo.append(klo.copy())
        self.K_hi.append(khi.copy())


def refine(ev, k, lo, hi, tol, iters=60):
    """Iterated Krawczyk on ``S_k`` from a box holding its unique root: every iterate
    K(X) ∩ X still holds the root. Returns the narrowest box reached."""
    lo, hi = lo.copy(), hi.copy()
    for _ in range(iters):
        if np.max(hi - lo) <= tol:
            break
        st, kl, kh = krawczyk_columns(ev, lo[:, None], hi[:, None])
        nlo = np.maximum(kl[k, :, 0], lo)
        nhi = np.minimum(kh[k, :, 0], hi)
        if not np.all(nlo <= nhi):
            raise AssertionError("Krawczyk refinement lost the root (a soundness bug)")
        if np.max(nhi - nlo) >= 0.999 * np.max(hi - lo):
            lo, hi = nlo, nhi
            break
        lo, hi = nlo, nhi
    return lo, hi


def newton(ev, x, iters=40):
    """Batched float Newton on S_k from points x (n, N); k per point (largest adj column).
    Returns (converged points, their columns k, mask)."""
    s = ev.s
    m, n = s.m, ev.n
    N = x.shape[1]
    x = x.copy()
    ok = np.zeros(N, dtype=bool)
    kcol = np.zeros(N, dtype=np.int64)
    nrow = 2 * m + 1
    a0 = nrow
    j0 = nrow + m * m
    for it in range(iters):
        out = ev.point(x)
        adj = out[a0:a0 + m * m].reshape(m, m, N)
        if it == 0:
            kcol = np.argmax(np.sqrt((adj ** 2).sum(axis=0)), axis=0)
        J = out[j0:j0 + nrow * n].reshape(nrow, n, N)
        rows = np.concatenate([np.repeat(np.arange(m + 1)[:, None], N, 1),
                               (m + 1 + kcol)[None, :]])
        G = np.take_along_axis(out[:nrow], rows, axis=0)         # (n, N)
        Jk = np.take_along_axis(J, rows[:, None, :], axis=0)     # (n, n, N)
        A = np.moveaxis(Jk, 2, 0)
        b = np.moveaxis(G, 1, 0)
        good = np.isfinite(A).all(axis=(1, 2)) & np.isfinite(b).all(axis=1)
        step = np.zeros((N, n))
        A = np.where(good[:, None, None], A, np.eye(n)[None])
        b = np.where(good[:, None], b, 0.0)
        try:
            step = np.linalg.solve(A, b[:, :, None])[:, :, 0]
        except np.linalg.LinAlgError:
            for i in np.flatnonzero(good):
                try:
                    step[i] = np.linalg.solve(A[i], b[i])
                except np.linalg.LinAlgError:
                    good[i] = False
        x -= step.T
        small = np.all(np.abs(step.T) <= 1e-13 * (1 + np.abs(x)), axis=0)
        ok = good & small & np.isfinite(x).all(axis=0)
        if ok.all():
            break
    return x, kcol, ok


def search_domain(system, box):
    model = system.model
    box = dict(box or {})
    known = set(model.joint_names) | set(model.pose_names) | set(model.passive_names)
    for k in box:
        if k not in known:
            raise InputError(f"box: {k!r} is not a joint or pose coordinate of {model.name}")
        if k in system.fixed:
            raise InputError(f"box: {k!r} is fixed by the slice")
        if k not in {u.name for u in system.unknowns}:
            raise InputError(f"box: {k!r} is eliminated (explicit in the other unknowns); "
                             "bound the others instead")
    lo, hi, period = [], [], []
    for u in system.unknowns:
        name = u.name
        if name in box:
            try:
                a, b = box[name]
            except (TypeError, ValueError):
                raise InputError(f"box[{name!r}]: expected (lower, upper), got "
                                 f"{box[name]!r}") from None
            a, b = exact_number(a, f"box[{name!r}][0]"), exact_number(b, f"box[{name!r}][1]")
        elif name in model.joint_limits:
            a, b = model.joint_limits[name]
        else:
            a, b = model.bounds[name]
        a_f, b_f = enclose_constant(a)[0], enclose_constant(b)[1]
        if not a_f <= b_f or not (sympy.sympify(a) <= sympy.sympify(b)):
            raise InputError(f"box[{name!r}]: the interval [{a}, {b}] is empty")
        lo.append(a_f)
        hi.append(b_f)
        whole = name in model.periodic and b_f - a_f >= TWO_PI
        period.append(TWO_PI if whole else 0.0)
    return np.array(lo), np.array(hi), np.array(period)


def split_scale(system, scale):
    """Bisection weights: a free joint that an equation gives as ``u^k = p(others)`` (the
    3-RPR legs) is contracted, hardly ever worth bisecting (its scale is multiplied by 8).
    A completed square ``(u + b)^2 = d`` (k = 3) contracts u much less (b and d are both
    wide): u keeps its scale."""
    out = scale.copy()
    nf = len(system.free)
    free = set(system.free)
    for ui, k, p in system.projections:
        if k != 3 and ui < nf and not (p.free_symbols & free):
            out[ui] *= 8
    return out
