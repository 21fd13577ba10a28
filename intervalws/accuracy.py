"""Certified accuracy: joint errors projected to pose errors, along trajectories and over
pavings of the workspace (seed 001, "Prospective work: Accuracy Analysis").

Joint errors
------------
``joint_error`` is either a constant box, ``|dRho_i| <= e_i`` (a number for every joint or a
list of one number per joint), or seed 001's error model

    dRho_i = k1i + k2i * rho_i' + k3i * rho_i''

given as ``{"k1": ..., "k2": ..., "k3": ...}`` (each a number for every joint or a list per
joint; numbers, sympy expressions or strings in the pose names, the joint names, their
velocities ``<joint>_dot`` and accelerations ``<joint>_ddot``). The coefficients are
magnitudes (a negative constant is an error), and the box used is

    |dRho_i| <= e_i = |k1i| + |k2i| |rho_i'| + |k3i| |rho_i''|,

which holds the source's signed value for every sign of the velocity and acceleration.

The two measures
----------------
With ``F(X, rho) = 0`` the model, ``A = dF/dX``, ``B = dF/drho`` and ``J = -A^-1 B`` (the rows
``dx/drho_i`` of seed 001):

(a) ``rss``: seed 001's first-order projection ``dx_j^2 = sum_i J_ji^2 e_i^2`` per pose
    coordinate ``j`` (and ``sqrt(sum_j dx_j^2)``), *enclosed*: the returned interval holds
    the source's number at every time (point) of the sub-interval or box. It is an estimate
    of the error, not a bound of it.
(b) ``bound``: a certified upper bound of the TRUE pose error ``|dX|`` (per coordinate and
    its Euclidean norm over ``axes``) of every joint error in the box. ``dX`` is the
    displacement of the solution of ``F(X + dX, rho + dRho) = 0`` reached continuously from
    ``dX = 0`` as the joint error grows from 0 to ``dRho`` (the robot's own assembly mode).
    ``linear`` is the same bound for the linearization ``A dX = -B dRho`` alone.

Theorem (the bound (b), mean-value form of the exact forward map)
    Let ``X0 ∈ [X]``, ``rho0 ∈ [Q]`` with ``F(X0, rho0) = 0``, ``E = [-e, e]`` and ``D`` a box
    around 0. Let ``[A'] ⊇ A([X] + D, [Q] + E)`` and ``[B'] ⊇ B([X] + D, [Q] + E)``, and let
    ``[J']`` be an interval matrix holding ``-A'^-1 B'`` for every real ``A' ∈ [A']``,
    ``B' ∈ [B']`` (preconditioned interval Gauss elimination, column by column: a pivot
    holding 0 fails, and no bound is returned). If ``[J'] E ⊂ int D``, then for every
    ``dRho ∈ E`` the continued solution ``dX`` exists, is unique in ``D`` and lies in
    ``[J'] dRho``; in particular ``|dX_j| <= sum_i mag(J'_ji) e_i`` and
    ``|dX| <= max over vertices v of E of sup |[J'] v|``.

    Proof. For ``dX ∈ D``, the mean-value theorem applied to each row ``F_i`` on the segment
    from ``(X0, rho0)`` to ``(X0 + dX, rho0 + dRho)`` (inside the convex box
    ``([X] + D) x ([Q] + E)``) gives ``0 = F_i(X0 + dX, rho0 + dRho) = A'_i dX + B'_i dRho``
    with the rows ``A'_i``, ``B'_i`` of matrices in ``[A']``, ``[B']``. The regularity of every
    ``A' ∈ [A']`` (Gauss succeeded) gives ``dX = -A'^-1 B' dRho ∈ [J'] dRho``. (i) Uniqueness in
    ``D``: two solutions there differ by ``d`` with ``A'' d = 0`` (mean value between them),
    so ``d = 0``. (ii) Existence: along ``s dRho``, ``s ∈ [0, 1]`` (inside ``E``), the solution
    starts at ``dX = 0``; ``A`` is regular on the box, so by the implicit function theorem it
    continues while it stays in ``D``; it cannot reach the boundary of ``D``, since any
    solution in ``D`` lies in ``[J'] E ⊂ int D``; by compactness it reaches ``s = 1``. (iii)
    The norm: ``dX = M dRho`` with ``M ∈ [J']`` (``M`` depends on ``dRho``), so
    ``|dX| <= sup_{M ∈ [J']} |M dRho|``; for fixed ``M`` the convex ``|M d|`` is maximal over
    the box ``E`` at a vertex, hence the bound. ∎

    ``D`` starts from 1.5 times the linear bound and is re-tried (hull of the last image,
    inflated) at most four times; where it fails, the bound is ``inf``. Since
    ``[A'] ⊇ A([X], [Q])``, the bound (b) also holds the linearized worst case on the box.
    Near a parallel singularity ``A`` is not regular on any box around the singular time:
    the bound is ``inf`` there (reported as unbounded), never a finite wrong value.

Along a trajectory the joint position, velocity and acceleration are enclosed on each time
sub-interval: the joints from the certified continuation of :mod:`intervalws.continuation`
(Krawczyk sheets of the working mode's branch), ``rho' = -B^-1 A X'`` and
``rho'' = -B^-1 (A X'' + h)``, ``h_i = (X', rho')^T Hess(F_i) (X', rho')``, both by the
same interval Gauss elimination (implicit differentiation of the IKP; for the decoupled
Delta-like robots ``B`` is diagonal and this is the derivative of the closed form).

Over a paving, each inside or undecided box is split to ``max_width``; on each piece the IKP
root of the working mode is found in floats (per leg, grid and bisection) and then enclosed
by Krawczyk (exactly one root for every pose of the piece), with the working-mode signs and
the joint limits certified; the other pieces (the workspace boundary) are not evaluated.

Examples
--------
>>> import intervalws as iw
>>> m = iw.load_model("orthoglide")
>>> r = iw.accuracy(m, {"x": "1/2*cos(t)", "y": "1/2*sin(t)", "z": "1/5"},
...                 t=(0, "2*pi"), joint_error=1e-5, working_mode=(1, 1, 1), steps=64)
>>> r.bounded
True
>>> bool(1e-5 < r.max_bound < 1e-4)
True
"""

