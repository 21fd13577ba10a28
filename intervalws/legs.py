"""Workspace maps of robots with decoupled legs: the IKP count as a product of leg counts.

The argument
------------
Take a workspace map (``map_workspace``): pose ``p`` paved, joints ``q`` unknown, searched in
the joint box ``D = prod_i [lo_i, hi_i]``. Hypotheses, each checked on the model's
equations by :func:`decoupled_legs` (which refuses the model, with the reason, otherwise):

L1. The model has no passive joints and no pose constraints; there are as many equations
    as joints, each equation ``E_i(p, q) = 0`` involves exactly one joint ``q_s(i)``, and
    each joint appears in exactly one equation (``Model.leg_of_joint``).
L2. ``E_i`` is a polynomial of degree 1 or 2 in its joint whose leading coefficient ``a_i``
    is a constant proven nonzero (an exact enclosure that excludes 0), and the joint is not
    periodic; its limits are finite.
L3. ``E_i`` is defined everywhere: built from +, *, nonnegative integer powers, sin, cos and
    exp of the variables (no root, division or log of a variable), so its interval
    enclosures carry no domain condition.

Then, exactly (no regularity or genericity assumption):

    {q in D : E(p, q) = 0} = prod_i {q_s(i) in [lo, hi] : E_i(p, q_s(i)) = 0},

so the number of IKP solutions in ``D`` is ``N(p) = prod_i n_i(p)``, the product of the
numbers of real roots of each leg's polynomial within its limits. For a quadratic leg,
``E_i = a_i ((q - v_i(p))^2 - Delta_i(p))`` identically (checked by sympy expansion), with
``v_i = -b_i / (2 a_i)`` and ``Delta_i = -E_i(p, v_i(p)) / a_i`` (the equation at the
vertex, not expanded: for a Delta-like leg ``Delta_i`` is the leg length squared minus a
sum of squares, each coordinate once, and its natural interval form is its exact range).
Its roots are ``v_i +- sqrt(Delta_i)``, real where ``Delta_i >= 0``. For a linear leg,
``E_i = a_i (q - v_i(p))``, one root ``v_i``.

Per box ``X`` (closed) and leg, from outward-rounded enclosures ``V ⊇ v_i(X)`` and
``W ⊇ Delta_i(X)`` (generated kernel, natural form intersected with the mean-value form
where a coordinate occurs twice; a centre that is a pose coordinate is the box's own side)
and ``R± = V ± sqrt(W ∩ [0, inf))`` (the outward-rounded operations of
:mod:`intervalws.interval`), a branch is

* *in* when ``W >= 0`` and ``R`` lies inside the limits (inner float limits): at every
  point of ``X`` that root exists and is within the limits;
* *out* when ``W < 0`` or ``R`` misses the limits (outer float limits): at no point of
  ``X`` is that root real and within the limits.

The leg count is certified on ``X`` when both branches are decided: 0 (both out), 1 (one
in, one out: the roots then differ at every point), 2 (both in and ``W > 0``: two distinct
roots everywhere); a linear leg: 1 or 0. The box count is ``prod_i n_i`` when every leg is
certified, 0 as soon as one leg is certified 0 (whatever the others), else uncertified; a
box where every leg has a branch *in* holds a solution at every point (``INSIDE``) even
when its count is open. Every certified count holds on the closed box, faces included.
Boxes are dyadic cells of the frame of :mod:`intervalws.paving`; a box whose count is not
certified is halved in every side still wider than ``eps`` (up to 2^d children) down to
``eps``, where it stays uncounted (it meets a surface where some leg's count changes,
``Delta_i = 0`` or a root on a joint limit, or the enclosures are too wide to tell). A leg
certified on a box holds on its sub-boxes: children inherit it and only the other legs are
evaluated again. The whole loop is compiled (cell bounds, enclosures, counts, leaves and
children in buffers reused from level to level) and runs on one thread.

Signs: ``B = dE/dq`` is a permuted diagonal matrix, so ``det B = sgn(s) prod_i dE_i/dq``,
and ``dE_i/dq = 2 a_i (q - v_i) = ± 2 a_i sqrt(Delta_i)`` has the sign of ``a_i`` on the
``+`` root and the opposite sign on the ``-`` root (``a_i`` for a linear leg). On a
certified box every counted root is simple, so the numbers ``(n+, n-)`` of solutions with
``det B > 0`` and ``< 0`` follow exactly from the branches that are *in*; they are stored
in ``Paving.sign_counts`` (``meta["sign_counts_of"] = "detB"``) wherever the count is.

Where it does not apply, and what the code does
-----------------------------------------------
* A model that fails L1-L3 (passive joints, coupled equations, a revolute joint in sin/cos,
  a leading coefficient that depends on the pose, a root or division of a variable): it is
  refused by :func:`decoupled_legs` with the reason; ``map_workspace`` then uses the
  regions engine by default, and ``method="legs"`` raises that reason.
* Joint-space maps (DKP) do not decouple: ``method="legs"`` maps workspaces only.
* Per-sheet signs (``signs=...``) need a sheet per solution over every box: by default such
  maps run the sheet engine, and ``method="legs"`` with ``signs`` is refused. The signs of
  det B are given per box instead (``sign_counts``); det A and the working modes are not.
* A kernel evaluation flagged outside its domain (not expected under L3) or a non-finite
  enclosure proves nothing: the box stays uncounted.
"""

