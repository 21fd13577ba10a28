"""The solver state and its work: sheets and pending boxes per parameter box.

For a parameter box ``Pb`` of a :class:`intervalws.problem.Problem` the solver keeps two lists:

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

Periodic unknowns are compared modulo 2 pi (:func:`intervalws.solve_kernels.disjoint_mod`
for distinct sheets, :func:`intervalws.solve_kernels.inside_mod` for covered boxes).
"""

import os

import numpy as np

from .problem import mid, take
from .solve_kernels import (NO_ROOT, UNIQUE, UNKNOWN, covered_by_sheets, distinct_sheets)

__all__ = ["SolveState", "add_sheets", "advance", "refresh_sheets", "product_sheets",
           "group_ranges", "bisect_widest", "domain_scale", "relative_width", "contracted",
           "AFFINE"]

# INTERVALWS_AFFINE=0 switches the affine sheet test off (Problem.affine_sheets), for
# comparisons
AFFINE = os.environ.get("INTERVALWS_AFFINE", "1") != "0"


def domain_scale(problem):
    """Widths of the problem's search domain (the scale of relative widths)."""
    return np.maximum(problem.domain_hi - problem.domain_lo, 1e-300)


def relative_width(problem, lo, hi, scale):
    """Per box (columns): the largest width relative to ``scale`` over the coordinates that
    are bisected (``problem.split_weight``)."""
    return np.max((hi - lo) / scale[:, None] * problem.split_weight[:, None], axis=0)


def contracted(lo, hi, klo, khi):
    """Boxes whose contraction to ``[klo, khi]`` gained more than 1/1000 of their width (a box
    whose contraction stalls counts as unchanged, so that hopeless boxes do not use up every
    round)."""
    return np.any((klo - lo) + (hi - khi) > 1e-3 * (hi - lo), axis=0)


def group_ranges(owner, nbox):
    """Sort order and [start, stop) per owner of an owner array: the items of owner ``b``
    (``0 <= b < nbox``) are ``order[start[b]:stop[b]]``, in their original order."""
    order = np.argsort(owner, kind="stable")
    so = owner[order]
    start = np.searchsorted(so, np.arange(nbox), side="left")
    stop = np.searchsorted(so, np.arange(nbox), side="right")
    return order, start, stop