from __future__ import annotations

import math

import numpy as np
import sympy

from .accuracy_bounds import (JointError, error_kernels, evaluate_kernel, interval_solve,
                              jacobian_enclosure, joint_jet, pose_axes, pose_error)
from .accuracy_map import AccuracyMap, ConditionMap, accuracy_map, condition_map
from .codegen import IntervalFunction
from .continuation import TIME, local_root, one_thread, track
from .errors import InputError, ModelError
from .trajectory import path_start

__all__ = ["accuracy", "AccuracyResult", "AccuracyMap", "accuracy_map", "condition_map",
           "ConditionMap", "JointError", "pose_error", "interval_solve",
           "jacobian_enclosure"]

_FILE = "<accuracy>"
_INF = math.inf


# --------------------------------------------------------------------------------------
# along a trajectory
# --------------------------------------------------------------------------------------

class _Path2:
    """X(t), X'(t), X''(t) enclosed over time intervals."""

    def __init__(self, exprs):
        self.exprs = list(exprs)
        self.n = len(exprs)
        d1 = [sympy.diff(e, TIME) for e in exprs]
        d2 = [sympy.diff(e, TIME) for e in d1]
        self.f = IntervalFunction(self.exprs + d1 + d2, [TIME], mean_value=True)

    def box(self, a, b):
        lo, hi, flag = evaluate_kernel(self.f, np.atleast_1d(a)[None, :],
                                       np.atleast_1d(b)[None, :])
        n = self.n
        bad = (flag != 0) | ~np.all(np.isfinite(lo) & np.isfinite(hi), axis=0)
        return (lo[:n], hi[:n]), (lo[n:2 * n], hi[n:2 * n]), (lo[2 * n:], hi[2 * n:]), bad