import math
import time
from dataclasses import dataclass

import numba
import numpy as np
import sympy

from . import _numba
from ._numba import njit
from .interval import i_add, i_sqrt, i_sub
from .paver import DyadicFrame, init_frame, run_levels
from .paving import INSIDE, OUTSIDE, PENDING, UNDECIDED, Paving, RunState

__all__ = ["Leg", "LegsNotApplicable", "decoupled_legs", "legs_apply", "pave_legs",
           "prepare_resume"]

# functions defined on the whole real line (hypothesis L3)
_EVERYWHERE = (sympy.sin, sympy.cos, sympy.exp)


class LegsNotApplicable(ValueError):
    """The model's IKP does not decouple into legs of degree <= 2 (the message says why)."""


@dataclass(frozen=True)
class Leg:
    """One leg: equation ``equation`` in its joint ``joint`` (index ``joint_index``).

    ``degree`` 1 or 2; ``lead_sign`` the sign of the leading coefficient; ``centre`` the
    expression ``v`` (the root of a linear leg, the vertex of a quadratic one); ``disc``
    ``Delta`` (roots ``v +- sqrt(Delta)``), None for a linear leg; ``limits`` the joint's
    exact limits."""

    equation: int
    joint: str
    joint_index: int
    degree: int
    lead_sign: int
    centre: sympy.Expr
    disc: object
    limits: tuple


def _defined_everywhere(expr):
    """True when ``expr`` uses only +, *, nonnegative integer powers, sin, cos and exp of
    its variables (constants may be anything the exact enclosures accept)."""
    for node in sympy.preorder_traversal(expr):
        if not node.free_symbols or node.is_Symbol or node.is_Add or node.is_Mul:
            continue
        if node.is_Pow and node.exp.is_Integer and int(node.exp) >= 0:
            continue
        if isinstance(node, _EVERYWHERE):
            continue
        return False
    return True


def _constant_sign(c):
    """+1 / -1 for a constant proven nonzero, 0 otherwise."""
    from .exact import ConstantError, enclose
    if c.free_symbols:
        return 0
    try:
        lo, hi = enclose(c)
    except (ConstantError, ValueError, TypeError):
        return 0
    return 1 if lo > 0 else (-1 if hi < 0 else 0)


