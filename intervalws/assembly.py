"""Non-singular assembly-mode changing paths: a walk in the sheet graph of one aspect.

A cuspidal robot can move from one direct-kinematics solution to another of the *same*
joint values without crossing a parallel singularity (det A = 0): both solutions lie in one
aspect. :func:`find_assembly_mode_path` looks for such a motion in a certified joint-space
map and then proves it.

1. **Solutions at the joint point.** The start and goal poses are refined by Newton and each
   is enclosed in a box ``C`` that parametric Krawczyk proves to hold exactly one solution at
   the joint point (and ``K ⊂ C`` containing it); det A is signed on ``K``. Two solutions
   whose det A signs differ cannot be joined inside one aspect: det A is continuous along
   any path of configurations, so it would vanish somewhere (the answer is then
   ``found=False`` with that reason, not an exception).
2. **Search.** In the joint-space paving (``map_joint_space(..., signs=["detA"])``) the
   sheet of the box holding the joint point whose region contains a solution's ``K`` is that
   solution's branch. A shortest chain of sheets linked by :func:`intervalws.sheet_graph`
   edges (proved to be one branch, det A of one decided sign) joins the start sheet to the
   goal sheet. Boxes without a certified count still carry their sheets, so the chain can
   cross a fold curve on a branch that does not fold there. No chain: ``found=False``
   ("at this resolution").
   Without a map (``search="branch"``) the chain is grown from the start instead: a flood
   fill of the start's branch over a grid of joint cells, each node a Krawczyk-proved pose
   box of one root over its cell with det A of the start's sign, linked to the cell it came
   from by containment, until a node at the joint point's cell holds the goal. Only the
   followed aspect is proved, not every DKP solution of every box (the 3-RPS, whose
   6-unknown Krawczyk test needs joint boxes of a few thousandths, cannot afford a complete
   map around a cusp).
   ``search="loops"`` tries random closed joint triangles through the joint point instead,
   the start followed in floating point (no proof) until one ends at the goal.
3. **Polyline.** Joint point, centres of the shared faces of consecutive boxes of the chain,
   joint point again (each segment lies in one box); straight shortcuts are taken while
   they stay inside the chain's boxes.
4. **Proof.** Each segment is a linear joint path ``q(t)``, ``t`` in ``[0, 1]``, followed by
   certified continuation (:mod:`intervalws.continuation`) from the configuration reached by
   the previous one: the first sheet of the segment must contain the previous segment's end
   enclosure (for the first segment: the start's ``K``), so the pieces form one continuous
   branch. det A and det B are proved nonzero along it and the pose proved inside the pose
   box, and :func:`intervalws.check_trajectory` (``joints=``, ``start=``) must say
   "singularity-free" for the same segment. The end enclosure of the last segment must lie
   in the goal's ``C`` (so it *is* the goal solution) and be disjoint from the start's ``C``
   (so it is not the start). Only then is ``certified`` True.

The paving only guides the search; the proof of step 4 does not depend on it.
"""

from dataclasses import dataclass, field
import math
import weakref

import numpy as np
import sympy

from .assembly_search import (Cells, branch_search, face_polyline, loop_search, search_box,
                              shortcut, shortest_chain)
from .continuation import TimePath, analyse, check_names, parse_path, root_at, track
from .kinematics import kinematics
from .solve import UNIQUE

from .solve_kernels import disjoint_mod, inside_mod

__all__ = ["AssemblyPath", "DKPSolution", "find_assembly_mode_path",
           "certify_assembly_mode_path"]

TWO_PI = 2.0 * np.pi


@dataclass
class DKPSolution:
    """One direct-kinematics solution at the joint point, certified.

    Attributes
    ----------
    pose : dict name -> float, Newton-refined values (midpoint of ``enclosure``)
    enclosure : (lo, hi) arrays: holds the solution (Krawczyk image ``K``)
    region : (lo, hi) arrays: proved to hold exactly this one solution at the joint point
    sign : int, certified sign of det A at the solution (+1 / -1)
    sheet : int, row of ``paving.sheets`` of this solution's branch over the box holding the
        joint point, -1 when no sheet there holds it
    """

    pose: dict
    enclosure: tuple
    region: tuple
    sign: int
    sheet: int = -1

    def __repr__(self):
        p = ", ".join(f"{k}={v:.6g}" for k, v in self.pose.items())
        return f"DKPSolution({p}; det A {'+' if self.sign > 0 else '-'}, sheet {self.sheet})"