def bisect_widest(lo, hi, scale):
    """Bisect each box (columns) along its widest dimension relative to ``scale``; returns the
    first halves then the second halves, as (lo, hi) column arrays."""
    rel = (hi - lo) / scale[:, None]
    dim = np.argmax(rel, axis=0)
    k = np.arange(lo.shape[1])
    half = 0.5 * lo[dim, k] + 0.5 * hi[dim, k]
    alo, ahi = lo.copy(), hi.copy()
    blo, bhi = lo.copy(), hi.copy()
    ahi[dim, k] = half
    blo[dim, k] = half
    return np.concatenate([alo, blo], axis=1), np.concatenate([ahi, bhi], axis=1)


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
        nb = 1 + max(int(boxes.max(initial=-1)), int(self.pend_owner.max(initial=-1)),
                     int(self.sh_owner.max(initial=-1)))
        # per old box: how many times it is selected, and where its run starts in the
        # sorted selection (a counting sort: no search)
        times = np.bincount(boxes, minlength=nb)
        first = np.cumsum(times) - times

        def pick(owner):
            # all (item, new owner) pairs with owner[item] == boxes[t]
            start = first[owner]
            cnt = times[owner]
            items = np.repeat(np.arange(owner.size), cnt)
            offs = np.arange(cnt.sum()) - np.repeat(np.cumsum(cnt) - cnt, cnt)
            pos = np.repeat(start, cnt) + offs
            return items, new_index[order[pos]]

        pi, po = pick(self.pend_owner)
        si, so = pick(self.sh_owner)
        return SolveState(self.m, po, take(self.pend_lo, pi), take(self.pend_hi, pi), so,
                          take(self.sh_lo, si), take(self.sh_hi, si), take(self.sh_klo, si),
                          take(self.sh_khi, si))

    def take_pending(self, active):
        """Remove the pending boxes of the ``active`` parameter boxes ((B,) bool) from the
        state and return them as ``(owner, lo, hi)``; None when there is none. The others
        stay, untouched, until :meth:`requeue` puts the worked ones back before them."""
        act = active[self.pend_owner]
        if not act.any():
            return None
        taken = self.pend_owner[act], take(self.pend_lo, act), take(self.pend_hi, act)
        self.pend_owner = self.pend_owner[~act]
        self.pend_lo, self.pend_hi = take(self.pend_lo, ~act), take(self.pend_hi, ~act)
        return taken

    def requeue(self, problem, nbox, owner, lo, hi, keep, splittable, changed,
                max_pending=None):
        """Put worked pending boxes back (see :meth:`take_pending`): the boxes ``keep``
        (indices), bisected when ``splittable`` (along the widest coordinate relative to the
        domain; not when that would exceed ``max_pending`` pending boxes in all). Returns
        which of the ``nbox`` parameter boxes changed: those with a box ``changed``
        (bool) or split."""
        sp = keep[splittable[keep]]
        stay = keep[~splittable[keep]]
        if max_pending is not None and sp.size and \
                self.pend_owner.size + owner.size + sp.size > max_pending:
            sp, stay = np.empty(0, dtype=np.int64), keep
        changed = changed.copy()
        changed[sp] = True
        scale = np.where(problem.split_weight > 0, domain_scale(problem), np.inf)
        slo, shi = bisect_widest(take(lo, sp), take(hi, sp), scale)
        self.pend_owner = np.concatenate([owner[stay], np.tile(owner[sp], 2),
                                          self.pend_owner])
        self.pend_lo = np.concatenate([take(lo, stay), slo, self.pend_lo], axis=1)
        self.pend_hi = np.concatenate([take(hi, stay), shi, self.pend_hi], axis=1)
        return np.bincount(owner[changed], minlength=nbox) > 0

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


def add_sheets(state, nbox, owner, clo, chi, klo, khi, period=None):
    """Add candidate sheets that are provably distinct from the existing ones (``period``
    (m,): 2 pi for the periodic unknowns, 0 otherwise; distinct modulo the periods)."""
    if owner.size == 0:
        return 0
    if period is None:
        period = np.zeros(state.m)
    order = np.argsort(owner, kind="stable")
    owner = owner[order]
    clo, chi, klo, khi = (take(a, order) for a in (clo, chi, klo, khi))
    so, start, stop = group_ranges(state.sh_owner, nbox)
    accept = np.zeros(owner.size, dtype=np.bool_)
    distinct_sheets(owner, clo, chi, klo, khi, start, stop,
                    *(take(a, so) for a in (state.sh_lo, state.sh_hi, state.sh_klo,
                                            state.sh_khi)), accept, period)
    if accept.any():
        state.sh_owner = np.concatenate([state.sh_owner, owner[accept]])
        state.sh_lo = np.concatenate([state.sh_lo, take(clo, accept)], axis=1)
        state.sh_hi = np.concatenate([state.sh_hi, take(chi, accept)], axis=1)
        state.sh_klo = np.concatenate([state.sh_klo, take(klo, accept)], axis=1)
        state.sh_khi = np.concatenate([state.sh_khi, take(khi, accept)], axis=1)
    return int(accept.sum())