def _leg(model, i, eq, name):
    q = sympy.Symbol(name)
    j = [str(s) for s in model.joints].index(name)
    where = f"{model.name}: equation {i + 1} ({eq} = 0)"
    if name in model.periodic:
        raise LegsNotApplicable(f"{where}: its joint {name} is periodic")
    other = eq.free_symbols - set(model.pose) - {q}
    if other:
        raise LegsNotApplicable(f"{where} involves {sorted(map(str, other))}, which are "
                                f"not pose coordinates")
    if not _defined_everywhere(eq):
        raise LegsNotApplicable(f"{where} has a root, division or function of a variable "
                                f"(its enclosures would carry a domain condition)")
    try:
        P = sympy.Poly(eq, q)
    except sympy.PolynomialError:
        raise LegsNotApplicable(f"{where} is not a polynomial in {name}") from None
    deg = P.degree()
    if deg not in (1, 2):
        raise LegsNotApplicable(f"{where} has degree {deg} in {name} (1 or 2 needed)")
    lead = P.LC()
    sign = _constant_sign(lead)
    if sign == 0:
        raise LegsNotApplicable(f"{where}: the coefficient of {name}^{deg}, {lead}, is not "
                                f"a constant proven nonzero")
    if deg == 2:
        centre = sympy.expand(-P.coeff_monomial(q) / (2 * lead))
        disc = -eq.xreplace({q: centre}) / lead
        form = lead * ((q - centre) ** 2 - disc)
    else:
        centre = -eq.xreplace({q: 0}) / lead
        disc = None
        form = lead * (q - centre)
    if sympy.expand(eq - form) != 0:
        raise LegsNotApplicable(f"{where}: the root form {form} could not be verified")
    lo, hi = model.joint_limits[name]
    if not all(sympy.sympify(b).is_finite for b in (lo, hi)):
        raise LegsNotApplicable(f"{where}: the limits of {name} are not finite")
    return Leg(i, name, j, deg, sign, centre, disc, (lo, hi))


def decoupled_legs(model):
    """The legs of a model whose workspace count decouples (hypotheses L1-L3 of the module
    docstring), as a tuple of :class:`Leg`; raises :class:`LegsNotApplicable` with the
    reason otherwise.

    >>> from intervalws import load_model
    >>> [(l.joint, str(l.centre), str(l.disc)) for l in decoupled_legs(load_model("orthoglide"))][0]
    ('rho1', 'x', '-y**2 - z**2 + 4')
    """
    if model.passive:
        raise LegsNotApplicable(f"{model.name} has passive joints {list(model.passive_names)}")
    if model.constraints:
        raise LegsNotApplicable(f"{model.name} has pose constraints")
    legs = model.leg_of_joint
    if legs is None or len(model.equations) != len(model.joints):
        raise LegsNotApplicable(f"{model.name}: its equations do not each involve exactly "
                                f"one joint, one equation per joint")
    by_eq = {i: n for n, i in legs.items()}
    return tuple(_leg(model, i, eq, by_eq[i]) for i, eq in enumerate(model.equations))


def legs_apply(model):
    """True when :func:`decoupled_legs` accepts the model (cached on the model)."""
    return _legs_or_reason(model)[0] is not None


_ANALYSED = {}


def _model_key(model):
    """What the legs of a model depend on (sympy objects: hashed, compared structurally)."""
    return (model.name, tuple(model.pose), tuple(model.joints), tuple(model.passive),
            tuple(model.equations), tuple(model.constraints), frozenset(model.periodic),
            tuple(tuple(model.joint_limits[str(q)]) for q in model.joints))


def _legs_or_reason(model):
    """(legs, None) or (None, reason), computed once per model content."""
    key = _model_key(model)
    if key not in _ANALYSED:
        try:
            _ANALYSED[key] = (decoupled_legs(model), None)
        except LegsNotApplicable as e:
            _ANALYSED[key] = (None, str(e))
    return _ANALYSED[key]


def _permutation_sign(perm):
    perm = list(perm)
    sign = 1
    for a in range(len(perm)):
        for b in range(a + 1, len(perm)):
            if perm[a] > perm[b]:
                sign = -sign
    return sign


# ---------------------------------------------------------------------------------------------
# per-box leg counts (compiled, outward rounded)
# ---------------------------------------------------------------------------------------------

