"""The quantity ``"aspects"`` of :func:`intervalws.design.design_map`: the number of aspects
of a design, certified for every design of a set of design cells.

Definition
----------
For a model whose reduced DKP has ONE unknown ``phi`` after the linear elimination of
:func:`intervalws.cusps.eliminate_linear`, with exactly two free joints ``a2, a3`` and all
three periodic over the whole circle (``rpr2prr_design``: ``x = L2 cos a3 - cos phi``,
``y = L2 sin a2 - b sin phi``, ``S2``, ``S3`` explicit), the configurations of a design ``d``
(and slice, e.g. rho1 = 1) are the surface ``M_d = {f = 0}`` of the torus
``T^3 = (phi, a2, a3)``, ``f`` the remaining equation with the eliminated unknowns substituted
(for ``rpr2prr_design`` ``f = (L2 cos a3 - cos phi)^2 + (L2 sin a2 - b sin phi)^2 - rho1^2``).
The eliminated unknowns are explicit, so ``M_d`` is the configuration set itself, provided
no configuration leaves the model's bounds (the guards, checked below). ``det A = c f_phi``
with a constant ``c != 0`` (checked exactly with sympy when the system is built: the
elimination uses constant pivots). With ``g = f_phi`` and ``S_d = {f = 0, g = 0}`` (the
parallel singularities), ``aspects(d)`` is the number of connected components of
``M_d \\ S_d`` (``det A != 0`` only, as source 000's slide "Aspects": "RPR-2PRR: 2 aspects").

The argument
------------
Stage A, REGULAR design cells (the task box is cut into dyadic cells no wider than eps).
Over ``T^3 x cell`` the following sets are proved empty by :func:`intervalws.setinv.pave_set`
(natural + mean-value form, one kernel with the outputs ``f, f_phi, f_a2, f_a3, f_phiphi, m``
and the guards), every non-OUTSIDE leaf marking the cells its closed design projection
touches as non-regular:

* (i)  ``{f = f_phi = f_a2 = f_a3 = 0}``: ``M_d`` is a smooth surface for every d of the cell;
* (ii) ``{f = f_phi = f_phiphi = m = 0}``, ``m = f_a2 f_phia3 - f_a3 f_phia2``: on ``S_d``
  the gradients of ``f`` and ``f_phi`` are independent (at ``f_phi = 0``,
  ``grad f = (0, f_a2, f_a3) != 0`` by (i), and ``grad f x grad f_phi =
  (m, f_a3 f_phiphi, -f_a2 f_phiphi)`` vanishes iff ``m = f_phiphi = 0``);
* (iii) for every eliminated unknown ``u`` with finite bounds ``[l, h]``:
  ``{f = 0, (u - l)(h - u) <= 0}``: every configuration lies strictly inside the bounds.

Then the projection of ``(M~, S~)`` (over ``T^3 x cell``) onto the cell is a proper
submersion on ``M~`` and on ``S~`` (``T^3`` compact without faces: all three unknowns are
periodic); Ehresmann's theorem for the pair makes ``(M_d, S_d)`` isotopic over a connected set
of regular cells (closed cells: a union of face-adjacent ones is connected), so
``aspects(d)`` is constant on every component of regular cells of a task.

Stage B, the count at ONE design ``d0`` per component (a point off the centre of its first
cell, ``_SPOT``, else of up to ``CANDIDATES - 1`` other cells; else -1 for the component):

1. An aspect ``C`` has a compact closure with ``g = 0`` on its boundary, so ``|g|`` reaches its
   maximum over ``cl(C)`` inside ``C``: a critical point of ``g|M`` (off ``S``: by stage A
   ``d(g|M) != 0`` on ``S``).
2. All critical points of ``g|M`` at ``d0``, certified complete: the roots of the square
   system ``G = {f, g_phi f_a2 - g_a2 f_phi, g_phi f_a3 - g_a3 f_phi}`` on ``T^3`` (Krawczyk
   sheets of :func:`intervalws.paver.solve_boxes`, the rest of ``T^3`` excluded). A root of
   ``G`` with ``f_phi != 0`` is a critical point; one with ``f_phi = 0`` is a cusp
   (``g_phi = f_phiphi = 0`` since ``(f_a2, f_a3) != 0``). Each root enclosure ``K`` is
   classified in ``mpmath.iv``: ``0 notin g(K)``: a critical point; else a cusp, proved by
   Krawczyk on ``{f, f_phi, f_phiphi}`` in the sheet's box (it holds one root of ``G``, and a
   cusp is one), or the design fails.
3. Index of each critical point (``mpmath.iv`` on ``K``): ``lambda = g_phi / f_phi``,
   ``H`` the Hessian of ``g - lambda f``, tangent basis ``t1 = (-f_a2, f_phi, 0)``,
   ``t2 = (-f_a3, 0, f_phi)``, ``Q = (t_i^T H t_j)``: negative definite: local max, positive
   definite: local min, ``det Q < 0``: saddle, else the design fails. So every critical point
   is nondegenerate, and the maximum of ``g`` over ``cl(C)`` of an aspect with ``g > 0`` is a
   local max in ``C`` (for ``g < 0`` the minimum, a local min).
4. Separation: ``pave_set`` at ``d0`` of ``{f = 0, f_phi >= 0}`` over ``T^3`` (same kernel).
   Its non-OUTSIDE leaves cover ``M+ = M ∩ {g > 0}`` (a leaf holding a point of ``M+`` is
   not OUTSIDE); their components ``U`` (face adjacency, which joins all the leaves around a
   point, plus the seam of each angle glued with closed contact: merging more is safe) each
   hold whole aspects. A local max with ``g > 0`` lies in the ``U`` whose leaves meet its
   enclosure (several: the design fails). A ``U`` with no max holds no aspect (each aspect
   holds one).
5. Connection: the maxima of one ``U`` are proved in one aspect by GRAPH SEGMENTS on an
   ``N^3`` grid of ``T^3`` (``GRID``): in direction ``k`` a column of consecutive cells on
   which ``f_k`` has one strict sign ``s`` and ``g`` the strict sign of the side, between a
   face where ``f`` has the strict sign ``-s`` and the next face with ``+s``; ``M`` meets
   the column in the graph of a continuous function over its whole rectangle (connected,
   inside ``M+``), and in nothing else. Two segments of one direction and sign in
   neighbouring columns whose cell ranges overlap share a point (on the common face ``f``
   is strictly monotone along ``k`` over the union of the ranges: one root); segments
   through one cell where ``f`` has opposite strict signs at two corners share that cell's
   point of ``M``. A max lies on every segment through a cell its enclosure meets (every
   such cell must have one). So a ``U`` whose maxima are all in one class of joined
   segments holds exactly one aspect. Otherwise the separation eps is halved and ``N``
   doubled (``REFINE`` times), else the design fails. The same for ``g < 0`` and local
   minima; ``aspects(d0)`` = the number of ``U`` of both signs holding extrema.
"""

