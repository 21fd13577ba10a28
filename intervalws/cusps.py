"""Certified cusp points (2-D joint slices) and cusp curves (3-D joint spaces).

A cusp of the joint-space projection ``g : M -> Q`` of the configuration set
``M = {F(X, q, p) = 0}`` is a singular configuration where the fold degenerates: with
``J = dF/d(X, p)`` (the DKP Jacobian, ``model.A``) and ``v`` spanning ``ker J``,

    F = 0,    det J = 0,    grad_{(X, p)} det J . v = 0,

i.e. the kernel direction (the direction in which ``g`` is not immersive) is tangent to the
singular set ``{F = 0, det J = 0}`` of a joint slice (``dq = 0`` along ``v``). On a 2-D joint
slice this is a square system in (free joints, X, p); on a 3-D joint space its solutions form
curves.

The kernel vector
-----------------
Where ``rank J = m - 1`` the adjugate is ``adj J = c v w^T`` (``c != 0``, ``w`` spanning the left
kernel), so its column ``k`` is ``c w_k v``. This module writes the tangency condition once
per column::

    h_k = grad det J . adj(J)[:, k] = c w_k (grad det J . v).

The square system ``S_k = (F, det J, h_k)`` has as solutions the cusps **and** the singular
points where ``w_k = 0`` (column ``k`` vanishes: spurious for that column) and the points of
corank >= 2 (where ``adj J = 0``). What is kept, and why it is sound:

* *exclusion*: a box is free of cusps as soon as ``0`` is outside the enclosure of one of
  ``F_i``, ``det J`` or **any** ``h_k`` (every cusp is a root of every ``h_k``), or when Krawczyk
  proves one ``S_k`` without root in it;
* *existence and uniqueness*: a box ``C`` is a cusp enclosure when Krawczyk proves ``S_k`` has
  exactly one root in ``C`` **and** the enclosure of column ``k`` of ``adj J`` over ``C`` excludes
  0 in some entry. Then the root has ``rank J = m - 1`` and ``w_k != 0``, so ``grad det J . v = 0``:
  it is a cusp; and every cusp in ``C`` is a root of ``S_k``: it is the only one. The column is
  chosen per box (the largest column at the Newton point), never fixed for the whole domain.

Equivalently (source 000), the 5x5 minors formulation ``J_k(J_k(S, Y), Y)``: ``rank [J; grad
det J] < m`` (tests check it at the cusps found).

Unknowns that an equation holds linearly with a constant coefficient (``e = c u + r``, ``u`` not
in ``r``; e.g. passive prismatic joints, or ``py`` in a 3-RPS constraint) are eliminated first
(``u = -r / c``). The reduced Jacobian is the Schur complement of that pivot, so its determinant
is ``det A`` up to a nonzero constant factor and its kernel is the projection of ``ker A``:
the cusp set is the same. The bounds of an eliminated unknown become range constraints.

Kernel size. ``det J``, ``adj J`` and ``h_k`` are expanded polynomials (natural ∩ mean-value
kernels) unless ``J`` is very sparse (at most ``m`` structural Leibniz terms) and its expanded
determinant large: then they stay unexpanded sums of products of the entries of ``J``, in
natural ∩ mean-value form (the leg-angle 3-RPS, ``models/3rps_legs.toml``: 4,829 kernel lines
instead of ~21,000; the quaternion 3-RPS modes have 18 of 24 terms and generate 11,000-18,000
lines either way, whose compilation did not finish in 11 minutes on the shared machine: use
the leg-angle model). The system is the same; only its printed form changes.

Singular configuration sets. Where the configuration set itself is singular (rank
``dF/d(free joints, X, p) < m``: e.g. two operation modes crossing) ``det J`` vanishes, and on
the leg-angle 3-RPS (``3rps_legs``, whose configurations are both modes) every ``h_k``
vanishes too, all along the transition curve ``q1 = q4 = 0`` (measured: ``|h_k| <= 1e-10``
against gradients of ``1e3`` to ``6e5``, rounding level): a continuum of roots of every ``S_k``, each with a singular
Jacobian. No Krawczyk box isolates them and no exclusion removes them: they stay undecided,
are never counted, and ``complete`` stays False. Cusps of one mode that lie on such a set
(the 4 OM2 cusps of the 3-RPS slice rho1 = 3) need a formulation of that mode alone:
:func:`intervalws.certify_cusps` (module ``cusp_whitney``) certifies them from approximate
points with that mode's Whitney system, without compiled kernels.

Search (slice mode): branch and bound over (free joints x D), exclusion by the generated
interval kernels, contraction of unknowns an equation holds as ``c u^k + r`` (``k = 1, 2``)
and of free joints an equation holds as ``c ((u + b)^2 - d)`` (``u = -b +- sqrt(d)``),
Krawczyk on the search boxes (each column), float Newton plus inflation for roots on faces,
refinement of each certified enclosure by iterated Krawczyk. Boxes that reach ``eps``
without a decision are *undecided* and reported; they are never counted.

Curve mode (3 free joints): the same exclusions on a bisection paving, down to ``eps``; the
kept boxes are joined into pieces (closures meeting, modulo the angle periods) and, with
``separate``, refined at ``eps / 2, eps / 4, ...`` so that the pieces separate
(:class:`CuspCurves` says what the pieces prove).
"""

