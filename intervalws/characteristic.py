"""Certified enclosures of the singularity projections and of the characteristic surfaces.

What is proven: **every point of each set lies in the union of the returned boxes** (an outer
enclosure; boxes may also hold points of no set: they are the boxes that could not be excluded
at ``eps``). Nothing is claimed about a single box.

* ``singular``: boxes of (free joints x D) covering the singular configurations
  ``{F = 0, det A = 0}`` (D the DKP search domain: pose box and passive bounds);
* ``projection``: the same boxes projected to the free joints, covering the singularity
  projection ``proj_q {F = 0, det A = 0}`` (the curves where the DKP count changes);
* ``characteristic``: boxes of (free joints x D) covering ``{F = 0, q in projection}``, i.e.
  ``g^-1(g(singular set))``: the configurations sharing their joint values with a singular
  one, for both signs of det A at once.

Per aspect (per sign of det A)
------------------------------
An aspect WA is a connected component of ``{F = 0, det A != 0}`` in (free joints x D); det A
has one sign s on it, and its boundary (inside the domain) is singular. Hence the
characteristic surface of WA,

    g^-1(g(boundary of WA)) ∩ WA  ⊂  C_s = {F = 0, q in g(singular set), sign det A = s}.

``surface(s)`` returns boxes covering ``C_s`` (so the characteristic surface of **every**
aspect of sign s): the characteristic boxes on which det A is not proven of sign ``-s``.
det A (the model's ``det A``, the determinant of ``dF/d(pose, passive)``) is enclosed on each
box by the generated interval kernel; a box where the enclosure holds 0 is bisected up to
``sign_splits`` times (the halves filtered again by F and the projection) and a box still
undecided goes to **both** signs (``split_sign`` 0). A box whose det A enclosure is
``>= 0`` holds no configuration of sign -1 (points with det A = 0 are singular: in no
aspect). For a robot whose aspects are one per sign with the whole singular set as their
common boundary (the 3-RPR in its 3-D joint space: two aspects), ``C_s`` is exactly the
characteristic surface of the aspect of sign s; on a joint slice it is that surface cut by
the slice (a configuration above the slice has its joint value in g(boundary) exactly when it
is the image of a singular configuration above the slice), and it also covers the
characteristic surface of every component of the slice's own non-singular configurations.
With several aspects of one sign, ``C_s`` covers the union of their surfaces (not split
further: splitting by the aspects of a workspace paving does not help, since the components
of one sign that :func:`intervalws.aspects.aspects` finds are always linked by the undecided
band around the singular surface between them, so they share a "may connect" group; measured
on the 3-RPR with similar triangles, four aspects, at eps 0.3, 0.15 and 0.1). Boundaries made
by joint limits or by faces of D are not included (their images are faces of the joint box or
of D).

After the linear elimination of :mod:`intervalws.cusps` the kernels hold ``det J`` of the
reduced system, ``det A = c det J`` with a nonzero constant c; the sign of c is proven at
two random rational points, where the signs of det A and det J are proven by rigorous
enclosures and interval determinants (``det_sign_factor``; 0, every box undecided, if that
fails).

Spaces: ``surface(s, "configuration")`` over ``variables`` (free joints, then the DKP
unknowns left after the elimination); ``"joint"``: the boxes of ``projection`` that meet
the joint part of a box of the sign's set (a point of ``C_s`` has its joint value in the
singularity projection and in its box: this covers ``g(C_s)``, the part of the singularity
projection above which a configuration of sign s lies); ``"workspace"``: projected to the pose
coordinates (``pose``; an eliminated pose coordinate by the interval enclosure of its
explicit expression on the box): an outer enclosure of the characteristic surfaces in the
workspace. ``paving(s, space)`` gives them as pavings that :mod:`intervalws.plotting` draws
(``plot_characteristic``).

Basic components are the aspects minus their characteristic surfaces. Relation to the
basic regions of a regions map (:func:`intervalws.uniqueness.basic_regions`): a basic region
R is connected and disjoint from the singularity projection, and the count of each sign is
constant on it (``n_s(R)``), so the configurations of sign s above R form a finite covering
of R; it has between 1 and ``n_s(R)`` components (``n_s(R)`` sheets homeomorphic to R when R
is simply connected), each inside one basic component of sign s (it is connected, in an
aspect of sign s, and disjoint from ``g^-1(g(singular set))``).

From a joint-space :class:`~intervalws.paving.Paving` (``map_joint_space``), ``projection``
is the set of boxes without a certified count: a certified count is built from Krawczyk
sheets, on which det A cannot vanish, so those boxes hold no singular value (no per-sign
split: ``surface`` needs a model).
"""

