"""Counting by regions: certified solution counts that are constant on regions free of the
characteristic set (docs/design.md section 3).

The argument
------------
Take a square system ``G(P, U) = 0`` (see :mod:`intervalws.solve`): ``P`` the paved
coordinates (joints for a joint-space map, pose for a workspace map), ``U`` the unknowns,
searched in the box ``D`` (the pose box plus passive bounds for the direct kinematics, the
joint limits plus passive bounds for the inverse kinematics). Let

    N(p) = #{u in D : G(p, u) = 0}          (periodic unknowns counted modulo 2 pi)

    Sigma = proj_P {G = 0, det dG/dU = 0, u in D}  ∪  proj_P {G = 0, u on a face of D}

(a periodic unknown whose range is the whole circle has no faces). Hypotheses:

H1. ``D`` is compact: every non-periodic unknown has finite bounds, and a periodic one spans
    exactly one period (then it lives on the circle). Checked by :func:`check_domain`, which
    refuses the model otherwise and names the coordinate.
H2. ``G`` is C^1 on a neighbourhood of ``P x D`` wherever it is evaluated: the generated
    kernels flag every evaluation that leaves the domain of an elementary function
    (sqrt of a negative part, a division by an interval holding 0, ...); a flagged box is
    never excluded and never proved regular, so such points can only make boxes uncounted.

Then N is constant on every connected set C of parameters disjoint from Sigma. Proof: for p
in C each solution in D is regular (implicit function theorem: it continues to a unique
smooth branch near p) and lies in the interior of D (it is not on a face), so near p the
solutions neither appear, disappear nor leave D, and by compactness of D no solution comes
in from far away (a sequence of solutions of nearby parameters has a limit point in D,
which is a solution at p, hence one of the branches). So N is locally constant on C, hence
constant since C is connected. The same holds for the numbers n+ and n- of solutions with
each sign of the determinant that is signed (det A for joint maps, det B for workspace
maps) once that determinant is also proved nonzero on the solutions over C.

The engine
----------
1. **Regularity** of a closed parameter box ``Pb`` (``Pb ∩ Sigma = ∅``) is proved by
   exclusion only, over nested sub-boxes ``V`` of ``D`` (per block of the system, see
   :class:`intervalws.solve.System`; a count is the product of the block counts, and the
   system's Jacobian is block diagonal, so a box regular for every block is regular). Each
   ``V`` is first contracted (linear projections, then the Krawczyk operator: every root of
   ``V`` lies in ``K ∩ V``); it is then done when

   * ``0`` is outside some ``G_i(Pb, V)`` (natural ∩ mean-value form), or the Krawczyk
     image is empty (no root), or a guard of a reduced block is violated on the whole box;
   * or: every matrix of ``dG/dU(Pb, V)`` is proved regular (``|I - Y J| w < w`` for a
     positive weight vector, see :meth:`intervalws.solve.Problem.regular`), and ``V`` is
     off the faces of ``D``: ``V`` is inside ``D``'s interior in every non-periodic
     coordinate, or each face slab (``V`` with that coordinate fixed at the face value) is
     proved free of roots by exclusion. For a reduced block (unknowns eliminated by
     explicit formulas, checked by *guards*) the faces of the eliminated unknowns are the
     guard bounds: ``V`` must hold the guards strictly inside their bounds, else it stays
     open. Such a ``V`` is *proved*: it is kept (inherited by the children, re-excluded
     on each smaller box) as it holds solutions.

   The other sub-boxes are bisected down to a width tied to ``Pb``'s (as the pending boxes
   of the sheet engine) and handed to the children of ``Pb`` when ``Pb`` is bisected. A
   box with no open sub-box left is regular; if some block has no sub-box left at all, the
   box provably holds no solution (OUTSIDE, count 0). Each test above is a function of
   ``(Pb, V)`` only, so a sub-box at the split width that a round left unchanged (not
   contracted, not decided) is *parked* until the rounds of that box end instead of being
   tested again; it stays open. A box at ``eps`` (a leaf whatever it gives) is left as
   it is once one of its sub-boxes is parked: it can then be neither regular nor empty,
   so its other rounds would prove nothing (not with the second pass, which starts from
   its sub-boxes). The float preconditioners (midpoint inverses) only steer the tests:
   any float matrix is sound there.
   When the system *separates* (every equation is ``a_i(p) + b_i(U)`` with one parameter
   each, as the 3-RPR's ``rho_i^2 = |leg_i(pose)|^2``; :mod:`intervalws.images`), Sigma is
   the image of the singular set of ``D`` and of its faces, which does not depend on the
   parameters: it is enclosed once, as marked fine cells of the paving, and a box none of
   whose fine cells is marked is regular at once, with no search of ``D`` per box
   (``sigma="images"``, the default ``"auto"`` where it applies; ``"search"`` forces the
   nested boxes above, and ``method="regions-search"`` in the map functions). The sign
   pairs then hold on every regular box (the signed determinant's zeros are marked too).
   Regular leaves are then at most ``LEAF_MAX`` eps wide in any dimension (splitting costs
   no test). Measured on the 3-D 3-RPR map at eps 31.5/64 (``benchmarks/bench_maps.py``,
   one run): 8.6 s CPU instead of 627 s, 10.28 % uncounted instead of 10.32 %.
2. Only the boxes not proved regular are bisected, down to ``eps``. Regular boxes are
   leaves once at most ``LEAF_MAX`` eps wide (``LEAF_MAX_3D`` for 3 or more coordinates);
   wider ones are split without any test (sub-boxes of a regular box are regular), so the
   leaves resolve the map evenly for figures and sampling. In 3 or more coordinates the
   regularity of a box is tested only when a round of bisections ends (every coordinate
   still wider than ``eps`` has the same depth) or at ``eps``; the boxes in between are
   bisected without a test and keep their parent's open and proved sub-boxes (skipping a
   test only leaves a box open: it is never a proof). A box proved regular before is
   regular at once (it inherits no open sub-box). Measured on the 3-RPR cube [10, 20]^3 at
   eps 31.5/64: the same leaves' uncounted share (18.2 %) for 30 % less CPU.
3. The regular leaves are joined into face-adjacency components (:mod:`intervalws.graph`,
   periodic parameters glued). Each component is a connected set disjoint from Sigma, so
   one certified count at one point of it holds for all its boxes. The point is the
   centre of its largest box; the count there is made by the sheet engine on the point
   (Krawczyk sheets plus exclusion of the rest of ``D``: small and well conditioned). When
   it does not certify, the centres of up to ``POINT_TRIES - 1`` other boxes are tried; then
   the component stays uncounted (count -1). A component holding a box proved empty
   has count 0 without a point count.
4. Boxes at ``eps`` that are not regular (they may meet Sigma) stay uncounted. A second
   pass (``pave_regions(..., second_pass=True)``) runs the per-box sheet engine on them,
   starting from their open and proved sub-boxes, and keeps a count only when it
   certifies (with its sheets). Measured on the 3-RPR slice rho1 = 14.98 it certified 0
   of 576 boxes at eps 1 and 0 of 4,750 at eps 31.5/320 for +60 % / +150 % time, so it is
   off by default (the boxes left are those that do meet Sigma, where no count is
   constant).

Signs: the signed determinant (det A for joint maps, det B for workspace maps) is enclosed
on the proved sub-boxes of every regular leaf (systems of one block; for a reduced block
the eliminated unknowns are enclosed from the free ones first). A sub-box is proved at a
coarse level and inherited, so it is much wider than the solution tube over the leaf: where
the enclosure holds 0, the sub-box is first contracted over the leaf (Krawczyk and exclusion
tests: every root stays inside, a piece proved empty drops out) and then bisected a few
times (``SIGN_ROUNDS``, ``SIGN_SPLITS``). Where it is decided on all
of them, it is nonzero on every solution over the box; the face-adjacency components of
those boxes have constant (n+, n-), read at a point from the signs of the point's sheets
and stored per box in ``Paving.sign_counts`` ((N, 2), -1 where not certified). A regular
box with an undecided sign keeps its count (from the components of all regular boxes) but
no pair. Multi-block systems (decoupled legs) get counts only: their determinant is not
enclosed block by block.

Where it does not apply, and what the code does
-----------------------------------------------
* ``D`` not bounded (an infinite bound, a periodic unknown over part of a circle is a plain
  bounded coordinate and is fine): the model is refused with the coordinate named.
* Sigma not thin (e.g. a whole region of singular solutions, as for an architecture
  singular design, or solutions that stick to a face of ``D`` over a region): no box
  there is ever proved regular; those boxes reach ``eps`` and are uncounted unless the
  per-box sheet test certifies them. Never a guess.
* ``G`` not smooth or not defined on part of ``P x D``: flagged evaluations prove nothing,
  so those boxes stay uncounted.
* Per-sheet signs (``signs=...`` in the map functions: det A / det B / working mode on each
  solution branch over each box, which :func:`intervalws.aspects`, the sheet graph and
  :func:`intervalws.find_assembly_mode_path` walk) need a sheet per solution over every
  box: a map asked for signs runs the sheet engine (``method="sheets"``), and says so in
  ``meta["method"]``.
* A run stopped by ``max_boxes`` / ``time_limit`` returns its leaves so far (regular
  leaves counted by components, the frontier PENDING), incomplete and resumable: the
  components are recomputed from all leaves on each return, so the finished run gives the
  same paving as one uninterrupted run.
"""

