"""The problem definition of the solver: square systems ``G(P, U) = 0`` and their kernels.

A :class:`Problem` is one square system: ``P`` the coordinates being paved (pose for inverse
kinematics, joints for direct kinematics), ``U`` the unknowns (the other side, plus passive
joints), searched inside a *domain* box (joint limits, or the model's pose box). It owns the
generated kernels (:class:`Kernels`) and the batched tests on boxes of ``P x U``: exclusion
and Krawczyk (:meth:`Problem.test`), the affine sheet test (:meth:`Problem.affine_sheets`),
float Newton (:meth:`Problem.newton`). A :class:`System` splits a square system into
independent blocks (one :class:`Problem` each) and signs expressions on sheets. The solver
state that works on these problems is :mod:`intervalws.sheets`; the numba kernels are
:mod:`intervalws.solve_kernels`.
"""

import numpy as np
import sympy

from .codegen import FloatFunction, IntervalFunction
from .solve_kernels import (NO_ROOT, UNIQUE, UNKNOWN, affine_image, affine_krawczyk,
                            affine_residual, interval_det, krawczyk, solve_small)

__all__ = ["Kernels", "Problem", "System", "check_periodic", "linear_term", "mid", "take",
           "PERIODIC_MARGIN"]


def take(a, k):
    """The columns ``k`` (indices or a bool mask) of a 2-D array, ``a[:, k]``, as a
    C-contiguous copy. numpy's ``a[:, k]`` returns a Fortran-ordered copy, several times
    slower to make on the (m, K) column batches of the solver (K >> m), and every kernel
    call then copies it again into C order."""
    k = np.asarray(k)
    if k.dtype == np.bool_:
        if k.shape != (a.shape[1],):
            raise IndexError(f"mask of shape {k.shape} for {a.shape[1]} columns")
        return np.compress(k, a, axis=1)
    return np.take(a, k, axis=1)


def mid(lo, hi):
    """Centres of boxes, clipped into them (a float midpoint of huge bounds may round out)."""
    c = 0.5 * lo + 0.5 * hi
    return np.clip(c, lo, hi)


def _perron_weights(y, jlo, jhi, r, m, iters=12):
    """Approximate Perron vectors (columns, from ``r``) of the float magnitude matrices
    ``|I - Y Jm| + |Y| Jr`` (``Jm``, ``Jr``: midpoints and radii of ``[jlo, jhi]``, all
    row-major (m*m, K) columns) by power iteration, floored at 1e-9: only weights for the
    regularity test (any positive vector is valid there). Column arithmetic (m*m rows of
    length K) instead of K small matrix products."""
    jm = 0.5 * (jlo + jhi)
    jr = 0.5 * (jhi - jlo)
    ya = np.abs(y)
    M = np.empty(jm.shape)
    for i in range(m):
        for j in range(m):
            s = y[i * m] * jm[j]
            t = ya[i * m] * jr[j]
            for l in range(1, m):
                s = s + y[i * m + l] * jm[l * m + j]
                t = t + ya[i * m + l] * jr[l * m + j]
            M[i * m + j] = np.abs((1.0 if i == j else 0.0) - s) + t
    w = r.copy()
    for _ in range(iters):
        v = np.empty(w.shape)
        for i in range(m):
            acc = M[i * m] * w[0]
            for j in range(1, m):
                acc = acc + M[i * m + j] * w[j]
            v[i] = acc + 1e-3 * w[i]
        w = v / np.maximum(np.max(v, axis=0), 1e-300)
    return np.maximum(w, 1e-9)


class Kernels:
    """The generated kernels of a system: G (natural ∩ mean value), dG/dU (natural) and a
    float evaluator of (G, dG/dU, dG/dP) at points. Variables: params then unknowns."""

    def __init__(self, equations, params, unknowns):
        V = list(params) + list(unknowns)
        M = sympy.Matrix(equations)
        ju = M.jacobian(list(unknowns))
        jp = M.jacobian(list(params))
        self.m_eq = len(equations)
        self.m_un = len(unknowns)
        self.G = IntervalFunction(list(equations), V, mean_value=True)
        self.JU = IntervalFunction(list(ju), V, mean_value=False)
        self.point = FloatFunction(list(equations) + list(ju) + list(jp), V)
        self._jp_exprs, self._vars, self._JP = list(jp), V, None

    @property
    def JP(self):
        """dG/dP (natural form), compiled on first use (only the affine sheet test needs
        it)."""
        if self._JP is None:
            self._JP = IntervalFunction(self._jp_exprs, self._vars, mean_value=False)
        return self._JP


# periodic unknowns whose domain is the whole circle are searched on the circle widened by
# this margin on each side: a root near +-pi then has a representative well inside the
# search box, and two representatives of one solution are merged (see ``Problem``)
PERIODIC_MARGIN = np.pi / 16