import itertools
import os
import time

import numpy as np
import sympy

from . import graph
from .codegen import FloatFunction, IntervalFunction, enclose_constant
from .cuspboxes import (Evaluator, FoundCusps, adj_nonzero, box_filter,
                        exact_number, krawczyk_columns, newton, refine, search_domain,
                        split_scale)
from .errors import InputError
from .model import leibniz_terms
from .problem import linear_term
from .sheets import bisect_widest

__all__ = ["CuspSystem", "cusp_system", "cusps", "CuspResult", "CuspCurves", "report_section",
           "eliminate_linear"]

_DEBUG = os.environ.get("INTERVALWS_CUSPS_DEBUG", "") not in ("", "0")
MAX_DET_OPS = 200_000
COMPACT_DET_OPS = 200

# What happens to a search box (and what it proves): excluded (an enclosure of F_i, det J
# or some h_k excludes 0, or Krawczyk proves one S_k without root: no cusp in it); certified
# (Krawczyk: exactly one root of S_k, and column k of adj J nonzero: exactly one cusp);
# undecided (reached eps: may hold a cusp, a continuum or a non-isolated solution; reported,
# never counted); pending (not processed: max_boxes reached).


# --------------------------------------------------------------------------------------
# the system
# --------------------------------------------------------------------------------------



def _leibniz_det(M):
    """det M as the sum over the structurally nonzero permutations of signed products of
    the entries, unexpanded."""
    m = M.shape[0]
    terms = []
    for p in itertools.permutations(range(m)):
        if all(M[i, p[i]] != 0 for i in range(m)):
            sign = (-1) ** sum(1 for a in range(m) for b in range(a + 1, m) if p[a] > p[b])
            terms.append(sign * sympy.Mul(*[M[i, p[i]] for i in range(m)]))
    return sympy.Add(*terms)


def _leibniz_adj(M):
    """adj M with each cofactor an unexpanded :func:`_leibniz_det` of its minor."""
    m = M.shape[0]
    adj = sympy.zeros(m, m)
    for i, j in itertools.product(range(m), repeat=2):
        minor = M.copy()
        minor.row_del(j)
        minor.col_del(i)
        adj[i, j] = (-1) ** (i + j) * _leibniz_det(minor)
    return adj


def _square_term(e, u):
    """(c, r) with e = c u^2 + r, c a nonzero constant and r free of u; None otherwise."""
    c = sympy.diff(e, u, 2) / 2
    if c.free_symbols or not c.is_number or c == 0:
        return None
    r = sympy.expand(e - c * u ** 2)
    return None if u in r.free_symbols else (c, r)


def _linear_pivot(e, unknowns):
    """(u, c, r) with e = c u + r, c a nonzero constant, u not in r; None if none."""
    for u in unknowns:
        term = linear_term(e, u) if u in e.free_symbols else None
        if term is not None:
            return (u, *term)
    return None


def eliminate_linear(equations, unknowns):
    """Substitute every unknown an equation holds linearly with a constant coefficient.

    Returns (reduced equations, remaining unknowns, [(u, expr in remaining unknowns)])."""
    eqs = [sympy.sympify(e) for e in equations]
    unk = list(unknowns)
    elim = []
    changed = True
    while changed:
        changed = False
        for i, e in enumerate(eqs):
            piv = _linear_pivot(e, unk)
            if piv is None:
                continue
            u, c, r = piv
            val = -r / c
            rest = eqs[:i] + eqs[i + 1:]
            eqs = [sympy.expand(x.xreplace({u: val})) if u in x.free_symbols else x
                   for x in rest]
            elim = [(s, x.xreplace({u: val})) for s, x in elim] + [(u, val)]
            unk.remove(u)
            changed = True
            break
    return eqs, unk, elim


def _projection(e, u):
    """(k, p) with e = c u^k + r and u^k = p = -r / c, k in (1, 2); None otherwise."""
    if u not in e.free_symbols:
        return None
    for k, term in ((1, linear_term(e, u)), (2, _square_term(e, u))):
        if term is not None:
            return k, -term[1] / term[0]
    return None


def _completed_square(e, u):
    """(3, (b, d)) with e = c ((u + b)^2 - d), c a nonzero constant, b and d free of u (a
    quadratic in u with a constant leading coefficient: the leg-angle 3-RPS joints); None
    otherwise."""
    if u not in e.free_symbols:
        return None
    c2 = sympy.diff(e, u, 2) / 2
    if c2.free_symbols or not c2.is_number or c2 == 0:
        return None
    c1, c0 = sympy.diff(e, u).xreplace({u: 0}), e.xreplace({u: 0})
    if sympy.expand(e - c2 * u ** 2 - c1 * u - c0) != 0:
        return None
    b = sympy.expand(c1 / (2 * c2))
    return 3, (b, sympy.expand(b ** 2 - c0 / c2))


