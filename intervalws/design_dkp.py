"""The quantity ``"dkp_max"`` of :func:`intervalws.design.design_map`: the maximum number of
DKP solutions over generic free joints, for every design of a box.

The definition, the argument (refined Bezout bound above, certified joint points below) and
its hypotheses are in :mod:`intervalws.design`'s docstring. Here: :func:`bezout_bound` (the
upper bound, exact, sympy), :func:`dkp_system` (the DKP System with the design coordinates
and the free joints as parameters) and :func:`dkp_leaves` (one task: design boxes bisected
until their certified lower bound reaches the bound, or eps).
"""

import math

import numpy as np
import sympy

from .errors import InputError
from .exact import float_bounds
from .model import full_circles

__all__ = ["bezout_bound", "dkp_system", "dkp_leaves", "DKP_GRID_POINTS", "DKP_CANDIDATES",
           "DKP_REFINE"]

# joint points of the candidate grid in all (certified point counts at a
# design box's centre); candidates per box; sub-boxes per coordinate of the lower-bound
# refinement of a box at eps. Measured on rpr2prr_design (rho1 = 1): the 4-solution regions
# of the joint plane are thin (0.3 to 13 % of the joint torus), and a fixed joint point keeps
# 4 certified solutions over design boxes about 0.0125 to 0.025 wide, rarely 0.05
DKP_GRID_POINTS = 2304
DKP_CANDIDATES = 6
DKP_REFINE = 4
# pending boxes of a certified count over (design box x joint point) are bisected down to this
# width relative to the search domain (1e-3: measured, 1e-2 certifies fewer boxes)
DKP_SPLIT_REL = 1e-3
DKP_CHUNK = 20000        # parameter boxes per solver call
DKP_POOL = 8             # joint points kept that reached the bound (newest first)
DKP_GRID_EPS = 2         # the joint grid is searched on boxes at most this many eps wide


def bezout_bound(equations, unknowns, domain, periodic):
    """The refined Bezout bound of a square system, or (None, reason).

    Every unknown ``u`` that enters through ``sin(u)``/``cos(u)`` (after ``expand_trig``) is
    replaced by two unknowns ``s_u, c_u`` and the equation ``s_u^2 + c_u^2 - 1``; allowed
    when ``u`` is periodic or its domain is narrower than 2 pi (then ``u -> (c_u, s_u)`` is
    one-to-one on the domain) and ``u`` does not also appear outside ``sin``/``cos``. The
    equations must then be polynomials in the unknowns (coefficients: any expressions of
    the parameters). Returns (product of the total degrees, None)."""
    unknowns = list(unknowns)
    lo, hi = domain
    rep, circles, gens = {}, [], []
    for u, a, b in zip(unknowns, lo, hi):
        trig = [e for e in equations if any(u in f.free_symbols for f in
                                            sympy.sympify(e).atoms(sympy.sin, sympy.cos))]
        if not trig:
            gens.append(u)
            continue
        if str(u) not in periodic and not float(b) - float(a) < 2 * math.pi:
            return None, (f"{u} enters through sin/cos but is neither periodic nor bounded "
                          f"within one turn: u -> (cos u, sin u) is not one-to-one")
        s, c = sympy.Dummy(f"s_{u}"), sympy.Dummy(f"c_{u}")
        rep[sympy.sin(u)], rep[sympy.cos(u)] = s, c
        circles.append(s ** 2 + c ** 2 - 1)
        gens += [s, c]
    degree = 1
    for e in equations:
        x = sympy.expand(sympy.expand_trig(sympy.expand(sympy.sympify(e))))
        x = x.xreplace(rep)
        left = [u for u in unknowns if u in x.free_symbols and u not in gens]
        if left:
            return None, (f"equation {e}: {', '.join(map(str, left))} also appears outside "
                          f"sin/cos of itself (or in sin/cos of a compound argument)")
        try:
            p = sympy.Poly(x, *gens)
        except sympy.PolynomialError as err:
            return None, f"equation {e} is not polynomial in the unknowns ({err})"
        if p.is_zero:
            return None, f"equation {e} is identically 0"
        degree *= p.total_degree()
    return degree * 2 ** len(circles), None