@dataclass
class AssemblyPath:
    """Result of :func:`find_assembly_mode_path`.

    Attributes
    ----------
    found : bool, a chain of sheets of one aspect joins the start and the goal
    reason : str, why not (or a one-line summary when found)
    certified : bool, every segment proved singularity-free on one continuous branch that
        starts at the start solution and ends at the goal solution (see the module
        docstring); False when not proved (or ``certify=False``)
    sign : int, det A sign of the aspect (0 when the two solutions differ in sign)
    joints : dict, the joint point
    start, goal : :class:`DKPSolution`
    polyline : (k, n_joints) float array, vertices of the joint path (first and last row:
        the joint point), columns in ``joint_names`` order
    joint_names : list of str
    sheets : (n,) int64, rows of ``paving.sheets`` along the chain
    boxes : (n,) int64, their boxes
    segments : list of TrajectoryResult, :func:`intervalws.check_trajectory` of each
        segment (``t`` in [0, 1])
    proofs : list of dict, per segment: the continuation's own verdict (``ok``, ``pieces``,
        ``reason``) and the end enclosure ``end = (lo, hi)``
    end : (lo, hi) or None, certified enclosure of the configuration reached at the end
    paving : the joint-space Paving searched (None with ``search="branch"``, where
        ``sheets`` and ``boxes`` number the cells of the chain)
    """

    found: bool
    reason: str
    certified: bool = False
    sign: int = 0
    joints: dict = field(default_factory=dict)
    start: DKPSolution = None
    goal: DKPSolution = None
    polyline: np.ndarray = None
    joint_names: list = field(default_factory=list)
    sheets: np.ndarray = None
    boxes: np.ndarray = None
    segments: list = field(default_factory=list)
    proofs: list = field(default_factory=list)
    end: tuple = None
    paving: object = field(default=None, repr=False)

    def __repr__(self):
        if not self.found:
            return f"<AssemblyPath not found: {self.reason}>"
        cert = "certified" if self.certified else "NOT certified"
        chain = "no sheet chain" if self.sheets is None else f"{len(self.sheets)} sheets"
        return (f"<AssemblyPath {cert}: det A {'+' if self.sign > 0 else '-'}, "
                f"{chain}, {len(self.polyline) - 1} segments; "
                f"{self.reason}>")


# ---------------------------------------------------------------------------------------------
# input
# ---------------------------------------------------------------------------------------------

def _exact(v, what):
    """Exact rational value of a number or a decimal string (ValueError otherwise)."""
    if isinstance(v, bool):
        raise ValueError(f"{what} must be a number, got {v!r}")
    if isinstance(v, (sympy.Rational,)):
        return v
    if isinstance(v, (int, np.integer)):
        return sympy.Integer(int(v))
    if isinstance(v, (float, np.floating)):
        if not math.isfinite(float(v)):
            raise ValueError(f"{what} must be finite, got {v!r}")
        return sympy.Rational(repr(float(v)))
    if isinstance(v, str):
        try:
            r = sympy.Rational(v.strip())
        except (TypeError, ValueError):
            raise ValueError(f"{what} must be a number or a decimal string, got {v!r}") \
                from None
        return r
    raise ValueError(f"{what} must be a number, got {type(v).__name__} {v!r}")


def _require_keys(values, names, what, kind, member, extra=""):
    """ValueError unless ``values`` is a dict with exactly the keys ``names`` (messages:
    "{what} must be a dict of {kind} ({names}){extra}", "... which is not {member}")."""
    if not isinstance(values, dict):
        raise ValueError(f"{what} must be a dict of {kind} ({', '.join(names)}){extra}, "
                         f"got {type(values).__name__}")
    check_names(values, names, lambda k: ValueError(
        f"{what} names {k!r}, which is not {member} (expected {names})"),
        lambda ms: ValueError(f"{what} gives no value for {ms}"))


def _joint_point(model, joints, paving):
    names = list(model.joint_names)
    _require_keys(joints, names, "joints", "the joint values", f"a joint of {model.name}")
    q = {n: _exact(joints[n], f"joints[{n!r}]") for n in names}
    sl = {k: sympy.Rational(v) for k, v in dict(paving.meta.get("slice", {})).items()}
    for k, v in sl.items():
        if q[k] != v:
            raise ValueError(f"joints[{k!r}] = {float(q[k])} is not on the slice {k} = "
                             f"{float(v)} of the joint-space map")
    for i, n in enumerate(paving.variables):
        lo, hi = paving.box_lo[i], paving.box_hi[i]
        if not (lo <= float(q[n]) <= hi):
            raise ValueError(f"the joint point {n} = {float(q[n])} lies outside the mapped "
                             f"box [{lo}, {hi}] of {n}")
    return q


def _check_paving(model, paving, slice_):
    meta = paving.meta or {}
    if meta.get("kind") != "joint space":
        raise ValueError("paving must be a joint-space map (map_joint_space), got kind "
                         f"{meta.get('kind')!r}")
    if meta.get("model") != model.name:
        raise ValueError(f"paving is a map of {meta.get('model')!r}, not of {model.name!r}")
    if "detA" not in paving.sheets or len(paving.sheets["box"]) == 0:
        raise ValueError("paving has no sheets with det A signs: map it with "
                         "signs=['detA'] (or signs=True)")
    if slice_ is not None:
        want = {k: sympy.Rational(str(v)) for k, v in dict(slice_).items()}
        have = {k: sympy.Rational(v) for k, v in dict(meta.get("slice", {})).items()}
        if want != have:
            raise ValueError(f"slice {dict(slice_)} differs from the paving's slice "
                             f"{dict(meta.get('slice', {}))}")