import random
import time

import mpmath
import numpy as np
import sympy

from .cuspboxes import Evaluator, box_filter, search_domain, split_scale
from .cusps import CuspSystem
from .errors import InputError
from .sheets import bisect_widest

__all__ = ["characteristic_surfaces", "CharacteristicSets", "det_sign_factor", "report_section"]

SPACES = ("configuration", "joint", "workspace")


class CharacteristicSets:
    """Outer enclosures (see the module docstring): ``singular_lower/upper`` and
    ``characteristic_lower/upper`` over ``variables`` (free joints, then the DKP unknowns left
    after the linear elimination), ``projection_lower/upper`` over ``joints`` (the free
    joints). ``complete`` False when ``max_boxes`` stopped a paving (its pending boxes are
    kept, so the enclosure stays sound).

    Per sign of det A (from a model): ``split_lower/upper`` (K, n) over ``variables``, the
    characteristic boxes after the sign splits, ``split_sign`` (K,) int8: +1 (det A proven
    >= 0 on the box), -1 (proven <= 0), 0 (undecided: in both signs' sets);
    ``split_pose_lower/upper`` (K, len(pose)) their enclosures in the pose coordinates
    ``pose``. :meth:`surface` and :meth:`paving` select one sign and one space."""

    def __init__(self, variables, joints, singular, projection, characteristic, complete,
                 seconds, split=None, pose=()):
        self.variables = tuple(variables)
        self.joints = tuple(joints)
        self.pose = tuple(pose)
        self.singular_lower, self.singular_upper = singular
        self.projection_lower, self.projection_upper = projection
        self.characteristic_lower, self.characteristic_upper = characteristic
        self.complete = bool(complete)
        self.seconds = float(seconds)
        if split is None:
            self.split_lower = self.split_upper = self.split_sign = None
            self.split_pose_lower = self.split_pose_upper = None
        else:
            (self.split_lower, self.split_upper, self.split_sign, self.split_pose_lower,
             self.split_pose_upper) = split

    def projection_paving(self):
        """The projection boxes as a :class:`~intervalws.paving.Paving` (for plotting);
        overlapping boxes are kept as they are (plotting draws them)."""
        from .paving import Paving
        return Paving.from_boxes(self.projection_lower, self.projection_upper,
                                 variables=list(self.joints))

    def classes(self, space="configuration"):
        """(lower, upper, code) of every box of ``space``; code +1 / -1: in that sign's set
        only, 0: in both. "configuration" and "workspace": the split boxes and their sign;
        "joint": the projection boxes, each with the signs of the split boxes whose joint
        part it meets (a projection box meeting none is left out)."""
        if self.split_sign is None:
            raise InputError("no per-sign split: characteristic_surfaces needs a model "
                             "(a joint-space paving gives the projection only)")
        if space not in SPACES:
            raise InputError(f"space: expected one of {SPACES}, got {space!r}")
        if space == "workspace":
            return self.split_pose_lower, self.split_pose_upper, self.split_sign
        if space == "configuration":
            return self.split_lower, self.split_upper, self.split_sign
        plus, minus = self._joint_meets(1), self._joint_meets(-1)
        keep = plus | minus
        code = np.where(plus & minus, 0, np.where(plus, 1, -1)).astype(np.int8)
        return self.projection_lower[keep], self.projection_upper[keep], code[keep]

    def _joint_meets(self, sign):
        """(P,) projection boxes meeting the joint part of a split box of ``sign`` or 0."""
        sel = (self.split_sign == sign) | (self.split_sign == 0)
        nf = len(self.joints)
        lo, hi = self.split_lower[sel, :nf], self.split_upper[sel, :nf]
        plo, phi = self.projection_lower, self.projection_upper
        if not len(lo) or not len(plo):
            return np.zeros(len(plo), dtype=bool)
        dlo = np.minimum(plo.min(axis=0), lo.min(axis=0))
        dhi = np.maximum(phi.max(axis=0), hi.max(axis=0))
        dhi = np.where(dhi > dlo, dhi, dlo + 1.0)
        return _Occupancy(lo, hi, dlo, dhi).meets(plo, phi)

    def surface(self, sign, space="configuration"):
        """(lower, upper) boxes covering the characteristic surfaces of the aspects where
        det A has sign ``sign`` (+1 or -1), in ``space`` (see :meth:`classes`):
        "configuration" (over ``variables``), "joint" (``joints``: the projection boxes
        meeting the joint part of a box of the sign's set) or "workspace" (``pose``). The
        boxes of an undecided sign are included for both signs."""
        if sign not in (1, -1):
            raise InputError(f"sign: expected +1 or -1, got {sign!r}")
        lo, hi, code = self.classes(space)
        sel = (code == sign) | (code == 0)
        return lo[sel], hi[sel]

    def paving(self, sign, space="workspace"):
        """:meth:`surface` as a :class:`~intervalws.paving.Paving` (overlapping boxes kept;
        status INSIDE for a box of this sign only, UNDECIDED for a box in both signs' sets).
        An empty set raises InputError."""
        from .paving import INSIDE, UNDECIDED, Paving
        lo, hi = self.surface(sign, space)
        names = {"workspace": self.pose, "joint": self.joints}.get(space, self.variables)
        if not len(lo):
            raise InputError(f"the enclosure of sign {sign:+d} is empty: no characteristic "
                             "surface of that sign in the domain")
        code = self.classes(space)[2]
        status = np.where(code[(code == sign) | (code == 0)] == 0, UNDECIDED, INSIDE)
        flat = ~(lo < hi)
        hi = np.where(flat, np.nextafter(hi, np.inf), hi)   # from_boxes needs lo < hi
        p = Paving.from_boxes(lo, hi, status=status, variables=list(names))
        p.meta["characteristic"] = dict(sign=int(sign), space=space)
        return p

    def __repr__(self):
        split = ("" if self.split_sign is None else
                 f", per sign +{int(np.sum(self.split_sign >= 0))} / "
                 f"-{int(np.sum(self.split_sign <= 0))} ({int(np.sum(self.split_sign == 0))}"
                 " undecided)")
        return (f"<CharacteristicSets: {len(self.singular_lower)} singular, "
                f"{len(self.projection_lower)} projection, {len(self.characteristic_lower)} "
                f"characteristic boxes{split}, complete={self.complete}>")