@njit
def _leg_counts(plo, phi, olo, ohi, flag, centre_row, disc_row, lead_sign, lims, det_sign,
                code, count, npos, nneg, some):
    """Per box (columns of the enclosures ``olo`` / ``ohi`` of every leg's centre and
    discriminant, rows ``centre_row`` / ``disc_row``, -1 for a linear leg; a centre that is
    the pose coordinate j has ``centre_row`` -1 - j and is read from the box ``plo`` /
    ``phi``): the certified
    count (-1 where not), ``npos`` / ``nneg`` its solutions with det B > 0 / < 0, and
    ``some`` (a solution at every point of the box). ``lims`` (L, 4): inner lo, inner hi,
    outer lo, outer hi of each joint; ``lead_sign``: sign of each leading coefficient,
    ``det_sign``: sign of the leg permutation in det B (module docstring). ``code`` (n, L)
    int8, in and out: -1 for a leg not yet certified on the box, else ``a + 2 b`` (``a``,
    ``b``: its root v + sqrt, v - sqrt is counted); a leg certified on the parent box holds
    on the box (a sub-box) and is not evaluated again."""
    n = flag.size
    L = centre_row.size
    for i in range(n):
        ok = flag[i] == 0
        certified = True
        zero = False
        every = True
        total = 1
        pos = 1
        neg = 0
        for k in range(L):
            if code[i, k] >= 0:                       # certified on the parent: inherited
                a = code[i, k] & 1
                b = code[i, k] >> 1
                total *= a + b
                up_, dn_ = (a, b) if lead_sign[k] > 0 else (b, a)
                pos, neg = pos * up_ + neg * dn_, pos * dn_ + neg * up_
                continue
            r = centre_row[k]
            vlo = olo[r, i] if r >= 0 else plo[-1 - r, i]
            vhi = ohi[r, i] if r >= 0 else phi[-1 - r, i]
            dlo = 0.0
            dhi = 0.0
            if disc_row[k] >= 0:
                dlo = olo[disc_row[k], i]
                dhi = ohi[disc_row[k], i]
            if not (ok and math.isfinite(vlo) and math.isfinite(vhi) and math.isfinite(dlo)
                    and math.isfinite(dhi)):
                certified = False
                every = False
                continue
            ilo, ihi, xlo, xhi = lims[k, 0], lims[k, 1], lims[k, 2], lims[k, 3]
            c = -1
            if disc_row[k] < 0:                       # linear leg: one root, v
                p_in = vlo >= ilo and vhi <= ihi
                p_out = vhi < xlo or vlo > xhi
                m_in = False
                if p_out:
                    c = 0
                elif p_in:
                    c = 1
            elif dhi < 0.0:                           # no real root at any point
                p_in = False
                m_in = False
                c = 0
            else:
                real = dlo >= 0.0
                slo, shi, _ = i_sqrt(max(dlo, 0.0), dhi)
                plo_, phi_ = i_add(vlo, vhi, slo, shi)      # v + sqrt(Delta)
                mlo_, mhi_ = i_sub(vlo, vhi, slo, shi)      # v - sqrt(Delta)
                p_in = real and plo_ >= ilo and phi_ <= ihi
                m_in = real and mlo_ >= ilo and mhi_ <= ihi
                p_out = phi_ < xlo or plo_ > xhi
                m_out = mhi_ < xlo or mlo_ > xhi
                if p_out and m_out:
                    c = 0
                elif (p_in and m_out) or (p_out and m_in):
                    c = 1
                elif p_in and m_in and dlo > 0.0:
                    c = 2
            if c < 0:
                certified = False
            if c == 0:
                zero = True
            every = every and (p_in or m_in)
            total *= max(c, 0)
            # roots counted with the sign of dE/dq: lead_sign on v + sqrt, minus on v - sqrt
            a = 1 if p_in else 0
            b = 1 if m_in else 0
            if c >= 0:
                code[i, k] = a + 2 * b
            up_, dn_ = (a, b) if lead_sign[k] > 0 else (b, a)
            pos, neg = pos * up_ + neg * dn_, pos * dn_ + neg * up_
        if det_sign < 0:
            pos, neg = neg, pos
        if zero:
            count[i], npos[i], nneg[i] = 0, 0, 0
        elif certified:
            count[i], npos[i], nneg[i] = total, pos, neg
        else:
            count[i], npos[i], nneg[i] = -1, -1, -1
        some[i] = every and not zero


@njit
def _cell_boxes(depth, index, frame_lo, frame_w, box_lo, box_hi, rows, eps, plo, phi, final):
    """Bounds of dyadic cells (the formula of :mod:`intervalws.paving`, bit for bit), cut to
    the paved box, into rows ``rows`` of ``plo`` / ``phi``; ``final``: every side <= eps."""
    n, d = depth.shape
    for i in range(n):
        fin = True
        for j in range(d):
            cw = frame_w[j] * _POW2[depth[i, j]]
            lo = max(frame_lo[j] + index[i, j] * cw, box_lo[j])
            hi = min(frame_lo[j] + (index[i, j] + 1) * cw, box_hi[j])
            plo[rows[j], i] = lo
            phi[rows[j], i] = hi
            fin = fin and hi - lo <= eps[j]
        final[i] = fin