# ---------------------------------------------------------------------------------------------
# certified solutions at the joint point
# ---------------------------------------------------------------------------------------------

class _Point:
    """The DKP at the joint point: Newton, Krawczyk, det A sign (trajectory kernels)."""

    def __init__(self, model, q):
        from .codegen import enclose_constant
        self.kin = kinematics(model, "joints")
        self.names = list(self.kin.U_names)
        enc = [enclose_constant(q[n]) for n in model.joint_names]
        self.dlo = np.array([e[0] for e in enc], float)[:, None]
        self.dhi = np.array([e[1] for e in enc], float)[:, None]
        self.d = 0.5 * self.dlo + 0.5 * self.dhi
        pb = self.kin.problem
        self.scale = 1.0 + np.abs(pb.domain_hi - pb.domain_lo)
        self.periodic = np.array([n in set(model.periodic) for n in self.names], bool)
        self.bounds = self.kin.limits

    def newton(self, u):
        x, ok, _ = self.kin.problem.newton(self.d, np.asarray(u, float)[:, None])
        return x[:, 0], bool(ok[0])

    def certify(self, x, cover=None):
        """(C, K, sign) for the float root x, or None; ``cover`` (lo, hi): a box C must
        contain (the end enclosure of a path, to identify its solution)."""
        pb = self.kin.problem
        for r in (1e-9, 1e-7, 1e-5, 1e-3):
            rad = r * self.scale
            clo, chi = x - rad, x + rad
            if cover is not None:
                clo, chi = np.minimum(clo, cover[0] - rad), np.maximum(chi, cover[1] + rad)
            st, klo, khi = pb.test(self.dlo, self.dhi, clo[:, None], chi[:, None])
            if st[0] == UNIQUE:
                klo, khi = klo[:, 0], khi[:, 0]
                a_lo, a_hi, fl = self.kin.ext_mv(np.vstack([self.dlo, klo[:, None]]),
                                                 np.vstack([self.dhi, khi[:, None]]))
                sg = 0 if fl[0] != 0 else (1 if a_lo[0, 0] > 0 else (-1 if a_hi[0, 0] < 0
                                                                     else 0))
                return (clo, chi), (klo, khi), sg
        return None

    def wrap(self, x):
        """Periodic coordinates moved into [lo, lo + 2 pi) of their bounds."""
        x = np.array(x, float)
        lo = self.bounds[0]
        p = self.periodic
        x[p] = lo[p] + np.mod(x[p] - lo[p], TWO_PI)
        return x

    def solution(self, pose, what):
        """DKPSolution from a dict of pose values (ValueError when it is not a solution)."""
        _require_keys(pose, self.names, what, "pose values", "a pose coordinate",
                      " or an index")
        try:
            u = np.array([float(pose[n]) for n in self.names])
        except (TypeError, ValueError):
            raise ValueError(f"{what} values must be numbers") from None
        if not np.all(np.isfinite(u)):
            raise ValueError(f"{what} values must be finite")
        x, ok = self.newton(u)
        fmt = lambda v: "{" + ", ".join(f"{n}: {a:.9g}" for n, a in zip(self.names, v)) + "}"
        if not ok or np.max(np.abs(x - u) / (1.0 + np.abs(u))) > 1e-6:
            near = f" (Newton went to {fmt(x)})" if ok else ""
            raise ValueError(f"{what} {fmt(u)} is not a DKP solution at the joint point"
                             f"{near}")
        x = self.wrap(x)
        lo, hi = self.bounds
        if np.any(x < lo) or np.any(x > hi):
            raise ValueError(f"{what} {fmt(x)} lies outside the model's pose box")
        return self._make(x, what)

    def _make(self, x, what, cover=None):
        cert = self.certify(x, cover)
        if cert is None or cert[2] == 0:
            raise ValueError(f"{what}: the solution at the joint point could not be "
                             f"certified (det A may vanish there: a singular configuration)")
        C, K, sg = cert
        mid = 0.5 * K[0] + 0.5 * K[1]
        return DKPSolution(pose=dict(zip(self.names, mid.tolist())), enclosure=K, region=C,
                           sign=int(sg))


def _inside(klo, khi, clo, chi, periodic):
    """K ⊂ C proved, modulo 2 pi in the periodic coordinates (``periodic``: a bool mask)."""
    return inside_mod(klo, khi, clo, chi, np.where(periodic, TWO_PI, 0.0))


def _disjoint(alo, ahi, blo, bhi, periodic):
    """A and B proved disjoint, modulo 2 pi in the periodic coordinates."""
    return disjoint_mod(alo, ahi, blo, bhi, np.where(periodic, TWO_PI, 0.0))