class CuspSystem:
    """The cusp equations of a model on a joint slice, generated with sympy.

    Attributes
    ----------
    model : Model
    fixed : dict name -> exact sympy number (the slice)
    params : list of Symbol (the fixed joints, interval parameters of the kernels)
    free : list of Symbol (free joints)
    dkp : list of Symbol (DKP unknowns left after the linear elimination)
    unknowns : list of Symbol (``free + dkp``)
    F : list of sympy.Expr (reduced DKP equations, ``len(dkp)`` of them)
    J : sympy.Matrix (``dF/d dkp``), det : sympy.Expr, adj : sympy.Matrix
    grad : list (``d det / d dkp``), tangency : list (``h_k = grad . adj[:, k]``)
    eliminated : list of (Symbol, expr in ``params + unknowns``)
    ranges : list of (index into eliminated, lo, hi) bounds of eliminated unknowns

    ``square(k)`` is the system ``F + [det, h_k]``; it is square when two joints are free.
    """

    def __init__(self, model, slice=None):
        slice = dict(slice or {})
        names = list(model.joint_names)
        for k in slice:
            if k not in names:
                raise InputError(f"slice: {k!r} is not an actuated joint of {model.name} "
                                 f"(joints: {', '.join(names)})")
        self.model = model
        self.fixed = {k: exact_number(v, f"slice[{k!r}]") for k, v in slice.items()}
        for k, v in self.fixed.items():          # a slice outside the joint limits: an error
            lo, hi = model.joint_limits[k]
            v_lo, v_hi = enclose_constant(v)
            if v_hi < enclose_constant(lo)[0] or v_lo > enclose_constant(hi)[1]:
                raise InputError(f"slice {k} = {slice[k]} lies outside its joint limits "
                                 f"[{lo}, {hi}]")
        self.params = [q for q in model.joints if q.name in self.fixed]
        self.free = [q for q in model.joints if q.name not in self.fixed]
        F, dkp, elim = eliminate_linear(model.F, model.dkp_unknowns)
        if not dkp:
            raise InputError(f"{model.name}: every DKP unknown is explicit; the joint-space "
                             "projection has no singularity (no det A)")
        self.F, self.dkp, self.eliminated = F, dkp, elim
        self.unknowns = self.free + self.dkp
        self.J = sympy.Matrix(F).jacobian(dkp)
        m = len(dkp)
        # a very sparse J (at most m structural Leibniz terms, e.g. the leg-angle 3-RPS:
        # 2 of 6) whose expanded det is large keeps det and adj as unexpanded sums of
        # products of its entries: expanding them makes kernels of thousands of lines
        # (3rps_legs: 12,546 lines for h_k, 1,726 unexpanded). Small expanded determinants
        # (3-RPR: 123 operations) keep the tighter expanded natural-and-mean-value kernels;
        # denser ones (3-RPS quaternions, 18 of 24 terms) too: there the derivatives of
        # the unexpanded products grow larger than the expansion (measured: 6,419 lines).
        self.compact = (1 < m and leibniz_terms(self.J) <= m
                        and sympy.count_ops(sympy.expand(self.J.det(method="berkowitz")))
                        > COMPACT_DET_OPS)
        if m == 1:
            det = self.J[0, 0]
            adj = sympy.Matrix([[1]])
        elif self.compact:
            det, adj = _leibniz_det(self.J), _leibniz_adj(self.J)
        else:
            det = self.J.det(method="berkowitz")
            if sympy.count_ops(det) > MAX_DET_OPS:
                raise InputError(f"{model.name}: det A is too large to generate "
                                 f"({m}x{m} after eliminating the explicit unknowns)")
            adj = self.J.adjugate(method="berkowitz")
        det = det if self.compact else sympy.expand(det)
        if det == 0 or (self.compact and sympy.expand(det) == 0):
            raise InputError(f"{model.name}: det A vanishes identically (every configuration "
                             "is singular): no cusp system")
        self.det, self.adj = det, adj
        self.grad = [sympy.diff(det, u) for u in dkp]
        self.tangency = [sum((self.grad[i] * adj[i, k] for i in range(m)), sympy.S.Zero)
                         for k in range(m)]
        self.m = m
        bounds = model.bounds
        self.ranges = []
        for j, (u, _) in enumerate(elim):
            if u.name in model.periodic:
                continue
            lo, hi = bounds[u.name]
            self.ranges.append((j, enclose_constant(lo)[0], enclose_constant(hi)[1]))
        self.projections = []
        for u_i, u in enumerate(self.unknowns):
            for e in F:
                pr = _projection(e, u)
                if pr is None and u in self.free:
                    pr = _completed_square(e, u)
                if pr is not None:
                    self.projections.append((u_i, pr[0], pr[1]))
                    break
        self._kernels = None

    def projection_rows(self):
        """The expressions the F kernel evaluates for the projections, in order."""
        return [x for _, _, p in self.projections
                for x in (p if isinstance(p, tuple) else (p,))]

    def square(self, k):
        return list(self.F) + [self.det, self.tangency[k]]

    # -- generated kernels -------------------------------------------------------------------
    @property
    def variables(self):
        return self.params + self.unknowns

    def kernels(self):
        """Generated kernels, built once: ``F`` (equations, eliminated unknowns,
        projections), ``D`` (det J and adj J), ``H`` (the tangency conditions h_k), all
        natural ∩ mean-value form; ``JAC`` (d(F, det, h)/d unknowns, natural form) and a
        float evaluator of (F, det, h, adj, JAC) at points."""
        if self._kernels is None:
            rows = list(self.F) + [self.det] + list(self.tangency)
            jac = list(sympy.Matrix(rows).jacobian(self.unknowns))
            V = self.variables
            self._kernels = dict(
                F=IntervalFunction(list(self.F) + [e for _, e in self.eliminated]
                                   + self.projection_rows(), V),
                D=IntervalFunction([self.det] + list(self.adj), V),
                H=IntervalFunction(list(self.tangency), V),
                JAC=IntervalFunction(jac, V, mean_value=False),
                point=FloatFunction(rows + list(self.adj) + jac, V))
        return self._kernels


