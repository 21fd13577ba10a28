"""Workspace and joint-space maps: the paver applied to a robot model.

``map_workspace`` paves the pose box; each box gets a certified number of inverse kinematic
solutions within the joint limits (one *sheet* per solution branch, with the signs of det A,
det B and the working mode on it). ``map_joint_space`` paves the joint box (or a slice of it)
with certified numbers of direct kinematic solutions inside the model's pose box (the search
domain: results say so in ``meta["search_domain"]``).
"""

import math

import numpy as np
import sympy

from .errors import InputError, ModelError
from .exact import float_bounds
from .model import as_model, full_circles
from .paver import pave
from .solve import System

__all__ = ["map_workspace", "map_joint_space", "resume", "ikp_problem", "dkp_problem"]

_PROBLEMS = {}


def _eps_vector(eps, names):
    """eps as one number, or a dict giving each paved coordinate its own minimum width."""
    if isinstance(eps, dict):
        unknown = set(eps) - set(names)
        if unknown:
            raise InputError(f"eps names {sorted(unknown)}, which are not paved coordinates "
                             f"(expected {names})")
        missing = [n for n in names if n not in eps]
        if missing:
            raise InputError(f"eps gives no width for {missing}")
        return np.array([_check_eps(eps[n]) for n in names])
    return np.full(len(names), _check_eps(eps))


def _check_eps(eps):
    if isinstance(eps, (bool, np.bool_)):
        raise InputError(f"eps must be a positive number, got {eps!r}")
    try:
        e = float(eps)
    except (TypeError, ValueError):
        raise InputError(f"eps must be a positive number, got {eps!r}") from None
    if not (e > 0) or not math.isfinite(e):
        raise InputError(f"eps must be a positive finite number, got {eps!r}")
    return e


def _slice_subs(model, slice_, allowed, kind):
    subs = {}
    if not slice_:
        return subs
    names = {str(s): s for s in allowed}
    for k, v in dict(slice_).items():
        if k not in names:
            raise InputError(f"slice names {k!r}, which is not a {kind} of {model.name} "
                             f"(expected one of {sorted(names)})")
        try:
            fv = float(v)
        except (TypeError, ValueError):
            raise InputError(f"slice value of {k!r} must be a number, got {v!r}") from None
        if not math.isfinite(fv):
            raise InputError(f"slice value of {k!r} must be finite, got {v!r}")
        # exact: numbers as decimals (0.1 -> 1/10), sympy expressions as given (no nsimplify,
        # which may replace a value by a nearby "simpler" one)
        val = sympy.Rational(str(v)) if isinstance(v, (int, float, str)) else \
            sympy.sympify(v).xreplace({f: sympy.Rational(str(f)) for f in
                                       sympy.sympify(v).atoms(sympy.Float)})
        subs[names[k]] = val
    return subs


def _extras(model, subs):
    ex = {}
    for name, which in (("detA", "A"), ("detB", "B")):
        # large determinants are never expanded: enclosed numerically from the generated
        # enclosures of the matrix entries (interval Gaussian elimination)
        ex[name] = model.kernel_det(which).xreplace(subs).as_extra()
    if getattr(model, "decoupled", False):
        mode = []
        for eq, q in zip(model.equations, model.joints):
            mode.append(sympy.diff(eq, q).xreplace(subs))
        ex["mode"] = mode
    return ex


def _fixed(params, subs):
    """Slice values as fixed parameters: index -> float enclosure of the exact value."""
    from .codegen import enclose_constant
    return {params.index(s): enclose_constant(v) for s, v in subs.items()}


def ikp_problem(model, slice_=None):
    """The inverse kinematic problem: pose coordinates paved, joints (+ passive) unknown.

    Returns (system, (box_lo, box_hi) of the free coordinates, slice substitutions, fixed)."""
    model = as_model(model)
    if model.constraints:
        raise InputError(f"{model.name} has pose constraints {list(model.constraints)}: its "
                         f"pose coordinates are not independent, so its workspace cannot be "
                         f"paved as a box; map its joint space instead")
    subs = _slice_subs(model, slice_, model.pose, "pose coordinate")
    params = list(model.pose)
    unknowns = list(model.joints) + list(model.passive)
    table = dict(model.joint_limits)
    table.update(model.bounds)
    dom = float_bounds([table[str(u)] for u in unknowns])
    eqs = list(model.equations)
    return _system("ikp", model, eqs, params, unknowns, dom, subs, model.bounds,
                   full_circles(model, unknowns, table))