class AccuracyResult:
    """Pose-error enclosures along a trajectory (:func:`accuracy`).

    Attributes
    ----------
    a, b : (N,) time sub-intervals [a_k, b_k], covering [t0, t1]
    rss : (lo, hi) arrays (N,): seed 001's first-order error sqrt(dx^2 + dy^2 + ...) over
        ``axes``, enclosed on each sub-interval; ``rss_axes`` (lo, hi) (d, N) per axis
    bound : (N,) certified upper bound of the true pose error norm on each sub-interval
        (``inf`` where none was proved: near a parallel singularity); ``bound_axes`` (d, N)
    linear : (N,) upper bound of the linearized worst case
    joints, velocity, acceleration, error : (lo, hi) (n, N) enclosures of rho, rho', rho''
        and of the joint-error half-widths e
    max_rss : (lo, hi): certified enclosure of max over [t0, t1] of the rss measure
    max_rss_at : (a, b) the sub-interval where the upper bound of the rss is largest
    max_bound : certified upper bound of the true pose error over [t0, t1] (inf if unbounded)
    max_bound_at : (a, b) where it occurs
    bounded : True when every sub-interval has a finite bound, False otherwise
    unbounded_times : merged sub-intervals without a finite bound (each narrowed to
        ``min_width``): the trajectory passes at or near a parallel singularity there
    working_mode, axes, units
    """

    def __init__(self, **kw):
        self.__dict__.update(kw)

    @property
    def verdict(self):
        if self.bounded:
            return (f"max pose error <= {self.max_bound:.6g} {self.units} (certified), "
                    f"seed-001 rss max in [{self.max_rss[0]:.6g}, {self.max_rss[1]:.6g}]")
        st = ", ".join(f"[{a:.9g}, {b:.9g}]" for a, b in self.unbounded_times[:4])
        return f"unbounded: no finite error bound near t in {st} (parallel singularity)"

    def __repr__(self):
        return f"<AccuracyResult t in [{self.t[0]:.6g}, {self.t[1]:.6g}]: {self.verdict}>"

    def to_dict(self):
        def f(v):
            return None if not math.isfinite(v) else float(v)
        return {
            "t": [float(self.t[0]), float(self.t[1])], "working_mode": list(self.working_mode)
            if self.working_mode else None, "axes": list(self.axes), "units": self.units,
            "bounded": bool(self.bounded), "verdict": self.verdict,
            "max_bound": f(self.max_bound), "max_bound_at": [float(x) for x in self.max_bound_at],
            "max_rss": [f(self.max_rss[0]), f(self.max_rss[1])],
            "max_rss_at": [float(x) for x in self.max_rss_at],
            "unbounded_times": [[float(a), float(b)] for a, b in self.unbounded_times],
            "sub_intervals": int(len(self.a)),
        }


def _track_branch(model, pose, t, working_mode, start):
    """The certified IKP branch of the pose path (:func:`intervalws.trajectory.path_start`,
    then :func:`intervalws.continuation.track`), followed to t1 or a ModelError."""
    st = path_start(model, "pose", pose, t, working_mode, start, file=_FILE)
    with one_thread():
        br = track(st.kin, st.path, st.t0, st.t1, st.u0, st.wm, st.check_start, wm=st.wm)
    if br.fail is not None or len(br.b) == 0 or br.b[-1] < st.t1:
        tf = br.b[-1] if len(br.b) else st.t0
        raise ModelError(_FILE, "pose", f"the trajectory leaves the workspace of working mode "
                         f"{st.wm if st.wm else 'of start'} near t = {tf:.9g} (the IKP branch "
                         f"cannot be continued: {br.fail[1] if br.fail else 'stopped'})")
    return st.kin, st.path, br, st.exprs, (st.t0, st.t1), st.wm


def _evaluate_steps(tkin, path, path2, br, kin, jerr, a, b, axes):
    """Every enclosure on the sub-intervals [a_k, b_k]: a flat dict of arrays whose last
    axis runs over the sub-intervals (see :func:`_take`, :func:`_join`)."""
    s, okk = br.sheet_of(a, b)
    if not np.all(okk):
        raise RuntimeError("a sub-interval straddles two sheets")
    X, Xd, Xdd, bad = path2.box(a, b)
    Dlo, Dhi, _, _, bad1 = path.box(a, b)
    X = (np.maximum(Dlo, X[0]), np.minimum(Dhi, X[1]))      # two enclosures of X(t)
    bad = bad | bad1
    klo, khi = local_root(tkin, path, a, b, X[0], X[1], br.clo[:, s], br.chi[:, s])
    Q = (klo, khi)
    AB = kin.AB(X, Q)
    Qd, Qdd, okd = joint_jet(kin, X, Xd, Xdd, Q, AB)
    e = jerr.enclose(X, Q, Qd, Qdd)
    pe = pose_error(kin, X, Q, e, axes, AB)
    fail = bad | ~okd
    lim_lo, lim_hi = tkin.limits
    out = np.any((khi < lim_lo[:, None]) | (klo > lim_hi[:, None]), axis=0)
    leaf = dict(a=np.asarray(a, float), b=np.asarray(b, float),
                bound=np.where(fail, _INF, pe["bound_norm"]),
                bound_axes=np.where(fail, _INF, pe["bound"]),
                linear=np.where(fail, _INF, pe["linear_norm"]),
                rss_lo=np.where(fail, 0.0, pe["rss_norm"][0]),
                rss_hi=np.where(fail, _INF, pe["rss_norm"][1]),
                rssax_lo=np.where(fail, 0.0, pe["rss"][0]),
                rssax_hi=np.where(fail, _INF, pe["rss"][1]),
                q_lo=klo, q_hi=khi, qd_lo=Qd[0], qd_hi=Qd[1], qdd_lo=Qdd[0], qdd_hi=Qdd[1],
                e_lo=e[0], e_hi=e[1], out=out)
    return leaf


