"""The characteristic set Sigma as an image, for systems whose parameters separate
(docs/design.md section 3; used by :mod:`intervalws.regions`).

When it applies
---------------
Write the system ``G(P, U) = 0`` (``P`` paved, ``U`` searched in ``D``) equation by
equation. It *separates* when every equation reads

    G_i(P, U) = a_i(p_k(i)) + b_i(U)

with ``a_i`` a function of one parameter only, every free (not sliced) parameter in exactly
one equation. This is checked exactly on the sympy equations: ``G_i`` involves one
parameter ``p`` and ``dG_i/dp`` involves no unknown (so the mixed partial derivatives
vanish and ``G_i - a_i(p)`` does not depend on ``p``). It holds for the direct kinematics of
a robot whose legs give ``joint_i^2 = |leg vector_i(pose)|^2``, the 3-RPR for one. Then
``dG/dU = db/dU`` does not depend on ``P``, the singular solutions are the points of

    S = {u in D : det dG/dU(u) = 0}                        (a set in D, not in P x D)

and a parameter ``p`` has a solution at ``u`` exactly when ``-a(p) = b(u)``. Write
``s(u) = b(u) - b(u*)`` for a fixed point ``u*`` of ``D`` and ``t(p) = -(a(p) + b(u*))``:
``G(p, u) = 0`` if and only if ``t(p) = s(u)``. So

    Sigma = {p : t(p) in s(S)}  ∪  {p : t(p) in s(faces of D)},

the image of the singular points and of the faces. (When the map asks for the counts of
each sign of a signed determinant, the zeros of that determinant on the solutions are
added to ``S``: then (n+, n-) is constant where the count is.)

How Sigma is enclosed
---------------------
The parameter box is cut into the *fine cells* of the paving (the dyadic cells at the
finest level, the same floats as the paving's boxes); ``T(c)``, the enclosure of ``t`` on a
cell, is read from the generated kernel of ``G`` (``-G(c, u*)``: it holds ``a(p) + b(u*)``
for every ``p`` of the cell). A branch and bound over ``D`` keeps the boxes ``B`` that may
hold a point of ``S`` (``det dG/dU(B)`` or the signed determinant holds 0; when the signed
determinant is exactly +-det dG/dU expanded, checked by sympy, its natural ∩ mean-value
enclosure is the one test) and whose image ``s(B)`` (``G(P*, B) - G(P*, u*)``, outward)
meets the cells of the paved box, and bisects them (the unknown that spreads the image over
the most cells) until the slab below is at most ``SLAB_REL`` of a cell thick along the
normal and the block at most ``EXT_MAX`` cells along every axis, or the block at most
``BLOCK_CELLS`` cells along every axis. Each final box marks the cells ``c`` (closed) with

* ``T(c)`` meeting ``s(B)`` in every coordinate (the *block*), and
* for the box's frame ``V`` (any float matrix; here an orthonormal basis whose first row is
  the left null vector of ``dG/dU`` at the box centre ``u_c``, the normal of Sigma there):
  ``V T(c)`` meeting ``V s(u_c) + |V dG/dU(B)| r`` (the mean-value form: ``s(u) = s(u_c) +
  dG/dU(xi) (u - u_c)`` with ``xi`` in ``B``, ``|u - u_c| <= r``). Near a fold the image of
  ``B`` is flat: it lies within second order of the tangent plane of Sigma, so this slab is
  much thinner than the block.

The faces of ``D`` (non-periodic unknowns; a periodic one spanning its circle has none) are
paved the same way with one coordinate fixed, without the determinant test, until their
blocks are at most ``BLOCK_CELLS`` cells along every axis, and mark their blocks. Every float dot product is widened by ``DOT_REL`` of its terms' magnitudes (more
than the rounding error of a short sum in any rounding mode); interval differences are
rounded outward with ``nextafter``.

So every cell holding a point of Sigma is marked (a point ``p`` of Sigma has ``t(p) =
s(u)`` with ``u`` in some final box ``B``, and ``t(p)`` lies in ``T(c)`` for every closed
cell ``c`` holding ``p``). A paving box none of whose cells is marked is disjoint from
Sigma: it is regular, as the nested-box search of :mod:`intervalws.regions` would prove it.

Where it does not apply (the regions engine then runs its nested-box search)
-----------------------------------------------------------------------------
* an equation involving no parameter or two, a free parameter in two equations, or a
  mixed term ``p u``: not separable;
* a kernel flag on some box of the search (a sqrt / log argument or a denominator that may
  leave its domain: hypothesis H2 would not be checked there);
* ``T`` not monotone along an axis (the block is read by binary search);
* more than ``MAX_BOXES_PER_CELL`` boxes per fine cell (plus ``MAX_BOXES_MIN``) in the
  search (the set would not be thin at this resolution), or more than ``MAX_CELLS`` fine
  cells (memory).

Measured (3-RPR, whole joint box [0.5, 32]^3 at eps 31.5/64, 128^3 fine cells): 2.1 million
boxes searched, 10.24 % of the cells marked, 3.4 s; the float corner sampling of the DKP
counts changes in 8.91 % of the cells, all of them marked (``tests/test_images.py`` checks
the marks against singular points computed independently).
"""

