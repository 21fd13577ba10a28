"""Certified solution counting over parametric boxes (Krawczyk / interval Newton).

A :class:`Problem` is a square system ``G(P, U) = 0``: ``P`` the coordinates being paved (pose
for inverse kinematics, joints for direct kinematics), ``U`` the unknowns (the other side, plus
passive joints), searched inside a *domain* box (joint limits, or the model's pose box).

For a parameter box ``Pb`` the solver keeps two lists:

* **sheets**: boxes ``C`` of U-space with a root enclosure ``K ⊂ int C`` for which the
  parametric Krawczyk test proves: for every ``p`` in ``Pb`` there is exactly one solution in
  ``C``, and it lies in ``K``. Two sheets of one parameter box are accepted only when each one's
  ``K`` is disjoint from the other's ``C``, so they hold distinct solutions;
* **pending** boxes: the part of the domain not yet proved to hold no solution other than the
  sheets' ones. A pending box is dropped when ``0 ∉ G(Pb, U)`` (natural ∩ mean-value form),
  when Krawczyk proves it empty, or when it lies inside a sheet's ``C``.

When no pending box is left, the number of sheets is a certified solution count for every
point of ``Pb``. A child of ``Pb`` inherits both lists (every statement proved for ``Pb`` holds
for its sub-boxes), so work done at coarse levels is never repeated.

Sheets come from pending boxes that pass Krawczyk themselves, or from *inflation*: a float
Newton iteration at the centre of ``Pb`` finds a root ``x*``; the boxes ``x* ± r`` (``r`` from
the pending box size and from the root's first-order spread over ``Pb``) are then tested. This
avoids the classical failure where a root sits on the face between two pending boxes.
"""

import numpy as np
import sympy

from ._numba import call, kernel, njit, prange
from .codegen import FloatFunction, IntervalFunction
from .interval import i_add, i_div, i_mid, i_mul, i_sub

__all__ = ["Kernels", "Problem", "System", "SolveState", "krawczyk", "advance", "product_sheets"]

NO_ROOT, UNIQUE, UNKNOWN = 0, 1, 2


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
        piv = col
        best = abs(w[col, col])
        for r in range(col + 1, m):
            if abs(w[r, col]) > best:
                best = abs(w[r, col])
                piv = r
        if not (best > 1e-300) or best != best:
            return False
        if piv != col:
            for j in range(2 * m):
                t = w[col, j]
                w[col, j] = w[piv, j]
                w[piv, j] = t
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
def solve_small(a, b, x, ok):
    """Batched dense solves a[:, k] x[:, k] = b[:, k] (a row-major (m*m, K)); ok[k] False
    when singular or not finite."""
    m = b.shape[0]
    for k in prange(b.shape[1]):
        w = np.empty((m, m + 1))
        for i in range(m):
            for j in range(m):
                w[i, j] = a[i * m + j, k]
            w[i, m] = b[i, k]
        good = True
        for col in range(m):
            piv = col
            best = abs(w[col, col])
            for r in range(col + 1, m):
                if abs(w[r, col]) > best:
                    best = abs(w[r, col])
                    piv = r
            if not (best > 1e-300):
                good = False
                break
            if piv != col:
                for j in range(m + 1):
                    t = w[col, j]
                    w[col, j] = w[piv, j]
                    w[piv, j] = t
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


@kernel
def krawczyk(ulo, uhi, c, fclo, fchi, jlo, jhi, klo, khi, status):
    """Parametric Krawczyk operator over a batch of boxes (columns).

    ``ulo, uhi, c``: (m, K) boxes and their centres; ``fclo, fchi``: (m, K) enclosure of
    ``G(P, c)``; ``jlo, jhi``: (m*m, K) enclosure of ``dG/dU(P, U)`` (row-major). Writes
    ``K ∩ U`` into ``klo, khi`` and a status: 0 no root in U, 1 exactly one root in U for
    every parameter (``K ⊂ int U``), 2 unknown.
    """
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


def _mid(lo, hi):
    c = 0.5 * lo + 0.5 * hi
    return np.clip(c, lo, hi)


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