class _Occupancy:
    """A grid over the joint box marking every cell that meets a projection box (rounded
    outward), with a summed-area table: ``meets(lo, hi)`` is True for every box that meets
    a projection box (and maybe for some others: sound for an outer enclosure)."""

    def __init__(self, plo, phi, dlo, dhi, cells=512):
        d = plo.shape[1]
        self.dlo, self.dhi = dlo, dhi
        self.n = cells if d <= 2 else max(16, int(round(2e6 ** (1 / d))))
        self.h = (dhi - dlo) / self.n
        grid = np.zeros((self.n,) * d, dtype=np.int64)
        a, b = self._index(plo, phi)
        for k in range(plo.shape[0]):
            grid[tuple(slice(a[k, t], b[k, t] + 1) for t in range(d))] = 1
        self.sat = grid
        for t in range(d):
            self.sat = np.cumsum(self.sat, axis=t)
        self.sat = np.pad(self.sat, [(1, 0)] * d)
        self.d = d

    def _index(self, lo, hi):
        a = np.floor((lo - self.dlo) / self.h).astype(np.int64) - 1
        b = np.floor((hi - self.dlo) / self.h).astype(np.int64) + 1
        return np.clip(a, 0, self.n - 1), np.clip(b, 0, self.n - 1)

    def meets(self, lo, hi):
        a, b = self._index(lo, hi)          # inclusive cell ranges
        d = self.d
        total = np.zeros(lo.shape[0], dtype=np.int64)
        for corner in range(1 << d):
            idx, sign = [], 1
            for t in range(d):
                if corner >> t & 1:
                    idx.append(a[:, t])
                    sign = -sign
                else:
                    idx.append(b[:, t] + 1)
            total += sign * self.sat[tuple(idx)]
        return total > 0