import math

import mpmath
import numpy as np
import sympy
from sympy.printing.pycode import MpmathPrinter

from .errors import InputError
from .exact import float_bounds, float_down, float_up
from .model import full_circles

__all__ = ["AspectSystem", "aspect_system", "regular_cells", "aspects_at", "aspect_leaves",
           "ANGLE_EPS"]

# angle eps of the stage-A paving (T^3 x task box) and its design eps (cell width /
# CELL_PAVE); measured on rpr2prr_design, rho1 = 1, b in [1.8, 2.3] x L2 in [0.9, 1.4] (cells
# 0.03125) / b, L2 in [1, 2]: regular cells 59.8 / 82.7 % at (0.05, 2), 71.5 / 91.4 % at
# (0.0125, 8), 77.0 / 91.8 % at (0.003, 16), each 0.5-2 s (a finer angle eps excludes sooner)
ANGLE_EPS = 0.003
CELL_PAVE = 16
# angle eps of the separation paving at d0 (halved on refinement)
SEPARATION_EPS = 0.1
REFINE = 1               # refinements (separation eps halved, graph grid doubled)
CANDIDATES = 3           # cells of a component tried for its count
SOLVE_SPLIT = 1e-7       # split_rel of the critical-point solve
SOLVE_ROUNDS = 400
_IV = ("sin", "cos", "pi")


def _lambdify_iv(args, exprs):
    """exprs as a function of mpmath.iv intervals (exact rationals printed as quotients)."""
    printer = MpmathPrinter({"fully_qualified_modules": False, "inline": True,
                             "allow_unknown_functions": False})
    ns = {n: getattr(mpmath.iv, n) for n in _IV}
    ns["mpf"] = mpmath.iv.mpf
    for e in exprs:
        if e.atoms(sympy.Float):
            raise InputError("quantity 'aspects': a floating-point constant in the equations; "
                             "give exact numbers")
    return sympy.lambdify(args, exprs, modules=[ns], printer=printer)


def _compact_equation(model, eqs, elim):
    """The one remaining equation with the eliminated unknowns substituted, unexpanded
    (a sum of squares stays one: a tighter interval form than the expanded one)."""
    sub = dict(elim)
    rest = [e.xreplace(sub) for e in eqs]
    left = [e for e in rest if sympy.expand(e) != 0]
    if len(left) != 1:
        raise NotImplementedError(f"quantity 'aspects' of {model.name}: {len(left)} equations "
                                  f"left after the elimination, expected 1")
    return left[0]