def _take(leaf, mask):
    return {k: v[..., mask] for k, v in leaf.items()}


def _join(l1, l2):
    return {k: np.concatenate([l1[k], l2[k]], axis=-1) for k in l1}


def _sorted(leaf):
    o = np.argsort(leaf["a"], kind="stable")
    return _take(leaf, o)


def accuracy(model, trajectory, joint_error=None, *, t=(0, 1), working_mode=None, start=None,
             axes=None, steps=256, refine=8, min_width=None, max_width=None, units=None):
    """Certified pose-error bounds from joint errors, along a trajectory or over a paving.

    Parameters
    ----------
    model : Model or str
    trajectory : dict pose name -> expression in ``t`` (a pose path X(t), as for
        :func:`intervalws.check_trajectory`), or a :class:`intervalws.Paving` from
        :func:`intervalws.map_workspace`
    joint_error : a number, a list (one per joint), or ``{"k1": .., "k2": .., "k3": ..}``
        (seed 001's model, see the module docstring). Over a paving only a constant box.
    t : (t0, t1) time range (numbers or constant expressions such as ``"2*pi"``)
    working_mode : signs of dF_i/drho_i (decoupled legs), or ``start`` (joint values at t0);
        over a paving the working mode's IKP branch (default all +1)
    axes : pose coordinates in the error norm (default all)
    steps : number of uniform time sub-intervals before refinement
    refine : rounds of bisection of the sub-intervals that may hold the maximum (and of the
        unbounded ones, until ``min_width``)
    min_width : narrowest sub-interval (default 1e-6 of the time range)
    max_width : paving: boxes are split to this width for the evaluation (default: the
        paving's eps)
    units : label of the length unit (figures, verdicts), default "length unit"

    Returns
    -------
    AccuracyResult (trajectory) or AccuracyMap (paving)

    Raises
    ------
    ModelError (a ValueError)
        A negative error coefficient, a working mode that does not exist (not +-1 signs, or
        no IKP solution at the start pose), a trajectory outside the workspace (start pose
        unreachable, branch not continuable, joints certified outside their limits).

    Examples
    --------
    >>> import intervalws as iw
    >>> m = iw.load_model("orthoglide")
    >>> r = iw.accuracy(m, {"x": "1/5*cos(t)", "y": "1/5*sin(t)", "z": "0"}, t=(0, 1),
    ...                 joint_error=[1e-5, 1e-5, 1e-5], working_mode=(1, 1, 1), steps=16)
    >>> bool(r.max_rss[0] <= r.max_rss[1] <= r.max_bound)
    True
    """
    from .model import load_model
    if isinstance(model, str):
        model = load_model(model)
    from .paving import Paving
    if isinstance(trajectory, Paving):
        return accuracy_map(model, trajectory, joint_error, working_mode=working_mode,
                            axes=axes, max_width=max_width, units=units)
    if joint_error is None:
        raise ModelError(_FILE, "joint_error", "give the joint error: a number, a list per "
                         "joint, or {'k1': .., 'k2': .., 'k3': ..}")
    kin = error_kernels(model)
    jerr = JointError(model, joint_error)
    ax = pose_axes(model, axes)
    if not (isinstance(steps, int) and steps >= 1):
        raise InputError(f"steps must be a positive integer, got {steps!r}")
    tkin, path, br, exprs, (t0, t1), wm = _track_branch(model, trajectory, t,
                                                        working_mode, start)
    path2 = _Path2(exprs)
    min_width = (t1 - t0) * 1e-6 if min_width is None else float(min_width)

    def evaluate(a, b):
        return _evaluate_steps(tkin, path, path2, br, kin, jerr, a, b, ax)

    def bisect(leaf, split):
        sa, sb = leaf["a"][split], leaf["b"][split]
        mid = 0.5 * sa + 0.5 * sb
        new = evaluate(np.concatenate([sa, mid]), np.concatenate([mid, sb]))
        return _sorted(_join(_take(leaf, ~split), new))

    # uniform grid, cut at the sheet ends
    grid = np.unique(np.concatenate([np.linspace(t0, t1, steps + 1), br.a, br.b]))
    grid = grid[(grid >= t0) & (grid <= t1)]
    leaf = _sorted(evaluate(grid[:-1], grid[1:]))
    # refine where the maximum may be (bound within 2 % of the best finite one, or rss upper
    # end above the best lower end)
    for _ in range(refine):
        w = leaf["b"] - leaf["a"]
        fin = np.isfinite(leaf["bound"])
        thr_b = np.max(leaf["bound"][fin]) if fin.any() else _INF
        thr_r = np.max(leaf["rss_lo"])
        split = (w > 2 * min_width) & ((fin & (leaf["bound"] >= 0.98 * thr_b)) |
                                       (leaf["rss_hi"] >= thr_r))
        if not np.any(split):
            break
        leaf = bisect(leaf, split)
    # narrow the unbounded sub-intervals from their finite neighbours, down to min_width
    for _ in range(64):
        inf = ~np.isfinite(leaf["bound"])
        if not inf.any():
            break
        nb = np.zeros_like(inf)
        nb[1:] |= ~inf[:-1]
        nb[:-1] |= ~inf[1:]
        split = inf & nb & (leaf["b"] - leaf["a"] > 2 * min_width)
        if inf[0] and leaf["b"][0] - leaf["a"][0] > 2 * min_width:
            split[0] = True
        if inf[-1] and leaf["b"][-1] - leaf["a"][-1] > 2 * min_width:
            split[-1] = True
        if not np.any(split):
            break
        leaf = bisect(leaf, split)
    if np.any(leaf["out"]):
        i = int(np.nonzero(leaf["out"])[0][0])
        raise ModelError(_FILE, "pose", f"the trajectory leaves the joint limits on working "
                         f"mode {wm} (certified) for t in [{leaf['a'][i]:.9g}, "
                         f"{leaf['b'][i]:.9g}]: it is outside the workspace there")
    return _result(leaf, (t0, t1), wm, [model.pose_names[i] for i in ax],
                   units or "length unit", model.name)