def _pave(ev, dlo, dhi, scale, eps, max_boxes, keep_fn):
    lo, hi = dlo[:, None].copy(), dhi[:, None].copy()
    kept, boxes, complete = [], 0, True
    while lo.shape[1]:
        if boxes + lo.shape[1] > max_boxes:
            kept.append((lo, hi))
            complete = False
            break
        boxes += lo.shape[1]
        lo, hi = keep_fn(lo, hi)
        small = np.max((hi - lo) / scale[:, None], axis=0) <= eps
        kept.append((lo[:, small], hi[:, small]))
        lo, hi = lo[:, ~small], hi[:, ~small]
        if lo.shape[1]:
            lo, hi = bisect_widest(lo, hi, scale)
    n = dlo.shape[0]
    klo = np.hstack([k[0] for k in kept]).T.copy() if kept else np.zeros((0, n))
    khi = np.hstack([k[1] for k in kept]).T.copy() if kept else np.zeros((0, n))
    return klo, khi, complete


def _iv_det(rows):
    """Interval enclosure of the determinant of a square matrix of ``mpmath.iv`` intervals
    (Laplace expansion along the first row: outward-rounded operations only, no pivoting
    decision that an interval could make wrong)."""
    n = len(rows)
    if n == 1:
        return rows[0][0]
    total = mpmath.iv.mpf(0)
    for j in range(n):
        term = rows[0][j] * _iv_det([r[:j] + r[j + 1:] for r in rows[1:]])
        total = total + term if j % 2 == 0 else total - term
    return total


def _det_sign_at(matrix, vals):
    """+1 / -1: the sign of det(matrix) at the constant point ``vals``, proven (every entry
    enclosed rigorously by :func:`intervalws.exact.enclose`, the determinant in interval
    arithmetic); 0 when the enclosure holds 0 or an entry cannot be enclosed."""
    from .exact import ConstantError, enclose
    rows = []
    for row in matrix.tolist():
        out = []
        for e in row:
            try:
                lo, hi = enclose(sympy.sympify(e).xreplace(vals))
            except (ConstantError, TypeError, ValueError, ZeroDivisionError):
                return 0
            out.append(mpmath.iv.mpf([lo, hi]))
        rows.append(out)
    d = _iv_det(rows)
    return 1 if d.a > 0 else -1 if d.b < 0 else 0


def det_sign_factor(system, tries=8, seed=0):
    """The sign of c in ``det A = c det J`` (J the Jacobian of the reduced system of a
    :class:`~intervalws.cusps.CuspSystem`; c is a nonzero constant, see
    :mod:`intervalws.cusps`): +1 without elimination (J is A). Otherwise, at random rational
    points (the eliminated unknowns at their explicit values), the signs of det A and det J
    are PROVEN (rigorous enclosures of the entries, the determinant in interval arithmetic,
    ``_det_sign_at``); their product is the sign of c. Two points with proven signs must
    agree (a check of the constancy); returns 0 when no two such points are found or they
    disagree (then every box is left of undecided sign)."""
    if not system.eliminated:
        return 1
    model = system.model
    rng = random.Random(seed)
    signs = []
    for _ in range(tries):
        vals = {v: sympy.Rational(rng.randint(-900, 900), 577) for v in system.variables}
        for u, expr in system.eliminated:
            vals[u] = expr.xreplace(vals)
        sa = _det_sign_at(model.A, vals)
        sj = _det_sign_at(system.J, vals)
        if sa and sj:
            signs.append(sa * sj)
        if len(signs) == 2:
            return signs[0] if signs[0] == signs[1] else 0
    return 0


def _sign_codes(ev, lo, hi, factor):
    """(N,) int8: +1 where the model's det A is proven >= 0 on the box (columns), -1 where
    proven <= 0, 0 otherwise (also where a domain flag is raised or factor is 0)."""
    dlo, dhi, flag = ev.run("D", lo, hi)
    code = np.zeros(lo.shape[1], dtype=np.int8)
    ok = (flag == 0) & (factor != 0)
    pos, neg = ok & (dlo[0] >= 0) & ~(dhi[0] <= 0), ok & (dhi[0] <= 0) & ~(dlo[0] >= 0)
    code[pos], code[neg] = 1, -1
    return code * np.int8(factor if factor else 1)