def _point_boxes(paving, p):
    """Boxes holding the joint point (``p`` = (lo, hi) enclosures of its free joints)."""
    lo, hi = p
    return np.nonzero(np.all((paving.lower <= lo) & (paving.upper >= hi), axis=1))[0]


def _solutions_at(point, paving, p):
    """Certified solutions at the joint point from the sheets of its box(es), sorted."""
    sh = paving.sheets
    boxes = _point_boxes(paving, p)
    rows = np.nonzero(np.isin(sh["box"], boxes))[0]
    sols = []
    for s in rows:
        x, ok = point.newton(0.5 * sh["klo"][s] + 0.5 * sh["khi"][s])
        if not ok:
            continue
        try:
            sol = point._make(point.wrap(x), "solution")
        except ValueError:
            continue
        if any(not _disjoint(*sol.enclosure, *o.region, point.periodic) for o in sols):
            continue
        sols.append(sol)
    sols.sort(key=lambda o: tuple(o.pose.values()))
    return sols


def _sheet_of(sol, paving, p, periodic):
    """Row of the sheet over the joint point's box whose region holds the solution, or -1."""
    sh = paving.sheets
    for b in _point_boxes(paving, p):
        for s in np.nonzero(sh["box"] == b)[0]:
            if _inside(*sol.enclosure, sh["lo"][s], sh["hi"][s], periodic):
                return int(s)
    return -1


# ---------------------------------------------------------------------------------------------
# proof
# ---------------------------------------------------------------------------------------------

def _num(v):
    """Exact decimal text of a float (or of an exact rational)."""
    if isinstance(v, sympy.Rational):
        return f"({v.p}/{v.q})"
    return f"({repr(float(v))})"


def _segment_spec(names, a, b):
    return {n: f"{_num(x)} + ({_num(y)} - {_num(x)})*t" if x != y else _num(x)
            for n, x, y in zip(names, a, b)}


def _prove_segment(model, spec, k_prev, tol, max_pieces):
    """Certified continuation of one joint segment from the root in ``k_prev`` at t = 0:
    (ok, reason, end enclosure or None, pieces)."""
    kin = kinematics(model, "joints")
    path = TimePath(parse_path(model, spec, list(model.joint_names), "joints"))
    d0, bad = path.point(0.0)
    if bad[0]:
        return False, "path not defined at t = 0", None, 0
    klo, khi = k_prev
    x, ok, _ = kin.problem.newton(d0, (0.5 * klo + 0.5 * khi)[:, None])
    if not ok[0]:
        return False, "Newton failed at the segment start", None, 0

    def check_start(br, clo, chi):
        # the first sheet holds exactly one root for every joint value of its piece; the
        # previous end root lies in k_prev, so k_prev ⊂ C makes it this sheet's root
        return bool(np.all(klo >= clo) and np.all(khi <= chi))

    br = track(kin, path, 0.0, 1.0, x[:, 0], None, check_start, wm=None,
               max_pieces=max_pieces)
    if br.fail is not None or len(br.a) == 0 or br.b[-1] != 1.0:
        why = br.fail[1] if br.fail is not None else "no piece"
        return False, f"continuation stopped: {why}", None, len(br.a)
    issues = analyse(br, tol, tol, max_items=max_pieces).issues()
    end = root_at(br, 1.0)
    if issues:
        return False, "not proved singularity-free (" + ", ".join(issues) + ")", end, \
            len(br.a)
    return True, "singularity-free", end, len(br.a)


def _certify(model, point, names, poly, start, goal, tol, max_pieces):
    from .trajectory import check_trajectory
    segments, proofs = [], []
    k_prev = start.enclosure
    ok_all = True
    reason = ""
    for a, b in zip(poly[:-1], poly[1:]):
        spec = _segment_spec(names, a, b)
        ok, why, end, pieces = _prove_segment(model, spec, k_prev, tol, max_pieces)
        mid = 0.5 * k_prev[0] + 0.5 * k_prev[1]
        res = check_trajectory(model, joints=spec, t=(0, 1),
                               start=dict(zip(point.names, mid.tolist())), tol=tol,
                               max_pieces=max_pieces)
        segments.append(res)
        proofs.append(dict(ok=ok, reason=why, pieces=pieces, end=end))
        if not ok or res.singularity_free is not True:
            ok_all = False
            reason = (f"segment {len(segments) - 1} not certified: continuation: {why}; "
                      f"check_trajectory: {res.verdict}")
            break
        k_prev = end
    end = k_prev if ok_all else None
    if ok_all:
        ok_all, reason, goal = _identify_end(point, end, start, goal)
    return ok_all, reason, segments, proofs, end, goal