@njit
def _sizes(plo, phi, rows, final, count, eps):
    """(number of leaves, upper bound on the number of children) of one level: a cell is a
    leaf when its count is certified or every side is <= eps; the others are halved in
    every dimension still wider than eps."""
    nleaf = 0
    nchild = 0
    for i in range(final.size):
        if final[i] or count[i] >= 0:
            nleaf += 1
        else:
            k = 0
            for j in range(rows.size):
                k += phi[rows[j], i] - plo[rows[j], i] > eps[j]
            nchild += 1 << k
    return nleaf, nchild


@njit
def _sort(depth, index, plo, phi, rows, final, count, npos, nneg, some, eps, frame_lo,
          frame_w, box_lo, box_hi, ld, lx, llo, lhi, lst, lct, lpr, m0, cd, cx, code,
          ccode):
    """One level's cells into leaves, appended from row ``m0`` of the leaf arrays (``ld``,
    ``lx`` cell coordinates, ``llo`` / ``lhi`` bounds, ``lst`` status, ``lct`` count,
    ``lpr`` (n+, n-)), and the children of the others into ``cd`` / ``cx`` (halved in every
    dimension still wider than eps, up to 2^d children; children outside the paved box
    dropped; they inherit the leg codes ``code`` of their parent in ``ccode``). Returns
    the number of children."""
    n, d = depth.shape
    dims = np.empty(d, np.int64)
    a = m0
    t = 0
    for i in range(n):
        c = count[i]
        if final[i] or c >= 0:
            for j in range(d):
                ld[a, j] = depth[i, j]
                lx[a, j] = index[i, j]
                llo[a, j] = plo[rows[j], i]
                lhi[a, j] = phi[rows[j], i]
            lst[a] = (INSIDE if c > 0 else OUTSIDE if c == 0 else
                      INSIDE if some[i] else UNDECIDED)
            lct[a] = c
            lpr[a, 0] = npos[i]
            lpr[a, 1] = nneg[i]
            a += 1
            continue
        k = 0
        for j in range(d):
            if phi[rows[j], i] - plo[rows[j], i] > eps[j]:
                dims[k] = j
                k += 1
        for octant in range(1 << k):
            empty = False
            for j in range(d):
                cd[t, j] = depth[i, j]
                cx[t, j] = index[i, j]
            for j in range(code.shape[1]):
                ccode[t, j] = code[i, j]
            for r in range(k):
                j = dims[r]
                kk = 2 * index[i, j] + ((octant >> r) & 1)
                cw = frame_w[j] * _POW2[depth[i, j] + 1]
                lo = max(frame_lo[j] + kk * cw, box_lo[j])
                hi = min(frame_lo[j] + (kk + 1) * cw, box_hi[j])
                empty = empty or not hi > lo
                cd[t, j] = depth[i, j] + 1
                cx[t, j] = kk
            t += 0 if empty else 1
    return t


class _Store:
    """Arrays reused from one level to the next, grown by doubling (a fresh large array
    costs a page fault per 4 KiB page when first written, a good part of a level's cost)."""

    _pool = []
    _POOL_BYTES = 1 << 30

    def __init__(self):
        self._flat = {}

    @classmethod
    def take(cls):
        """The buffers of an earlier run (their pages are mapped already) or new ones."""
        return cls._pool.pop() if cls._pool else cls()

    def give(self):
        if not self._pool and sum(a.nbytes for a in self._flat.values()) <= self._POOL_BYTES:
            self._pool.append(self)

    def get(self, name, shape, dtype=float, keep=0):
        """A C-contiguous ``shape`` view of the buffer ``name`` (``keep`` leading elements
        of its old content kept when it grows)."""
        size = int(np.prod(shape))
        a = self._flat.get(name)
        if a is None or a.size < size or a.dtype != np.dtype(dtype):
            b = np.empty(max(size, 2 * (0 if a is None else a.size)), dtype)
            if keep and a is not None:
                b[:keep] = a[:keep]
            self._flat[name] = a = b
        return a[:size].reshape(shape)


# 2^-k, exact (the cell widths of depth k are frame_w * 2^-k, as in intervalws.paving)
_POW2 = np.ldexp(1.0, -np.arange(128))