def _split_by_sign(ev, lo, hi, nf, occ, factor, scale, splits):
    """The characteristic boxes (rows) with a det A sign each: boxes of undecided sign are
    bisected (widest scaled side) up to ``splits`` times; each half is filtered again (F,
    projection occupancy) as the paving did, and what stays undecided gets sign 0."""
    L, H = lo.T.copy(), hi.T.copy()
    out = []
    for r in range(splits + 1):
        code = _sign_codes(ev, L, H, factor) if L.shape[1] else np.zeros(0, np.int8)
        und = code == 0
        out.append((L[:, ~und], H[:, ~und], code[~und]))
        L, H = L[:, und], H[:, und]
        if r == splits or not L.shape[1]:
            break
        L, H = bisect_widest(L, H, scale)
        L, H, _, _ = box_filter(ev, L, H, det=False)
        keep = occ.meets(L[:nf].T, H[:nf].T)
        L, H = L[:, keep], H[:, keep]
    out.append((L, H, np.zeros(L.shape[1], np.int8)))
    return (np.hstack([o[0] for o in out]).T.copy(), np.hstack([o[1] for o in out]).T.copy(),
            np.concatenate([o[2] for o in out]))


def _pose_boxes(ev, lo, hi):
    """Enclosures (N, len(pose)) of the pose coordinates on the boxes (rows): a DKP unknown
    by its side, an eliminated one by the interval kernel of its explicit expression."""
    s = ev.s
    names = [u.name for u in s.unknowns]
    elim = [u.name for u, _ in s.eliminated]
    plo = np.empty((lo.shape[0], len(s.model.pose_names)))
    phi = np.empty_like(plo)
    if any(p in elim for p in s.model.pose_names) and lo.shape[0]:
        flo, fhi, _ = ev.run("F", lo.T.copy(), hi.T.copy())
    for c, p in enumerate(s.model.pose_names):
        if p in names:
            plo[:, c], phi[:, c] = lo[:, names.index(p)], hi[:, names.index(p)]
        elif lo.shape[0]:
            row = s.m + elim.index(p)
            plo[:, c], phi[:, c] = flo[row], fhi[row]
    return plo, phi


def characteristic_surfaces(paving_or_model, slice=None, box=None, eps=1 / 64,
                            max_boxes=2_000_000, sign_splits=3):
    """Enclosures of the singularity projections and characteristic surfaces.

    Parameters
    ----------
    paving_or_model : Model, or a joint-space Paving (then only the projection is returned:
        its boxes without a certified count)
    slice : dict, fixed joints (model input)
    box : dict name -> (lower, upper), search domain (model input)
    eps : float, relative to the domain: boxes not excluded at this width are kept
    max_boxes : int, limit per paving
    sign_splits : int, bisections of a characteristic box whose det A sign is undecided
        (model input; see the module docstring)

    Returns
    -------
    CharacteristicSets

    Examples
    --------
    >>> import intervalws as iw
    >>> c = iw.characteristic_surfaces(iw.load_model("3rpr"), slice={"rho1": 14.98},
    ...                                eps=1 / 16)
    >>> c.joints, len(c.projection_lower) > 0
    (('rho2', 'rho3'), True)
    >>> lo, hi = c.surface(+1, "workspace")          # det A > 0: boxes over (x, y, alpha)
    >>> c.pose, lo.shape[1]
    (('x', 'y', 'alpha'), 3)
    """
    from .paving import Paving
    t0 = time.perf_counter()
    if isinstance(paving_or_model, Paving):
        p = paving_or_model
        sel = p.count < 0
        return CharacteristicSets(p.variables, p.variables, (np.zeros((0, 0)),) * 2,
                                  (p.lower[sel], p.upper[sel]), (np.zeros((0, 0)),) * 2,
                                  p.complete, time.perf_counter() - t0)
    model = paving_or_model
    if not hasattr(model, "joint_names"):
        raise TypeError(f"expected a Model or a joint-space Paving, got "
                        f"{type(model).__name__}")
    if not (isinstance(eps, (int, float)) and eps > 0):
        raise InputError(f"eps: expected a positive number, got {eps!r}")
    if isinstance(sign_splits, bool) or not isinstance(sign_splits, int) or sign_splits < 0:
        raise InputError(f"sign_splits: expected an integer >= 0, got {sign_splits!r}")
    system = CuspSystem(model, slice)
    ev = Evaluator(system)
    dlo, dhi, _ = search_domain(system, box)
    scale = split_scale(system, np.where(dhi > dlo, dhi - dlo, 1.0))
    nf = len(system.free)

    def singular(lo, hi):
        lo, hi, _, _ = box_filter(ev, lo, hi, tangency=False)
        return lo, hi

    slo, shi, c1 = _pave(ev, dlo, dhi, scale, eps, max_boxes, singular)
    plo, phi = slo[:, :nf], shi[:, :nf]
    n = len(dlo)
    empty = np.zeros((0, n))
    clo, chi, c2, split = empty, empty, True, (empty, empty, np.zeros(0, np.int8))
    if len(plo):
        occ = _Occupancy(plo, phi, dlo[:nf], dhi[:nf])

        def charac(lo, hi):
            lo, hi, _, _ = box_filter(ev, lo, hi, det=False)
            keep = occ.meets(lo[:nf].T, hi[:nf].T)
            return lo[:, keep], hi[:, keep]

        clo, chi, c2 = _pave(ev, dlo, dhi, scale, eps, max_boxes, charac)
        split = _split_by_sign(ev, clo, chi, nf, occ, det_sign_factor(system), scale,
                               sign_splits)
    names = [u.name for u in system.unknowns]
    return CharacteristicSets(names, names[:nf], (slo, shi), (plo, phi), (clo, chi),
                              c1 and c2, time.perf_counter() - t0,
                              split=split + _pose_boxes(ev, split[0], split[1]),
                              pose=model.pose_names)