def check_periodic(equations, unknowns, periodic):
    """The indices of ``unknowns`` listed in ``periodic``, after checking that every equation
    is invariant under ``u -> u + 2 pi`` (raises ValueError otherwise)."""
    names = {str(p) for p in periodic}
    idx = [i for i, u in enumerate(unknowns) if str(u) in names]
    for i in idx:
        u = unknowns[i]
        for e in equations:
            d = sympy.sympify(e).subs(u, u + 2 * sympy.pi) - e
            if d != 0 and sympy.simplify(sympy.expand_trig(d)) != 0:
                raise ValueError(f"{u} is declared periodic but the equation {e} is not "
                                 f"2 pi-periodic in it")
    return idx


def linear_term(e, u):
    """``(c, r)`` with ``e = c u + r``, ``c`` a nonzero number and ``r`` free of ``u``, or
    None when ``e`` does not hold ``u`` linearly with a constant coefficient (then
    ``u = -r / c`` on ``e = 0``)."""
    c = sympy.diff(e, u)
    if c.free_symbols or not c.is_number or c == 0:
        return None
    r = sympy.expand(e - c * u)
    if u in r.free_symbols:
        return None
    return c, r


def _linear_projections(equations, unknowns):
    """(equation, unknown, expression) for every unknown that an equation holds linearly with
    a constant nonzero coefficient c: ``e = c u + r`` (r free of u) gives ``u = -r / c``."""
    out = []
    for i, e in enumerate(equations):
        for j, u in enumerate(unknowns):
            term = linear_term(e, u)
            if term is not None:
                out.append((i, j, -term[1] / term[0]))
    return out


def _explicit_chain(projections, m, allowed=None):
    """Unknowns that a chain of projections determines from the parameters and the free
    unknowns. ``projections``: (equation, unknown, set of the unknowns its expression
    uses). Unknowns without a projection (or not ``allowed``) are free; an unknown becomes
    explicit when its expression uses only free and already explicit unknowns (an acyclic
    chain, one equation per explicit unknown). Returns the (equation, unknown) pairs in
    the order of the chain; empty when no unknown would stay free."""
    allowed = set(range(m)) if allowed is None else set(allowed)
    projections = [p for p in projections if p[1] in allowed]
    has = {j for _, j, _ in projections}
    free = {j for j in range(m) if j not in has}
    explicit, used, order = set(), set(), []
    changed = True
    while changed:
        changed = False
        for i, j, deps in projections:
            if i in used or j in explicit:
                continue
            if deps - {j} <= free | explicit:
                explicit.add(j)
                used.add(i)
                order.append((i, j))
                changed = True
    return order if len(explicit) < m else []