def _identify_end(point, end, start, goal):
    """(ok, reason, goal): the end enclosure proved to be ``goal``'s solution (or, with
    ``goal`` None, a DKPSolution certified around it: a region holding exactly one solution
    at the joint point contains the end enclosure) and disjoint from the start's region."""
    if goal is None:
        x, ok = point.newton(0.5 * end[0] + 0.5 * end[1])
        try:
            if not ok:
                raise ValueError("Newton failed")
            goal = point._make(point.wrap(x), "end", cover=end)
        except ValueError:
            return False, ("the end configuration could not be certified as one DKP "
                           "solution at the joint point"), None
    if not _inside(*end, *goal.region, point.periodic):
        return False, "the end enclosure is not inside the goal's region", goal
    if _inside(*end, *start.region, point.periodic):
        return False, ("singularity-free, but the path returns to the start solution (no "
                       "change of assembly mode)"), goal
    if not _disjoint(*end, *start.region, point.periodic):
        return False, "the end enclosure is not disjoint from the start's region", goal
    return True, ("certified: every segment singularity-free on one branch, end "
                  "configuration proved to be the goal solution, distinct from the "
                  "start"), goal


# ---------------------------------------------------------------------------------------------
# public entry point
# ---------------------------------------------------------------------------------------------

def find_assembly_mode_path(model, joints, *, start, goal, slice=None, box=None, eps=0.05,
                            paving=None, search="map", certify=True, simplify=True, tol=1e-6,
                            max_pieces=200000, max_nodes=200000):
    """A non-singular path joining two DKP solutions of the same joint values.

    Parameters
    ----------
    model : Model or str
    joints : dict name -> number (or decimal string): the joint point, every joint of the
        model (joints fixed by ``slice`` must have their slice value)
    start, goal : dict of pose values of a DKP solution at ``joints`` (refined by Newton),
        or an index into the certified solutions at ``joints`` (the sheets of the map's box
        holding the point, sorted by their pose values in model order; incomplete when
        that box's count is not certified)
    slice, box, eps : the joint-space map to search (see
        :func:`intervalws.map_joint_space`); ignored when ``paving`` is given
    paving : an existing ``map_joint_space(..., signs=["detA"])`` result to search
    search : ``"map"`` (default): the sheet graph of a joint-space map (``paving``, or
        ``map_joint_space(model, eps, slice=slice, box=box)``); ``"branch"``: no map, the
        start's branch is followed by a flood fill over a grid of joint cells of width
        ``eps`` covering ``box`` (every free joint bounded), the joint point at the centre
        of a cell; a node is a cell with a Krawczyk-proved pose box of one root, det A of
        the start's sign proved on it, linked to the cell it came from by containment (one
        branch). For robots whose complete maps are too expensive (the 3-RPS: every DKP
        solution of every box must be proved, where the path needs one). ``start`` and
        ``goal`` are then pose dicts. ``"loops"``: no map either; ``max_nodes`` random
        closed joint triangles (joint point, two vertices uniform in ``box``, joint point;
        seeded, so reproducible) along which the start is followed in floating point at
        joint steps of at most ``eps`` (:func:`intervalws.assembly_search.loop_search`);
        the shortest that end at the goal (at most 3) are proved in turn. For robots whose
        mode-changing loops go far around cusp curves (the 3-PPPS), where cells small
        enough for Krawczyk are too many.
    certify : bool, prove the path (segments by :func:`intervalws.check_trajectory`)
    simplify : bool, take straight shortcuts inside the chain's boxes (fewer segments)
    tol : float, time tolerance of the segment checks (0 < tol <= 1e-6)
    max_pieces : int, limit of the continuation per segment
    max_nodes : int, limit of the branch search (``search="branch"``), number of triangles
        tried (``search="loops"``)

    Returns
    -------
    AssemblyPath
        ``found=False`` with a ``reason`` when the solutions have opposite det A signs (no
        path inside one aspect exists at all), when a solution has no certified sheet at
        the joint point, or when no chain of sheets joins them at this resolution.

    Raises
    ------
    ValueError
        start equal to goal, a joint point outside the mapped box or off its slice, a pose
        that is not a DKP solution at the joint point, an index out of range, a paving of
        another model or without det A signs.

    Examples
    --------
    The cusp (16.03, 29.57) of the slice rho1 = 14.98 of the default 3-RPR; at the joint
    point below, in its wedge, the certified solutions sorted by x are (10.21, 10.96, 0.060)
    and (14.156, -4.900, -0.082) (det A > 0) and two with det A < 0 (the map takes about
    5 minutes of CPU):

    >>> import intervalws as iw
    >>> res = iw.find_assembly_mode_path(                              # doctest: +SKIP
    ...     "3rpr", {"rho1": 14.98, "rho2": 16.48, "rho3": 28.67}, start=2, goal=0,
    ...     slice={"rho1": 14.98}, box={"rho2": (15.2, 16.9), "rho3": (28.6, 30.3)},
    ...     eps=0.025)
    >>> res.found, res.certified, res.sign                           # doctest: +SKIP
    (True, True, 1)
    >>> iw.find_assembly_mode_path("3rpr", res.joints, start=2, goal=1,  # doctest: +SKIP
    ...                            paving=res.paving).reason
    'start and goal have opposite det A signs (+1 / -1): ...'
    """
    from .maps import map_joint_space
    from .model import as_model
    model = as_model(model)
    if search not in ("map", "branch", "loops"):
        raise ValueError(f"search must be 'map', 'branch' or 'loops', got {search!r}")
    if search != "map":
        return _find_without_map(model, joints, start, goal, slice, box, eps, certify,
                                 simplify, tol, max_pieces, max_nodes, search)
    if paving is None:
        if box is not None and not isinstance(box, dict):
            raise ValueError(f"box must be a dict name -> (lo, hi), got {box!r}")
        paving = map_joint_space(model, eps, signs=["detA"], slice=slice, box=box)
    _check_paving(model, paving, slice)
    q = _joint_point(model, joints, paving)
    names = list(model.joint_names)
    free = list(paving.variables)
    point = _Point(model, q)
    jn = list(model.joint_names)
    pe = (point.dlo[[jn.index(n) for n in free], 0], point.dhi[[jn.index(n) for n in free], 0])
    p = np.array([float(q[n]) for n in free])
    periodic_u = [u for u in paving.unknowns if u in set(model.periodic)]

    sols = None

    def resolve(spec, what):
        nonlocal sols
        if isinstance(spec, (int, np.integer)) and not isinstance(spec, bool):
            if sols is None:
                sols = _solutions_at(point, paving, pe)
            if not 0 <= int(spec) < len(sols):
                raise ValueError(f"{what} = {spec} is not an index of the {len(sols)} "
                                 f"certified solutions at the joint point")
            return sols[int(spec)]
        return point.solution(spec, what)

    s0 = resolve(start, "start")
    s1 = resolve(goal, "goal")
    if not _disjoint(*s0.enclosure, *s1.region, point.periodic):
        raise ValueError("start and goal are the same DKP solution")
    s0.sheet = _sheet_of(s0, paving, pe, point.periodic)
    s1.sheet = _sheet_of(s1, paving, pe, point.periodic)
    res = AssemblyPath(found=False, reason="", joints={n: float(q[n]) for n in names},
                       start=s0, goal=s1, joint_names=names, paving=paving)
    if s0.sign != s1.sign:
        res.reason = _opposite(s0, s1)
        return res
    res.sign = s0.sign
    for s, what in ((s0, "start"), (s1, "goal")):
        if s.sheet < 0:
            res.reason = (f"the {what} solution has no certified sheet over the map's box "
                          f"holding the joint point (refine eps or move the joint point)")
            return res
    g = _sheet_graph(paving, model, periodic_u)
    box_of = np.asarray(paving.sheets["box"], np.int64)
    centre = 0.5 * paving.lower + 0.5 * paving.upper
    w = np.linalg.norm(centre[box_of[g.edge_i]] - centre[box_of[g.edge_j]], axis=1)
    chain, reached = shortest_chain(g.n, g.edge_i, g.edge_j, w, s0.sheet, [s1.sheet])
    if chain is None:
        nb = np.unique(box_of[reached]).size
        res.reason = (f"no chain of sheets proved to be one branch (det A {s0.sign:+d}) joins "
                      f"the start to the goal in this map (eps {paving.meta.get('eps')}): "
                      f"the start's component has {int(reached.sum())} sheets over {nb} "
                      f"boxes")
        return res
    chain = np.asarray(chain, np.int64)
    boxes = box_of[chain]
    res.sheets, res.boxes = chain, boxes
    res.reason = f"chain of {len(chain)} sheets over {np.unique(boxes).size} boxes"
    return _finish(res, model, point, q, names, free, paving, boxes, p, simplify, certify,
                   tol, max_pieces)