def cusp_system(model, slice=None):
    """The cusp equations of ``model`` on ``slice`` (see :class:`CuspSystem`).

    Examples
    --------
    >>> import intervalws as iw
    >>> s = iw.cusp_system(iw.load_model("3rpr"), slice={"rho1": 14.98})
    >>> [str(u) for u in s.unknowns], len(s.square(0))
    (['rho2', 'rho3', 'x', 'y', 'alpha'], 5)
    """
    return CuspSystem(model, slice)


# --------------------------------------------------------------------------------------
# results
# --------------------------------------------------------------------------------------

class CuspResult:
    """Certified cusps of a 2-D joint slice.

    Attributes
    ----------
    variables : tuple of str
        Joint names, then pose names, then passive names (``model.joint_names +
        model.pose_names + model.passive_names``).
    lower, upper : (N, d) float arrays
        Enclosure of the N cusps: box ``i`` holds exactly one cusp (Krawczyk, see the module
        docstring), refined to ``upper - lower <= tol`` where the arithmetic allows (the
        fixed joints are the enclosure of their slice value).
    complete : bool
        True when every other point of the domain is proven to hold no cusp (no undecided
        and no pending box, no enclosure on the domain boundary).
    undecided_lower, undecided_upper : (U, n) float arrays
        Search boxes (``search_variables``) that reached ``eps`` without exclusion or proof
        (a continuum of cusps, a non-isolated or degenerate solution, or a cusp on the
        domain boundary); never counted.
    pending : int
        Boxes not processed when ``max_boxes`` stopped the search.
    search_variables : tuple of str
        Free joints, then the DKP unknowns left after the linear elimination.
    boxes : int
        Search boxes evaluated. ``seconds``: wall time.
    """

    def __init__(self, variables, lower, upper, complete, undecided_lower, undecided_upper,
                 pending, search_variables, boxes, seconds, slice, model_name, columns):
        self.variables = tuple(variables)
        self.lower, self.upper = lower, upper
        self.complete = bool(complete)
        self.undecided_lower, self.undecided_upper = undecided_lower, undecided_upper
        self.pending = int(pending)
        self.search_variables = tuple(search_variables)
        self.boxes = int(boxes)
        self.seconds = float(seconds)
        self.slice = dict(slice)
        self.model_name = model_name
        self.columns = columns

    def __len__(self):
        return self.lower.shape[0]

    @property
    def mid(self):
        return 0.5 * self.lower + 0.5 * self.upper

    def _cols(self, names):
        return [self.variables.index(n) for n in names]

    def values(self, name):
        """Midpoints of one coordinate over the cusps."""
        return self.mid[:, self.variables.index(name)]

    @property
    def width(self):
        return (self.upper - self.lower).max(axis=1) if len(self) else np.zeros(0)

    def poses(self, names=None):
        """One dict per cusp, name -> (lo, hi), for the given coordinates (default all)."""
        names = self.variables if names is None else names
        idx = self._cols(names)
        return [{n: (float(self.lower[i, j]), float(self.upper[i, j]))
                 for n, j in zip(names, idx)} for i in range(len(self))]

    def __repr__(self):
        return (f"<CuspResult {self.model_name} {self.slice}: {len(self)} cusps, "
                f"complete={self.complete}, {len(self.undecided_lower)} undecided, "
                f"{self.boxes} boxes, {self.seconds:.2f} s>")