class AspectSystem:
    """The functions of the aspects argument for one model, design coordinates and slice.

    ``variables`` = (phi, a2, a3, coordinates): the coordinates are the design names and the
    slice joints in the model's order (a slice joint is a coordinate with a degenerate
    range), so a slice and a 3-D design share one kernel. ``exprs`` = (f, f_phi, f_a2, f_a3,
    f_phiphi, m, guard products...)."""

    def __init__(self, model, names, slice_):
        from .cusps import eliminate_linear
        self.model = model
        ps = model.parameter_symbols
        order = [n for n in list(model.parameters) + list(model.joint_names)
                 if n in names or n in slice_]
        self.coord_names = order
        self.coords = [ps[n] if n in ps else model.symbols[n] for n in order]
        self.fixed = {k: v for k, v in slice_.items()}
        self.design_index = [order.index(n) for n in names]
        subs = {s: model.parameters[n] for n, s in ps.items() if n not in order}
        eqs = [sympy.sympify(e).xreplace(subs) for e in model.symbolic_equations]
        eqs += [sympy.sympify(e).xreplace(subs) for e in model.symbolic_constraints]
        free = [q for q in model.joints if q.name not in order]
        F, dkp, elim = eliminate_linear(eqs, model.dkp_unknowns)
        why = None
        if len(dkp) != 1:
            why = f"the reduced DKP has {len(dkp)} unknowns (needs 1)"
        elif len(free) != 2:
            why = (f"{len(free)} free joints ({', '.join(q.name for q in free) or 'none'}) "
                   f"with slice {sorted(slice_)} and design {list(names)} (needs exactly 2)")
        table = dict(model.joint_limits)
        table.update(model.bounds)
        self.unknowns = list(dkp) + free if why is None else []
        if why is None:
            per = full_circles(model, self.unknowns, table)
            if len(per) != 3:
                why = (f"the reduced unknowns {', '.join(map(str, self.unknowns))} are not "
                       f"all periodic over the whole circle (periodic: {list(per)})")
        if why is not None:
            raise NotImplementedError(
                f"quantity 'aspects' of {model.name}: {why}; the certified count (isotopy "
                f"over design cells, critical points of det A on a compact surface of the "
                f"torus) is implemented for a reduced DKP of one periodic unknown with two "
                f"free periodic joints")
        phi, a2, a3 = self.unknowns
        f = _compact_equation(model, eqs, elim)
        if sympy.expand(f - F[0]) != 0:
            raise NotImplementedError(f"quantity 'aspects' of {model.name}: the reduced "
                                      f"equation is not the substituted one")
        self.c = _det_factor(model, eqs, elim, f, phi)
        fp, f2, f3 = (sympy.diff(f, v) for v in (phi, a2, a3))
        fpp = sympy.diff(fp, phi)
        m = f2 * sympy.diff(fp, a3) - f3 * sympy.diff(fp, a2)
        self.f, self.g = f, fp
        self.guards = []
        for u, e in elim:
            lo, hi = float_bounds([table[str(u)]])
            lo, hi = float(lo[0]), float(hi[0])
            if math.isfinite(lo) and math.isfinite(hi):
                # the exact bounds (float_bounds widened them: a guard on those would admit
                # a configuration an ulp beyond the model's bound)
                elo, ehi = (sympy.sympify(v) for v in table[str(u)])
                self.guards.append((str(u), e, elo, ehi))
            elif math.isfinite(lo) or math.isfinite(hi):
                raise NotImplementedError(f"quantity 'aspects' of {model.name}: {u} has a "
                                          f"one-sided bound")
        self.variables = [phi, a2, a3] + self.coords
        self.exprs = [f, fp, f2, f3, fpp, m] + [(e - lo) * (hi - e)
                                                for _, e, lo, hi in self.guards]
        self._system = self._iv = self._pk = None
        self.info = dict(unknowns=[str(u) for u in self.unknowns],
                         coordinates=list(order), f=str(f), det_factor=str(self.c),
                         guards=[g[0] for g in self.guards], method="aspects")

    def box(self, lo, hi):
        """The pave_set box of T^3 x (design box lo, hi) x slice values."""
        out = [(-sympy.pi, sympy.pi)] * 3
        for n in self.coord_names:
            if n in self.fixed:
                out.append((self.fixed[n], self.fixed[n]))
            else:
                j = self.design_index.index(self.coord_names.index(n))
                out.append((float(lo[j]), float(hi[j])))
        return out

    def point(self, d0):
        """The full coordinate vector (exact sympy numbers) of the design point d0."""
        out = []
        for n in self.coord_names:
            if n in self.fixed:
                out.append(sympy.sympify(self.fixed[n]))
            else:
                out.append(sympy.Rational(repr(float(d0[self.design_index.index(
                    self.coord_names.index(n))]))))
        return out

    def y(self, which):
        """Targets of pave_set for the sets of the argument (unused outputs: anything)."""
        inf = math.inf
        y = [(-inf, inf)] * len(self.exprs)
        zero = (0.0, 0.0)
        if which == "i":
            y[0] = y[1] = y[2] = y[3] = zero
        elif which == "ii":
            y[0] = y[1] = y[4] = y[5] = zero
        elif which == "+":
            y[0], y[1] = zero, (0.0, inf)
        elif which == "-":
            y[0], y[1] = zero, (-inf, 0.0)
        else:                               # guard k violated
            y[0], y[6 + which] = zero, (-inf, 0.0)
        return y

    @property
    def system(self):
        """The square System G of the critical points of g|M (parameters: the coordinates)."""
        if self._system is None:
            from .solve import System
            phi, a2, a3 = self.unknowns
            f, g = self.f, self.g
            fp, f2, f3 = (sympy.diff(f, v) for v in (phi, a2, a3))
            gp, g2, g3 = (sympy.diff(g, v) for v in (phi, a2, a3))
            G = [f, gp * f2 - g2 * fp, gp * f3 - g3 * fp]
            pi = float(np.pi)
            self._system = System(G, self.coords, self.unknowns,
                                  (np.array([-pi] * 3), np.array([pi] * 3)),
                                  periodic=[str(u) for u in self.unknowns])
        return self._system

    def iv(self):
        """mpmath.iv functions of (unknowns, coordinates): g, the cusp system and its
        Jacobian, and the tangent Hessian Q (entries q11, q12, q22)."""
        if self._iv is None:
            U = self.unknowns
            f, g = self.f, self.g
            cusp = [f, g, sympy.diff(g, U[0])]
            J = [sympy.diff(e, u) for e in cusp for u in U]
            lam = sympy.Symbol("_lam")
            L = g - lam * f
            H = sympy.Matrix(3, 3, lambda i, j: sympy.diff(L, U[i], U[j]))
            fp, f2, f3 = (sympy.diff(f, v) for v in U)
            t1 = sympy.Matrix([-f2, fp, 0])
            t2 = sympy.Matrix([-f3, 0, fp])
            Q = [(t1.T * H * t1)[0], (t1.T * H * t2)[0], (t2.T * H * t2)[0]]
            args = list(U) + self.coords
            self._iv = dict(g=_lambdify_iv(args, [g, fp, sympy.diff(g, U[0])]),
                            cusp=_lambdify_iv(args, cusp), cuspJ=_lambdify_iv(args, J),
                            Q=_lambdify_iv(args + [lam], Q))
        return self._iv