def _finish(res, model, point, q, names, free, cells, boxes, p, simplify, certify, tol,
            max_pieces):
    """Polyline through the chain's boxes, then its proof (both search modes)."""
    s0, s1 = res.start, res.goal
    pts = face_polyline(cells, boxes, p)
    if simplify:
        pts = shortcut(cells, boxes, pts)
    # full joint vectors (slice joints constant); end points exactly the joint point
    poly = np.empty((len(pts), len(names)))
    exact_rows = []
    for k, row in enumerate(pts):
        full = []
        for j, n in enumerate(names):
            if n in free:
                v = row[free.index(n)]
                full.append(q[n] if k in (0, len(pts) - 1) else float(v))
            else:
                full.append(q[n])
        exact_rows.append(full)
        poly[k] = [float(v) for v in full]
    res.found = True
    res.polyline = poly
    res.reason = res.reason + f", {len(poly) - 1} segments"
    if certify:
        ok, why, segs, proofs, end, _ = _certify(model, point, names, exact_rows, s0, s1,
                                                 tol, max_pieces)
        res.certified, res.segments, res.proofs, res.end = ok, segs, proofs, end
        res.reason = res.reason + "; " + why
    return res


def _find_without_map(model, joints, start, goal, slice_, box, eps, certify, simplify, tol,
                      max_pieces, max_nodes, search):
    """``search="branch"`` or ``"loops"``: see :func:`find_assembly_mode_path`."""
    names = list(model.joint_names)
    slice_ = dict(slice_ or {})
    for k in slice_:
        if k not in names:
            raise ValueError(f"slice names {k!r}, which is not a joint of {model.name} "
                             f"(expected {names})")
    free = [n for n in names if n not in slice_]
    bx, h = search_box(box, free, eps, search)

    class _Frame:                      # what _joint_point checks: slice and box
        meta = {"slice": {k: str(_exact(v, f"slice[{k!r}]")) for k, v in slice_.items()}}
        variables = free
        box_lo = np.array([bx[n][0] for n in free])
        box_hi = np.array([bx[n][1] for n in free])

    q = _joint_point(model, joints, _Frame)
    point = _Point(model, q)
    p = np.array([float(q[n]) for n in free])
    for what, spec in (("start", start), ("goal", goal)):
        if not isinstance(spec, dict):
            raise ValueError(f"{what} must be a dict of pose values with search={search!r} "
                             f"(indices refer to the sheets of a map), got {spec!r}")
    s0 = point.solution(start, "start")
    s1 = point.solution(goal, "goal")
    if not _disjoint(*s0.enclosure, *s1.region, point.periodic):
        raise ValueError("start and goal are the same DKP solution")
    res = AssemblyPath(found=False, reason="", joints={n: float(q[n]) for n in names},
                       start=s0, goal=s1, joint_names=names)
    if s0.sign != s1.sign:
        res.reason = _opposite(s0, s1)
        return res
    res.sign = s0.sign
    if search == "loops":
        return _by_loops(res, model, point, q, names, free, bx, h, p, certify, tol,
                         max_pieces, max_nodes)
    chain, n_nodes, why = branch_search(point, free, p, bx, h, s0, s1, max_nodes)
    if chain is None:
        res.reason = f"no path found at this resolution: {why}"
        return res
    cells = Cells(*chain)
    boxes = np.arange(len(chain[0]), dtype=np.int64)
    res.boxes = boxes
    res.sheets = boxes
    res.reason = (f"branch search: chain of {len(boxes)} cells of width {h} "
                  f"({n_nodes} nodes explored)")
    return _finish(res, model, point, q, names, free, cells, boxes, p, simplify, certify,
                   tol, max_pieces)