class Problem:
    """A square system ``G(P, U) = 0`` with its generated kernels.

    Parameters
    ----------
    equations : list of sympy expressions (m of them)
    params : list of sympy Symbols (paved coordinates P)
    unknowns : list of sympy Symbols (m unknowns U)
    domain : (lo, hi) float arrays of shape (m,): the search box of U
    extras : dict name -> list of sympy expressions evaluated on sheets (e.g. det A, det B)
    periodic : names of unknowns that are angles whose ``domain`` is the whole circle (the
        equations must be 2 pi-periodic in them). They are searched on the domain widened by
        ``PERIODIC_MARGIN`` on each side, and solutions are counted modulo 2 pi: a sheet is
        accepted only when it is proved distinct from the others also after a shift by
        +-2 pi, and a pending box inside a sheet shifted by +-2 pi is dropped (its roots are
        that sheet's solution). Sheet enclosures of these unknowns may then lie up to the
        margin beyond the circle: read them modulo 2 pi.

    Unknowns that an equation holds linearly with a constant coefficient (``u = -r / c``) are
    contracted by that projection before each test (a cheap constraint propagation: explicit
    passive joints and coordinates then cost no bisection).
    """

    def __init__(self, equations, params, unknowns, domain, extras=None, periodic=(),
                 kernels=None, rows=None, cols=None, fill=None, guards=()):
        self.equations = [sympy.sympify(e) for e in equations]
        self.params = list(params)
        self.unknowns = list(unknowns)
        m = len(self.unknowns)
        if len(self.equations) != m:
            raise ValueError(f"{len(self.equations)} equations for {m} unknowns")
        self.m = m
        self.dp = len(self.params)
        self.domain_lo = np.array(domain[0], dtype=float)
        self.domain_hi = np.array(domain[1], dtype=float)
        self.period = np.zeros(m)
        for i in check_periodic(self.equations, self.unknowns, periodic):
            if not self.domain_hi[i] - self.domain_lo[i] >= 2 * np.pi:
                raise ValueError(f"periodic unknown {self.unknowns[i]}: the domain "
                                 f"[{self.domain_lo[i]}, {self.domain_hi[i]}] is not the "
                                 f"whole circle")
            self.period[i] = 2 * np.pi
            self.domain_lo[i] -= PERIODIC_MARGIN
            self.domain_hi[i] += PERIODIC_MARGIN
        # the kernels may belong to a larger system of which this problem is a block:
        # its equations are rows ``rows`` and its unknowns columns ``cols`` of that system,
        # the other unknowns being held at ``fill`` (the block's equations do not use them)
        self.kernels = kernels if kernels is not None else Kernels(self.equations,
                                                                   self.params,
                                                                   self.unknowns)
        self.rows = np.arange(m) if rows is None else np.asarray(rows, dtype=np.int64)
        self.cols = np.arange(m) if cols is None else np.asarray(cols, dtype=np.int64)
        self.fill = np.zeros(0) if fill is None else np.asarray(fill, dtype=float)
        mu = self.kernels.m_un
        self._ju_rows = (self.rows[:, None] * mu + self.cols[None, :]).ravel()
        # the block is the whole system: its kernels' outputs need no row selection
        self._all_rows = np.array_equal(self.rows, np.arange(self.kernels.m_eq))
        self._all_ju = np.array_equal(self._ju_rows, np.arange(self.kernels.m_eq * mu))
        self._jp_rows = (self.rows[:, None] * self.dp + np.arange(self.dp)[None, :]).ravel()
        V = self.params + self.unknowns
        self.extras = {}
        for name, exprs in (extras or {}).items():
            self.extras[name] = IntervalFunction(list(exprs), V, mean_value=True)
        proj = _linear_projections(self.equations, self.unknowns) if m > 1 else []
        self._proj_cols = np.array([j for _, j, _ in proj], dtype=np.int64)
        self._proj = IntervalFunction([r for _, _, r in proj], V) if proj else None
        # unknowns given explicitly by a chain of projections from the free ones are not
        # bisected (the projections contract them): weight 0 in the choice of the split
        deps = [(i, j, {k for k, u in enumerate(self.unknowns) if u in r.free_symbols})
                for i, j, r in proj]
        self.split_weight = np.ones(m)
        for _, j in _explicit_chain(deps, m):
            self.split_weight[j] = 0.0
        # guards: expressions of (P, U) that every counted solution keeps within bounds
        # (the bounds of unknowns eliminated by a reduced system, see ``System``)
        self._guard = None
        if guards:
            self._guard = IntervalFunction([g for g, _, _ in guards], V)
            self._guard_lo = np.array([lo_ for _, lo_, _ in guards], dtype=float)[:, None]
            self._guard_hi = np.array([hi_ for _, _, hi_ in guards], dtype=float)[:, None]

    def contract(self, plo, phi, ulo, uhi, passes=2):
        """Boxes ``U' ⊂ U`` holding every root of ``U`` (linear projections), and a mask of
        the boxes proved empty."""
        empty = np.zeros(ulo.shape[1], dtype=bool)
        if self._proj is None or ulo.shape[1] == 0:
            return ulo, uhi, empty
        lo0, hi0 = ulo, uhi
        ulo, uhi = ulo.copy(), uhi.copy()
        for _ in range(passes):
            rlo, rhi, fl = self._proj(np.vstack([plo, ulo]), np.vstack([phi, uhi]))
            good = fl == 0
            for k, j in enumerate(self._proj_cols):
                ulo[j] = np.where(good, np.maximum(ulo[j], rlo[k]), ulo[j])
                uhi[j] = np.where(good, np.minimum(uhi[j], rhi[k]), uhi[j])
            empty |= np.any(~(ulo <= uhi), axis=0)
            if empty.any():  # keep the boxes proved empty well formed
                ulo[:, empty] = take(lo0, empty)
                uhi[:, empty] = take(hi0, empty)
        return ulo, uhi, empty

    def _full(self, p, u):
        if self.kernels.m_un == self.m:
            return np.vstack([p, u])
        x = np.empty((self.dp + self.kernels.m_un, u.shape[1]))
        x[:self.dp] = p
        x[self.dp:] = self.fill[:, None]
        x[self.dp + self.cols] = u
        return x

    def G(self, plo, phi, ulo, uhi):
        lo, hi, fl = self.kernels.G(self._full(plo, ulo), self._full(phi, uhi))
        if self._all_rows:
            return lo, hi, fl
        return lo[self.rows], hi[self.rows], fl

    def JU(self, plo, phi, ulo, uhi):
        lo, hi, fl = self.kernels.JU(self._full(plo, ulo), self._full(phi, uhi))
        if self._all_ju:
            return lo, hi, fl
        return lo[self._ju_rows], hi[self._ju_rows], fl

    def JP(self, plo, phi, ulo, uhi):
        lo, hi, fl = self.kernels.JP(self._full(plo, ulo), self._full(phi, uhi))
        return lo[self._jp_rows], hi[self._jp_rows], fl

    def affine_sheets(self, plo, phi, x, factors=(1.5, 3.0)):
        """Sheets around float roots ``x`` (m, K) of ``G(pm, .)`` (``pm`` the centres of the
        parameter boxes), proved by a Krawczyk test on the *deviation from the first-order
        motion of the root*, for parameter boxes too wide for the plain test.

        The root moves with ``p`` about as ``c + Z (p - pm)``, ``Z = -JU^-1 JP`` at
        ``(pm, c)``. A box ``U`` holding the root for every ``p`` must be as wide as that
        motion, and the plain Krawczyk test on ``U`` fails as soon as the Jacobian varies
        over ``U`` by a fixed fraction. Here ``H(p, e) = G(p, c + Z (p - pm) + e)`` is tested
        on a small box ``E`` of ``e`` (its residual ``H(p, 0)`` is second order in
        ``p - pm``): success proves, for every ``p`` in ``P``, exactly one root in
        ``c + Z (p - pm) + E``, inside ``K = c + Z (P - pm) + K_e``. A box ``C ⊃ K`` (``K``
        inflated) on which every matrix of ``JU(P, C)`` is proved regular then holds no other
        root (two roots in the convex ``C`` would make some matrix of ``JU(P, C)``
        singular, by the mean-value theorem row by row).

        Returns ``(ok, clo, chi, klo, khi)``: on the columns with ``ok``, for every ``p`` of
        its parameter box there is exactly one root in ``C``, and it lies in ``K ⊂ int C``.
        """
        K = x.shape[1]
        ok = np.zeros(K, dtype=bool)
        out = [x.copy(), x.copy(), x.copy(), x.copy()]
        motion = self._first_order_motion(plo, phi, x) if K else None
        if motion is None:
            return (ok, *out)
        idx = motion[0]
        found, kel, keh = self._deviation_test(*motion[1:], factors)
        w = np.nonzero(found)[0]
        if w.size == 0:
            return (ok, *out)
        Pl, Ph, Pm, c, y, z = (take(a, w) for a in motion[1:])
        acc, clo, chi, klo, khi = self._affine_accept(Pl, Ph, Pm, c, y, z, take(kel, w),
                                                      take(keh, w))
        cols = idx[w[acc]]
        ok[cols] = True
        out[0][:, cols], out[1][:, cols] = take(clo, acc), take(chi, acc)
        out[2][:, cols], out[3][:, cols] = take(klo, acc), take(khi, acc)
        return (ok, *out)

    def _first_order_motion(self, plo, phi, x):
        """``(idx, P_lo, P_hi, pm, c, Y, Z)`` on the columns ``idx`` where the float
        Jacobians at ``(pm, c = x)`` are finite and ``JU`` invertible: ``Y = JU^-1`` and
        ``Z = -Y JP`` row-major in columns (any float Y and Z are sound, they only steer the
        test; these make it sharp). None when no column qualifies."""
        m, dp = self.m, self.dp
        K = x.shape[1]
        pm = mid(plo, phi)
        _, ju, jp = self.point(pm, x)
        JU = ju.T.reshape(K, m, m)
        JPm = jp.T.reshape(K, m, dp)
        fin = np.all(np.isfinite(JU.reshape(K, -1)), axis=1) & np.all(
            np.isfinite(JPm.reshape(K, -1)), axis=1)
        with np.errstate(all="ignore"):
            det = np.where(fin, np.linalg.det(np.where(fin[:, None, None], JU, np.eye(m))), 0)
        idx = np.nonzero(fin & (np.abs(det) > 0) & np.isfinite(det))[0]
        if idx.size == 0:
            return None
        with np.errstate(all="ignore"):
            Ym = np.linalg.inv(JU[idx])
        Zm = -Ym @ JPm[idx]
        good = np.all(np.isfinite(Ym.reshape(idx.size, -1)), axis=1) & np.all(
            np.isfinite(Zm.reshape(idx.size, -1)), axis=1)
        idx, Ym, Zm = idx[good], Ym[good], Zm[good]
        n = idx.size
        if n == 0:
            return None
        y = Ym.reshape(n, m * m).T
        z = Zm.reshape(n, m * dp).T
        return (idx, *(take(a, idx) for a in (plo, phi, pm, x)), y, z)

    def _deviation_test(self, Pl, Ph, Pm, c, y, z, factors):
        """Krawczyk on ``H(p, e) = G(p, c + Z (p - pm) + e)`` over ``E = [-r, r]``, ``r`` the
        residual's magnitude times each factor in turn. Returns ``(found, kel, keh)``: on the
        found columns ``K_e`` encloses the one zero of ``H(p, .)`` in ``E`` for every ``p``."""
        m, n = c.shape
        zero = np.zeros((m, n))
        vlo, vhi = affine_image(Pl, Ph, Pm, c, z, zero, zero)
        h0lo, h0hi, f0 = self.G(Pm, Pm, c, c)
        jplo, jphi, f1 = self.JP(Pl, Ph, vlo, vhi)
        julo, juhi, f2 = self.JU(Pl, Ph, vlo, vhi)
        rlo, rhi = affine_residual(h0lo, h0hi, jplo, jphi, julo, juhi, z, Pl, Ph, Pm, y)
        flags_ok = (f0 == 0) & (f1 == 0) & (f2 == 0)
        rmag = np.maximum(np.abs(rlo), np.abs(rhi))
        tiny = 1e-12 * (1.0 + np.abs(c))
        found = np.zeros(n, dtype=bool)
        kel, keh = np.zeros((m, n)), np.zeros((m, n))
        for f in factors:
            rest = np.nonzero(~found & flags_ok & np.all(np.isfinite(rmag), axis=0))[0]
            if rest.size == 0:
                break
            r = f * take(rmag, rest) + take(tiny, rest)
            sub = [take(a, rest) for a in (Pl, Ph, Pm, c, z)]
            wlo, whi = affine_image(*sub, -r, r)
            jlo, jhi, fl = self.JU(sub[0], sub[1], wlo, whi)
            kl, kh, st = affine_krawczyk(take(rlo, rest), take(rhi, rest), take(y, rest), jlo,
                                         jhi, r)
            st &= fl == 0
            w = rest[st]
            found[w] = True
            kel[:, w], keh[:, w] = take(kl, st), take(kh, st)
        return found, kel, keh

    def _affine_accept(self, Pl, Ph, Pm, c, y, z, kel, keh):
        """``K = c + Z (P - pm) + K_e``, then ``C`` = K inflated by half its width (inside the
        domain), accepted where ``K ⊂ int C``, every matrix of ``JU(P, C)`` is regular
        (uniqueness in C) and the guards hold. Returns ``(accepted, clo, chi, klo, khi)``."""
        klo, khi = affine_image(Pl, Ph, Pm, c, z, kel, keh)
        pad = 0.5 * (khi - klo) + 1e-12 * (1.0 + np.abs(c))
        clo = np.maximum(klo - pad, self.domain_lo[:, None])
        chi = np.minimum(khi + pad, self.domain_hi[:, None])
        inner = np.all((clo < klo) & (khi < chi), axis=0)
        # uniqueness in C: every matrix of JU(P, C) regular (|I - Y A| r < r, r = rad C)
        jlo, jhi, fl = self.JU(Pl, Ph, clo, chi)
        rc = 0.5 * (chi - clo)
        reg = self.regular(y, jlo, jhi, rc)
        acc = inner & reg & (fl == 0) & (rc > 0).all(axis=0)
        if self._guard is not None and acc.any():
            a = np.nonzero(acc)[0]
            acc[a] = self._guard_test(take(Pl, a), take(Ph, a), take(klo, a),
                                      take(khi, a)) == UNIQUE
        return acc, clo, chi, klo, khi

    def regular(self, y, jlo, jhi, r):
        """Columns where every matrix ``A`` of the interval matrices ``[jlo, jhi]`` (row-major
        (m*m, K)) is proved regular: ``|I - Y A| w < w`` componentwise for a positive weight
        vector ``w`` (then the spectral radius of ``I - Y A`` is below 1). Any positive
        ``w`` is valid; ``r`` is tried first, then an approximate Perron vector of the
        float magnitude matrix (only a choice of weights: the test itself is interval
        arithmetic)."""
        m = self.m
        z = np.zeros(r.shape)
        _, khi, ok = affine_krawczyk(z, z, y, jlo, jhi, r)
        # khi = M r with M = |I - Y A| (magnitudes): when (M r)_i >= r_i for every i, the
        # spectral radius of M is >= 1 (Collatz-Wielandt) and no weight vector passes
        with np.errstate(all="ignore"):
            hopeless = np.all(khi >= (1 + 1e-6) * r, axis=0)
        bad = np.nonzero(~ok & ~hopeless)[0]
        if bad.size:
            yb, lob, hib = take(y, bad), take(jlo, bad), take(jhi, bad)
            with np.errstate(all="ignore"):
                w = _perron_weights(yb, lob, hib, take(r, bad), m)
            fine = np.all(np.isfinite(w), axis=0)
            w = np.where(fine, w, 1.0)
            z2 = np.zeros(w.shape)
            _, _, ok2 = affine_krawczyk(z2, z2, yb, lob, hib, w)
            ok[bad] = ok2 & fine
        return ok

    def point(self, p, u):
        k = self.kernels
        out = k.point(self._full(p, u))
        f = out[self.rows]
        ju = out[k.m_eq + self._ju_rows]
        jp = out[k.m_eq + k.m_eq * k.m_un + self._jp_rows]
        return f, ju, jp

    # -- batched tests ----------------------------------------------------------------------
    def test(self, plo, phi, ulo, uhi):
        """Exclusion + Krawczyk on a batch. Returns (status, klo, khi): status UNIQUE proves
        exactly one root in U for every parameter, inside K; with UNKNOWN every root of U
        lies in K (a contraction of U)."""
        K = ulo.shape[1]
        status = np.full(K, UNKNOWN, dtype=np.int64)
        if K == 0:
            return status, ulo.copy(), uhi.copy()
        # every root of U lies in the contracted box U'; Krawczyk runs on a box U'' between
        # U' and U (U' inflated: a projection can be as narrow as its rounding, and Krawczyk
        # needs room for the interior test); one root in U'' is then the only root in U
        clo, chi, empty = self.contract(plo, phi, ulo, uhi)
        if self._proj is not None:
            pad = 0.25 * (chi - clo) + 1e-9 * (1.0 + np.abs(clo) + np.abs(chi))
            tlo = np.where(empty, ulo, np.maximum(ulo, clo - pad))
            thi = np.where(empty, uhi, np.minimum(uhi, chi + pad))
        else:
            tlo, thi = ulo, uhi
        glo, ghi, gflag = self.G(plo, phi, clo, chi)
        excl = np.any((glo > 0) | (ghi < 0), axis=0) | (gflag == 2) | empty
        if self._guard is not None:
            excl |= self._guard_test(plo, phi, clo, chi) == NO_ROOT
        klo, khi = clo.copy(), chi.copy()
        idx = np.nonzero(~excl & (gflag == 0))[0]
        status[excl] = NO_ROOT
        if idx.size:
            pl, ph, ul, uh = take(plo, idx), take(phi, idx), take(tlo, idx), take(thi, idx)
            c = mid(ul, uh)
            flo, fhi, fflag = self.G(pl, ph, c, c)
            jlo, jhi, jflag = self.JU(pl, ph, ul, uh)
            kl, kh, st = krawczyk(ul, uh, c, flo, fhi, jlo, jhi)
            st[(fflag != 0) | (jflag != 0)] = UNKNOWN
            if self._proj is not None:
                # K holds every root of U'' (hence of U), and so does U'
                kl = np.maximum(kl, take(clo, idx))
                kh = np.minimum(kh, take(chi, idx))
                st[(st != NO_ROOT) & np.any(~(kl <= kh), axis=0)] = NO_ROOT
            if self._guard is not None:
                # one root in U: counted only when its guards hold for every parameter
                u = np.nonzero(st == UNIQUE)[0]
                if u.size:
                    st[u] = self._guard_test(take(pl, u), take(ph, u), take(kl, u),
                                             take(kh, u))
            status[idx] = st
            klo[:, idx] = kl
            khi[:, idx] = kh
        return status, klo, khi

    def _guard_test(self, plo, phi, ulo, uhi):
        """UNIQUE where every guard holds on the whole box, NO_ROOT where one fails on the
        whole box, UNKNOWN otherwise."""
        lo, hi, fl = self._guard(np.vstack([plo, ulo]), np.vstack([phi, uhi]))
        res = np.full(ulo.shape[1], UNKNOWN, dtype=np.int64)
        ok = fl == 0
        res[ok & np.all((lo >= self._guard_lo) & (hi <= self._guard_hi), axis=0)] = UNIQUE
        res[ok & np.any((hi < self._guard_lo) | (lo > self._guard_hi), axis=0)] = NO_ROOT
        return res

    def newton(self, p, x0, iters=10):
        """Float Newton for G(p, .) = 0 from x0; p (dp, K), x0 (m, K). Returns (x, ok, S)
        with S = |dU/dP| estimate (K, m, dp) at the result."""
        m, dp = self.m, self.dp
        x = x0.copy()
        K = x.shape[1]
        ok = np.zeros(K, dtype=bool)
        S = np.zeros((K, m, dp))
        if K == 0:
            return x, ok, S
        scale = 1.0 + np.abs(self.domain_hi - self.domain_lo)[:, None]
        live = np.ones(K, dtype=bool)
        for it in range(iters):
            idx = np.nonzero(live)[0]
            if idx.size == 0:
                break
            g, ju, _ = self.point(take(p, idx), take(x, idx))
            step, fine = solve_small(ju, g)
            xi = take(x, idx) - np.where(fine, step, np.nan)
            x[:, idx] = xi
            small = fine & np.all(np.abs(step) <= 1e-13 * scale, axis=0)
            ok[idx] = small
            live[idx] = fine & ~small
        idx = np.nonzero(ok)[0]
        good = ok.copy()
        if idx.size:
            _, ju, jp = self.point(take(p, idx), take(x, idx))
            for j in range(dp):
                sol, fine = solve_small(ju, jp[j::dp])
                S[idx, :, j] = np.abs(sol.T)
                good[idx[~fine]] = False
        inside = np.all((x >= self.domain_lo[:, None]) & (x <= self.domain_hi[:, None]), axis=0)
        return x, good & inside & np.all(np.isfinite(S.reshape(K, -1)), axis=1), S

    def evaluate_extras(self, plo, phi, klo, khi):
        """Enclosures of the extra expressions over (P, K) boxes: name -> (lo, hi)."""
        res = {}
        for name, f in self.extras.items():
            lo, hi, fl = f(np.vstack([plo, klo]), np.vstack([phi, khi]))
            # part of the box outside a domain (sqrt/log argument, a denominator holding 0):
            # no sign there
            lo[:, fl != 0], hi[:, fl != 0] = -np.inf, np.inf
            res[name] = (lo, hi)
        return res