class CuspCurves:
    """A certified enclosure of the cusp curves of a 3-D joint space.

    Every cusp (a point of ``F = 0, det J = 0, h_k = 0`` for all k, in the domain) lies in
    the union of the boxes ``lower[i], upper[i]`` (over ``variables``: the joints, then the
    DKP unknowns left after the elimination). The boxes are those of a bisection paving not
    excluded at ``eps``; they over-approximate the curves (some may hold no cusp).
    ``complete`` is False when ``max_boxes`` stopped the paving (``pending`` boxes kept in
    the enclosure).

    ``piece`` labels the connected pieces of the union of the closed boxes (boxes whose
    closures meet, modulo the periods of the angles, joined by
    :func:`intervalws.graph.union_find_components`). What that proves: the pieces are
    disjoint closed sets covering the cusp set, so every connected component of the cusp
    curves lies in one piece, and cusps of two pieces are on different curve components
    (a piece may also hold no cusp: it then bounds nothing). ``levels`` lists ``(eps,
    boxes, pieces)`` for each refinement (``separate`` halvings of ``eps``, each refining
    the boxes kept at the level before, so pieces only split or vanish).
    """

    def __init__(self, variables, lower, upper, piece, complete, pending, boxes, seconds,
                 model_name, levels=()):
        self.levels = [tuple(x) for x in levels]
        self.variables = tuple(variables)
        self.lower, self.upper = lower, upper
        self.piece = piece
        self.complete = bool(complete)
        self.pending = int(pending)
        self.boxes = int(boxes)
        self.seconds = float(seconds)
        self.model_name = model_name

    def __len__(self):
        return self.lower.shape[0]

    @property
    def pieces(self):
        return int(self.piece.max() + 1) if len(self) else 0

    def joint_boxes(self, joints):
        """(lower, upper) of the boxes projected to the named joints."""
        idx = [self.variables.index(j) for j in joints]
        return self.lower[:, idx], self.upper[:, idx]

    def meets(self, point, names):
        """Mask of the boxes whose projection on ``names`` contains ``point``."""
        idx = [self.variables.index(n) for n in names]
        p = np.asarray(point, dtype=float)
        return np.all((self.lower[:, idx] <= p) & (p <= self.upper[:, idx]), axis=1)

    def __repr__(self):
        return (f"<CuspCurves {self.model_name}: {len(self)} boxes in {self.pieces} pieces, "
                f"complete={self.complete}, {self.seconds:.2f} s>")


# --------------------------------------------------------------------------------------
# the search
# --------------------------------------------------------------------------------------

def _report_box(ev, x_lo, x_hi):
    """Full variables (joints, pose, passive) of a box of unknowns."""
    s = ev.s
    model = s.model
    _, _, (elo, ehi) = ev.values(x_lo[:, None], x_hi[:, None])
    vals = {}
    for q, a, b in zip(s.params, ev.plo, ev.phi):
        vals[q.name] = (a, b)
    for u, a, b in zip(s.unknowns, x_lo, x_hi):
        vals[u.name] = (a, b)
    for j, (u, _) in enumerate(s.eliminated):
        vals[u.name] = (elo[j, 0], ehi[j, 0])
    names = list(model.joint_names) + list(model.pose_names) + list(model.passive_names)
    return names, np.array([vals[n][0] for n in names]), np.array([vals[n][1] for n in names])


def _in_domain(ev, dlo, dhi, period, klo, khi):
    """'in', 'out' or 'boundary' for a refined cusp enclosure."""
    s = ev.s
    nonper = period == 0
    if np.any((khi < dlo) & nonper) or np.any((klo > dhi) & nonper):
        return "out"
    state = "in"
    if np.any(((klo < dlo) | (khi > dhi)) & nonper):
        state = "boundary"
    _, _, (elo, ehi) = ev.values(klo[:, None], khi[:, None])
    for j, lo, hi in s.ranges:
        a, b = elo[j, 0], ehi[j, 0]
        if b < lo or a > hi:
            return "out"
        if a < lo or b > hi:
            state = "boundary"
    return state


def _start(system, box):
    """What both searches start from: the evaluator, the search domain ``(dlo, dhi,
    period)``, its widths ``scale`` (1 where flat) and the bisection weights."""
    dlo, dhi, period = search_domain(system, box)       # a bad box fails before codegen
    ev = Evaluator(system)
    scale = np.where(dhi > dlo, dhi - dlo, 1.0)
    return ev, dlo, dhi, period, scale, split_scale(system, scale)


def _seed(ev, found, cusp_boxes, undecided, starts, dlo, dhi, period, scale, tol):
    """Float Newton from a grid of ``starts`` points per search coordinate (cell centres);
    every converged point inside the domain that Krawczyk certifies is recorded (each is a
    certified cusp; the branch and bound still has to exclude the rest)."""
    axes = [dlo[i] + (np.arange(starts) + 0.5) * (dhi[i] - dlo[i]) / starts
            for i in range(ev.n)]
    pts = np.array(list(itertools.product(*axes))).T
    x, _, ok = newton(ev, pts)
    per = period > 0
    x[per] = dlo[per, None] + np.mod(x[per] - dlo[per, None], period[per, None])
    inside = ok & np.all((x >= dlo[:, None]) & (x <= dhi[:, None]), axis=0)
    for j in np.flatnonzero(inside):
        if not (len(found) and found.inside(x[:, j:j + 1], x[:, j:j + 1])[0]):
            _inflate(ev, found, cusp_boxes, undecided, x[:, j], scale, tol, dlo, dhi, period)