class Problem:
    """A square system ``G(P, U) = 0`` with its generated kernels.

    Parameters
    ----------
    equations : list of sympy expressions (m of them)
    params : list of sympy Symbols (paved coordinates P)
    unknowns : list of sympy Symbols (m unknowns U)
    domain : (lo, hi) float arrays of shape (m,): the search box of U
    extras : dict name -> list of sympy expressions evaluated on sheets (e.g. det A, det B)
    """

    def __init__(self, equations, params, unknowns, domain, extras=None, periodic=(),
                 kernels=None, rows=None, cols=None, fill=None):
        self.equations = [sympy.sympify(e) for e in equations]
        self.params = list(params)
        self.unknowns = list(unknowns)
        m = len(self.unknowns)
        if len(self.equations) != m:
            raise ValueError(f"{len(self.equations)} equations for {m} unknowns")
        self.m = m
        self.dp = len(self.params)
        self.domain_lo = np.asarray(domain[0], dtype=float)
        self.domain_hi = np.asarray(domain[1], dtype=float)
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
        self._jp_rows = (self.rows[:, None] * self.dp + np.arange(self.dp)[None, :]).ravel()
        V = self.params + self.unknowns
        self.extras = {}
        for name, exprs in (extras or {}).items():
            self.extras[name] = IntervalFunction(list(exprs), V, mean_value=True)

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
        return lo[self.rows], hi[self.rows], fl

    def JU(self, plo, phi, ulo, uhi):
        lo, hi, fl = self.kernels.JU(self._full(plo, ulo), self._full(phi, uhi))
        return lo[self._ju_rows], hi[self._ju_rows], fl

    def point(self, p, u):
        k = self.kernels
        out = k.point(self._full(p, u))
        f = out[self.rows]
        ju = out[k.m_eq + self._ju_rows]
        jp = out[k.m_eq + k.m_eq * k.m_un + self._jp_rows]
        return f, ju, jp

    # -- batched tests ----------------------------------------------------------------------
    def test(self, plo, phi, ulo, uhi):
        """Exclusion + Krawczyk on a batch. Returns (status, klo, khi)."""
        K = ulo.shape[1]
        status = np.full(K, UNKNOWN, dtype=np.int64)
        if K == 0:
            return status, ulo.copy(), uhi.copy()
        glo, ghi, gflag = self.G(plo, phi, ulo, uhi)
        excl = np.any((glo > 0) | (ghi < 0), axis=0) | (gflag == 2)
        klo, khi = ulo.copy(), uhi.copy()
        idx = np.nonzero(~excl & (gflag == 0))[0]
        status[excl] = NO_ROOT
        if idx.size:
            pl, ph, ul, uh = plo[:, idx], phi[:, idx], ulo[:, idx], uhi[:, idx]
            c = _mid(ul, uh)
            flo, fhi, fflag = self.G(pl, ph, c, c)
            jlo, jhi, jflag = self.JU(pl, ph, ul, uh)
            kl, kh = np.empty_like(ul), np.empty_like(uh)
            st = np.empty(idx.size, dtype=np.int64)
            call(krawczyk, idx.size, ul, uh, c, flo, fhi, jlo, jhi, kl, kh, st)
            st[(fflag != 0) | (jflag != 0)] = UNKNOWN
            status[idx] = st
            klo[:, idx] = kl
            khi[:, idx] = kh
        return status, klo, khi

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
            g, ju, _ = self.point(p[:, idx], x[:, idx])
            step = np.empty((m, idx.size))
            fine = np.empty(idx.size, dtype=np.bool_)
            call(solve_small, idx.size, np.ascontiguousarray(ju), np.ascontiguousarray(g),
                 step, fine)
            xi = x[:, idx] - np.where(fine, step, np.nan)
            x[:, idx] = xi
            small = fine & np.all(np.abs(step) <= 1e-13 * scale, axis=0)
            ok[idx] = small
            live[idx] = fine & ~small
        idx = np.nonzero(ok)[0]
        good = ok.copy()
        if idx.size:
            _, ju, jp = self.point(p[:, idx], x[:, idx])
            sol = np.empty((m, idx.size))
            for j in range(dp):
                fine = np.empty(idx.size, dtype=np.bool_)
                call(solve_small, idx.size, np.ascontiguousarray(ju),
                     np.ascontiguousarray(jp[j::dp]), sol, fine)
                S[idx, :, j] = np.abs(sol.T)
                good[idx[~fine]] = False
        inside = np.all((x >= self.domain_lo[:, None]) & (x <= self.domain_hi[:, None]), axis=0)
        return x, good & inside & np.all(np.isfinite(S.reshape(K, -1)), axis=1), S

    def evaluate_extras(self, plo, phi, klo, khi):
        """Enclosures of the extra expressions over (P, K) boxes: name -> (lo, hi)."""
        res = {}
        for name, f in self.extras.items():
            lo, hi, _ = f(np.vstack([plo, klo]), np.vstack([phi, khi]))
            res[name] = (lo, hi)
        return res