def dkp_problem(model, slice_=None):
    """The direct kinematic problem: joints paved, pose (+ passive) unknown."""
    model = as_model(model)
    subs = _slice_subs(model, slice_, model.joints, "joint")
    params = list(model.joints)
    unknowns = list(model.pose) + list(model.passive)
    dom = float_bounds([model.bounds[str(u)] for u in unknowns])
    eqs = list(model.equations) + list(model.constraints)
    return _system("dkp", model, eqs, params, unknowns, dom, subs, model.joint_limits,
                   full_circles(model, unknowns, model.bounds))


def _system(kind, model, eqs, params, unknowns, dom, subs, param_table, periodic=()):
    """The (cached) System of a problem, the float box of its free parameters, the slice
    substitutions and the fixed-parameter enclosures."""
    # compact in floats (hypothesis H1 of the regions engine; the sheet and legs engines
    # bisect and exclude on finite boxes too), checked before any kernel is built
    from .regions import check_domain
    search, paved = ("joint limits", "pose box") if kind == "ikp" else \
        ("pose box", "joint limits")
    check_domain([str(u) for u in unknowns], dom[0], dom[1],
                 [float(str(u) in periodic) for u in unknowns],
                 f"search domain ({search}) of {model.name}")
    free = [p for p in params if p not in subs]
    box = float_bounds([param_table[str(p)] for p in free])
    check_domain([str(p) for p in free], box[0], box[1], [0.0] * len(free),
                 f"paved box ({paved}) of {model.name}")
    key = (kind, model.name, tuple(map(str, eqs)), tuple(map(str, dom[0])),
           tuple(map(str, dom[1])), periodic)
    if key not in _PROBLEMS:
        _PROBLEMS[key] = System(eqs, params, unknowns, dom, extras=_extras(model, {}),
                                periodic=periodic)
    return _PROBLEMS[key], box, subs, _fixed(params, subs)


def _check_slice_in_bounds(model, subs, table, what="bounds"):
    from .exact import enclose, proven_zero
    for s, v in subs.items():
        lo, hi = table[str(s)]
        # proven with exact enclosures (a sympy comparison may rest on a 15-digit evalf)
        if not all(enclose(d)[0] >= 0 or proven_zero(d) for d in (v - lo, hi - v)):
            raise InputError(f"slice {s} = {float(v):g} lies outside its bounds "
                             f"[{float(lo):g}, {float(hi):g}] ({what} of {model.name})")


def _restrict(names, lo, hi, box):
    """Restrict the paved box to ``box`` = {name: (lo, hi)} (a region of interest)."""
    if not box:
        return lo, hi
    lo, hi = lo.copy(), hi.copy()
    for k, v in dict(box).items():
        if k not in names:
            raise InputError(f"box names {k!r}, which is not a paved coordinate (expected one "
                             f"of {names})")
        try:
            a, b = (float(v[0]), float(v[1]))
        except (TypeError, ValueError, IndexError):
            raise InputError(f"box[{k!r}] must be a pair (lo, hi), got {v!r}") from None
        if not (math.isfinite(a) and math.isfinite(b) and a < b):
            raise InputError(f"box[{k!r}] needs finite lo < hi, got {v!r}")
        i = names.index(k)
        if a < lo[i] or b > hi[i]:
            raise InputError(f"box[{k!r}] = ({a:g}, {b:g}) leaves the model's range "
                             f"[{lo[i]:.10g}, {hi[i]:.10g}] of {k}")
        lo[i], hi[i] = a, b
    return lo, hi


def _decide(signs):
    dec = ["count"]
    if signs is True:
        dec += ["detA", "detB"]
    elif signs:
        dec += list(signs)
    return dec


def _meta(model, kind, subs, eps, search, periodic_unknowns=()):
    return dict(model=model.name, kind=kind, parameters={k: str(v) for k, v in
                                                          model.parameters.items()},
                periodic_unknowns=list(periodic_unknowns),
                slice={str(k): str(v) for k, v in subs.items()}, search_domain=search,
                eps_requested=({k: float(v) for k, v in eps.items()} if isinstance(eps, dict)
                               else float(eps)),
                units={str(k): str(v) for k, v in dict(getattr(model, "units", {}) or {}).items()},
                geometry=_geometry_meta(model) if kind == "workspace" else {})