def _det_factor(model, eqs, elim, f, phi):
    """The constant c of det A = c f_phi on the configurations (exact, sympy); raises when
    the ratio is not a nonzero constant."""
    X = list(model.dkp_unknowns)
    A = sympy.Matrix(eqs[:len(X)]).jacobian(X) if len(eqs) == len(X) else None
    if A is None:
        raise NotImplementedError(f"quantity 'aspects' of {model.name}: the DKP is not square")
    det = sympy.expand(A.det(method="berkowitz").xreplace(dict(elim)))
    fp = sympy.expand(sympy.diff(f, phi))
    c = sympy.cancel(det / fp) if fp != 0 else None
    if c is None or c.free_symbols or c == 0:
        raise NotImplementedError(f"quantity 'aspects' of {model.name}: det A is not a "
                                  f"nonzero constant times f_phi after the elimination")
    if sympy.expand(det - c * fp) != 0:
        raise NotImplementedError(f"quantity 'aspects' of {model.name}: det A != c f_phi")
    return c


_CACHE = {}


def aspect_system(model, names, slice_):
    """The AspectSystem (cached per process) and its info dict."""
    key = (model.name, str(model.file), tuple(sorted(model.parameters.items())),
           tuple(names), tuple(sorted((k, str(v)) for k, v in slice_.items())))
    if key not in _CACHE:
        s = AspectSystem(model, names, slice_)
        _CACHE[key] = (s, s.info)
    return _CACHE[key]


# ----------------------------------------------------------------------------------------
# stage A: regular cells
# ----------------------------------------------------------------------------------------

def cell_edges(lo, hi, eps):
    """Dyadic cell edges of each design coordinate of a task: 2^k equal cells no wider than
    eps (the last edge exactly ``hi``)."""
    out = []
    for a, b, e in zip(lo, hi, eps):
        k = max(0, math.ceil(math.log2((b - a) / e) - 1e-12))
        n = 2 ** k
        ed = np.array([a + (b - a) * (i / n) for i in range(n + 1)])
        ed[0], ed[-1] = a, b
        out.append(ed)
    return out


def _mark(bad, edges, dlo, dhi):
    """Mark (in place) every cell whose closed box meets one of the closed boxes dlo, dhi."""
    rng = []
    for j, ed in enumerate(edges):
        n = len(ed) - 1
        i0 = np.clip(np.searchsorted(ed, dlo[:, j], "left") - 1, 0, n - 1)
        i1 = np.clip(np.searchsorted(ed, dhi[:, j], "right") - 1, 0, n - 1)
        rng.append((i0, i1))
    for k in range(dlo.shape[0]):
        bad[tuple(slice(r[0][k], r[1][k] + 1) for r in rng)] = True