class SolveState:
    """Sheets and pending boxes of a batch of parameter boxes (struct of arrays).

    ``owner`` arrays index the parameter boxes (0..B-1).
    """

    def __init__(self, m, pend_owner, pend_lo, pend_hi, sh_owner, sh_lo, sh_hi, sh_klo,
                 sh_khi):
        self.m = m
        self.pend_owner = pend_owner
        self.pend_lo = pend_lo
        self.pend_hi = pend_hi
        self.sh_owner = sh_owner
        self.sh_lo = sh_lo
        self.sh_hi = sh_hi
        self.sh_klo = sh_klo
        self.sh_khi = sh_khi

    @classmethod
    def initial(cls, problem, nbox):
        m = problem.m
        own = np.arange(nbox, dtype=np.int64)
        lo = np.repeat(problem.domain_lo[:, None], nbox, axis=1)
        hi = np.repeat(problem.domain_hi[:, None], nbox, axis=1)
        e = np.empty((m, 0))
        return cls(m, own, lo, hi, np.empty(0, dtype=np.int64), e, e.copy(), e.copy(),
                   e.copy())

    def select(self, boxes, new_index=None):
        """The state restricted to parameter boxes ``boxes`` (renumbered 0..len-1, or by
        ``new_index`` when a box appears several times, e.g. children of one parent)."""
        boxes = np.asarray(boxes, dtype=np.int64)
        if new_index is None:
            new_index = np.arange(boxes.size, dtype=np.int64)
        order = np.argsort(boxes, kind="stable")
        sb = boxes[order]

        def pick(owner):
            # all (item, new owner) pairs with owner[item] == boxes[t]
            start = np.searchsorted(sb, owner, side="left")
            stop = np.searchsorted(sb, owner, side="right")
            cnt = stop - start
            items = np.repeat(np.arange(owner.size), cnt)
            offs = np.arange(cnt.sum()) - np.repeat(np.cumsum(cnt) - cnt, cnt)
            pos = np.repeat(start, cnt) + offs
            return items, new_index[order[pos]]

        pi, po = pick(self.pend_owner)
        si, so = pick(self.sh_owner)
        return SolveState(self.m, po, self.pend_lo[:, pi], self.pend_hi[:, pi], so,
                          self.sh_lo[:, si], self.sh_hi[:, si], self.sh_klo[:, si],
                          self.sh_khi[:, si])

    def counts(self, nbox):
        ns = np.bincount(self.sh_owner, minlength=nbox)
        npd = np.bincount(self.pend_owner, minlength=nbox)
        return ns, npd

    @staticmethod
    def concat(states, sizes):
        """Concatenate the states of consecutive batches of ``sizes`` parameter boxes each
        (owners are renumbered by the batch offsets)."""
        m = states[0].m
        offs = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64)
        cat = lambda name, axis: np.concatenate([getattr(s, name) for s in states], axis=axis)
        po = np.concatenate([s.pend_owner + o for s, o in zip(states, offs)])
        so = np.concatenate([s.sh_owner + o for s, o in zip(states, offs)])
        return SolveState(m, po, cat("pend_lo", 1), cat("pend_hi", 1), so, cat("sh_lo", 1),
                          cat("sh_hi", 1), cat("sh_klo", 1), cat("sh_khi", 1))