def advance(problem, plo, phi, state, split_rel, rounds=8, max_pending=4_000_000):
    """Work on the pending boxes of the parameter boxes ``plo, phi`` (dp, B).

    ``split_rel`` (B,): a pending box is bisected while its width relative to the domain
    exceeds it. Each round tests the pending boxes (:meth:`Problem.test`), certifies,
    contracts, inflates sheets around float roots (:func:`_inflate`), drops the boxes with
    no root or covered by a sheet, and bisects the rest. Returns the updated state (modified
    in place too).
    """
    B = plo.shape[1]
    scale = domain_scale(problem)
    # a parameter box whose pending boxes did not change in a round is left alone from then
    # on, so that each box's result does not depend on the other boxes of the batch
    active = np.ones(B, dtype=bool)
    for _ in range(rounds):
        taken = state.take_pending(active)
        if taken is None:
            break
        ow, ulo, uhi = taken
        sh_before = np.bincount(state.sh_owner, minlength=B)
        st, klo, khi = problem.test(take(plo, ow), take(phi, ow), ulo, uhi)
        # certify: certified pending boxes become sheets (C = the box, K = Krawczyk image)
        cert = np.nonzero(st == UNIQUE)[0]
        add_sheets(state, B, ow[cert], *(take(a, cert) for a in (ulo, uhi, klo, khi)),
                   problem.period)
        # contract the unknown ones to K ∩ U (all their roots lie there)
        unk = st == UNKNOWN
        moved = unk & contracted(ulo, uhi, klo, khi)
        ulo = np.where(unk, klo, ulo)
        uhi = np.where(unk, khi, uhi)
        relw = relative_width(problem, ulo, uhi, scale)
        # inflate: sheets around float Newton roots, for unknown boxes near the bottom
        near = np.nonzero(unk & (relw <= 4 * split_rel[ow]))[0]
        if near.size:
            _inflate(problem, plo, phi, state, B, ow[near], take(ulo, near), take(uhi, near),
                     scale)
        # drop: no root; certified and accepted (now covered by their own sheet); covered
        keep = (st != NO_ROOT) & ~_covered(problem, state, B, ow, klo, khi)
        changed = state.requeue(problem, B, ow, ulo, uhi, np.nonzero(keep)[0],
                                relw > split_rel[ow], ~keep | moved, max_pending)
        changed |= np.bincount(state.sh_owner, minlength=B) != sh_before
        active &= changed
    return state


def _covered(problem, state, nbox, ow, klo, khi):
    """Pending boxes whose roots are a sheet's solution: K (UNKNOWN: the contracted box;
    UNIQUE: the enclosure of its one root) inside a sheet's C of the same parameter box (a
    UNIQUE box refused as a duplicate sheet is dropped here)."""
    cov = np.zeros(ow.size, dtype=np.bool_)
    if state.sh_owner.size:
        so, start, stop = group_ranges(state.sh_owner, nbox)
        covered_by_sheets(ow, klo, khi, start, stop, take(state.sh_lo, so),
                          take(state.sh_hi, so), cov, problem.period)
    return cov


def _newton_roots(problem, plo, phi, owner, lo, hi, scale):
    """Float Newton roots from the centres of pending boxes (columns, of parameter boxes
    ``owner``), one per (parameter box, root): ``(index, x, spread)``, with ``spread`` the
    root's first-order motion over the parameter box."""
    pmid = mid(take(plo, owner), take(phi, owner))
    prad = 0.5 * (take(phi, owner) - take(plo, owner))
    x, ok, S = problem.newton(pmid, mid(lo, hi))
    good = np.nonzero(ok)[0]
    if good.size > 1:
        # neighbouring pending boxes converge to the same root: one candidate per
        # (parameter box, root) is enough (duplicates would be refused anyway)
        q = np.round(take(x, good) / (1e-7 * scale[:, None]))
        keys = np.vstack([owner[good][None, :].astype(float), q]).T
        _, first = np.unique(keys, axis=0, return_index=True)
        good = good[np.sort(first)]
    spread = np.einsum("kij,jk->ik", S[good], take(prad, good))
    return good, take(x, good), spread