def regular_cells(asys, lo, hi, eps, angle_eps=ANGLE_EPS):
    """Stage A over one task: (edges, regular (n1, .., nd) bool, leaves paved)."""
    from .setinv import pave_set, OUTSIDE
    edges = cell_edges(lo, hi, eps)
    bad = np.zeros([len(e) - 1 for e in edges], bool)
    box = asys.box(lo, hi)
    pe = [angle_eps] * 3
    for n in asys.coord_names:
        if n in asys.fixed:
            pe.append(1.0)
        else:
            j = asys.design_index.index(asys.coord_names.index(n))
            pe.append((edges[j][1] - edges[j][0]) / CELL_PAVE)
    cols = [3 + i for i in asys.design_index]
    n_leaves = 0
    for which in ["i", "ii"] + list(range(len(asys.guards))):
        p = pave_set(asys.exprs, asys.variables, box, asys.y(which), pe, ratio=0.5)
        keep = p.status != OUTSIDE
        n_leaves += len(p.status)
        if keep.any():
            _mark(bad, edges, p.lower[keep][:, cols], p.upper[keep][:, cols])
    return edges, ~bad, n_leaves


# ----------------------------------------------------------------------------------------
# stage B: the count at one design
# ----------------------------------------------------------------------------------------

def _critical_roots(asys, clo, chi):
    """The certified roots of G for the coordinates in [clo, chi] (floats): (sheet boxes lo,
    hi, enclosures klo, khi), (3, S) arrays, or None when the solve is not complete."""
    from .paver import solve_boxes
    from .solve import SolveState
    system = asys.system
    states = [SolveState.initial(bp, 1) for bp, _ in system.blocks]
    ns, npd, sh, _ = solve_boxes(system, clo[:, None], chi[:, None], states,
                                 np.full(1, SOLVE_SPLIT), SOLVE_ROUNDS)
    if npd[0] != 0:
        return None
    owner, slo, shi, klo, khi = sh
    if slo.shape[1] != ns[0]:
        return None
    return slo, shi, klo, khi


def _iv_box(lo, hi):
    return [mpmath.iv.mpf([float(a), float(b)]) for a, b in zip(lo, hi)]


def _cusp_in(fn, box, coords):
    """Krawczyk (mpmath.iv) proves a root of the cusp system {f, f_phi, f_phiphi} in the
    box (unknowns lo, hi): True, else False."""
    iv = mpmath.iv
    X = _iv_box(*box)
    mid = [x.mid for x in X]
    c = coords
    Jm = fn["cuspJ"](*[iv.mpf(v) for v in mid], *c)
    try:
        Y = mpmath.matrix([[float(Jm[3 * i + j].mid) for j in range(3)]
                           for i in range(3)]) ** -1
    except ZeroDivisionError:
        return False
    Fm = fn["cusp"](*[iv.mpf(v) for v in mid], *c)
    JX = fn["cuspJ"](*X, *c)
    for i in range(3):
        acc = iv.mpf(mid[i])
        for j in range(3):
            acc -= iv.mpf(Y[i, j]) * Fm[j]
        for j in range(3):
            s = iv.mpf(1 if i == j else 0)
            for t in range(3):
                s -= iv.mpf(Y[i, t]) * JX[3 * t + j]
            acc += s * (X[j] - iv.mpf(mid[j]))
        if not (acc.a > X[i].a and acc.b < X[i].b):
            return False
    return True


def _classify(asys, roots, coords):
    """Per root of G: +1 local max with g > 0, -1 local min with g < 0, 0 anything else that
    is proved (a saddle, a cusp, a max with g < 0, a min with g > 0); None when one root
    cannot be classified."""
    fn = asys.iv()
    slo, shi, klo, khi = roots
    c = coords
    kinds = []
    for s in range(klo.shape[1]):
        K = _iv_box(klo[:, s], khi[:, s])
        g, fp, gp = fn["g"](*K, *c)
        if g.a <= 0 <= g.b:
            lo = np.maximum(slo[:, s], klo[:, s] - 1e-9 * (1 + np.abs(klo[:, s])))
            hi = np.minimum(shi[:, s], khi[:, s] + 1e-9 * (1 + np.abs(khi[:, s])))
            if not _cusp_in(fn, (lo, hi), coords):
                return None
            kinds.append(0)
            continue
        lam = gp / fp
        q11, q12, q22 = fn["Q"](*K, *c, lam)
        det = q11 * q22 - q12 * q12
        if det.b < 0:
            kinds.append(0)                 # saddle
        elif det.a > 0 and (q11.b < 0 or q11.a > 0):
            mx = q11.b < 0
            kinds.append(1 if mx and g.a > 0 else -1 if not mx and g.b < 0 else 0)
        else:
            return None
    return kinds