def _geometry_meta(model):
    """``model.geometry`` in floats (JSON, for the figures' base and platform points) with
    the model's pose names; {} without a ``[geometry]`` field."""
    g = dict(getattr(model, "geometry", {}) or {})
    if not g:
        return {}

    def pts(table):
        return {n: [float(c) for c in v] for n, v in (table or {}).items()}
    return dict(frame=list(g["frame"]), pose=[str(v) for v in model.pose],
                base=pts(g.get("base")), platform=pts(g.get("platform")),
                guides={n: dict(point=[float(c) for c in d["point"]],
                                direction=[float(c) for c in d["direction"]],
                                joint=d.get("joint"),
                                range=None if d.get("range") is None
                                else [float(c) for c in d["range"]])
                        for n, d in (g.get("guides") or {}).items()})



def map_workspace(model, eps=0.05, *, signs=False, slice=None, box=None, max_boxes=None,
                  time_limit=None, progress=False, method=None):
    """Certified map of the pose box: number of IKP solutions within joint limits per box.

    Parameters
    ----------
    model : Model or str
    eps : float, or dict {coordinate: width}: boxes narrower than ``eps`` in every coordinate
        are not split further (a dict gives angles and lengths their own resolution)
    signs : False, True, or a list among ``"detA"``, ``"detB"``, ``"mode"``: also split until
        these signs are decided on every sheet (or ``eps`` is reached)
    slice : dict, fixes some pose coordinates (a section of the workspace)
    box : dict name -> (lo, hi), restricts the paved box to a region of interest
    max_boxes, time_limit : stop limits; the result is then incomplete and resumable
    progress : show a tqdm progress bar
    method : None (default): ``"legs"`` for a model whose legs decouple, else
        ``"regions"``; ``"legs"``: the count is the product of each leg's closed-form root
        count, proved per box (robots whose equation i is a quadratic in joint i alone, as
        the Delta-like family; see :mod:`intervalws.legs`; other models are refused with the
        reason); ``"regions"``: counts constant on regions proven free of the
        characteristic set (:mod:`intervalws.regions`; Sigma enclosed once as an image
        where the system separates, :mod:`intervalws.images`, else by a nested-box search
        per box); ``"regions-search"``: the regions engine with its nested-box search
        forced (for comparison); ``"sheets"``: the per-box engine, a certified sheet per
        solution over every counted box. A map asked for ``signs`` runs the sheet engine.

    Returns
    -------
    Paving over the (free) pose coordinates.

    Examples
    --------
    >>> import intervalws as iw
    >>> ws = iw.map_workspace("orthoglide", eps=0.5)        # doctest: +SKIP
    >>> sorted(ws.counts())                                  # doctest: +SKIP
    [0, 1]
    """
    return _map("workspace", model, eps, signs, slice, box, max_boxes, time_limit, progress,
                method)


def map_joint_space(model, eps=0.05, *, signs=False, slice=None, box=None, max_boxes=None,
                    time_limit=None, progress=False, method="regions"):
    """Certified map of the joint box: number of DKP solutions inside the pose box per box.

    Same parameters as :func:`map_workspace`; ``slice`` fixes some joints, e.g.
    ``{"rho1": 14.98}`` for a 2-D section of the 3-RPR joint space.
    """
    return _map("joint space", model, eps, signs, slice, box, max_boxes, time_limit,
                progress, method)


METHODS = ("regions", "sheets", "legs", "regions-search")


def _map(kind, model, eps, signs, slice_, box, max_boxes, time_limit, progress,
         method=None):
    """The common body of map_workspace / map_joint_space."""
    from .build import budget          # kernel compilation: progress lines, time limit
    with budget(time_limit, progress):
        return _map_run(kind, model, eps, signs, slice_, box, max_boxes, time_limit,
                        progress, method)