class System:
    """A square system split into independent blocks, plus expressions to sign on sheets.

    The equations are grouped by the connected components of the bipartite graph
    "equation uses unknown": decoupled legs become one 1-D :class:`Problem` each, a coupled
    system stays one block. A solution of the whole system is one sheet of every block; the
    count is the product of the block counts.
    """

    def __init__(self, equations, params, unknowns, domain, extras=None, periodic=(),
                 reduce=True):
        self.equations = [sympy.sympify(e) for e in equations]
        self.params = list(params)
        self.unknowns = list(unknowns)
        self.m = len(self.unknowns)
        lo = np.asarray(domain[0], float)
        hi = np.asarray(domain[1], float)
        self.blocks = []
        self.kernels = Kernels(self.equations, self.params, self.unknowns)
        fill = 0.5 * lo + 0.5 * hi
        periodic = [str(p) for p in periodic]
        expl_idx, expl_exprs = [], []
        for eq_idx, un_idx in _blocks(self.equations, self.unknowns):
            red = _reduce(self.equations, self.unknowns, eq_idx, un_idx, periodic) \
                if reduce else None
            if red is None:
                pb = Problem([self.equations[i] for i in eq_idx], self.params,
                             [self.unknowns[j] for j in un_idx], (lo[un_idx], hi[un_idx]),
                             periodic=periodic, kernels=self.kernels, rows=eq_idx,
                             cols=un_idx, fill=fill)
                self.blocks.append((pb, np.asarray(un_idx, dtype=np.int64)))
                continue
            # a reduced block: the explicit unknowns are eliminated, the block is solved
            # for the free ones, and the explicit ones are computed on the sheets
            eqs, free, expl = red
            guards = [(e, lo[j], hi[j]) for j, e in expl]
            pb = Problem(eqs, self.params, [self.unknowns[j] for j in free],
                         (lo[free], hi[free]), periodic=periodic, guards=guards)
            self.blocks.append((pb, np.asarray(free, dtype=np.int64)))
            for j, e in expl:
                expl_idx.append(j)
                expl_exprs.append(e)
        self.explicit_idx = np.array(expl_idx, dtype=np.int64)
        self.explicit_fn = (IntervalFunction(expl_exprs, self.params + self.unknowns)
                            if expl_exprs else None)
        # the search box as the blocks use it (periodic unknowns widened) and the periods
        self.domain_lo, self.domain_hi = lo.copy(), hi.copy()
        self.period = np.zeros(self.m)
        for pb, ix in self.blocks:
            self.domain_lo[ix] = pb.domain_lo
            self.domain_hi[ix] = pb.domain_hi
            self.period[ix] = pb.period
        self.periodic_unknowns = [str(u) for u, t in zip(self.unknowns, self.period) if t > 0]
        V = self.params + self.unknowns
        # one kernel for all the expressions signed on sheets (natural ∩ mean value), and
        # one natural kernel for the entries of matrices whose determinant is enclosed
        # numerically
        self.extra_names = []
        exprs, entries = [], []
        for name, ex in (extras or {}).items():
            # ("det", entries) asks for the determinant of a matrix given by its entries
            if isinstance(ex, tuple) and ex and ex[0] == "det":
                ex = list(ex[1])
                self.extra_names.append((name, len(entries), len(entries) + len(ex), "det"))
                entries += ex
            else:
                ex = list(ex)
                self.extra_names.append((name, len(exprs), len(exprs) + len(ex), "list"))
                exprs += ex
        self.extras_fn = IntervalFunction(exprs, V, mean_value=True) if exprs else None
        self.entries_fn = IntervalFunction(entries, V, mean_value=False) if entries else None

    def complete_sheets(self, plo, phi, lo, hi, klo, khi):
        """Fill the rows of the explicit unknowns of full sheets (columns, with parameter
        boxes ``plo, phi`` per sheet): C from the expressions over (P, C), K over (P, K),
        each intersected with C (all enclose the sheet's solution for every parameter)."""
        if self.explicit_fn is None or lo.shape[1] == 0:
            return lo, hi, klo, khi
        e = self.explicit_idx
        for a, b in ((lo, hi), (klo, khi)):
            a[e] = 0.0
            b[e] = 0.0
        clo, chi, _ = self.explicit_fn(np.vstack([plo, lo]), np.vstack([phi, hi]))
        lo[e] = np.maximum(clo, self.domain_lo[e][:, None])
        hi[e] = np.minimum(chi, self.domain_hi[e][:, None])
        kl, kh, _ = self.explicit_fn(np.vstack([plo, klo]), np.vstack([phi, khi]))
        klo[e] = np.maximum(kl, lo[e])
        khi[e] = np.minimum(kh, hi[e])
        return lo, hi, klo, khi

    def evaluate_extras(self, plo, phi, klo, khi):
        res = {}
        X = (np.vstack([plo, klo]), np.vstack([phi, khi]))
        lo = hi = elo = ehi = None
        if self.extras_fn is not None:
            lo, hi, fl = self.extras_fn(*X)
            # part of the box outside a domain (sqrt/log argument, a denominator holding 0):
            # no sign there
            lo[:, fl != 0], hi[:, fl != 0] = -np.inf, np.inf
        if self.entries_fn is not None:
            elo, ehi, efl = self.entries_fn(*X)
        for name, a, b, kind in self.extra_names:
            if kind == "det":
                dlo, dhi = interval_det(elo[a:b], ehi[a:b])
                dlo[efl != 0], dhi[efl != 0] = -np.inf, np.inf
                res[name] = (dlo[None, :], dhi[None, :])
            else:
                res[name] = (lo[a:b], hi[a:b])
        return res