def _solve_slice(system, box, eps, tol, max_boxes, newton_width, starts=0):
    t0 = time.perf_counter()
    ev, dlo, dhi, period, scale, weights = _start(system, box)
    m, n = system.m, ev.n
    found = FoundCusps(n, period)
    cusp_boxes, undecided = [], []
    if starts:
        _seed(ev, found, cusp_boxes, undecided, starts, dlo, dhi, period, scale, tol)
    lo, hi = dlo[:, None].copy(), dhi[:, None].copy()
    boxes = pending = 0
    newton_tried = np.zeros((n, 0))
    while lo.shape[1]:
        if boxes + lo.shape[1] > max_boxes:        # the rest stays undecided and pending
            pending = lo.shape[1]
            undecided.append((lo, hi))
            break
        boxes += lo.shape[1]
        # contract, then exclude by the enclosures
        lo, hi, alo, ahi = box_filter(ev, lo, hi)
        if len(found):
            keep = ~found.inside(lo, hi)
            lo, hi, alo, ahi = lo[:, keep], hi[:, keep], alo[:, keep], ahi[:, keep]
        if not lo.shape[1]:
            break
        if _DEBUG:
            print(f"level: {lo.shape[1]} boxes kept, {len(found)} found, {boxes} evaluated",
                  flush=True)
        # Krawczyk on the search boxes, every column
        width = np.max((hi - lo) / scale[:, None], axis=0)
        trial = width <= 0.25
        decided = np.zeros(lo.shape[1], dtype=bool)
        if trial.any():
            idx = np.flatnonzero(trial)
            st, klo, khi = krawczyk_columns(ev, lo[:, idx], hi[:, idx])
            nz = adj_nonzero(ev, alo[:, idx], ahi[:, idx])
            none = (st == 0).any(axis=0)
            decided[idx[none]] = True
            for j in np.flatnonzero(~none):
                ks = np.flatnonzero((st[:, j] == 1) & nz[:, j])
                if not ks.size:
                    continue
                k = int(ks[0])
                b = idx[j]
                _record(ev, found, cusp_boxes, undecided, k, lo[:, b], hi[:, b],
                        klo[k, :, j], khi[k, :, j], tol, dlo, dhi, period)
                decided[b] = True
        lo, hi = lo[:, ~decided], hi[:, ~decided]
        width = width[~decided]
        # Newton + inflation for roots on faces
        cand = np.flatnonzero(width <= newton_width)
        if cand.size:
            c = 0.5 * lo[:, cand] + 0.5 * hi[:, cand]
            x, kcol, ok = newton(ev, c)
            per = period > 0
            x[per] = dlo[per, None] + np.mod(x[per] - dlo[per, None], period[per, None])
            for j in np.flatnonzero(ok):
                p = x[:, j].copy()
                if newton_tried.shape[1] and np.any(np.all(
                        np.abs(newton_tried - p[:, None]) <= 1e-9 * scale[:, None], axis=0)):
                    continue
                newton_tried = np.hstack([newton_tried, p[:, None]])
                if len(found) and found.inside(p[:, None], p[:, None])[0]:
                    continue
                _inflate(ev, found, cusp_boxes, undecided, p, scale, tol, dlo, dhi, period)
            if len(found):
                keep = ~found.inside(lo, hi)
                lo, hi, width = lo[:, keep], hi[:, keep], width[keep]
        # undecided at eps, bisect the rest
        small = np.max(hi - lo, axis=0) <= eps
        if small.any():
            undecided.append((lo[:, small], hi[:, small]))
        lo, hi = lo[:, ~small], hi[:, ~small]
        if lo.shape[1]:
            lo, hi = bisect_widest(lo, hi, weights)
    # boxes left undecided may lie inside a certified box found after they were set aside
    ulo = np.hstack([u[0] for u in undecided]) if undecided else np.zeros((n, 0))
    uhi = np.hstack([u[1] for u in undecided]) if undecided else np.zeros((n, 0))
    if len(found) and ulo.shape[1]:
        keep = ~found.inside(ulo, uhi)
        ulo, uhi = ulo[:, keep], uhi[:, keep]
    names = (list(system.model.joint_names) + list(system.model.pose_names)
             + list(system.model.passive_names))
    d = len(names)
    lower = np.array([b[0] for b in cusp_boxes]).reshape(-1, d)
    upper = np.array([b[1] for b in cusp_boxes]).reshape(-1, d)
    cols = [b[2] for b in cusp_boxes]
    order = np.lexsort(tuple((lower[:, j] for j in reversed(range(d))))) if len(lower) else []
    lower, upper = lower[order], upper[order]
    cols = [cols[i] for i in order]
    complete = ulo.shape[1] == 0 and pending == 0
    return CuspResult(names, lower, upper, complete, ulo.T.copy(), uhi.T.copy(), pending,
                      [u.name for u in system.unknowns], boxes, time.perf_counter() - t0,
                      {k: float(v) for k, v in system.fixed.items()}, system.model.name, cols)


def _record(ev, found, cusp_boxes, undecided, k, clo, chi, klo, khi, tol, dlo, dhi, period):
    """A box C with exactly one cusp (root of S_k, column k nonzero), K its Krawczyk image."""
    rlo, rhi = refine(ev, k, np.maximum(klo, clo), np.minimum(khi, chi), tol)
    verdict = found.match(rlo, rhi)
    if verdict == "dup":
        return
    if verdict == "ambiguous":
        undecided.append((clo[:, None].copy(), chi[:, None].copy()))
        return
    found.add(clo, chi, rlo, rhi)
    where = _in_domain(ev, dlo, dhi, period, rlo, rhi)
    if where == "out":
        return
    if where == "boundary":
        undecided.append((rlo[:, None].copy(), rhi[:, None].copy()))
        return
    names, a, b = _report_box(ev, rlo, rhi)
    t = tol
    for _ in range(4):      # eliminated coordinates are wider than the search box: refine on
        if np.max(b - a) <= tol:
            break
        t /= 8
        rlo, rhi = refine(ev, k, rlo, rhi, t)
        names, a, b = _report_box(ev, rlo, rhi)
    cusp_boxes.append((a, b, k))