def _by_loops(res, model, point, q, names, free, bx, h, p, certify, tol, max_pieces,
              n_loops):
    """``search="loops"``: the shortest triangles of :func:`loop_search` that reach the goal,
    proved in turn (at most 3) until one is certified."""
    polys, tried, why = loop_search(point, free, p, bx, h, res.start, res.goal, n_loops)
    if not polys:
        res.reason = f"no path found: {why}"
        return res
    res.found = True
    head = f"loop search: {len(polys)} of {tried} random triangles reach the goal"
    for k, tri in enumerate(polys):
        rows = [[q[n] if i in (0, 3) or n not in free else float(tri[i][free.index(n)])
                 for n in names] for i in range(4)]
        res.polyline = np.array([[float(v) for v in r] for r in rows])
        res.reason = f"{head}, triangle {k} of perimeter " \
            f"{np.linalg.norm(np.diff(tri, axis=0), axis=1).sum():.3g}, 3 segments"
        if not certify:
            return res
        ok, why, res.segments, res.proofs, res.end, _ = _certify(
            model, point, names, rows, res.start, res.goal, tol, max_pieces)
        res.certified = ok
        res.reason += "; " + why
        if ok:
            break
    return res


def certify_assembly_mode_path(model, polyline, *, start, goal=None, slice=None, tol=1e-6,
                               max_pieces=200000):
    """Prove a given closed joint polyline to be a non-singular assembly-mode change.

    The proof is step 4 of the module docstring, the one :func:`find_assembly_mode_path`
    runs on the paths it finds: each segment ``q(t)`` (``t`` in [0, 1], exact vertices) is
    followed by certified continuation (parametric Krawczyk over pieces of ``t``, bisected
    as needed) from the configuration the previous segment reached, the first from the
    start solution; det A and det B are proved nonzero along it, the pose inside the pose
    box, and :func:`intervalws.check_trajectory` must say "singularity-free" for the same
    segment. det A therefore keeps the start's sign along one continuous branch. The end
    enclosure at the joint point is then identified: inside the region of ``goal`` (proved
    to hold exactly one solution at the joint point) or, without ``goal``, inside such a
    region certified around it (``res.goal``), and proved disjoint from the start's region.

    Parameters
    ----------
    model : Model or str
    polyline : sequence of vertices, each a dict joint name -> number (or exact decimal or
        rational string), or a (k, n) array; the first and the last vertex are the joint
        point (equal), k >= 3, no two consecutive vertices equal. Array columns: the joints
        in model order, or only those not fixed by ``slice``
    start : dict of pose values of a DKP solution at the joint point (refined by Newton),
        or a :class:`intervalws.points.PointSolution` of ``solve_dkp``
    goal : optional, the same: the solution the path must reach
    slice : dict joint -> value, joints held fixed at every vertex (vertex dicts may then
        omit them)
    tol, max_pieces : as for :func:`find_assembly_mode_path`

    Returns
    -------
    AssemblyPath
        ``found`` True (the path was given), ``sheets``/``boxes`` None; ``certified`` True
        with ``goal`` the solution reached, or False with ``reason`` naming the segment that
        failed (``"segment k not certified: ..."``: a singularity, a fold where the branch
        ends, the pose box left) or the end check (the path returns to the start solution,
        the end not identified); ``found=False`` when start and goal have opposite det A
        signs.

    Raises
    ------
    ValueError
        a malformed polyline (not closed, fewer than 3 vertices, a repeated vertex, a value
        off the slice), a start or goal that is not a DKP solution at the joint point, start
        equal to goal.
    """
    from .model import as_model
    model = as_model(model)
    names = list(model.joint_names)
    rows = _polyline_rows(names, polyline, slice)
    q = dict(zip(names, rows[0]))
    point = _Point(model, q)
    s0 = point.solution(_pose_of(start), "start")
    s1 = None if goal is None else point.solution(_pose_of(goal), "goal")
    if s1 is not None and not _disjoint(*s0.enclosure, *s1.region, point.periodic):
        raise ValueError("start and goal are the same DKP solution")
    res = AssemblyPath(found=True, reason="given polyline", joints={n: float(q[n]) for n in
                       names}, start=s0, goal=s1, sign=s0.sign, joint_names=names,
                       polyline=np.array([[float(v) for v in r] for r in rows]))
    if s1 is not None and s0.sign != s1.sign:
        res.found, res.sign, res.reason = False, 0, _opposite(s0, s1)
        return res
    ok, why, segs, proofs, end, s1 = _certify(model, point, names, rows, s0, s1, tol,
                                              max_pieces)
    res.certified, res.segments, res.proofs, res.end, res.goal = ok, segs, proofs, end, s1
    res.reason = f"given polyline of {len(rows) - 1} segments; {why}"
    return res