import math
import time

import numpy as np

from .errors import InputError
from .images import NotApplicable, SigmaImages
from .paver import SheetsRun, join_leaves, leaf_sheets, solve_boxes
from .paving import INSIDE, OUTSIDE, PENDING, UNDECIDED, Paving, empty_sheets
from .sheets import bisect_widest, contracted, domain_scale, relative_width
from .problem import take
from .solve import NO_ROOT, SolveState
from .solve_kernels import solve_small

__all__ = ["check_domain", "pave_regions", "POINT_TRIES"]

# how many box centres of one component are tried for its certified count
POINT_TRIES = 4
# pending boxes of a point count are bisected down to this width relative to the domain
POINT_SPLIT_REL = 1e-5
# sub-boxes of D are bisected while wider (relative to D) than these fractions of the
# parameter box's relative width (at eps: the second one)
REG_SPLIT, REG_SPLIT_FINAL = 0.25, 0.25
# regular leaves are at most this many eps wide (maps of 1 or 2 coordinates, of more)
LEAF_MAX, LEAF_MAX_3D = 2, 8
# rounds of contraction / exclusion / bisection of the sub-boxes per level (per box: boxes
# wider than eps, boxes at eps)
REG_ROUNDS, REG_ROUNDS_FINAL = 4, 6
# the determinant's sign on a proved sub-box: contraction rounds, then bisections
SIGN_ROUNDS, SIGN_SPLITS = 3, 3
# how Sigma is kept away from regular boxes (RegionsRun's ``sigma``)
SIGMA = ("auto", "images", "search")