import numpy as np
import sympy

from ._numba import njit
from .problem import take
from .solve_kernels import interval_det

__all__ = ["separation", "SigmaImages", "NotApplicable"]

# a box of the search is final once the slab along the normal of Sigma is at most
# SLAB_REL of a cell thick and its block at most EXT_MAX cells along each axis (a face box:
# once its block is at most BLOCK_CELLS cells along each axis)
SLAB_REL, EXT_MAX, BLOCK_CELLS = 0.03, 8, 2
# boxes per batch of the search (memory stays bounded: the search is depth first by batch)
BATCH = 1 << 16
# relative widening of float dot products: above gamma_n of any rounding mode for n <= 30
DOT_REL = 64.0 * 2.0 ** -52
DOT_ABS = 1e-300
# a box narrower than this (relative to D) is final whatever its image
MIN_REL = 1e-10
# at most this many fine cells (the marks take 1 byte a cell, their summed-area table 4:
# 512^3 cells, the 3-D 3-RPR map at eps 31.5/256, fit; 1024^3 do not)
MAX_CELLS = 1 << 28
# the search gives up beyond MAX_BOXES_PER_CELL boxes per fine cell plus MAX_BOXES_MIN (the
# 3-RPR's takes about one per cell at eps 31.5/64, half a box per cell at eps/2)
MAX_BOXES_PER_CELL, MAX_BOXES_MIN = 4, 2_000_000


class NotApplicable(Exception):
    """The image construction does not apply (the message says why)."""


def separation(system, fixed_idx):
    """For each equation, the index of its one parameter, when the system separates (see
    the module docstring); raises :class:`NotApplicable` with the reason otherwise."""
    params, unknowns = list(system.params), set(system.unknowns)
    owner = []
    for i, e in enumerate(system.equations):
        ps = [k for k, p in enumerate(params) if e.has(p)]
        if not ps:
            # a constraint on the unknowns (a unit quaternion's): the image construction
            # holds with a_i = 0, but measured on the 3-RPS (7 unknowns, 4 constraints) its
            # marks are much wider than the nested-box search's band (66 % of a window
            # certified instead of 85 %), so such systems keep the search
            raise NotApplicable(f"equation {i + 1} involves no parameter (a constraint on "
                                f"the unknowns)")
        if len(ps) != 1:
            raise NotApplicable(f"equation {i + 1} involves {len(ps)} parameters (one is "
                                f"needed)")
        if sympy.diff(e, params[ps[0]]).free_symbols & unknowns:
            raise NotApplicable(f"equation {i + 1} is not of the form a({params[ps[0]]}) + "
                                f"b(unknowns)")
        owner.append(ps[0])
    free = [k for k in range(len(params)) if k not in set(int(f) for f in fixed_idx)]
    for k in free:
        if owner.count(k) != 1:
            raise NotApplicable(f"parameter {params[k]} is in {owner.count(k)} equations "
                                f"(one is needed)")
    return np.asarray(owner, np.int64)


def _down(a):
    return np.nextafter(a, -np.inf)


def _up(a):
    return np.nextafter(a, np.inf)


def _sub(alo, ahi, blo, bhi):
    """[alo, ahi] - [blo, bhi], outward."""
    with np.errstate(invalid="ignore", over="ignore"):
        return _down(alo - bhi), _up(ahi - blo)