def _result(leaf, t, wm, axes, units, model_name):
    """The AccuracyResult of the evaluated sub-intervals ``leaf``."""
    A, Bt = leaf["a"], leaf["b"]
    bound = leaf["bound"]
    unb = ~np.isfinite(bound)
    ub = []
    for i in np.nonzero(unb)[0]:
        if ub and A[i] <= ub[-1][1]:
            ub[-1][1] = max(ub[-1][1], Bt[i])
        else:
            ub.append([A[i], Bt[i]])
    bounded = not np.any(unb)
    if bounded:
        k = int(np.argmax(bound))
        max_bound, at = float(bound[k]), (float(A[k]), float(Bt[k]))
    else:
        k = int(np.nonzero(unb)[0][0])
        max_bound, at = _INF, (float(A[k]), float(Bt[k]))
    kr = int(np.argmax(leaf["rss_hi"]))
    max_rss = (float(np.max(leaf["rss_lo"])), float(np.max(leaf["rss_hi"])))
    return AccuracyResult(
        a=A, b=Bt, t=t, bound=bound, rss=(leaf["rss_lo"], leaf["rss_hi"]),
        bound_axes=leaf["bound_axes"], linear=leaf["linear"],
        rss_axes=(leaf["rssax_lo"], leaf["rssax_hi"]),
        joints=(leaf["q_lo"], leaf["q_hi"]), velocity=(leaf["qd_lo"], leaf["qd_hi"]),
        acceleration=(leaf["qdd_lo"], leaf["qdd_hi"]), error=(leaf["e_lo"], leaf["e_hi"]),
        max_rss=max_rss, max_rss_at=(float(A[kr]), float(Bt[kr])), max_bound=max_bound,
        max_bound_at=at, bounded=bounded, unbounded_times=[tuple(map(float, u)) for u in ub],
        working_mode=wm, axes=axes, units=units, model=model_name)