def check_domain(names, lo, hi, period, what):
    """Refuse a search domain that is not compact (hypothesis H1): a non-finite bound or a
    width beyond the float range (:class:`~intervalws.errors.InputError`)."""
    for n, a, b, t in zip(names, lo, hi, period):
        if t > 0:
            continue
        if not (math.isfinite(a) and math.isfinite(b) and math.isfinite(float(b) - float(a))):
            raise InputError(f"the {what} is not bounded in {n} ([{a}, {b}]): certified "
                             f"counts need a compact search domain; give {n} finite bounds "
                             f"whose width is a finite float")


def _inv_mid(jlo, jhi, m):
    """Float inverses of the midpoint matrices (row-major (m*m, K) columns), as a row-major
    (m*m, K) array, and a mask of the columns where the inverse is finite (any float matrix
    is a sound preconditioner: this one only makes the tests sharp)."""
    K = jlo.shape[1]
    a = np.ascontiguousarray(0.5 * jlo + 0.5 * jhi)
    ok = np.all(np.isfinite(a), axis=0)
    if m == 3:
        return _inv3(a, ok)
    y = np.zeros((m * m, K))
    for j in range(m):
        e = np.zeros((m, K))
        e[j] = 1.0
        x, good = solve_small(a, e)
        ok &= good
        y[j::m] = x
    y[:, ~ok] = 0.0
    return y, ok


def _inv3(a, ok):
    """``_inv_mid`` for 3 x 3 matrices: adjugate over determinant in column arithmetic
    (15 % less CPU on the 3-D 3-RPR map than three batched eliminations; the same arrays
    at eps 31.5/32). Columns whose determinant is below 1e-300 in magnitude or whose
    inverse is not finite are not ok."""
    a0, a1, a2, a3, a4, a5, a6, a7, a8 = a
    with np.errstate(all="ignore"):
        c = [a4 * a8 - a5 * a7, a2 * a7 - a1 * a8, a1 * a5 - a2 * a4,
             a5 * a6 - a3 * a8, a0 * a8 - a2 * a6, a2 * a3 - a0 * a5,
             a3 * a7 - a4 * a6, a1 * a6 - a0 * a7, a0 * a4 - a1 * a3]
        det = a0 * c[0] + a1 * c[3] + a2 * c[6]
        y = np.vstack(c) / det
    ok = ok & (np.abs(det) > 1e-300) & np.all(np.isfinite(y), axis=0)
    y[:, ~ok] = 0.0
    return y, ok


class _Sign:
    """The signed determinant on full-unknown boxes of a single-block system (or None)."""

    def __init__(self, system, name):
        self.system, self.name = system, name
        names = [n for n, *_ in system.extra_names]
        # one block: its unknowns are all the unknowns, or the free ones of a reduced
        # system (the eliminated ones are enclosed from them, as on sheets)
        self.active = len(system.blocks) == 1 and name in names
        self.ix = system.blocks[0][1] if system.blocks else None

    def decided(self, plo, phi, ulo, uhi):
        """Columns (sub-boxes ``U`` of the block's domain, each with its parameter box) on
        whose roots the determinant is proved nonzero. Read on ``U`` first; where undecided,
        on ``U`` contracted over its parameter box (``SIGN_ROUNDS`` Krawczyk / exclusion
        tests: every root of ``U`` for every parameter stays inside, a box proved empty
        drops out), then on the contracted halves of ``SIGN_SPLITS`` bisections."""
        K = ulo.shape[1]
        if not self.active or K == 0:
            return np.ones(K, bool)
        pb = self.system.blocks[0][0]
        own = np.arange(K)
        for level in range(SIGN_SPLITS + 2):
            if level > 1:
                ulo, uhi = bisect_widest(ulo, uhi, domain_scale(pb))
                own, plo, phi = (np.concatenate([a, a], axis=-1) for a in (own, plo, phi))
            for _ in range(SIGN_ROUNDS if level else 0):
                st, ulo, uhi = pb.test(plo, phi, ulo, uhi)
                k = st != NO_ROOT
                own, plo, phi, ulo, uhi = own[k], *(take(a, k) for a in (plo, phi, ulo, uhi))
            k = ~self._nonzero(plo, phi, ulo, uhi)
            own, plo, phi, ulo, uhi = own[k], *(take(a, k) for a in (plo, phi, ulo, uhi))
            if own.size == 0:
                break
        return np.bincount(own, minlength=K) == 0

    def _nonzero(self, plo, phi, ulo, uhi):
        if ulo.shape[1] == 0:
            return np.ones(0, bool)
        sy = self.system
        if ulo.shape[0] != sy.m:
            K = ulo.shape[1]
            flo, fhi = np.zeros((sy.m, K)), np.zeros((sy.m, K))
            flo[self.ix], fhi[self.ix] = ulo, uhi
            flo, fhi, _, _ = sy.complete_sheets(plo, phi, flo, fhi, flo.copy(), fhi.copy())
            ulo, uhi = flo, fhi
        lo, hi = sy.evaluate_extras(plo, phi, ulo, uhi)[self.name]
        return np.all((lo > 0) | (hi < 0), axis=0)