def _seam_pairs(lower, upper, lo_edge, hi_edge):
    """Pairs of boxes on the two sides of the seam of each angle (0..2) whose other
    coordinates meet (closed): the gluing of the torus."""
    I, J = [], []
    d = lower.shape[1]
    for t in range(3):
        a = np.nonzero(lower[:, t] <= lo_edge[t])[0]
        b = np.nonzero(upper[:, t] >= hi_edge[t])[0]
        if not a.size or not b.size:
            continue
        ok = np.ones((a.size, b.size), bool)
        for s in range(d):
            if s != t:
                ok &= (lower[a, s][:, None] <= upper[b, s][None, :]) & \
                      (lower[b, s][None, :] <= upper[a, s][:, None])
        ii, jj = np.nonzero(ok)
        I.append(a[ii])
        J.append(b[jj])
    if not I:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    return np.concatenate(I), np.concatenate(J)


def _components(p):
    """Components of the non-OUTSIDE leaves of a pave_set over T^3 (faces, seams glued):
    (boxes lo, hi (n, 3), labels (n,))."""
    from .graph import adjacency, float_boxes_to_int, union_find_components
    from .setinv import OUTSIDE
    keep = p.status != OUTSIDE
    lo, hi = p.lower[keep][:, :3], p.upper[keep][:, :3]
    if lo.shape[0] == 0:
        return lo, hi, np.zeros(0, np.int64)
    ilo, ihi = float_boxes_to_int(lo, hi)
    # float_boxes_to_int keeps the degenerate coordinates out: only the angles are used
    i, j = adjacency(ilo, ihi)
    si, sj = _seam_pairs(lo, hi, p.lower[:, :3].min(axis=0), p.upper[:, :3].max(axis=0))
    labels = union_find_components(lo.shape[0], np.concatenate([i, si]),
                                   np.concatenate([j, sj]))
    return lo, hi, labels


def _owner(lo, hi, labels, klo, khi):
    """The label of the component whose boxes meet the enclosure klo, khi (mod 2 pi), or
    None when none or several do."""
    two_pi = 2 * math.pi
    hit = np.zeros(lo.shape[0], bool)
    for sh in np.array(np.meshgrid(*[[-1, 0, 1]] * 3, indexing="ij")).reshape(3, -1).T:
        a = klo + sh * two_pi - 1e-9
        b = khi + sh * two_pi + 1e-9
        hit |= np.all((lo <= b) & (hi >= a), axis=1)
    labs = np.unique(labels[hit])
    return int(labs[0]) if labs.size == 1 else None


# ----------------------------------------------------------------------------------------
# stage B, step 4: certified connections (graph cells)
# ----------------------------------------------------------------------------------------

_TINY = 5e-324          # the smallest positive double: y = (_TINY, inf) proves "> 0"


def _statuses(asys, lo, hi, y):
    """pave_set statuses (natural form, no split) of the boxes lo, hi (n, nvars)."""
    from . import _numba
    from .codegen import PredicateKernel
    if asys._pk is None:
        asys._pk = PredicateKernel(asys.exprs, asys.variables, False, candidates=True)
    n = lo.shape[0]
    st = np.empty(n + 1, np.int8)
    kd = np.empty(n + 1, np.int64)
    y = np.asarray(y, float)
    if n:
        _numba.call(asys._pk.fn, n, np.ascontiguousarray(lo.T), np.ascontiguousarray(hi.T),
                    y[:, 0].copy(), y[:, 1].copy(), np.full(lo.shape[1], np.inf), st, kd)
    return st[:n] & 7


def _edges(N):
    """Cell edges of one angle: N cells covering [-pi, pi] (the ends enclose -pi, pi)."""
    e = np.linspace(-math.pi, math.pi, N + 1)
    e[0], e[-1] = float_down(-sympy.pi), float_up(sympy.pi)
    return e


def _positive(asys, lo, hi, k, sign):
    """Boxes on which output k has the strict sign ``sign``."""
    y = [(-math.inf, math.inf)] * len(asys.exprs)
    y[k] = (_TINY, math.inf) if sign > 0 else (-math.inf, -_TINY)
    return _statuses(asys, lo, hi, y) == 1


# cells per angle of the first graph-cell grid (doubled on refinement): at b = 0.7, L2 = 0.4
# the two maxima of g of one aspect are joined at 64 (not at 32)
GRID = 64


def _grid_candidates(asys, coords, N, sign):
    """Cells of the N^3 grid that may meet M ∩ {sign g >= 0} (not excluded by the natural
    form; found level by level from a 8^3 grid)."""
    n = 8
    idx = np.stack(np.meshgrid(*[np.arange(n)] * 3, indexing="ij"), -1).reshape(-1, 3)
    y = asys.y("+" if sign > 0 else "-")
    while True:
        E = _edges(n)
        lo = np.hstack([E[idx], np.tile(coords[0], (len(idx), 1))])
        hi = np.hstack([E[idx + 1], np.tile(coords[1], (len(idx), 1))])
        idx = idx[_statuses(asys, lo, hi, y) != 0]
        if n >= N:
            return idx
        kids = np.stack(np.meshgrid(*[[0, 1]] * 3, indexing="ij"), -1).reshape(-1, 3)
        idx = (2 * idx[:, None, :] + kids[None]).reshape(-1, 3)
        n *= 2