def _inflate(ev, found, cusp_boxes, undecided, p, scale, tol, dlo, dhi, period):
    """Try to certify a float root p: boxes p +- r for shrinking r, each column."""
    for rel in (1e-3, 1e-5, 1e-7):
        r = rel * scale
        clo, chi = p - r, p + r
        st, klo, khi = krawczyk_columns(ev, clo[:, None], chi[:, None])
        _, (alo, ahi), _ = ev.values(clo[:, None], chi[:, None])
        nz = adj_nonzero(ev, alo, ahi)[:, 0]
        ks = np.flatnonzero((st[:, 0] == 1) & nz)
        if ks.size:
            k = int(ks[0])
            _record(ev, found, cusp_boxes, undecided, k, clo, chi, klo[k, :, 0],
                    khi[k, :, 0], tol, dlo, dhi, period)
            return True
    return False


def _touching_pairs(lo, hi, period=None):
    """Pairs of boxes (N, d) whose closures intersect, modulo the periods (``period[t] > 0``:
    coordinate t is a circle of that length; sort and sweep on dimension 0 over copies of
    the boxes shifted by -1, 0, +1 periods)."""
    N, d = lo.shape
    per = [] if period is None else [t for t in range(d) if period[t] > 0]
    shifts = np.array(list(itertools.product((-1.0, 0.0, 1.0), repeat=len(per))))
    slo, shi = [], []
    for sh in shifts:
        off = np.zeros(d)
        off[per] = sh * np.asarray(period)[per]
        slo.append(lo + off)
        shi.append(hi + off)
    alo, ahi = np.vstack(slo), np.vstack(shi)
    order = np.argsort(alo[:, 0], kind="stable")
    olo, ohi = alo[order], ahi[order]
    I, J = [], []
    for a in range(olo.shape[0]):
        b_end = np.searchsorted(olo[:, 0], ohi[a, 0], side="right")
        if b_end <= a + 1:
            continue
        cand = np.arange(a + 1, b_end)
        ok = np.all((olo[cand] <= ohi[a]) & (ohi[cand] >= olo[a]), axis=1)
        I.append(np.full(int(ok.sum()), order[a]) % N)
        J.append(order[cand[ok]] % N)
    if not I:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    i, j = np.concatenate(I).astype(np.int64), np.concatenate(J).astype(np.int64)
    keep = i != j
    return i[keep], j[keep]


def _curve_level(ev, lo, hi, weights, eps, budget):
    """Bisect boxes (n, N) until each is excluded or at most ``eps`` wide (relative to the
    weights): (kept lo, kept hi, pending lo, pending hi, boxes evaluated)."""
    kept_lo, kept_hi = [], []
    boxes = 0
    while lo.shape[1] and boxes + lo.shape[1] <= budget:
        boxes += lo.shape[1]
        lo, hi, _, _ = box_filter(ev, lo, hi)
        if _DEBUG:
            print(f"curve level: {lo.shape[1]} boxes kept, {boxes} evaluated", flush=True)
        if not lo.shape[1]:
            break
        small = np.max((hi - lo) / weights[:, None], axis=0) <= eps
        kept_lo.append(lo[:, small])
        kept_hi.append(hi[:, small])
        lo, hi = lo[:, ~small], hi[:, ~small]
        if lo.shape[1]:
            lo, hi = bisect_widest(lo, hi, weights)
    n = lo.shape[0]
    klo = np.hstack(kept_lo) if kept_lo else np.zeros((n, 0))
    khi = np.hstack(kept_hi) if kept_hi else np.zeros((n, 0))
    return klo, khi, lo, hi, boxes


def _pieces(lo, hi, period):
    """Labels of the connected pieces of the union of the closed boxes (N, d)."""
    if not lo.shape[0]:
        return np.zeros(0, dtype=np.int64)
    i, j = _touching_pairs(lo, hi, period)
    return graph.union_find_components(lo.shape[0], i, j)


def _pave_curves(system, box, eps, max_boxes, separate):
    t0 = time.perf_counter()
    ev, dlo, dhi, period, _, weights = _start(system, box)
    lo, hi = dlo[:, None].copy(), dhi[:, None].copy()
    boxes, levels = 0, []
    for level in range(separate + 1):
        klo, khi, plo, phi, b = _curve_level(ev, lo, hi, weights, eps / 2 ** level,
                                             max_boxes - boxes)
        boxes += b
        lo, hi = np.hstack([klo, plo]), np.hstack([khi, phi])   # pending boxes stay in
        piece = _pieces(lo.T, hi.T, period)
        npieces = int(piece.max() + 1) if piece.size else 0
        levels.append((eps / 2 ** level, lo.shape[1], npieces))
        if plo.shape[1] or not lo.shape[1]:
            break
    pending = plo.shape[1]          # boxes not processed (max_boxes): kept in the enclosure
    return CuspCurves([u.name for u in system.unknowns], lo.T.copy(), hi.T.copy(), piece,
                      pending == 0, pending, boxes, time.perf_counter() - t0,
                      system.model.name, levels)