def _inflate(problem, plo, phi, state, nbox, owner, lo, hi, scale):
    """Sheets around the float roots found from the pending boxes ``lo, hi`` (columns, of
    parameter boxes ``owner``): boxes ``x* ± r`` tested by Krawczyk, then the affine test."""
    good, xs, spread = _newton_roots(problem, plo, phi, owner, lo, hi, scale)
    if good.size == 0:
        return
    # candidate radii: the pending box size, and multiples of the root's first-order spread
    # over the parameter box; the first certified one wins
    base = spread + 1e-10 * scale[:, None]
    radii = (np.maximum(take(hi, good) - take(lo, good), 1.25 * base), 1.25 * base, 2.5 * base,
             5.0 * base)
    taken = np.zeros(good.size, dtype=bool)
    o = owner[good]
    for r in radii:
        rest = np.nonzero(~taken)[0]
        if rest.size == 0:
            break
        clo = np.maximum(take(xs, rest) - take(r, rest), problem.domain_lo[:, None])
        chi = np.minimum(take(xs, rest) + take(r, rest), problem.domain_hi[:, None])
        s2, kl2, kh2 = problem.test(take(plo, o[rest]), take(phi, o[rest]), clo, chi)
        w = np.nonzero(s2 == UNIQUE)[0]
        if w.size:
            taken[rest[w]] = True
            add_sheets(state, nbox, o[rest[w]], *(take(a, w) for a in (clo, chi, kl2, kh2)),
                       problem.period)
    # parameter boxes too wide for the plain test: test the deviation from the root's
    # first-order motion instead (Problem.affine_sheets)
    rest = np.nonzero(~taken)[0]
    if rest.size and AFFINE:
        ok2, alo, ahi, aklo, akhi = problem.affine_sheets(
            take(plo, o[rest]), take(phi, o[rest]), take(xs, rest))
        w = np.nonzero(ok2)[0]
        if w.size:
            add_sheets(state, nbox, o[rest[w]], *(take(a, w) for a in (alo, ahi, aklo, akhi)),
                       problem.period)


def refresh_sheets(problem, plo, phi, state):
    """Re-run Krawczyk on inherited sheets with the (smaller) parameter boxes: tighter K."""
    if state.sh_owner.size == 0:
        return state
    o = state.sh_owner
    st, kl, kh = problem.test(take(plo, o), take(phi, o), state.sh_lo, state.sh_hi)
    good = st == UNIQUE
    state.sh_klo = np.where(good, np.maximum(kl, state.sh_klo), state.sh_klo)
    state.sh_khi = np.where(good, np.minimum(kh, state.sh_khi), state.sh_khi)
    return state


def product_sheets(states, nbox, index_maps, m):
    """Cartesian product of the block sheets of each box.

    Returns (owner, lo, hi, klo, khi) of the full sheets, with (m, S) arrays, ordered by box
    then by block sheet order.
    """
    owner = np.arange(nbox, dtype=np.int64)
    rows = np.zeros((0, nbox), dtype=np.int64)
    for st in states:
        so, start, stop = group_ranges(st.sh_owner, nbox)
        cnt = (stop - start)[owner]
        rep = np.repeat(np.arange(owner.size), cnt)
        offs = np.arange(cnt.sum()) - np.repeat(np.cumsum(cnt) - cnt, cnt)
        pick = so[start[owner[rep]] + offs]
        rows = np.vstack([take(rows, rep), pick[None, :]])
        owner = owner[rep]
    S = owner.size
    lo = np.empty((m, S))
    hi = np.empty((m, S))
    klo = np.empty((m, S))
    khi = np.empty((m, S))
    for b, (st, idx) in enumerate(zip(states, index_maps)):
        r = rows[b]
        lo[idx] = take(st.sh_lo, r)
        hi[idx] = take(st.sh_hi, r)
        klo[idx] = take(st.sh_klo, r)
        khi[idx] = take(st.sh_khi, r)
    order = np.argsort(owner, kind="stable")
    return owner[order], take(lo, order), take(hi, order), take(klo, order), take(khi, order)