def report_section(char):
    """(HTML section, JSON-able dict) describing the characteristic surfaces per det A sign,
    for :func:`intervalws.report` (which adds the figures): per sign, the number of boxes
    covering the characteristic surfaces of its aspects in each space, the undecided ones
    (in both signs' sets) and their share of the volume."""
    import html
    if not isinstance(char, CharacteristicSets):
        raise TypeError(f"characteristic=: expected the CharacteristicSets of "
                        f"iw.characteristic_surfaces, got {type(char).__name__}")
    data = dict(variables=list(char.variables), joints=list(char.joints),
                pose=list(char.pose), complete=char.complete, seconds=char.seconds,
                singular_boxes=len(char.singular_lower),
                projection_boxes=len(char.projection_lower),
                characteristic_boxes=len(char.characteristic_lower))
    rows = []
    if char.split_sign is not None:
        vol = np.prod(char.split_upper - char.split_lower, axis=1)
        und = char.split_sign == 0
        data["undecided_boxes"] = int(und.sum())
        data["undecided_volume_share"] = float(vol[und].sum() / vol.sum()) if len(vol) else 0.0
        for sgn, text in ((1, "det A &gt; 0"), (-1, "det A &lt; 0")):
            n = {sp: len(char.surface(sgn, sp)[0]) for sp in SPACES}
            data[f"sign {sgn:+d}"] = n
            rows.append(f"<tr><td>{text}</td><td>{n['configuration']}</td>"
                        f"<td>{n['workspace']}</td><td>{n['joint']}</td></tr>")
    status = "complete" if char.complete else "stopped by max_boxes (pending boxes kept)"
    table = ("<table><tr><th>aspects with</th><th>configuration boxes</th><th>workspace "
             "boxes</th><th>joint-space boxes</th></tr>" + "".join(rows) + "</table>"
             if rows else "<p>No per-sign split (computed from a joint-space paving).</p>")
    share = data.get("undecided_volume_share", 0.0)
    section = (f"<h2>Characteristic surfaces</h2><p>Outer enclosures ({status}): every "
               f"point of the characteristic surface of an aspect of sign s lies in the "
               f"boxes of sign s; {data.get('undecided_boxes', 0)} boxes of undecided det A "
               f"sign ({100 * share:.2g} % of the volume) are in both. Joint-space boxes are "
               f"boxes of the singularity projection ({data['projection_boxes']} boxes, "
               f"over {html.escape(', '.join(char.joints))}).</p>{table}")
    return section, data