@njit
def _disjoint_from_sheets(cand_owner, clo, chi, cklo, ckhi, sh_start, sh_stop, slo, shi, sklo,
                          skhi, accept):
    """Accept candidate sheets (in order) when, for every accepted sheet of the same owner,
    K_new ∩ C_old = ∅ and K_old ∩ C_new = ∅. Existing sheets are given per owner by the
    [sh_start, sh_stop) ranges of the sorted arrays; accepted candidates are checked against
    each other too (candidates must be sorted by owner)."""
    m = clo.shape[0]
    n = clo.shape[1]
    first = 0
    for c in range(n):
        o = cand_owner[c]
        if c > 0 and cand_owner[c - 1] != o:
            first = c
        ok = True
        for s in range(sh_start[o], sh_stop[o]):
            if not (_disj(cklo, ckhi, c, slo, shi, s, m) and _disj(sklo, skhi, s, clo, chi, c, m)):
                ok = False
                break
        if ok:
            for c2 in range(first, c):
                if accept[c2]:
                    if not (_disj(cklo, ckhi, c, clo, chi, c2, m)
                            and _disj(cklo, ckhi, c2, clo, chi, c, m)):
                        ok = False
                        break
        accept[c] = ok


@njit
def _disj(alo, ahi, a, blo, bhi, b, m):
    for i in range(m):
        if ahi[i, a] < blo[i, b] or alo[i, a] > bhi[i, b]:
            return True
    return False


@njit
def _covered(pend_owner, plo, phi, sh_start, sh_stop, slo, shi, out):
    m = plo.shape[0]
    for k in range(plo.shape[1]):
        o = pend_owner[k]
        res = False
        for s in range(sh_start[o], sh_stop[o]):
            inside = True
            for i in range(m):
                if plo[i, k] < slo[i, s] or phi[i, k] > shi[i, s]:
                    inside = False
                    break
            if inside:
                res = True
                break
        out[k] = res


def _ranges(owner, nbox):
    """Sort order and [start, stop) per owner of an owner array."""
    order = np.argsort(owner, kind="stable")
    so = owner[order]
    start = np.searchsorted(so, np.arange(nbox), side="left")
    stop = np.searchsorted(so, np.arange(nbox), side="right")
    return order, start, stop


def _split(lo, hi, scale):
    """Bisect each box (columns) along its widest dimension relative to ``scale``."""
    rel = (hi - lo) / scale[:, None]
    dim = np.argmax(rel, axis=0)
    k = np.arange(lo.shape[1])
    mid = 0.5 * lo[dim, k] + 0.5 * hi[dim, k]
    alo, ahi = lo.copy(), hi.copy()
    blo, bhi = lo.copy(), hi.copy()
    ahi[dim, k] = mid
    blo[dim, k] = mid
    return np.concatenate([alo, blo], axis=1), np.concatenate([ahi, bhi], axis=1)


def add_sheets(state, nbox, owner, clo, chi, klo, khi):
    """Add candidate sheets that are provably distinct from the existing ones."""
    if owner.size == 0:
        return 0
    order = np.argsort(owner, kind="stable")
    owner, clo, chi, klo, khi = owner[order], clo[:, order], chi[:, order], klo[:, order], \
        khi[:, order]
    so, start, stop = _ranges(state.sh_owner, nbox)
    accept = np.zeros(owner.size, dtype=np.bool_)
    _disjoint_from_sheets(owner, clo, chi, klo, khi, start, stop, state.sh_lo[:, so],
                          state.sh_hi[:, so], state.sh_klo[:, so], state.sh_khi[:, so], accept)
    if accept.any():
        state.sh_owner = np.concatenate([state.sh_owner, owner[accept]])
        state.sh_lo = np.concatenate([state.sh_lo, clo[:, accept]], axis=1)
        state.sh_hi = np.concatenate([state.sh_hi, chi[:, accept]], axis=1)
        state.sh_klo = np.concatenate([state.sh_klo, klo[:, accept]], axis=1)
        state.sh_khi = np.concatenate([state.sh_khi, khi[:, accept]], axis=1)
    return int(accept.sum())