def dkp_system(model, names, slice_):
    """The DKP System of ``dkp_max`` (parameters: the design coordinates, then the free
    joints; unknowns: pose + passive) and its info (Bezout bound, free-joint box)."""
    from .solve import System
    ps = model.parameter_symbols
    subs = {s: model.parameters[n] for n, s in ps.items() if n not in names}
    for k, v in slice_.items():
        subs[model.symbols[k]] = v
    free = [q for q in model.joints if q.name not in slice_ and q.name not in names]
    if not free:
        raise InputError(f"quantity 'dkp_max' needs at least one free joint (the maximum is "
                         f"taken over them); {model.name} has none with slice {sorted(slice_)} "
                         f"and design {names}")
    eqs = [sympy.sympify(e).xreplace(subs) for e in model.symbolic_equations]
    eqs += [sympy.sympify(e).xreplace(subs) for e in model.symbolic_constraints]
    unknowns = list(model.pose) + list(model.passive)
    dom = float_bounds([model.bounds[str(u)] for u in unknowns])
    periodic = full_circles(model, unknowns, model.bounds)
    bound, why = bezout_bound(eqs, unknowns, dom, periodic)
    if bound is None:
        raise InputError(f"quantity 'dkp_max' of {model.name} needs an upper bound on the "
                         f"number of DKP solutions (the refined Bezout bound of its "
                         f"equations written as polynomials in the unknowns, sin/cos of an "
                         f"angle u as s_u, c_u with s_u^2 + c_u^2 = 1), and there is none: "
                         f"{why}")
    params = [ps[n] if n in ps else model.symbols[n] for n in names] + free
    system = System(eqs, params, unknowns, dom, periodic=periodic)
    jlo, jhi = float_bounds([model.joint_limits[q.name] for q in free])
    jper = full_circles(model, free, model.joint_limits)
    info = dict(unknowns=[str(u) for u in unknowns], free_joints=[q.name for q in free],
                bezout_bound=int(bound), joint_lo=list(map(float, jlo)),
                joint_hi=list(map(float, jhi)),
                joint_periodic=[q.name in jper for q in free], periodic=list(periodic))
    return system, info


def _joint_grid(info):
    """The candidate joint points: a grid over the free-joint box (periodic joints: a turn
    without its end, the others: cell centres), ``DKP_GRID_POINTS`` points in all."""
    nj = len(info["free_joints"])
    n = max(4, int(round(DKP_GRID_POINTS ** (1.0 / nj))))
    axes = []
    for a, b, per in zip(info["joint_lo"], info["joint_hi"], info["joint_periodic"]):
        axes.append(np.linspace(a, b, n, endpoint=False) if per else
                    a + (np.arange(n) + 0.5) * (b - a) / n)
    mesh = np.meshgrid(*axes, indexing="ij")
    return np.stack([m.ravel() for m in mesh], axis=1), (n,) * nj


def _counts(system, plo, phi, split_rel):
    """Certified DKP counts on parameter boxes (columns), -1 where not certified or where a
    sheet is not proved inside the open search domain (a root on a face would put the joint
    on the characteristic set)."""
    from .paver import solve_boxes
    from .solve import SolveState
    K = plo.shape[1]
    if K == 0:
        return np.zeros(0, np.int64)
    out = np.empty(K, np.int64)
    bounded = system.period == 0
    for a in range(0, K, DKP_CHUNK):
        pl, ph = plo[:, a:a + DKP_CHUNK], phi[:, a:a + DKP_CHUNK]
        k = pl.shape[1]
        states = [SolveState.initial(bp, k) for bp, _ in system.blocks]
        ns, npd, sh, _ = solve_boxes(system, pl, ph, states, np.full(k, split_rel), 64)
        owner, _, _, klo, khi = sh
        inside = np.all((klo[bounded] > system.domain_lo[bounded, None]) &
                        (khi[bounded] < system.domain_hi[bounded, None]), axis=0)
        bad = np.bincount(owner[~inside], minlength=k) > 0
        out[a:a + k] = np.where((npd == 0) & ~bad, ns, -1)
    return out