def _cells_of(N, klo, khi):
    """Index triples of the N^3 grid cells meeting the enclosure klo, khi (mod 2 pi)."""
    E = _edges(N)
    two_pi = 2 * math.pi
    per_dim = []
    for a, b in zip(klo, khi):
        got = set()
        for sh in (-two_pi, 0.0, two_pi):
            i0 = np.searchsorted(E, a + sh - 1e-12, "right") - 1
            i1 = np.searchsorted(E, b + sh + 1e-12, "left")
            got.update(i for i in range(max(i0, 0), min(i1, N)))
        per_dim.append(sorted(got))
    return [(i, j, k) for i in per_dim[0] for j in per_dim[1] for k in per_dim[2]]


def aspects_at(asys, d0, eps=SEPARATION_EPS):
    """The certified number of aspects at the design d0 (design coordinates), or -1."""
    from .setinv import pave_set
    exact = asys.point(d0)
    clo = np.array([float_down(v) for v in exact])
    chi = np.array([float_up(v) for v in exact])
    roots = _critical_roots(asys, clo, chi)
    if roots is None:
        return -1
    kinds = _classify(asys, roots, [mpmath.iv.mpf([a, b]) for a, b in zip(clo, chi)])
    if kinds is None:
        return -1
    kinds = np.array(kinds, int)
    box = [tuple(b) for b in asys.box(d0, d0)]
    total = 0
    for sign in (1, -1):
        ext = np.nonzero(kinds == sign)[0]
        encl = [(roots[2][:, s], roots[3][:, s]) for s in ext]
        e, N = eps, GRID
        for _ in range(REFINE + 1):
            p = pave_set(asys.exprs, asys.variables, box, asys.y("+" if sign > 0 else "-"),
                         [e] * 3 + [1.0] * len(asys.coords), ratio=0.5)
            lo, hi, labels = _components(p)
            own = [_owner(lo, hi, labels, a, b) for a, b in encl]
            if any(o is None for o in own):
                return -1
            own = np.array(own, int)
            multi = [u for u in np.unique(own) if np.sum(own == u) > 1]
            if not multi:
                total += len(np.unique(own))
                break
            cls = _extremum_classes(asys, (clo, chi), N, sign, encl)
            if all(len({cls[s] for s in np.nonzero(own == u)[0]} - {None}) == 1 and
                   None not in {cls[s] for s in np.nonzero(own == u)[0]} for u in multi):
                total += len(np.unique(own))
                break
            e, N = e / 2, N * 2
        else:
            return -1
    return total


def _cell_boxes(E, idx, coords, k=None, face=None):
    """Boxes (n, nvars) of grid cells idx (n, 3); with k: their lower k-face."""
    lo = np.hstack([E[idx], np.tile(coords[0], (len(idx), 1))])
    hi = np.hstack([E[idx + 1], np.tile(coords[1], (len(idx), 1))])
    if k is not None:
        hi[:, k] = lo[:, k]
    return lo, hi


def _segments(mono, low, s, N):
    """Graph segments of one direction (the last axis) and monotonicity sign s: runs of
    cells with mono == s between a lower face where f has the strict sign -s and the next
    face with the strict sign +s, none with -s between (cyclic columns). Returns the dense
    (N, N, N) segment ids (-1: none) and their number."""
    seg = np.full((N, N, N), -1, np.int64)
    open_ = np.zeros((N, N), bool)
    start = np.zeros((N, N), np.int64)
    nseg = 0
    for i in range(2 * N):
        c = i % N
        lf = low[:, :, c]
        close = open_ & (lf == s)
        if close.any():
            r, q = np.nonzero(close)
            for a, b in zip(r, q):
                cells = np.arange(start[a, b], i) % N
                seg[a, b, cells] = nseg
                nseg += 1
            open_ &= ~close
        begin = lf == -s
        if i < N:
            open_ |= begin
            start[begin] = i
        else:
            open_ &= ~begin
        open_ &= mono[:, :, c] == s
    return seg, nseg