def advance(problem, plo, phi, state, split_rel, rounds=8, max_pending=4_000_000):
    """Work on the pending boxes of the parameter boxes ``plo, phi`` (dp, B).

    ``split_rel`` (B,): a pending box is bisected while its width relative to the domain
    exceeds it. Returns the updated state (modified in place too).
    """
    B = plo.shape[1]
    scale = np.maximum(problem.domain_hi - problem.domain_lo, 1e-300)
    tiny = 1e-10 * scale
    # a parameter box whose pending boxes did not change in a round is left alone from then
    # on, so that each box's result does not depend on the other boxes of the batch
    active = np.ones(B, dtype=bool)
    for _ in range(rounds):
        if state.pend_owner.size == 0:
            break
        act = active[state.pend_owner]
        if not act.any():
            break
        fz_owner = state.pend_owner[~act]
        fz_lo, fz_hi = state.pend_lo[:, ~act], state.pend_hi[:, ~act]
        ow = state.pend_owner[act]
        ulo, uhi = state.pend_lo[:, act], state.pend_hi[:, act]
        sh_before = np.bincount(state.sh_owner, minlength=B)
        st, klo, khi = problem.test(plo[:, ow], phi[:, ow], ulo, uhi)
        # certified pending boxes become sheets (C = the box, K = Krawczyk image)
        cert = np.nonzero(st == UNIQUE)[0]
        n_before = state.sh_owner.size
        add_sheets(state, B, ow[cert], ulo[:, cert], uhi[:, cert], klo[:, cert], khi[:, cert])
        unk = st == UNKNOWN
        # contract the unknown ones to K ∩ U (all their roots lie there)
        contracted = unk & np.any((klo > ulo) | (khi < uhi), axis=0)
        ulo = np.where(unk, klo, ulo)
        uhi = np.where(unk, khi, uhi)
        relw = np.max((uhi - ulo) / scale[:, None], axis=0)
        splittable = relw > split_rel[ow]
        # inflation around float Newton roots, for unknown boxes near the bottom
        near = np.nonzero(unk & (relw <= 4 * split_rel[ow]))[0]
        if near.size:
            pmid = _mid(plo[:, ow[near]], phi[:, ow[near]])
            prad = 0.5 * (phi[:, ow[near]] - plo[:, ow[near]])
            x, ok, S = problem.newton(pmid, _mid(ulo[:, near], uhi[:, near]))
            good = np.nonzero(ok)[0]
            if good.size:
                idx = near[good]
                xs = x[:, good]
                spread = np.einsum("kij,jk->ik", S[good], prad[:, good])
                # candidate radii: the pending box size, and multiples of the root's
                # first-order spread over the parameter box; the first certified one wins
                base = spread + tiny[:, None]
                radii = (np.maximum(uhi[:, idx] - ulo[:, idx], 1.25 * base), 1.25 * base,
                         2.5 * base, 5.0 * base)
                taken = np.zeros(idx.size, dtype=bool)
                o = ow[idx]
                for r in radii:
                    rest = np.nonzero(~taken)[0]
                    if rest.size == 0:
                        break
                    clo = np.maximum(xs[:, rest] - r[:, rest], problem.domain_lo[:, None])
                    chi = np.minimum(xs[:, rest] + r[:, rest], problem.domain_hi[:, None])
                    s2, kl2, kh2 = problem.test(plo[:, o[rest]], phi[:, o[rest]], clo, chi)
                    w = np.nonzero(s2 == UNIQUE)[0]
                    if w.size:
                        taken[rest[w]] = True
                        add_sheets(state, B, o[rest[w]], clo[:, w], chi[:, w], kl2[:, w],
                                   kh2[:, w])
        # drop: no root; certified and accepted (now covered by their own sheet); covered
        keep = st != NO_ROOT
        if state.sh_owner.size:
            so, start, stop = _ranges(state.sh_owner, B)
            cov = np.zeros(ow.size, dtype=np.bool_)
            _covered(ow, ulo, uhi, start, stop, state.sh_lo[:, so], state.sh_hi[:, so], cov)
            keep &= ~cov
        keep_idx = np.nonzero(keep)[0]
        sp = keep_idx[splittable[keep_idx]]
        stay = keep_idx[~splittable[keep_idx]]
        if sp.size and state.pend_owner.size + sp.size > max_pending:
            sp, stay = np.empty(0, dtype=np.int64), keep_idx
        box_changed = ~keep | contracted
        box_changed[sp] = True
        changed = np.bincount(ow[box_changed], minlength=B) > 0
        changed |= np.bincount(state.sh_owner, minlength=B) != sh_before
        active &= changed
        slo, shi = _split(ulo[:, sp], uhi[:, sp], scale)
        state.pend_owner = np.concatenate([ow[stay], np.tile(ow[sp], 2), fz_owner])
        state.pend_lo = np.concatenate([ulo[:, stay], slo, fz_lo], axis=1)
        state.pend_hi = np.concatenate([uhi[:, stay], shi, fz_hi], axis=1)
    return state