_LEAF_FIELDS = (("depth", np.int64, True), ("index", np.int64, True),
                ("lower", float, True), ("upper", float, True), ("status", np.int8, False),
                ("count", np.int32, False), ("pairs", np.int32, 2))


class _LegsKernel:
    """The enclosures of every leg's centre and discriminant (one generated kernel), and
    the constants of the count kernel."""

    def __init__(self, model, legs, key):
        from .codegen import IntervalFunction, single_use
        from .exact import float_down, float_up
        self.legs = legs
        self.key = key
        self.pose = [str(p) for p in model.pose]
        self.joints = [str(q) for q in model.joints]
        exprs, centre, disc = [], [], []
        pose = list(model.pose)
        for leg in legs:
            if leg.centre in pose:           # the box's own bounds: exact, no kernel output
                centre.append(-1 - pose.index(leg.centre))
            else:
                centre.append(len(exprs))
                exprs.append(leg.centre)
            disc.append(len(exprs) if leg.disc is not None else -1)
            if leg.disc is not None:
                exprs.append(leg.disc)
        if not exprs:
            exprs.append(sympy.Integer(0))   # linear legs in bare coordinates only
        self.fn = IntervalFunction(exprs, pose,
                                   mean_value=[not single_use(e) for e in exprs])
        self.centre_row = np.array(centre, np.int64)
        self.disc_row = np.array(disc, np.int64)
        self.lead_sign = np.array([leg.lead_sign for leg in legs], np.int64)
        self.lims = np.array([(float_up(lo), float_down(hi), float_down(lo), float_up(hi))
                              for lo, hi in (leg.limits for leg in legs)], float)
        self.det_sign = _permutation_sign([leg.joint_index for leg in legs])

    def counts(self, plo, phi, code, store):
        """(count, n+, n-, some) per box (columns of plo / phi, every pose coordinate), in
        buffers of ``store``."""
        n = plo.shape[1]
        k = len(self.fn.exprs)
        olo, ohi, flag = self.fn(plo, phi, out=(store.get("olo", (k, n)),
                                                store.get("ohi", (k, n)),
                                                store.get("flag", (n,), np.int64)))
        count = store.get("count", (n,), np.int64)
        npos = store.get("npos", (n,), np.int64)
        nneg = store.get("nneg", (n,), np.int64)
        some = store.get("some", (n,), np.bool_)
        _numba.call(_leg_counts, n, plo, phi, olo, ohi, flag, self.centre_row, self.disc_row,
                    self.lead_sign, self.lims, self.det_sign, code, count, npos, nneg,
                    some)
        return count, npos, nneg, some


# ---------------------------------------------------------------------------------------------
# the paver: dyadic cells of the frame, level by level (as intervalws.paving)
# ---------------------------------------------------------------------------------------------