def _pose_of(spec):
    """A pose dict from a dict or a PointSolution (its ``values``)."""
    return spec.values if isinstance(getattr(spec, "values", None), dict) else spec


def _polyline_rows(names, polyline, slice_):
    """Exact vertices (lists in ``names`` order) of a closed polyline (see
    :func:`certify_assembly_mode_path`)."""
    fixed = {k: _exact(v, f"slice[{k!r}]") for k, v in dict(slice_ or {}).items()}
    _require_keys({**{n: 0 for n in names}, **fixed}, names, "slice", "joint values", "a joint")
    free = [n for n in names if n not in fixed]
    rows = []
    for i, v in enumerate(list(polyline)):
        what = f"polyline[{i}]"
        if not isinstance(v, dict):
            v = list(np.atleast_1d(np.asarray(v, dtype=object)))
            if len(v) not in (len(names), len(free)):
                raise ValueError(f"{what} has {len(v)} values, expected {len(names)} "
                                 f"({names}) or {len(free)} ({free})")
            v = dict(zip(names if len(v) == len(names) else free, v))
        _require_keys({**fixed, **v}, names, what, "the joint values", "a joint")
        rows.append([_exact(v[n], f"{what}[{n!r}]") if n in v else fixed[n] for n in names])
        off = [n for n in fixed if rows[-1][names.index(n)] != fixed[n]]
        if off:
            raise ValueError(f"{what}: {off[0]} is not on the slice {off[0]} = "
                             f"{float(fixed[off[0]])}")
        if i and rows[-1] == rows[-2]:
            raise ValueError(f"polyline vertices {i - 1} and {i} are equal (an empty segment)")
    if len(rows) < 3 or rows[0] != rows[-1]:
        raise ValueError(f"polyline must be closed, with at least 3 vertices: its first and "
                         f"last vertices (the joint point) equal; got {len(rows)} vertices")
    return rows


def _opposite(s0, s1):
    return (f"start and goal have opposite det A signs ({s0.sign:+d} / {s1.sign:+d}): det A "
            f"is continuous along any motion, so every path joining them crosses a parallel "
            f"singularity (det A = 0); no path exists inside one aspect")


# the det A sheet graph of each joint paving searched (kept while the paving lives)
_GRAPHS = weakref.WeakKeyDictionary()


def _sheet_graph(paving, model, periodic_u):
    from .aspects import sheet_graph
    g = _GRAPHS.get(paving)
    if g is None:
        g = sheet_graph(paving, by=("detA",), periodic_unknowns=periodic_u, model=model)
        _GRAPHS[paving] = g
    return g