def _dot(V, lo, hi):
    """Enclosure of ``V x`` for ``x`` in the box ``[lo, hi]``: ``V`` (K, n, m), ``lo, hi``
    (m, K); returns (n, K) twice."""
    a = V * lo.T[:, None, :]
    b = V * hi.T[:, None, :]
    slo = np.sum(np.minimum(a, b), axis=2)
    shi = np.sum(np.maximum(a, b), axis=2)
    err = DOT_REL * np.sum(np.maximum(np.abs(a), np.abs(b)), axis=2) + DOT_ABS
    return (slo - err).T, (shi + err).T


def _frames(J):
    """Orthonormal float frames (K, m, m): first row the left null vector of the (nearly
    singular) matrices ``J`` (K, m, m). Any float frame is sound; this one makes the slab
    along the normal of Sigma thin."""
    K, m, _ = J.shape
    if m != 3:
        u, _, _ = np.linalg.svd(J)
        return np.ascontiguousarray(np.transpose(u, (0, 2, 1))[:, ::-1, :])
    c = [J[:, :, 0], J[:, :, 1], J[:, :, 2]]
    cr = np.stack([np.cross(c[1], c[2]), np.cross(c[2], c[0]), np.cross(c[0], c[1])], 1)
    k = np.argmax(np.sum(cr * cr, axis=2), axis=1)
    n = cr[np.arange(K), k]
    cn = np.stack([np.sum(ci * ci, axis=1) for ci in c], 1)
    t = np.stack(c, 1)[np.arange(K), np.argmax(cn, axis=1)]
    with np.errstate(invalid="ignore", divide="ignore"):
        n = n / np.linalg.norm(n, axis=1, keepdims=True)
        t = t - np.sum(t * n, axis=1, keepdims=True) * n
        t = t / np.linalg.norm(t, axis=1, keepdims=True)
    w = np.cross(n, t)
    F = np.stack([n, t, w], 1)
    bad = ~np.all(np.isfinite(F), axis=(1, 2))
    F[bad] = np.eye(3)
    return F


@njit
def _mark_kernel(mark, strides, j0, j1, slab, V, clo, chi, tlo, thi, eq_axis):
    """Marks the cells of each box's block (``j0..j1`` per axis) that meet its slabs
    (``slab[b]``: the ``m`` rows of ``V[b]``, ranges ``clo..chi``) or all of them."""
    K, d = j0.shape
    m = eq_axis.shape[0]
    idx = np.empty(d, np.int64)
    for b in range(K):
        for a in range(d):
            idx[a] = j0[b, a]
        while True:
            hit = True
            if slab[b]:
                for k in range(m):
                    lo = 0.0
                    hi = 0.0
                    mag = 0.0
                    for i in range(m):
                        ax = eq_axis[i]
                        ci = idx[ax] if ax >= 0 else 0
                        v = V[b, k, i]
                        p = v * tlo[i, ci]
                        q = v * thi[i, ci]
                        if p < q:
                            lo += p
                            hi += q
                        else:
                            lo += q
                            hi += p
                        mag += max(abs(p), abs(q))
                    e = 64.0 * 2.0 ** -52 * mag + 1e-300
                    if hi + e < clo[k, b] or lo - e > chi[k, b]:
                        hit = False
                        break
            if hit:
                f = 0
                for a in range(d):
                    f += idx[a] * strides[a]
                mark[f] = 1
            a = d - 1
            while a >= 0:
                idx[a] += 1
                if idx[a] <= j1[b, a]:
                    break
                idx[a] = j0[b, a]
                a -= 1
            if a < 0:
                break