def _graph_classes(asys, coords, N, sign):
    """Union-find classes of certified graph segments of M ∩ {sign g > 0} on the N^3 grid:
    (dense (3, N, N, N) ids per direction, labels per id)."""
    from .graph import union_find_components
    E = _edges(N)
    cand = _grid_candidates(asys, coords, N, sign)
    lo, hi = _cell_boxes(E, cand, coords)
    gpos = _positive(asys, lo, hi, 1, sign)
    # opposite strict signs of f at two corners: M meets the cell
    corners = np.stack(np.meshgrid(*[[0, 1]] * 3, indexing="ij"), -1).reshape(-1, 3)
    pos = np.zeros(len(cand), bool)
    neg = np.zeros(len(cand), bool)
    for cc in corners:
        pt = np.hstack([E[cand + cc], np.tile(coords[0], (len(cand), 1))])
        pth = np.hstack([E[cand + cc], np.tile(coords[1], (len(cand), 1))])
        pos |= _positive(asys, pt, pth, 0, 1)
        neg |= _positive(asys, pt, pth, 0, -1)
    meets = pos & neg
    ids = np.full((3, N, N, N), -1, np.int64)
    base = 0
    I, J = [], []
    for k in range(3):
        order = [t for t in range(3) if t != k] + [k]
        mono = np.zeros((N, N, N), np.int8)
        for s in (1, -1):
            ok = gpos & _positive(asys, lo, hi, 1 + k, s)
            mono[tuple(cand[ok].T)] = s
        fc = np.unique(np.vstack([cand, (cand + np.eye(3, dtype=np.int64)[k]) % N]), axis=0)
        flo, fhi = _cell_boxes(E, fc, coords, k)
        low = np.zeros((N, N, N), np.int8)
        low[tuple(fc[_positive(asys, flo, fhi, 0, 1)].T)] = 1
        low[tuple(fc[_positive(asys, flo, fhi, 0, -1)].T)] = -1
        for s in (1, -1):
            seg, n = _segments(mono.transpose(order), low.transpose(order), s, N)
            seg = np.moveaxis(seg, [0, 1, 2], order)     # back to (phi, a2, a3)
            here = seg >= 0
            ids[k][here] = seg[here] + base
            # neighbouring columns (across t != k) of the same direction and sign
            for t in range(3):
                if t == k:
                    continue
                nb = np.roll(seg, -1, axis=t)
                both = (seg >= 0) & (nb >= 0)
                I.append(seg[both] + base)
                J.append(nb[both] + base)
            base += n
    # segments of different directions through one cell that M meets
    cm = tuple(cand[meets].T)
    for k in range(3):
        for k2 in range(k + 1, 3):
            a, b = ids[k][cm], ids[k2][cm]
            both = (a >= 0) & (b >= 0)
            I.append(a[both])
            J.append(b[both])
    I = np.concatenate(I) if I else np.zeros(0, np.int64)
    J = np.concatenate(J) if J else np.zeros(0, np.int64)
    labels = union_find_components(base, I, J) if base else np.zeros(0, np.int64)
    return ids, labels


def _extremum_classes(asys, coords, N, sign, encl):
    """Per enclosure (klo, khi): the class of graph segments holding its point, or None."""
    ids, labels = _graph_classes(asys, coords, N, sign)
    out = []
    for klo, khi in encl:
        cl = set()
        for c in _cells_of(N, klo, khi):
            here = ids[(slice(None),) + c]
            here = here[here >= 0]
            if not here.size:
                cl.add(None)
            cl.update(int(labels[h]) for h in here)
        out.append(cl.pop() if len(cl) == 1 else None)
    return out


# ----------------------------------------------------------------------------------------
# one task
# ----------------------------------------------------------------------------------------

# where in a cell the count is read (fractions of its width per coordinate): off the
# centre and different per coordinate, so that d0 avoids the special designs of round
# cells (b = L2: a degenerate critical point of g at phi = a2 = pi/2 for rpr2prr_design)
_SPOT = (0.618034, 0.236068, 0.854102)


def aspect_leaves(asys, lo, hi, eps):
    """Pave one design task for ``aspects``: the dyadic cells of the task (lower, upper,
    status, count). Regular cells (stage A) are grouped into face-connected components;
    the count of a component is read at one design of it (stage B: the first of its cells
    in order, else up to ``CANDIDATES`` cells), -1 when none certifies."""
    from .boxes import INSIDE, OUTSIDE, UNDECIDED
    from .graph import components
    edges, regular, _ = regular_cells(asys, lo, hi, eps)
    shape = regular.shape
    idx = np.stack(np.meshgrid(*[np.arange(n) for n in shape], indexing="ij"),
                   -1).reshape(-1, len(shape))
    lower = np.stack([edges[j][idx[:, j]] for j in range(len(shape))], 1)
    upper = np.stack([edges[j][idx[:, j] + 1] for j in range(len(shape))], 1)
    reg = regular.ravel()
    labels = components(idx, idx + 1, select=reg)
    count = np.full(len(reg), -1, np.int64)
    spot = np.array([_SPOT[j % len(_SPOT)] for j in range(len(shape))])
    for c in range(labels.max() + 1 if labels.size else 0):
        cells = np.nonzero(labels == c)[0]
        pick = cells[np.unique(np.linspace(0, len(cells) - 1, CANDIDATES).astype(int))]
        for k in pick:
            # clamped: the float formula could round an ulp out of the (closed) cell
            d0 = np.clip(lower[k] + spot * (upper[k] - lower[k]), lower[k], upper[k])
            n = aspects_at(asys, d0)
            if n >= 0:
                count[cells] = n
                break
    status = np.where(count < 0, UNDECIDED, np.where(count == 0, OUTSIDE, INSIDE))
    return lower, upper, status.astype(np.int8), count.astype(np.int32)
