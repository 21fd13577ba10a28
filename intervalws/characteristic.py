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
  one. For an aspect WA whose boundary is singular, the characteristic surface
  ``g^-1(g(boundary of WA)) ∩ WA`` is contained in it (for every aspect at once: the boxes are
  not split per aspect). Boundaries made by joint limits or by faces of the pose box are not
  included (their images are faces of the joint box or of D).

From a joint-space :class:`~intervalws.paving.Paving` (``map_joint_space``), ``projection``
is the set of boxes without a certified count: a certified count is built from Krawczyk
sheets, on which det A cannot vanish, so those boxes hold no singular value.
"""

import time

import numpy as np

from .cuspboxes import Evaluator, box_filter, search_domain, split_scale
from .cusps import CuspSystem
from .errors import InputError
from .sheets import bisect_widest

__all__ = ["characteristic_surfaces", "CharacteristicSets"]


class CharacteristicSets:
    """Outer enclosures (see the module docstring): ``singular_lower/upper`` and
    ``characteristic_lower/upper`` over ``variables`` (free joints, then the DKP unknowns left
    after the linear elimination), ``projection_lower/upper`` over ``joints`` (the free
    joints). ``complete`` False when ``max_boxes`` stopped a paving (its pending boxes are
    kept, so the enclosure stays sound)."""

    def __init__(self, variables, joints, singular, projection, characteristic, complete,
                 seconds):
        self.variables = tuple(variables)
        self.joints = tuple(joints)
        self.singular_lower, self.singular_upper = singular
        self.projection_lower, self.projection_upper = projection
        self.characteristic_lower, self.characteristic_upper = characteristic
        self.complete = bool(complete)
        self.seconds = float(seconds)

    def projection_paving(self):
        """The projection boxes as a :class:`~intervalws.paving.Paving` (for plotting);
        overlapping boxes are kept as they are (plotting draws them)."""
        from .paving import Paving
        return Paving.from_boxes(self.projection_lower, self.projection_upper,
                                 variables=list(self.joints))

    def __repr__(self):
        return (f"<CharacteristicSets: {len(self.singular_lower)} singular, "
                f"{len(self.projection_lower)} projection, {len(self.characteristic_lower)} "
                f"characteristic boxes, complete={self.complete}>")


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


def characteristic_surfaces(paving_or_model, slice=None, box=None, eps=1 / 64,
                            max_boxes=2_000_000):
    """Enclosures of the singularity projections and characteristic surfaces.

    Parameters
    ----------
    paving_or_model : Model, or a joint-space Paving (then only the projection is returned:
        its boxes without a certified count)
    slice : dict, fixed joints (model input)
    box : dict name -> (lower, upper), search domain (model input)
    eps : float, relative to the domain: boxes not excluded at this width are kept
    max_boxes : int, limit per paving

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
    if len(plo):
        occ = _Occupancy(plo, phi, dlo[:nf], dhi[:nf])

        def charac(lo, hi):
            lo, hi, _, _ = box_filter(ev, lo, hi, det=False)
            keep = occ.meets(lo[:nf].T, hi[:nf].T)
            return lo[:, keep], hi[:, keep]

        clo, chi, c2 = _pave(ev, dlo, dhi, scale, eps, max_boxes, charac)
    else:
        clo, chi, c2 = np.zeros((0, len(dlo))), np.zeros((0, len(dlo))), True
    names = [u.name for u in system.unknowns]
    return CharacteristicSets(names, names[:nf], (slo, shi), (plo, phi), (clo, chi),
                              c1 and c2, time.perf_counter() - t0)