def _face_free(pb, plo, phi, vlo, vhi):
    """Columns whose box ``V`` is off the faces of the block's domain (non-periodic
    coordinates), or whose face slabs are proved free of roots by exclusion."""
    K = vlo.shape[1]
    ok = np.ones(K, bool)
    for j in range(pb.m):
        if pb.period[j] > 0:
            continue
        for face, touch in ((pb.domain_lo[j], vlo[j] <= pb.domain_lo[j]),
                            (pb.domain_hi[j], vhi[j] >= pb.domain_hi[j])):
            idx = np.nonzero(touch & ok)[0]
            if idx.size == 0:
                continue
            slo, shi = take(vlo, idx).copy(), take(vhi, idx).copy()
            slo[j] = face
            shi[j] = face
            glo, ghi, fl = pb.G(take(plo, idx), take(phi, idx), slo, shi)
            excl = (np.any((glo > 0) | (ghi < 0), axis=0) & (fl == 0)) | (fl == 2)
            ok[idx[~excl]] = False
    if pb._guard is not None:
        # faces of the eliminated unknowns: their guards must stay strictly inside
        lo, hi, fl = pb._guard(np.vstack([plo, vlo]), np.vstack([phi, vhi]))
        ok &= (fl == 0) & np.all((lo > pb._guard_lo) & (hi < pb._guard_hi), axis=0)
    return ok


def regularity(pb, plo, phi, state, split_rel, rounds, sign=None, only=None, give_up=None):
    """Prove parameter boxes regular for one block ``pb`` by exclusion over nested boxes.

    ``state.pend_*`` holds the open sub-boxes of ``D`` per parameter box (``owner``); the
    sheets of ``state`` mark the parameter boxes where some sub-box was proved regular (it
    may hold solutions; one marker box each, inherited by the children), so a box with no
    open sub-box and no marker provably holds no solution of this block. On return the open
    sub-boxes are those not yet proved excluded or regular. ``only`` (B,) bool: the boxes to
    work on (default all); the others keep their state untouched. ``give_up`` (B,) bool:
    boxes that are left as they are once one of their sub-boxes is parked (it stays open
    whatever the other rounds prove: such a box is not regular and not empty, so the rest
    of its rounds would prove nothing for a box that is a leaf). ``rounds``: a number, or
    one per box ((B,) ints)."""
    B = plo.shape[1]
    m = pb.m
    scale = np.maximum(pb.domain_hi - pb.domain_lo, 1e-300)
    active = np.ones(B, bool) if only is None else only.copy()
    if state.sh_owner.size and active.any():
        # proved sub-boxes inherited from the parent: drop those that hold no root over
        # this (smaller) box, so that a block without solutions here is seen as such
        so = state.sh_owner
        glo, ghi, fl = pb.G(take(plo, so), take(phi, so), state.sh_lo, state.sh_hi)
        excl = np.any((glo > 0) | (ghi < 0), axis=0) | (fl == 2)   # as Problem.test
        if pb._guard is not None:
            excl |= pb._guard_test(take(plo, so), take(phi, so), state.sh_lo,
                                   state.sh_hi) == NO_ROOT
        excl &= active[so]
        if excl.any():
            k = ~excl
            state.sh_owner = so[k]
            state.sh_lo, state.sh_hi = take(state.sh_lo, k), take(state.sh_hi, k)
            state.sh_klo, state.sh_khi = take(state.sh_klo, k), take(state.sh_khi, k)
    parked = []
    per_box = np.ndim(rounds) > 0
    for r in range(int(np.max(rounds)) if np.size(rounds) else 0):
        if per_box:
            active &= rounds > r
        taken = state.take_pending(active)
        if taken is None:
            break
        ow, ulo, uhi = taken
        pl, ph = take(plo, ow), take(phi, ow)
        st, klo, khi = pb.test(pl, ph, ulo, uhi)
        live = st != NO_ROOT
        # every root of U lies in K (UNKNOWN: K ∩ U; UNIQUE: the Krawczyk image)
        vlo = np.where(live, klo, ulo)
        vhi = np.where(live, khi, uhi)
        done = ~live
        li = np.nonzero(live)[0]
        if li.size:
            jlo, jhi, jfl = pb.JU(take(pl, li), take(ph, li), take(vlo, li), take(vhi, li))
            y, yok = _inv_mid(jlo, jhi, m)
            r = 0.5 * (take(vhi, li) - take(vlo, li)) + 1e-12 * scale[:, None]
            reg = pb.regular(y, jlo, jhi, np.ascontiguousarray(r)) & yok & (jfl == 0)
            ri = np.nonzero(reg)[0]
            if ri.size:
                good = _face_free(pb, *(take(a, li[ri]) for a in (pl, ph, vlo, vhi)))
                ok = li[ri[good]]
                done[ok] = True
                # the proved sub-boxes are kept among the state's "sheets" (inherited by
                # the children): they mark the blocks that may hold solutions, and the
                # second pass starts from them and the open sub-boxes
                state.sh_owner = np.concatenate([state.sh_owner, ow[ok]])
                for name, a in (("sh_lo", vlo), ("sh_hi", vhi), ("sh_klo", vlo),
                                ("sh_khi", vhi)):
                    setattr(state, name, np.concatenate([getattr(state, name), take(a, ok)],
                                                        axis=1))
        splittable = relative_width(pb, vlo, vhi, scale) > split_rel[ow]
        moved = contracted(ulo, uhi, vlo, vhi)
        # a sub-box at the split width that this round left unchanged would give the same
        # result again on this parameter box: it is parked until the rounds end
        stall = ~done & ~splittable & ~moved
        pk = np.nonzero(stall)[0]
        parked.append((ow[pk], take(vlo, pk), take(vhi, pk)))
        if give_up is not None and pk.size:
            active[ow[pk][give_up[ow[pk]]]] = False
        active &= state.requeue(pb, B, ow, vlo, vhi, np.nonzero(~done & ~stall)[0],
                                splittable, done | moved)
    if parked:
        po = np.concatenate([p[0] for p in parked])
        plo_ = np.concatenate([p[1] for p in parked], axis=1)
        phi_ = np.concatenate([p[2] for p in parked], axis=1)
        state.pend_owner = np.concatenate([state.pend_owner, po])
        state.pend_lo = np.concatenate([state.pend_lo, plo_], axis=1)
        state.pend_hi = np.concatenate([state.pend_hi, phi_], axis=1)
    return state