class _LegsRun(DyadicFrame):
    """A run of the legs engine (frontier cells and leaves); a stopped run leaves a
    :class:`intervalws.paving.RunState` on its paving (:meth:`snapshot`), which
    :func:`intervalws.resume` turns back into a run (:meth:`restore`)."""

    def __init__(self, kernel, box_lo, box_hi, eps, fixed, periodic, variables, meta):
        self.kernel = kernel
        self.dp = dp = len(kernel.pose)
        init_frame(self, dp, fixed, box_lo, box_hi, eps)
        w = self.box_hi - self.box_lo
        self.periodic = list(periodic)
        self.variables = list(variables)
        self.meta = dict(meta)
        d = w.size
        self.f_depth = np.zeros((1, d), np.int64)
        self.f_index = np.zeros((1, d), np.int64)
        self.f_code = np.full((1, len(kernel.legs)), -1, np.int8)
        self.store = _Store.take()
        self.nleaf = 0
        self.processed = 0
        self.levels = 0
        self.elapsed = 0.0

    def leaf_arrays(self, n):
        """The leaf buffers, with room for n leaves (the first ``nleaf`` kept)."""
        d, m = len(self.variables), self.nleaf
        return [self.store.get("leaf_" + k, (n, d) if w is True else (n, w) if w else (n,),
                               dt, keep=m * (d if w is True else w if w else 1))
                for k, dt, w in _LEAF_FIELDS]

    def leaves(self):
        """Copies of the leaf arrays so far: {field: array}."""
        return {k: a.copy() for (k, _, _), a in zip(_LEAF_FIELDS,
                                                      self.leaf_arrays(self.nleaf))}

    def step(self):
        """Counts of the frontier cells: the leaves are appended, the children become the
        frontier (buffers of ``store``, reused from level to level)."""
        depth, index = self.f_depth, self.f_index
        B, d = depth.shape
        st = self.store
        plo, phi = st.get("plo", (self.dp, B)), st.get("phi", (self.dp, B))
        if self.fixed_idx.size:
            plo[self.fixed_idx] = self.fixed_lo[:, None]
            phi[self.fixed_idx] = self.fixed_hi[:, None]
        final = st.get("final", (B,), np.bool_)
        fw = self.frame_hi - self.frame_lo
        _numba.call(_cell_boxes, B, depth, index, self.frame_lo, fw, self.box_lo,
                    self.box_hi, self.free_idx, self.eps, plo, phi, final)
        code = self.f_code
        count, npos, nneg, some = self.kernel.counts(plo, phi, code, st)
        nleaf, nchild = _sizes(plo, phi, self.free_idx, final, count, self.eps)
        leaf = self.leaf_arrays(self.nleaf + nleaf)
        side = "a" if self.levels % 2 else "b"
        cd = st.get("depth_" + side, (nchild, d), np.int64)
        cx = st.get("index_" + side, (nchild, d), np.int64)
        cc = st.get("code_" + side, (nchild, code.shape[1]), np.int8)
        t = _sort(depth, index, plo, phi, self.free_idx, final, count, npos, nneg, some,
                  self.eps, self.frame_lo, fw, self.box_lo, self.box_hi, *leaf, self.nleaf,
                  cd, cx, code, cc)
        self.nleaf += nleaf
        self.f_depth, self.f_index, self.f_code = cd[:t], cx[:t], cc[:t]

    def run(self, max_boxes=None, time_limit=None, progress=False):
        bar = None
        if progress:
            from tqdm.auto import tqdm
            bar = tqdm(desc=f"paving {self.meta.get('model', '')} (legs)", unit="box")

        def level():
            n = self.f_depth.shape[0]
            self.step()
            if bar is not None:
                bar.update(n)
                bar.set_postfix(level=self.levels + 1, frontier=self.f_depth.shape[0])

        # one thread: a box costs a few dozen operations, and the thread pool's start-up and
        # synchronization cost more CPU time than they save (measured: about twice the CPU
        # time of one thread on the 2-core machine)
        threads = numba.get_num_threads()
        numba.set_num_threads(1)
        try:
            status = run_levels(self, level, max_boxes, time_limit)
        finally:
            numba.set_num_threads(threads)
            if bar is not None:
                bar.close()
        p = self.paving(status)
        if status == "complete":          # nothing left to resume: the buffers can serve again
            self.store.give()
            self.store = None
        return p

    def paving(self, run_status):
        rec = self.leaves()
        if self.f_depth.shape[0]:
            lo, hi = self.bounds(self.f_depth, self.f_index)
            n = lo.shape[0]
            pend = dict(depth=self.f_depth, index=self.f_index, lower=lo, upper=hi,
                        status=np.full(n, PENDING, np.int8), count=np.full(n, -1, np.int32),
                        pairs=np.full((n, 2), -1, np.int32))
            rec = {k: np.concatenate([rec[k], pend[k]]) for k in rec}
        meta = dict(self.meta)
        meta.update(eps=self.eps.tolist(), decide=["count"], levels=self.levels,
                    processed=self.processed, elapsed_s=self.elapsed, method="legs",
                    sign_counts_of="detB",
                    legs=[dict(joint=leg.joint, degree=leg.degree, centre=str(leg.centre),
                               disc=None if leg.disc is None else str(leg.disc))
                          for leg in self.kernel.legs])
        p = Paving(self.variables, rec["lower"], rec["upper"], rec["status"], rec["count"],
                   rec["depth"], rec["index"], self.frame_lo, self.frame_hi, self.box_lo,
                   self.box_hi, unknowns=self.kernel.joints, meta=meta,
                   run_status=run_status, periodic=self.periodic)
        p.sign_counts = rec["pairs"]
        p.run_state = self.snapshot() if run_status != "complete" else None
        return p

    # -- run state: what resume needs (intervalws.paving.RunState) -------------------------
    def snapshot(self):
        """The run's state as plain data (frontier, leaves so far, settings, counters)."""
        arrays = dict(eps=self.eps, box_lo=self.box_lo, box_hi=self.box_hi,
                      fixed_idx=self.fixed_idx, fixed_lo=self.fixed_lo,
                      fixed_hi=self.fixed_hi, f_depth=self.f_depth.copy(),
                      f_index=self.f_index.copy(), f_code=self.f_code.copy())
        arrays.update({"leaf_" + k: v for k, v in self.leaves().items()})
        settings = dict(periodic=self.periodic, variables=self.variables, meta=self.meta,
                        processed=self.processed, levels=self.levels, elapsed=self.elapsed,
                        kernel_key=_text_key(self.kernel.key),
                        run_class=f"{type(self).__module__}:{type(self).__qualname__}")
        return RunState("legs", settings, arrays, self.kernel)

    @classmethod
    def restore(cls, rs, problem=None):
        """The run of a :class:`RunState` made by :meth:`snapshot` (``problem`` is not used:
        the legs are rebuilt from the model named in the settings, and must be the same)."""
        s, a = rs.settings, rs.arrays
        kern = rs.problem if isinstance(rs.problem, _LegsKernel) else _kernel_from_key(
            tuple(s["kernel_key"]), s["meta"].get("model"))
        fixed = {int(i): (float(lo), float(hi)) for i, lo, hi in
                 zip(a["fixed_idx"], a["fixed_lo"], a["fixed_hi"])}
        run = cls(kern, a["box_lo"], a["box_hi"], a["eps"], fixed, s["periodic"],
                  s["variables"], s["meta"])
        run.processed, run.levels, run.elapsed = s["processed"], s["levels"], s["elapsed"]
        run.f_depth, run.f_index = a["f_depth"].copy(), a["f_index"].copy()
        run.f_code = a["f_code"].copy()
        n = len(a["leaf_status"])
        for (k, _, _), buf in zip(_LEAF_FIELDS, run.leaf_arrays(n)):
            buf[...] = a["leaf_" + k]
        run.nleaf = n
        return run