def cusps(model, slice=None, box=None, eps=1e-6, tol=1e-9, max_boxes=2_000_000,
          curves=None, newton_width=1 / 64, separate=0, starts=0):
    """Certified cusp points of a 2-D joint slice, or cusp curves of a 3-D joint space.

    Parameters
    ----------
    model : Model
    slice : dict joint name -> value, optional
        Fixed joints. Exactly two joints must stay free (``curves`` False), or three
        (``curves`` True).
    box : dict name -> (lower, upper), optional
        Search domain of free joints and DKP unknowns (default: joint limits and pose box).
    eps : float
        Boxes whose widest side is at most ``eps`` (absolute, slice mode; relative to the
        domain, curve mode, default ``1/64`` there) are not bisected further: undecided.
    tol : float
        Width to which each cusp enclosure is refined (slice mode).
    max_boxes : int
        Limit on evaluated search boxes; the rest is ``pending`` (``complete`` False).
    curves : bool, optional
        Curve mode (3 free joints). Default: True when no slice is given and the model has
        3 joints.
    starts : int
        Slice mode: first run float Newton from a grid of ``starts`` points per search
        coordinate and certify the roots it reaches (Krawczyk, as every cusp), so that cusps
        are found even when ``max_boxes`` stops the exclusion of the rest (``complete`` then
        False: the certified cusps are cusps, others may exist).
    separate : int
        Curve mode: refine the enclosure ``separate`` more times, halving ``eps`` each time,
        so that its connected pieces separate (``CuspCurves.levels`` gives the pieces at
        each ``eps``).

    Returns
    -------
    CuspResult (slice mode) or CuspCurves (curve mode).

    Raises
    ------
    InputError
        A slice naming an unknown joint, a slice leaving the wrong number of free joints,
        a model without a usable det A, an empty box.

    Examples
    --------
    >>> import intervalws as iw
    >>> res = iw.cusps(iw.load_model("3rpr"), slice={"rho1": 14.98})
    >>> len(res), res.complete, bool(res.width.max() <= 1e-9)
    (6, True, True)
    """
    if not hasattr(model, "joint_names"):
        raise InputError(f"model: expected an intervalws Model, got {type(model).__name__}")
    if slice is not None and not isinstance(slice, dict):
        raise InputError(f"slice: expected a dict joint name -> value, got {slice!r}")
    nfree = len(model.joints) - len(slice or {})
    if curves is None:
        curves = slice is None and nfree == 3
    if curves:
        if nfree != 3:
            raise InputError(f"cusps(curves=True): {nfree} joints are free, the curve mode "
                             "needs 3 (fix the others with slice=...)")
    elif nfree != 2:
        free = [q for q in model.joint_names if q not in (slice or {})]
        raise InputError(f"cusps: the slice leaves {nfree} free joints ({', '.join(free)}); "
                         "cusp points need exactly 2 (fix the others with slice=...), "
                         "cusp curves 3 (curves=True)")
    if not (isinstance(eps, (int, float)) and eps > 0):
        raise InputError(f"eps: expected a positive number, got {eps!r}")
    system = CuspSystem(model, slice)
    if curves:
        if not (isinstance(separate, int) and separate >= 0):
            raise InputError(f"separate: expected a nonnegative int, got {separate!r}")
        return _pave_curves(system, box, eps if eps != 1e-6 else 1 / 64, max_boxes, separate)
    if not (isinstance(starts, int) and starts >= 0):
        raise InputError(f"starts: expected a nonnegative int, got {starts!r}")
    return _solve_slice(system, box, eps, tol, max_boxes, newton_width, starts)


def report_section(result):
    """(HTML section, JSON-able dict) listing certified cusps, for :func:`intervalws.report`.

    One row per cusp: the midpoint of each coordinate (joints, then pose and passive) and
    the width of its enclosure. A cusp lies on det A = 0, where two aspects meet, so no
    single aspect is named."""
    import html
    if not isinstance(result, CuspResult):
        raise TypeError(f"cusps=: expected the CuspResult of iw.cusps, got "
                        f"{type(result).__name__}")
    names = result.variables
    rows = []
    for i in range(len(result)):
        cells = "".join(f"<td>{result.mid[i, j]:.9g}</td>" for j in range(len(names)))
        rows.append(f"<tr><td>{i + 1}</td>{cells}<td>{result.width[i]:.1e}</td></tr>")
    head = "".join(f"<th>{html.escape(n)}</th>" for n in names)
    status = ("complete: the rest of the domain is proven to hold no cusp" if result.complete
              else f"not complete: {len(result.undecided_lower)} undecided and "
                   f"{result.pending} pending boxes may hold more (not counted)")
    section = (f"<h2>Cusp points</h2><p>{len(result)} certified cusps on the slice "
               f"{html.escape(str(result.slice))} ({status}); each row is the midpoint of a "
               f"Krawczyk enclosure holding exactly one cusp (width in the last column).</p>"
               f"<table><tr><th>#</th>{head}<th>width</th></tr>{''.join(rows)}</table>")
    data = dict(count=len(result), complete=result.complete, slice=result.slice,
                variables=list(names), lower=result.lower.tolist(),
                upper=result.upper.tolist(), boxes=result.boxes, seconds=result.seconds)
    return section, data