def _tested(depth, wide, final):
    """The boxes of a level whose regularity is tested: in 3 or more coordinates, those at
    eps and those whose coordinates still wider than eps have the same depth (the boxes
    that end a round of bisections); in 1 or 2, all."""
    if depth.shape[1] <= 2:
        return np.ones(depth.shape[0], bool)
    big = np.iinfo(np.int64).max
    dmin = np.min(np.where(wide, depth, big), axis=1)
    dmax = np.max(np.where(wide, depth, -1), axis=1)
    return final | (dmin >= dmax)


class RegionsRun(SheetsRun):
    """A paving run of the regions engine (frontier, leaves, resumable)."""

    ENGINE = "regions"
    EXTRA = ("sign_name", "second_pass", "sigma")
    COUNTERS = SheetsRun.COUNTERS + ("n_second", "sigma_used", "sigma_info")

    def __init__(self, *args, sign_name=None, second_pass=False, sigma="auto", **kw):
        super().__init__(*args, **kw)
        if sigma not in SIGMA:
            raise InputError(f"sigma must be one of {list(SIGMA)}, got {sigma!r}")
        self.sign = _Sign(self.problem, sign_name) if sign_name else None
        self.sign_name = sign_name
        self.second_pass = second_pass
        self.n_second = 0
        # how Sigma is kept away: "images" (the image of the singular set, intervalws.images)
        # or "search" (nested boxes of D per parameter box); decided at the first step
        self.sigma = sigma
        self.sigma_used = None
        self.sigma_info = {}
        self._images = None

    # -- Sigma by images ------------------------------------------------------------------
    def _fine_depth(self):
        """Per paved axis, the depth at which a cell is at most eps wide (the leaves)."""
        fw = self.frame_hi - self.frame_lo
        L = np.zeros(fw.size, np.int64)
        while np.any(fw * np.ldexp(1.0, -L) > self.eps):
            L += fw * np.ldexp(1.0, -L) > self.eps
        return L

    def _fine_cells(self):
        """The fine cells of every paved axis, with the bounds the paving's boxes have
        (``DyadicFrame.bounds``, the same float operations)."""
        L = self._fine_depth()
        cells = []
        for a in range(L.size):
            j = np.arange(1 << int(L[a]), dtype=np.int64)
            depth = np.zeros((j.size, L.size), np.int64)
            index = np.zeros((j.size, L.size), np.int64)
            depth[:, a] = L[a]
            index[:, a] = j
            lo, hi = self.bounds(depth, index)
            cells.append((lo[:, a].copy(), hi[:, a].copy()))
        return cells

    def _setup_sigma(self, mark=None):
        """Decide how Sigma is handled (and build the marks of the images)."""
        t0 = time.perf_counter()
        if self.sigma == "search" or self.second_pass:
            why = "asked (sigma='search')" if self.sigma == "search" else \
                "the second pass starts from the search's sub-boxes of D"
            self.sigma_used, self.sigma_info = "search", dict(reason=why)
            return
        sign = self.sign_name if self.sign is not None and self.sign.active else None
        try:
            fixed = {int(k): (float(a), float(b)) for k, a, b in
                     zip(self.fixed_idx, self.fixed_lo, self.fixed_hi)}
            im = SigmaImages(self.problem, self.free_idx, fixed, self._fine_cells(), sign)
            if mark is None:
                im.build()
            else:
                im.mark = mark
        except NotApplicable as e:
            if self.sigma == "images":
                raise InputError(f"sigma='images' does not apply to this system: {e}")
            self.sigma_used, self.sigma_info = "search", dict(reason=str(e))
            return
        self._images = im.table()
        self.sigma_used = "images"
        if mark is None:
            self.sigma_info = dict(search_boxes=int(im.boxes), final_boxes=int(im.final),
                                   det_test="signed determinant (= +-det dG/dU)"
                                   if im.det_is_sign else "det dG/dU and signed determinant"
                                   if sign else "det dG/dU",
                                   marked_cells=int(im.mark.sum()),
                                   cells=int(im.mark.size),
                                   seconds=time.perf_counter() - t0)

    def _cell_ranges(self, depth, index):
        """The fine-cell index ranges (first, stop) of boxes (depth, index): a box deeper
        than the fine level lies in one fine cell."""
        L = self._fine_depth()[None, :]
        sh = L - depth
        first = np.where(sh >= 0, index << np.maximum(sh, 0), index >> np.maximum(-sh, 0))
        stop = np.where(sh >= 0, (index + 1) << np.maximum(sh, 0), first + 1)
        n = np.asarray(self._images.shape)[None, :]
        return np.clip(first, 0, n), np.clip(stop, 0, n)

    def _step_images(self, depth, index, state):
        """A chunk of the paving when Sigma is enclosed by images: a box none of whose fine
        cells is marked is regular (no search of D); the others are bisected to eps."""
        lo, hi = self.bounds(depth, index)
        B = lo.shape[0]
        final = np.all(hi - lo <= self.eps, axis=1)
        regular = self._images.marked(*self._cell_ranges(depth, index)) == 0
        # splitting costs no test here: regular leaves at most LEAF_MAX eps wide in any
        # dimension (they resolve the map evenly for figures and sampling)
        small = np.all(hi - lo <= LEAF_MAX * self.eps, axis=1)
        leaf = final | (regular & small)
        li = np.nonzero(leaf)[0]
        n = li.size
        sign_ok = regular[li] if self.sign is not None and self.sign.active \
            else np.zeros(n, bool)
        self.leaves.append(dict(depth=depth[li], index=index[li], lower=lo[li], upper=hi[li],
                                regular=regular[li], empty=np.zeros(n, bool),
                                count=np.full(n, -1, np.int32),
                                pairs=np.full((n, 2), -1, np.int32),
                                found=np.zeros(n, bool), sign_ok=sign_ok))
        si = np.nonzero(~leaf)[0]
        if si.size == 0:
            return (np.zeros((0, depth.shape[1]), np.int64),) * 2 + (None,)
        # no search of D: the children carry no sub-boxes
        empty = [st.select(np.zeros(0, np.int64)) for st in state]
        return self._children(depth, index, hi - lo, si, empty)

    def snapshot(self):
        rs = super().snapshot()
        if self._images is not None:
            rs.arrays["sigma_mark"] = self._images.mark
        return rs

    @classmethod
    def restore(cls, rs, problem):
        run = super().restore(rs, problem)
        if run.sigma_used == "images":
            run._setup_sigma(mark=rs.arrays["sigma_mark"])
        return run

    def step_chunk(self, depth, index, state):
        if self.sigma_used is None:
            self._setup_sigma()
        if self.sigma_used == "images":
            return self._step_images(depth, index, state)
        pb = self.problem
        lo, hi = self.bounds(depth, index)
        B = lo.shape[0]
        plo, phi = self._params(lo, hi)
        rel = np.max((hi - lo) / self.rel_scale, axis=1)
        final = np.all(hi - lo <= self.eps, axis=1)
        split_rel = np.where(final, rel * REG_SPLIT_FINAL, rel * REG_SPLIT)
        regular = np.ones(B, bool)
        empty = np.zeros(B, bool)
        tested = _tested(depth, hi - lo > self.eps, final)
        for (bp, _), st in zip(pb.blocks, state):
            # the first level starts from D itself: as many rounds as the sheet engine's
            # final ones (the sub-boxes stall at the split width well before, usually)
            rounds = (np.full(B, 64) if self.levels == 0 else
                      np.where(final, REG_ROUNDS_FINAL, REG_ROUNDS))
            # a leaf at eps with a sub-box that stays open is uncounted whatever its other
            # sub-boxes give (unless the second pass starts from them)
            regularity(bp, plo, phi, st, split_rel, rounds, only=tested,
                       give_up=None if self.second_pass else final)
            openb = np.bincount(st.pend_owner, minlength=B) > 0
            tube = np.bincount(st.sh_owner, minlength=B) > 0
            regular &= ~openb
            empty |= ~openb & ~tube
        # regular boxes wider than LEAF_MAX * eps are split further without any test (their
        # children inherit an empty list of open sub-boxes: regular at once), so that the
        # leaves resolve the map evenly (figures, sampling of regions)
        lm = LEAF_MAX if lo.shape[1] <= 2 else LEAF_MAX_3D
        small = np.all(hi - lo <= lm * self.eps, axis=1)
        leaf = final | (regular & small) | empty
        li = np.nonzero(leaf)[0]
        rec = dict(depth=depth[li], index=index[li], lower=lo[li], upper=hi[li],
                   regular=regular[li] & ~empty[li], empty=empty[li],
                   count=np.where(empty[li], 0, -1).astype(np.int32),
                   pairs=np.where(empty[li, None], 0, -1).repeat(2, axis=1).astype(np.int32),
                   found=np.zeros(li.size, bool), sign_ok=np.zeros(li.size, bool))
        if self.sign is not None and self.sign.active:
            # (n+, n-) is constant where, besides, the signed determinant is proved nonzero
            # on every proved sub-box (they hold all the solutions of a regular box)
            st = state[0]
            rg = np.zeros(B, bool)
            rg[li] = regular[li] & ~empty[li]
            k = np.nonzero(rg[st.sh_owner])[0]
            dec = self.sign.decided(take(plo, st.sh_owner[k]), take(phi, st.sh_owner[k]),
                                    take(st.sh_lo, k), take(st.sh_hi, k))
            bad = np.bincount(st.sh_owner[k[~dec]], minlength=B) > 0
            rec["sign_ok"] = rg[li] & ~bad[li]
        # second pass: the sheet engine on the boxes at eps that are not regular, from
        # their open and proved sub-boxes (every root of D lies in one of them)
        fo = np.nonzero(final[li] & ~regular[li] & ~empty[li])[0]
        if self.second_pass and fo.size:
            b = li[fo]
            sub = []
            for st in state:
                s2 = st.select(b)
                e = np.empty((st.m, 0))
                sub.append(SolveState(
                    st.m, np.concatenate([s2.pend_owner, s2.sh_owner]),
                    np.concatenate([s2.pend_lo, s2.sh_lo], axis=1),
                    np.concatenate([s2.pend_hi, s2.sh_hi], axis=1),
                    np.empty(0, np.int64), e, e.copy(), e.copy(), e.copy()))
            c2, ns2, pr2, sh = self._sheet_counts(take(plo, b), take(phi, b),
                                                  rel[b] * self.inner_rel / 4.0, 64, sub)
            rec["count"][fo] = c2
            rec["pairs"][fo] = pr2
            rec["found"][fo] = ns2 > 0
            so, slo, shi, sklo, skhi, signs = sh
            if so.size:
                rec["sheets"] = leaf_sheets(signs, fo[so], slo, shi, sklo, skhi,
                                            np.arange(so.size))
            self.n_second += fo.size
        self.leaves.append(rec)
        si = np.nonzero(~leaf)[0]
        if si.size == 0:
            return (np.zeros((0, depth.shape[1]), np.int64),) * 2 + (None,)
        return self._children(depth, index, hi - lo, si, state)

    # -- counts: per component at a point, then the second pass ----------------------------
    def _count_points(self, pts):
        """Certified counts at parameter points (rows of ``pts``, free coordinates): (count
        (-1 when not certified), n+ and n- (-1 when not certified), sheets of the point)."""
        n = pts.shape[0]
        plo, phi = self._params(pts, pts)
        return self._sheet_counts(plo, phi, np.full(n, POINT_SPLIT_REL), rounds=64)

    def _sheet_counts(self, plo, phi, split_rel, rounds, states=None):
        pb = self.problem
        B = plo.shape[1]
        if states is None:
            states = [SolveState.initial(bp, B) for bp, _ in pb.blocks]
        ns, npd, sh, signs = solve_boxes(pb, plo, phi, states, split_rel, rounds)
        count = np.where(npd == 0, ns, -1)
        sh_owner = sh[0]
        pairs = np.full((B, 2), -1, np.int64)
        if self.sign_name in signs:
            s = signs[self.sign_name][0]
            npos = np.bincount(sh_owner[s > 0], minlength=B)
            nneg = np.bincount(sh_owner[s < 0], minlength=B)
            nz = np.bincount(sh_owner[s == 0], minlength=B)
            okp = (count >= 0) & (nz == 0)
            pairs[okp, 0] = npos[okp]
            pairs[okp, 1] = nneg[okp]
        pairs[count == 0] = 0
        return count, ns, pairs, sh + (signs,)

    def _component_counts(self, p, sel, empty, nl, known=None):
        """Per box of the components of ``sel``: the certified count (and (n+, n-)) at a
        point of its component (-1 when no point certified); 0 for a component holding a
        box proved empty; a component holding a box of ``known`` count takes that count."""
        from .connectivity import components
        N = len(p)
        lab = components(p, select=sel)
        ncomp = int(lab.max()) + 1
        ccount = np.full(ncomp, -1, np.int64)
        cpairs = np.full((ncomp, 2), -1, np.int64)
        e = np.nonzero(sel[:nl] & empty)[0]
        ccount[lab[e]] = 0
        cpairs[lab[e]] = 0
        if known is not None:
            kb = np.nonzero(sel & (known >= 0))[0]
            ccount[lab[kb]] = known[kb]
        vol = p.box_volumes()
        todo = np.nonzero(ccount < 0)[0]
        # candidate boxes per component, largest first
        boxes = np.nonzero(sel & (lab >= 0))[0]
        boxes = boxes[ccount[lab[boxes]] < 0]
        order = np.lexsort((boxes, -vol[boxes], lab[boxes]))
        boxes = boxes[order]
        cl = lab[boxes]
        first = np.searchsorted(cl, todo)
        stop = np.searchsorted(cl, todo, side="right")
        for t in range(POINT_TRIES):
            pick = first + t
            live = (pick < stop) & (ccount[todo] < 0)
            if not live.any():
                break
            comp = todo[live]
            bx = boxes[pick[live]]
            pts = 0.5 * p.lower[bx] + 0.5 * p.upper[bx]
            c, _, pr, _ = self._count_points(pts)
            self._npoint += bx.size
            self._nfail += int(np.sum(c < 0))
            ok = c >= 0
            ccount[comp[ok]] = c[ok]
            cpairs[comp[ok]] = pr[ok]
        out_c = np.full(N, -1, np.int64)
        out_p = np.full((N, 2), -1, np.int64)
        m = sel & (lab >= 0)
        out_c[m] = ccount[lab[m]]
        out_p[m] = cpairs[lab[m]]
        return out_c, out_p

    def paving(self, run_status):
        d = len(self.variables)
        rec, _ = join_leaves(self.leaves)
        cat = lambda k, shape, dt=float: rec[k] if k in rec else np.zeros(shape, dt)
        lower, upper = cat("lower", (0, d)), cat("upper", (0, d))
        depth, index = cat("depth", (0, d), np.int64), cat("index", (0, d), np.int64)
        regular, empty = cat("regular", (0,), bool), cat("empty", (0,), bool)
        nl = lower.shape[0]
        if self.f_depth.shape[0]:
            flo, fhi = self.bounds(self.f_depth, self.f_index)
            lower, upper = np.vstack([lower, flo]), np.vstack([upper, fhi])
            depth, index = np.vstack([depth, self.f_depth]), np.vstack([index, self.f_index])
        N = lower.shape[0]
        count = np.full(N, -1, np.int32)
        pairs = np.full((N, 2), -1, np.int32)
        status = np.full(N, UNDECIDED, np.int8)
        status[nl:] = PENDING
        if nl:
            count[:nl] = cat("count", (0,), np.int32)
            pairs[:nl] = cat("pairs", (0, 2), np.int32)
            # at least one certified solution: INSIDE even when the count is open
            status[:nl][cat("found", (0,), bool)] = INSIDE
        sheets = rec.get("sheets") or empty_sheets(0, self.problem.m, 0)
        p = Paving(self.variables, lower, upper, status, count, depth, index, self.frame_lo,
                   self.frame_hi, self.box_lo, self.box_hi,
                   unknowns=[str(u) for u in self.problem.unknowns], meta=dict(self.meta),
                   run_status=run_status, periodic=self.periodic)
        t0 = time.perf_counter()
        sel = np.zeros(N, bool)
        sel[:nl] = regular | empty
        sok = np.zeros(N, bool)
        sok[:nl] = (cat("sign_ok", (0,), bool) & regular) | empty
        self._npoint = self._nfail = 0
        if sok.any() and self.sign is not None and self.sign.active:
            # components where (n+, n-) is constant: counts and pairs from their points
            c, pr = self._component_counts(p, sok, empty, nl)
            m = sok & (c >= 0)
            count[m] = c[m]
            pairs[m] = pr[m]
        if sel.any():
            # components where the count is constant: the counts
            c, _ = self._component_counts(p, sel, empty, nl, known=count)
            m = sel & (count < 0) & (c >= 0)
            count[m] = c[m]
        t2 = time.perf_counter()
        status[count > 0] = INSIDE
        status[count == 0] = OUTSIDE
        p.status = status
        p.count = count
        p.sheets = sheets
        p.sign_counts = pairs
        p.meta.update(eps=self.eps.tolist(), decide=["count"], levels=self.levels,
                      processed=self.processed, elapsed_s=self.elapsed, method="regions",
                      sign_counts_of=self.sign_name if self.sign and self.sign.active
                      else None,
                      regions=dict(regular_leaves=int(regular.sum()),
                                   sigma=dict(method=self.sigma_used, **self.sigma_info),
                                   point_counts=self._npoint,
                                   point_failures=self._nfail,
                                   second_pass_boxes=self.n_second,
                                   paving_s=self.elapsed, components_points_s=t2 - t0))
        return p


def pave_regions(system, box_lo, box_hi, eps, variables=None, periodic=(), max_boxes=None,
                 time_limit=None, progress=False, inner_rel=2.0, chunk=20000, meta=None,
                 fixed=None, rel_scale=None, sign_name=None, second_pass=False,
                 domain_names=None, domain_what="search domain", sigma="auto"):
    """Pave the box of the system's parameters by the regions engine (see the module
    docstring); same arguments as :func:`intervalws.paver.pave`."""
    box_lo = np.asarray(box_lo, float)
    box_hi = np.asarray(box_hi, float)
    names = domain_names or [str(u) for u in system.unknowns]
    check_domain(names, system.domain_lo, system.domain_hi, system.period, domain_what)
    fixed = dict(fixed or {})
    variables = variables or [str(p) for i, p in enumerate(system.params) if i not in fixed]
    run = RegionsRun(system, box_lo, box_hi, eps, ("count",), inner_rel, chunk, periodic,
                      variables, meta or {}, fixed=fixed, rel_scale=rel_scale,
                      sign_name=sign_name, second_pass=second_pass, sigma=sigma)
    return run.run(max_boxes=max_boxes, time_limit=time_limit, progress=progress)