_KERNELS = {}


def _kernel(model):
    legs, reason = _legs_or_reason(model)
    if legs is None:
        raise LegsNotApplicable(reason)
    key = _model_key(model)
    if key not in _KERNELS:
        _KERNELS[key] = _LegsKernel(model, legs, key)
    return _KERNELS[key]


def _text_key(key):
    """The JSON-able form of a model key (run states)."""
    return [str(k) for k in key]


def prepare_resume(model):
    """Build (and keep, in this process) the legs kernel of ``model``, so that a saved legs
    run state made from it resumes here even when ``model`` is not a built-in model (the run
    state names its kernel by the model's key; see :func:`intervalws.maps.resume`)."""
    _kernel(model)


def _kernel_from_key(key, name):
    """The kernel of a run state (another process: rebuilt from the built-in model)."""
    for kern in _KERNELS.values():
        if _text_key(kern.key) == list(key):
            return kern
    from .model import load_model
    kern = _kernel(load_model(name))
    if _text_key(kern.key) != list(key):
        raise ValueError(f"this paving was mapped from another model than the built-in "
                         f"{name!r} (its equations or joint limits differ)")
    return kern


def pave_legs(model, box_lo, box_hi, eps, *, fixed=None, periodic=(), variables=None,
              max_boxes=None, time_limit=None, progress=False, meta=None):
    """Certified IKP-count map of the pose box ``[box_lo, box_hi]`` (the free pose
    coordinates; ``fixed``: pose index -> (lo, hi) enclosure of a sliced coordinate) by
    the legs engine (module docstring). Raises :class:`LegsNotApplicable` when the model's
    legs do not decouple. Returns a :class:`intervalws.paving.Paving`."""
    kern = _kernel(model)
    fixed = dict(fixed or {})
    variables = variables or [str(p) for i, p in enumerate(model.pose) if i not in fixed]
    run = _LegsRun(kern, box_lo, box_hi, eps, fixed, periodic, variables, meta or {})
    return run.run(max_boxes=max_boxes, time_limit=time_limit, progress=progress)