def refresh_sheets(problem, plo, phi, state):
    """Re-run Krawczyk on inherited sheets with the (smaller) parameter boxes: tighter K."""
    if state.sh_owner.size == 0:
        return state
    o = state.sh_owner
    st, kl, kh = problem.test(plo[:, o], phi[:, o], state.sh_lo, state.sh_hi)
    good = st == UNIQUE
    state.sh_klo = np.where(good, np.maximum(kl, state.sh_klo), state.sh_klo)
    state.sh_khi = np.where(good, np.minimum(kh, state.sh_khi), state.sh_khi)
    return state


class System:
    """A square system split into independent blocks, plus expressions to sign on sheets.

    The equations are grouped by the connected components of the bipartite graph
    "equation uses unknown": decoupled legs become one 1-D :class:`Problem` each, a coupled
    system stays one block. A solution of the whole system is one sheet of every block; the
    count is the product of the block counts.
    """

    def __init__(self, equations, params, unknowns, domain, extras=None):
        self.equations = [sympy.sympify(e) for e in equations]
        self.params = list(params)
        self.unknowns = list(unknowns)
        self.m = len(self.unknowns)
        lo = np.asarray(domain[0], float)
        hi = np.asarray(domain[1], float)
        self.domain_lo, self.domain_hi = lo, hi
        self.blocks = []
        self.kernels = Kernels(self.equations, self.params, self.unknowns)
        fill = 0.5 * lo + 0.5 * hi
        for eq_idx, un_idx in _blocks(self.equations, self.unknowns):
            pb = Problem([self.equations[i] for i in eq_idx], self.params,
                         [self.unknowns[j] for j in un_idx], (lo[un_idx], hi[un_idx]),
                         kernels=self.kernels, rows=eq_idx, cols=un_idx, fill=fill)
            self.blocks.append((pb, np.asarray(un_idx, dtype=np.int64)))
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

    def evaluate_extras(self, plo, phi, klo, khi):
        res = {}
        X = (np.vstack([plo, klo]), np.vstack([phi, khi]))
        lo = hi = elo = ehi = None
        if self.extras_fn is not None:
            lo, hi, _ = self.extras_fn(*X)
        if self.entries_fn is not None:
            elo, ehi, _ = self.entries_fn(*X)
        for name, a, b, kind in self.extra_names:
            if kind == "det":
                n = elo.shape[1]
                dlo, dhi = np.empty(n), np.empty(n)
                call(interval_det, n, np.ascontiguousarray(elo[a:b]),
                     np.ascontiguousarray(ehi[a:b]), dlo, dhi)
                res[name] = (dlo[None, :], dhi[None, :])
            else:
                res[name] = (lo[a:b], hi[a:b])
        return res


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


def product_sheets(states, nbox, index_maps, m):
    """Cartesian product of the block sheets of each box.

    Returns (owner, lo, hi, klo, khi) of the full sheets, with (m, S) arrays, ordered by box
    then by block sheet order.
    """
    owner = np.arange(nbox, dtype=np.int64)
    rows = np.zeros((0, nbox), dtype=np.int64)
    for st in states:
        so, start, stop = _ranges(st.sh_owner, nbox)
        cnt = (stop - start)[owner]
        rep = np.repeat(np.arange(owner.size), cnt)
        offs = np.arange(cnt.sum()) - np.repeat(np.cumsum(cnt) - cnt, cnt)
        pick = so[start[owner[rep]] + offs]
        rows = np.vstack([rows[:, rep], pick[None, :]])
        owner = owner[rep]
    S = owner.size
    lo = np.empty((m, S))
    hi = np.empty((m, S))
    klo = np.empty((m, S))
    khi = np.empty((m, S))
    for b, (st, idx) in enumerate(zip(states, index_maps)):
        r = rows[b]
        lo[idx] = st.sh_lo[:, r]
        hi[idx] = st.sh_hi[:, r]
        klo[idx] = st.sh_klo[:, r]
        khi[idx] = st.sh_khi[:, r]
    order = np.argsort(owner, kind="stable")
    return owner[order], lo[:, order], hi[:, order], klo[:, order], khi[:, order]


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
def interval_det(alo, ahi, dlo, dhi):
    """det of interval matrices given row-major in columns (m*m, K): preconditioned by the
    inverse Y of the midpoint matrix, det A = det(Y A) / det(Y), both by interval Gaussian
    elimination (sound; tight when the boxes are small)."""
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