class SigmaImages:
    """The marked fine cells of a paving's frame (see the module docstring).

    ``system``: the :class:`intervalws.problem.System`; ``free_idx`` the paved parameters in
    the paving's order; ``fixed`` {parameter index: (lo, hi)} the sliced ones; ``cells``:
    per paved axis, the (lo, hi) float arrays of its fine cells (clipped to the box; empty
    cells have hi <= lo); ``sign_name``: the signed determinant whose zeros are added to
    ``S`` (or None). Raises :class:`NotApplicable`."""

    def __init__(self, system, free_idx, fixed, cells, sign_name=None):
        self.system = system
        self.owner = separation(system, list(fixed))
        self.free_idx = np.asarray(free_idx, np.int64)
        self.fixed = dict(fixed)
        self.sign_name = sign_name
        self.shape = tuple(len(c[0]) for c in cells)
        ncell = int(np.prod(self.shape)) if self.shape else 1
        if ncell > MAX_CELLS:
            raise NotApplicable(f"{ncell:,} fine cells (more than {MAX_CELLS:,}: the marks "
                                f"and their table would not fit in memory)")
        self.valid = [(c[1] > c[0]) for c in cells]
        m = system.m
        dp = len(system.params)
        # the search domain: a periodic unknown over one period
        self.dlo = system.domain_lo.copy()
        self.dhi = np.where(system.period > 0, system.domain_lo + system.period,
                            system.domain_hi)
        self.ustar = 0.5 * self.dlo + 0.5 * self.dhi
        # P*: a point of each free parameter's cells, the enclosure of a fixed one
        self.pstar_lo, self.pstar_hi = np.empty(dp), np.empty(dp)
        for a, k in enumerate(self.free_idx):
            v = cells[a][0][self.valid[a]][0]
            self.pstar_lo[k] = self.pstar_hi[k] = v
        for k, (lo, hi) in self.fixed.items():
            self.pstar_lo[k], self.pstar_hi[k] = lo, hi
        blo, bhi, fl = self._G(self.pstar_lo, self.pstar_hi, self.ustar[:, None],
                               self.ustar[:, None])
        if fl[0] != 0:
            raise NotApplicable("the equations are not defined at the centre of D")
        self.beta = (blo[:, 0], bhi[:, 0])
        # T on the cells, per equation (a fixed parameter: one value)
        self.eq_axis = np.full(m, -1, np.int64)
        n = max(self.shape) if self.shape else 1
        self.tlo = np.zeros((m, n))
        self.thi = np.zeros((m, n))
        self.flip = np.zeros(m, bool)
        axis_of = {int(k): a for a, k in enumerate(self.free_idx)}
        for i, k in enumerate(self.owner):
            a = axis_of.get(int(k), -1)
            self.eq_axis[i] = a
            if a < 0:
                plo, phi = self.pstar_lo[:, None], self.pstar_hi[:, None]
            else:
                nc = self.shape[a]
                plo = np.repeat(self.pstar_lo[:, None], nc, 1)
                phi = np.repeat(self.pstar_hi[:, None], nc, 1)
                lo, hi = cells[a]
                plo[k], phi[k] = np.where(self.valid[a], lo, lo[self.valid[a]][0]), \
                    np.where(self.valid[a], hi, hi[self.valid[a]][0])
            glo, ghi, gfl = self._G(plo, phi, np.repeat(self.ustar[:, None], plo.shape[1], 1),
                                    np.repeat(self.ustar[:, None], plo.shape[1], 1))
            if np.any(gfl != 0) or not (np.all(np.isfinite(glo[i])) and
                                        np.all(np.isfinite(ghi[i]))):
                raise NotApplicable(f"equation {i + 1} is not defined on every cell of the "
                                    f"paved box")
            tl, th = -ghi[i], -glo[i]
            self.tlo[i, :tl.size], self.thi[i, :th.size] = tl, th
            if a >= 0:
                v = self.valid[a]
                dl, dh = np.diff(tl[v]), np.diff(th[v])
                if np.all(dl >= 0) and np.all(dh >= 0):
                    pass
                elif np.all(dl <= 0) and np.all(dh <= 0):
                    self.flip[i] = True
                else:
                    raise NotApplicable(f"the enclosure of equation {i + 1}'s parameter "
                                        f"part is not monotone on the cells")
        # the hull of the cells of each paved axis (the signed determinant may depend on the
        # parameters: it is enclosed over the whole paved box)
        self.pbox_lo, self.pbox_hi = self.pstar_lo.copy(), self.pstar_hi.copy()
        for a, k in enumerate(self.free_idx):
            self.pbox_lo[k] = np.min(cells[a][0][self.valid[a]])
            self.pbox_hi[k] = np.max(cells[a][1][self.valid[a]])
        self.det_is_sign = self._sign_is_det()
        self.mark = np.zeros(int(np.prod(self.shape)) if self.shape else 1, np.uint8)
        self.boxes = 0
        self.final = 0

    def _sign_is_det(self):
        """Whether the signed determinant is, exactly, +-det dG/dU expanded (then its zeros
        are those of det dG/dU and one test serves both; checked by sympy on systems of at
        most 4 unknowns)."""
        sy = self.system
        if self.sign_name is None or sy.m > 4 or sy.extras_fn is None:
            return False
        kind = [k for n, a, b, k in sy.extra_names if n == self.sign_name]
        if kind != ["list"]:
            return False
        _, a, b, _ = [t for t in sy.extra_names if t[0] == self.sign_name][0]
        if b - a != 1:
            return False
        ex = sy.extras_fn.exprs[a]
        # exact only on exact numbers: sympy Floats would be compared after rounding
        if ex.has(sympy.Float) or any(e.has(sympy.Float) for e in sy.equations):
            return False
        d = sympy.expand(sympy.Matrix(sy.equations).jacobian(sy.unknowns).det(
            method="berkowitz"))
        return sympy.expand(d - ex) == 0 or sympy.expand(d + ex) == 0

    # -- kernels --------------------------------------------------------------------------
    def _G(self, plo, phi, ulo, uhi):
        K = ulo.shape[1]
        if plo.ndim == 1:
            plo, phi = np.repeat(plo[:, None], K, 1), np.repeat(phi[:, None], K, 1)
        return self.system.kernels.G(np.vstack([plo, ulo]), np.vstack([phi, uhi]))

    def _image(self, ulo, uhi):
        """s(B) = G(P*, B) - G(P*, u*), outward, and the kernel flags."""
        glo, ghi, fl = self._G(self.pstar_lo, self.pstar_hi, ulo, uhi)
        slo, shi = _sub(glo, ghi, self.beta[0][:, None], self.beta[1][:, None])
        return slo, shi, fl

    def _block(self, slo, shi):
        """Per box: the first and last cell index along each axis meeting the image, and
        whether the image meets the cells at all (fixed parameters: their value)."""
        K = slo.shape[1]
        d = len(self.shape)
        j0 = np.zeros((K, d), np.int64)
        j1 = np.zeros((K, d), np.int64)
        ok = np.isfinite(slo).all(axis=0) & np.isfinite(shi).all(axis=0)
        for i, a in enumerate(self.eq_axis):
            if a < 0:
                ok &= (self.thi[i, 0] >= slo[i]) & (self.tlo[i, 0] <= shi[i])
                continue
            v = np.nonzero(self.valid[a])[0]
            tl, th = self.tlo[i, v], self.thi[i, v]
            if self.flip[i]:
                tl, th = tl[::-1], th[::-1]
            # cells with th >= slo and tl <= shi: a contiguous run (both sorted)
            first = np.searchsorted(th, slo[i], side="left")
            last = np.searchsorted(tl, shi[i], side="right") - 1
            if self.flip[i]:
                first, last = v.size - 1 - last, v.size - 1 - first
            ok &= first <= last
            j0[:, a] = v[np.clip(first, 0, v.size - 1)]
            j1[:, a] = v[np.clip(last, 0, v.size - 1)]
        return j0, j1, ok

    def _singular(self, plo, phi, ulo, uhi):
        """Boxes that may hold a zero of det dG/dU or of the signed determinant, and the
        interval Jacobians (row-major columns)."""
        jlo, jhi, jfl = self.system.kernels.JU(np.vstack([plo, ulo]), np.vstack([phi, uhi]))
        z = jfl != 0
        # a box is dropped only where a determinant is proved > 0 or < 0 (a NaN bound
        # proves nothing)
        if not self.det_is_sign:
            dlo, dhi = interval_det(np.ascontiguousarray(jlo), np.ascontiguousarray(jhi))
            z |= ~((dlo > 0) | (dhi < 0))
        if self.sign_name is not None:
            s = self.system.evaluate_extras(plo, phi, ulo, uhi)[self.sign_name]
            z |= ~np.all((s[0] > 0) | (s[1] < 0), axis=0)
        return z, jlo, jhi, jfl

    # -- the search -----------------------------------------------------------------------
    def build(self):
        """Search ``D`` and its faces and mark the cells (see the module docstring)."""
        m = self.system.m
        stack = [(self.dlo[:, None].copy(), self.dhi[:, None].copy(), np.zeros(1, bool))]
        for j in range(m):
            if self.system.period[j] > 0:
                continue
            for face in (self.dlo[j], self.dhi[j]):
                lo, hi = self.dlo[:, None].copy(), self.dhi[:, None].copy()
                lo[j] = hi[j] = face
                stack.append((lo, hi, np.ones(1, bool)))
        scale = np.maximum(self.dhi - self.dlo, 1e-300)
        budget = MAX_BOXES_PER_CELL * self.mark.size + MAX_BOXES_MIN
        while stack:
            lo, hi, face = stack.pop()
            if lo.shape[1] > BATCH:
                stack.append((lo[:, BATCH:], hi[:, BATCH:], face[BATCH:]))
                lo, hi, face = lo[:, :BATCH], hi[:, :BATCH], face[:BATCH]
            self.boxes += lo.shape[1]
            if self.boxes > budget:
                raise NotApplicable(f"more than {budget:,} boxes in the search of Sigma (4 "
                                    f"per fine cell): the set is not thin at this "
                                    f"resolution")
            nxt = self._step(lo, hi, face, scale)
            if nxt is not None:
                stack.append(nxt)
        return self

    def _step(self, lo, hi, face, scale):
        """One batch of the search: drop, mark or bisect; returns the children (or None)."""
        slo, shi, fl = self._image(lo, hi)
        if np.any(fl != 0) or not (np.all(np.isfinite(slo)) and np.all(np.isfinite(shi))):
            raise NotApplicable("a kernel flag or a non-finite enclosure in the search of "
                                "Sigma (hypothesis H2 is not checked there)")
        j0, j1, ok = self._block(slo, shi)
        K = lo.shape[1]
        m = self.system.m
        keep = ok.copy()
        kk = np.nonzero(keep & ~face)[0]
        jlo = np.zeros((m * m, K))
        jhi = np.zeros((m * m, K))
        if kk.size:
            plo = np.repeat(self.pbox_lo[:, None], kk.size, 1)
            phi = np.repeat(self.pbox_hi[:, None], kk.size, 1)
            z, jl, jh, _ = self._singular(plo, phi, take(lo, kk), take(hi, kk))
            keep[kk[~z]] = False
            jlo[:, kk], jhi[:, kk] = jl, jh
        ext = j1 - j0 + 1
        cw = self._cell_widths(j0)
        V = np.zeros((K, m, m))
        R = np.zeros((m, K))
        slab = np.zeros(K, bool)
        kk = np.nonzero(keep & ~face)[0]
        if kk.size:
            V[kk], R[:, kk], slab[kk] = self._slabs(take(lo, kk), take(hi, kk),
                                                    take(jlo, kk), take(jhi, kk))
        # final: the normal slab is thin against a cell (or a face box's block is small)
        thick = np.sum(np.abs(V[:, 0, :]).T * cw, axis=0)
        thin = slab & (R[0] <= SLAB_REL * thick) & np.all(ext <= EXT_MAX, axis=1)
        small = (thin & ~face) | np.all(ext <= BLOCK_CELLS, axis=1) | \
            np.all((hi - lo) <= MIN_REL * scale[:, None], axis=0)
        fin = np.nonzero(keep & small)[0]
        if fin.size:
            self._mark(take(lo, fin), take(hi, fin), face[fin], j0[fin], j1[fin], V[fin],
                       take(R, fin), slab[fin])
        sp = np.nonzero(keep & ~small)[0]
        if sp.size == 0:
            return None
        lo, hi, face = take(lo, sp), take(hi, sp), face[sp]
        jm = np.maximum(np.abs(take(jlo, sp)), np.abs(take(jhi, sp)))
        w = hi - lo
        # bisect the unknown that spreads the image over the most cells
        cw = cw[:, sp]
        spread = np.zeros((m, sp.size))
        for i in range(m):
            for j in range(m):
                spread[j] += jm[i * m + j] * w[j] / cw[i]
        spread[:, face] = (w / scale[:, None])[:, face]
        spread[w <= 0] = -1.0
        dim = np.argmax(spread, axis=0)
        r = np.arange(sp.size)
        mid = 0.5 * lo[dim, r] + 0.5 * hi[dim, r]
        lo2, hi2 = lo.copy(), hi.copy()
        hi[dim, r] = mid
        lo2[dim, r] = mid
        return (np.hstack([lo, lo2]), np.hstack([hi, hi2]), np.concatenate([face, face]))

    def _cell_widths(self, j0):
        """Per equation, the width of T on the first cell of each box's block (the
        resolution its image is measured against); fixed parameters: the median width of
        the paved axes' cells."""
        m = self.system.m
        K = j0.shape[0]
        cw = np.ones((m, K))
        med = []
        for i, a in enumerate(self.eq_axis):
            if a >= 0:
                w = self.thi[i, j0[:, a]] - self.tlo[i, j0[:, a]]
                cw[i] = np.maximum(w, 1e-300)
                med.append(np.median(cw[i]) if K else 1.0)
        for i, a in enumerate(self.eq_axis):
            if a < 0:
                cw[i] = med[0] if med else 1.0
        return cw

    def _slabs(self, lo, hi, jlo, jhi):
        """The frames ``V`` (K, m, m) of boxes (from the midpoint Jacobians) and the
        mean-value radii ``R`` (m, K) of ``V s`` over each box about its centre:
        ``|V J(B)| r`` with ``J(B)`` in ``[Jm - Jr, Jm + Jr]``, so ``|V J| <= |V Jm| + |V|
        Jr`` (the rounding of ``V Jm`` is covered by ``2 DOT_REL |V| |Jm|``). Also whether
        the radii are finite."""
        K = lo.shape[1]
        m = self.system.m
        uc = 0.5 * lo + 0.5 * hi
        r = _up(np.maximum(uc - lo, hi - uc))
        JL = jlo.T.reshape(K, m, m)
        JH = jhi.T.reshape(K, m, m)
        with np.errstate(invalid="ignore", over="ignore"):
            Jm = 0.5 * JL + 0.5 * JH
            V = _frames(Jm)
            Jr = _up(np.maximum(Jm - JL, JH - Jm))
            A = np.abs(np.matmul(V, Jm))
            Bs = np.matmul(np.abs(V), Jr + 2.0 * DOT_REL * np.abs(Jm))
            mag = (A + Bs) * (1.0 + DOT_REL) + DOT_ABS
            R = np.matmul(mag, r.T[:, :, None])[:, :, 0].T * (1.0 + DOT_REL) + DOT_ABS
        ok = np.all(np.isfinite(R), axis=0)
        return V, np.where(ok, R, 0.0), ok

    def _mark(self, lo, hi, face, j0, j1, V, R, slab):
        """Mark the cells of final boxes: a face box (or one without a finite slab) its
        block, the others the block cells meeting the slabs ``V s(u_c) +- R``."""
        K = lo.shape[1]
        self.final += K
        uc = 0.5 * lo + 0.5 * hi
        clo, chi, fl = self._image(uc, uc)
        cl, ch = _dot(V, clo, chi)
        cl, ch = _down(cl - R), _up(ch + R)
        slab = slab & ~face & (fl == 0) & np.all(np.isfinite(cl), axis=0) & \
            np.all(np.isfinite(ch), axis=0)
        strides = np.ones(len(self.shape), np.int64)
        for a in range(len(self.shape) - 2, -1, -1):
            strides[a] = strides[a + 1] * self.shape[a + 1]
        _mark_kernel(self.mark, strides, np.ascontiguousarray(j0), np.ascontiguousarray(j1),
                     slab, np.ascontiguousarray(V), np.ascontiguousarray(cl),
                     np.ascontiguousarray(ch), self.tlo, self.thi, self.eq_axis)

    # -- queries --------------------------------------------------------------------------
    def table(self):
        """The summed-area table of the marks (one zero row in front per axis)."""
        M = self.mark.reshape(self.shape).astype(np.int32)   # at most MAX_CELLS < 2^31
        for a in range(M.ndim):
            M = np.cumsum(M, axis=a, dtype=np.int32)
        self.sat = np.pad(M, [(1, 0)] * M.ndim)
        return self

    def marked(self, first, stop):
        """The number of marked cells in the index boxes ``first..stop - 1`` ((B, d))."""
        d = first.shape[1]
        total = np.zeros(first.shape[0], np.int64)
        for corner in range(1 << d):
            ix = []
            sign = 1
            for a in range(d):
                if corner >> a & 1:
                    ix.append(stop[:, a])
                else:
                    ix.append(first[:, a])
                    sign = -sign
            total += sign * self.sat[tuple(ix)]
        return total