def _reduce(equations, unknowns, eq_idx, un_idx, periodic):
    """Eliminate the unknowns of a block that a chain of linear projections gives
    explicitly (``u = -r / c``, see :func:`_linear_projections`; periodic unknowns stay).
    Returns (reduced equations, free unknown indices, [(explicit unknown index, its
    expression in the parameters and free unknowns)]) or None when nothing is eliminated.
    The reduced system has the same solutions (the explicit unknowns are functions of the
    free ones), so its counts are the block's counts once the bounds of the explicit
    unknowns are checked (the guards of :class:`Problem`)."""
    if len(un_idx) < 2:
        return None
    eqs = [sympy.sympify(equations[i]) for i in eq_idx]
    uns = [unknowns[j] for j in un_idx]
    proj = _linear_projections(eqs, uns)
    deps = [(i, j, {k for k, u in enumerate(uns) if u in r.free_symbols}) for i, j, r in proj]
    allowed = [j for j, u in enumerate(uns) if str(u) not in set(periodic)]
    order = _explicit_chain(deps, len(uns), allowed)
    if not order:
        return None
    expr = {(i, j): r for i, j, r in proj}
    subs = {}
    for i, j in order:
        subs[uns[j]] = expr[(i, j)].xreplace(subs)
    used = {i for i, _ in order}
    red = [e.xreplace(subs) for i, e in enumerate(eqs) if i not in used]
    free = [un_idx[j] for j in range(len(uns)) if uns[j] not in subs]
    expl = [(un_idx[j], subs[uns[j]]) for _, j in order]
    return red, free, expl


def _blocks(equations, unknowns):
    n = len(equations)
    sets = [set(unknowns.index(s) for s in e.free_symbols if s in unknowns) for e in equations]
    parent = list(range(n))

    def find(a):
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    for a in range(n):
        for b in range(a + 1, n):
            if sets[a] & sets[b]:
                parent[find(a)] = find(b)
    groups = {}
    for a in range(n):
        groups.setdefault(find(a), []).append(a)
    blocks = []
    for eqs in groups.values():
        uns = sorted(set().union(*[sets[a] for a in eqs]))
        blocks.append((eqs, uns))
    if any(len(e) != len(u) for e, u in blocks) or \
            sorted(j for _, u in blocks for j in u) != list(range(len(unknowns))):
        return [(list(range(n)), list(range(len(unknowns))))]
    blocks.sort(key=lambda b: b[1][0])
    return blocks