def _map_run(kind, model, eps, signs, slice_, box, max_boxes, time_limit, progress,
             method=None):
    if method is not None and method not in METHODS:
        raise InputError(f"method must be one of {list(METHODS)}, got {method!r}")
    model = as_model(model)
    if not isinstance(eps, dict):
        _check_eps(eps)                 # before the system is built (kernels)
    if kind == "workspace":
        pb, (lo, hi), subs, fixed = ikp_problem(model, slice_)
        table, search, what = model.bounds, "joint limits", "pose box"
    else:
        pb, (lo, hi), subs, fixed = dkp_problem(model, slice_)
        table, search, what = model.joint_limits, "pose box", "joint limits"
    free = [str(p) for p in pb.params if p not in subs]
    eps_vec = _eps_vector(eps, free)
    _check_slice_in_bounds(model, subs, table, what)
    full = hi - lo
    lo, hi = _restrict(free, lo, hi, box)
    meta = _meta(model, kind, subs, eps, search, pb.periodic_unknowns)
    if method is None:
        from .legs import legs_apply
        method = "legs" if kind == "workspace" and not signs and legs_apply(model) \
            else "regions"
    if method == "legs":
        if kind != "workspace" or signs:
            raise InputError("method='legs' maps workspaces without per-sheet signs (the IKP "
                             "count of decoupled legs); use 'regions' or 'sheets'")
        from .legs import pave_legs
        return pave_legs(model, lo, hi, eps_vec, fixed=fixed, variables=free,
                         periodic=[p for p in free if p in model.periodic],
                         max_boxes=max_boxes, time_limit=time_limit, progress=progress,
                         meta=meta)
    if method in ("regions", "regions-search") and not signs:
        from .regions import pave_regions
        return pave_regions(pb, lo, hi, eps_vec, fixed=fixed, rel_scale=full,
                            periodic=[p for p in free if p in model.periodic],
                            max_boxes=max_boxes, time_limit=time_limit, progress=progress,
                            meta=meta, sign_name="detB" if kind == "workspace" else "detA",
                            domain_what=search,
                            sigma="search" if method == "regions-search" else "auto")
    # per-sheet signs need a sheet per solution over every box: the sheet engine
    meta["method"] = "sheets"
    return pave(pb, lo, hi, eps_vec, decide=_decide(signs), fixed=fixed, rel_scale=full,
                periodic=[p for p in free if p in model.periodic],
                max_boxes=max_boxes, time_limit=time_limit, progress=progress, meta=meta)


def resume(paving, max_boxes=None, time_limit=None, progress=False, model=None):
    """Continue a map that a limit stopped, in memory or loaded by ``Paving.load``.

    ``max_boxes`` counts the boxes of this call (at least one level is processed, so every
    call makes progress). A loaded paving keeps its run state (frontier, solver state,
    settings) but not its system: it is rebuilt from ``model`` (a Model or a model name;
    default: the built-in model named in ``meta["model"]``) and the slice in ``meta``, and
    must be the system the map was made from (checked). The finished run gives the arrays
    of the uninterrupted one. Raises ValueError when the paving is complete."""
    from .build import budget
    from .paver import resume as resume_run
    rs = paving.run_state
    problem = None
    if not paving.complete and rs is not None and rs.problem is None and \
            rs.engine in ("sheets", "regions") and \
            paving.meta.get("kind") in ("workspace", "joint space"):
        model = as_model(model if model is not None else paving.meta.get("model"))
        if model.name != paving.meta.get("model"):
            raise InputError(f"this paving is a map of {paving.meta.get('model')!r}, not of "
                             f"{model.name!r}")
        subs = {k: sympy.sympify(v) for k, v in paving.meta.get("slice", {}).items()}
        make = ikp_problem if paving.meta["kind"] == "workspace" else dkp_problem
        problem = make(model, subs or None)[0]
    elif not paving.complete and rs is not None and rs.engine == "legs" and model is not None:
        # the legs run state names its kernel by the model's key: build it from the given
        # model here (another process would otherwise look for a built-in model of that name)
        from .legs import prepare_resume
        model = as_model(model)
        if model.name != paving.meta.get("model"):
            raise InputError(f"this paving is a map of {paving.meta.get('model')!r}, not of "
                             f"{model.name!r}")
        prepare_resume(model)
    with budget(time_limit, progress):
        return resume_run(paving, max_boxes=max_boxes, time_limit=time_limit,
                          progress=progress, problem=problem)