def _depth(mask, periodic):
    """Per grid point of ``mask`` (K, *shape): how many erosions by the unit cube (periodic
    axes wrapped) it survives (0 outside the mask)."""
    depth = np.zeros(mask.shape, np.int64)
    cur = mask.copy()
    for _ in range(max(mask.shape[1:]) // 2):
        depth += cur
        nxt = cur.copy()
        for ax, per in enumerate(periodic, start=1):
            for sh in (1, -1):
                r = np.roll(cur, sh, axis=ax)
                if not per:
                    idx = [slice(None)] * cur.ndim
                    idx[ax] = 0 if sh == 1 else -1
                    r[tuple(idx)] = False
                nxt &= r
        if not nxt.any():
            break
        cur = nxt
    return depth.reshape(mask.shape[0], -1)


def _candidates(counts, shape, periodic, k):
    """Per row of ``counts`` (boxes x grid points): grid indices, deepest inside their
    region of the grid first: ``k`` with the row's largest count, then ``k // 2`` with the
    next count (a fallback for the lower bound); -1: none."""
    K = counts.shape[0]
    top = counts.max(axis=1)
    second = np.where(counts < top[:, None], counts, -1).max(axis=1)
    out = []
    for level, n in ((top, k), (second, k // 2)):
        depth = _depth((counts == level[:, None]).reshape((K,) + shape), periodic)
        order = np.argsort(-depth, axis=1, kind="stable")[:, :n]
        ok = (np.take_along_axis(depth, order, axis=1) > 0) & (level[:, None] >= 0)
        out.append(np.where(ok, order, -1))
    return np.hstack(out)


def _certify(system, lo, hi, q):
    """(K, P) certified counts over (design box k) x (joint point q_p)."""
    K, P = lo.shape[0], q.shape[0]
    if K == 0 or P == 0:
        return np.full((K, P), -1, np.int64)
    plo = np.hstack([np.repeat(lo, P, axis=0), np.tile(q, (K, 1))]).T
    phi = np.hstack([np.repeat(hi, P, axis=0), np.tile(q, (K, 1))]).T
    return _counts(system, plo, phi, DKP_SPLIT_REL).reshape(K, P)


class _Lower:
    """Certified lower bounds of the maximum on design boxes: the largest count certified
    over (box x joint point) for joint points from a pool (the points that reached the
    bound on earlier boxes of the task, newest first), then from the certified point counts
    on the joint grid at the centre of the boxes where ``grid`` (bool or (K,) bool) holds)."""

    def __init__(self, system, info):
        self.system, self.bound = system, info["bezout_bound"]
        self.grid, self.shape = _joint_grid(info)
        self.periodic = info["joint_periodic"]
        self.pool = np.zeros((0, self.grid.shape[1]))

    def _remember(self, q):
        if q.shape[0]:
            keep = [r for r in self.pool if not np.any(np.all(q == r, axis=1))]
            self.pool = np.vstack([q] + keep)[:DKP_POOL]

    def __call__(self, lo, hi, grid=True, extra=None):
        K = lo.shape[0]
        q = self.pool if extra is None else np.vstack([self.pool, extra])
        c = _certify(self.system, lo, hi, q)
        best = c.max(axis=1) if q.shape[0] else np.full(K, -1, np.int64)
        rest = np.nonzero((best < self.bound) & grid)[0]
        self.cand = np.full((K, DKP_CANDIDATES + DKP_CANDIDATES // 2), -1, np.int64)
        if rest.size:
            J = self.grid.shape[0]
            ctr = 0.5 * lo[rest] + 0.5 * hi[rest]
            pts = np.hstack([np.repeat(ctr, J, axis=0), np.tile(self.grid, (rest.size, 1))]).T
            pc = _counts(self.system, pts, pts, 1e-5).reshape(rest.size, J)
            cand = _candidates(pc, self.shape, self.periodic, DKP_CANDIDATES)
            self.cand[rest] = cand
            rows, cols = np.nonzero(cand >= 0)
            qq = self.grid[cand[rows, cols]]
            cc = _counts(self.system, np.hstack([lo[rest][rows], qq]).T,
                         np.hstack([hi[rest][rows], qq]).T, DKP_SPLIT_REL)
            np.maximum.at(best, rest[rows], cc)
            self._remember(qq[cc >= self.bound][:DKP_POOL])
        return best

    def refined(self, lo, hi):
        """Lower bounds of boxes from ``DKP_REFINE``^d sub-boxes each (every design lies in
        one: the box's bound is the smallest of its sub-boxes'), with the pool and the
        candidates of the box's own grid (no grid per sub-box)."""
        K, d = lo.shape
        R = DKP_REFINE
        t = np.stack(np.meshgrid(*[np.arange(R)] * d, indexing="ij"), -1).reshape(-1, d)
        w = hi - lo
        slo = (lo[:, None, :] + w[:, None, :] * (t / R)[None]).reshape(-1, d)
        shi = (lo[:, None, :] + w[:, None, :] * ((t + 1) / R)[None]).reshape(-1, d)
        last = np.broadcast_to(t == R - 1, (K,) + t.shape).reshape(-1, d)
        shi = np.where(last, np.repeat(hi, t.shape[0], axis=0), shi)
        out = np.empty(K, np.int64)
        cands = self.cand
        for k in range(K):
            cand = cands[k][cands[k] >= 0]
            sl = slice(k * t.shape[0], (k + 1) * t.shape[0])
            out[k] = self(slo[sl], shi[sl], grid=False, extra=self.grid[cand]).min()
        return out


def dkp_leaves(system, info, lo, hi, eps):
    """Pave one design task for ``dkp_max``: boxes bisected (every coordinate wider than
    eps halved) until the certified lower bound reaches the Bezout bound or the box is at
    eps (then refined once into sub-boxes). Returns (lower, upper, count, lower bound)."""
    bound = info["bezout_bound"]
    lower_of = _Lower(system, info)
    L, H = np.asarray(lo, float)[None], np.asarray(hi, float)[None]
    low = np.full(1, -1, np.int64)
    out = []
    while L.shape[0]:
        final = np.all(H - L <= eps, axis=1)
        low = np.maximum(low, lower_of(L, H, grid=np.all(H - L <= DKP_GRID_EPS * eps, axis=1)))
        ref = np.nonzero(final & (low < bound))[0]
        if ref.size:
            lower_of.cand = lower_of.cand[ref]
            low[ref] = np.maximum(low[ref], lower_of.refined(L[ref], H[ref]))
        if np.any(low > bound):
            raise RuntimeError(f"dkp_max: a certified count {low.max()} exceeds the Bezout "
                               f"bound {bound}")
        leaf = final | (low >= bound)
        out.append((L[leaf], H[leaf], low[leaf]))
        L, H, low = L[~leaf], H[~leaf], low[~leaf]
        if L.shape[0]:
            wide = H - L > eps
            mid = 0.5 * L + 0.5 * H
            kids = np.stack(np.meshgrid(*[[0, 1]] * L.shape[1], indexing="ij"),
                            -1).reshape(-1, L.shape[1]) == 1
            nl, nh, nlow = [], [], []
            for k in kids:
                keep = ~np.any(k & ~wide, axis=1)      # upper halves of wide coordinates only
                nl.append(np.where(k & wide, mid, L)[keep])
                nh.append(np.where(~k & wide, mid, H)[keep])
                nlow.append(low[keep])
            L, H, low = np.vstack(nl), np.vstack(nh), np.concatenate(nlow)
    lower = np.vstack([o[0] for o in out])
    upper = np.vstack([o[1] for o in out])
    lowb = np.concatenate([o[2] for o in out])
    count = np.where(lowb >= bound, bound, -1)
    return lower, upper, count.astype(np.int32), lowb.astype(np.int32)
