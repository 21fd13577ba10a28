"""Certified singularity analysis along a trajectory (pose path or joint path).

A *pose path* ``X(t)`` is followed on one inverse-kinematics branch (a working mode), a
*joint path* ``q(t)`` on one direct-kinematics branch (an assembly mode), by the certified
continuation of :mod:`intervalws.continuation`: sheets over time pieces, each proved to hold
exactly one root for every time of its piece, linked into one continuous branch (angles
followed modulo 2 pi). On the certified branch, with ``g(t) = det A(X(t), q(t))``, each
piece is then checked (and bisected while undecided): ``det A`` and ``det B`` excluded from
0, joints inside their limits. A root of ``g`` is *certified simple* on ``[a, b]`` when
``g(a)``, ``g(b)`` have opposite certified signs and ``g'`` is certified nonzero on
``[a, b]``; it is refined by bisection to ``tol``. A piece of width ``eps`` where ``g``'s
enclosure holds 0 and nothing is proved is a **cluster** (possible tangency, double root):
the trajectory is then never called singularity-free.

*Spurious* singular times (seed 001, "Spurious Singular Points"): the projected singularity
``xi(X) = prod over the IKP branches of det A`` also vanishes where *another* working mode is
singular. They are found by running the same continuation on every other working mode of a
decoupled model and keeping its certified roots that the followed branch does not share.

:func:`check_trajectory` runs in three steps: the start (:func:`path_start`: inputs, the first
root and how the branch is chosen; :func:`intervalws.accuracy` starts the same way), the
followed branch (continuation, analysis, verdict), and the spurious
roots on the other working modes.

Examples
--------
>>> import intervalws as iw
>>> from intervalws.trajectory import check_trajectory
>>> model = iw.load_model("orthoglide")
>>> res = check_trajectory(model, pose={"x": "1/2*cos(t)", "y": "1/2*sin(t)", "z": "1/5"},
...                        t=(0, "2*pi"), working_mode=(1, 1, 1))
>>> res.singularity_free
True
"""

from __future__ import annotations

import itertools
from collections import namedtuple
from types import SimpleNamespace

import numpy as np

from .codegen import enclose_constant
from .continuation import (TimePath, analyse, format_values, kinematics, leg_roots,
                           merge_intervals, one_thread, parse_path, parse_time, root_at,
                           sign_of, start_vector, track, within_limits)
from .errors import InputError, ModelError

__all__ = ["check_trajectory", "TrajectoryResult", "Spurious", "path_start", "PathStart"]

_FILE = "<trajectory>"

#: A root of det A on another branch where the followed one is regular.
Spurious = namedtuple("Spurious", "lo hi branch within_limits joints")


# --------------------------------------------------------------------------------------
# result
# --------------------------------------------------------------------------------------

class TrajectoryResult:
    """Verdict of :func:`check_trajectory`.

    Attributes
    ----------
    singularity_free : True, False or None
        True: det A and det B are proved nonzero and the joints proved inside their limits
        on the whole time range, on the followed branch. False: at least one singular time
        is certified (a simple root of det A, or a certified sign change). None: undecided
        (clusters / possible tangencies, pieces not tracked, limits violated or not decided).
    singular_times : list of (lo, hi)
        Certified enclosures, each holding exactly one simple root of det A (width <= tol).
    clusters : list of (lo, hi)
        det A's enclosure holds 0 there at width eps and no simple root is proved: possible
        tangency or multiple root (undecided).
    undecided : list of (lo, hi, reason)
        Everything not decided (clusters included).
    joint_limit_violations : list of (lo, hi)
        Outer enclosure of the times where a joint leaves its limits.
    within_limits : True / False / None
    spurious : list of Spurious(lo, hi, branch, within_limits, joints)
        Roots of the projected singularity xi(X(t)) on other working modes.
    spurious_undecided : list of (lo, hi, branch, reason)
    working_mode : tuple or None
        The followed working mode (certified signs of dF_i/dq_i), decoupled models.
    pieces : int
        Certified sheets of the followed branch.
    """

    def __init__(self, **kw):
        self.__dict__.update(kw)

    def table(self):
        """Rows ``{label, t, kind, branch, <pose...>, <joints...>}`` at each singular and
        spurious time (midpoints; joints on the *followed* branch), sorted by t: seed 001's
        table S1-S4."""
        rows = sorted(self._rows, key=lambda r: r["t"])
        for i, r in enumerate(rows):
            r["label"] = f"S{i + 1}"
        return rows

    @property
    def verdict(self):
        if self.singularity_free is True:
            return "singularity-free (certified)"
        if self.singularity_free is False:
            n = len(self.singular_times)
            extra = f", {len(self.crossings)} sign change(s)" if self.crossings else ""
            return f"singular: {n} certified simple singular time(s){extra}"
        why = []
        if self.clusters:
            why.append(f"{len(self.clusters)} cluster(s)/possible tangency")
        if self.within_limits is False:
            why.append("joint limits violated")
        elif self.within_limits is None:
            why.append("joint limits undecided")
        if any("continuation" in r or "max_pieces" in r for _, _, r in self.undecided):
            why.append("branch not tracked on the whole range")
        if self.serial:
            why.append("det B undecided")
        return "undecided: " + (", ".join(why) or "see undecided")

    def __repr__(self):
        st = ", ".join(f"[{lo:.12g}, {hi:.12g}]" for lo, hi in self.singular_times)
        return (f"<TrajectoryResult {self.kind} path t in [{self.t[0]:.6g}, {self.t[1]:.6g}]: "
                f"{self.verdict}; singular at {st or 'none'}; {len(self.spurious)} spurious; "
                f"{self.pieces} pieces>")

    def to_dict(self):
        def fl(v):
            return [[float(a) for a in x] if isinstance(x, (tuple, list)) else float(x)
                    for x in v]
        return {
            "kind": self.kind,
            "t": [float(self.t[0]), float(self.t[1])],
            "singularity_free": self.singularity_free,
            "verdict": self.verdict,
            "working_mode": list(self.working_mode) if self.working_mode else None,
            "singular_times": fl(self.singular_times),
            "crossings": fl(self.crossings),
            "clusters": fl(self.clusters),
            "undecided": [[float(a), float(b), r] for a, b, r in self.undecided],
            "joint_limit_violations": fl(self.joint_limit_violations),
            "within_limits": self.within_limits,
            "spurious": [{"lo": float(s.lo), "hi": float(s.hi), "branch": list(s.branch),
                          "within_limits": s.within_limits,
                          "joints": {k: float(v) for k, v in s.joints.items()}}
                         for s in self.spurious],
            "spurious_undecided": [[float(a), float(b), list(br), r]
                                   for a, b, br, r in self.spurious_undecided],
            "table": [{k: (float(v) if isinstance(v, (float, np.floating)) else
                           (list(v) if isinstance(v, tuple) else v)) for k, v in r.items()}
                      for r in self.table()],
            "pieces": int(self.pieces),
        }



def check_trajectory(model, pose=None, joints=None, t=(0, 1), working_mode=None, start=None,
                     tol=1e-9, max_pieces=200000, eps=None, spurious=True):
    """Certified singularity check of a trajectory, on one branch.

    Parameters
    ----------
    model : Model
    pose : dict name -> str, optional
        A pose path: every pose coordinate as an expression in ``t`` (whitelist parser;
        ``pi`` and the model's parameter names are allowed).
    joints : dict name -> str, optional
        A joint path instead (every actuated joint as an expression in ``t``).
    t : (t0, t1)
        Time range: numbers or constant expressions such as ``"-pi"``, ``"2*pi"``. The range
        analysed is the outward float enclosure of ``[t0, t1]``.
    working_mode : tuple of +1/-1, optional
        Pose path on a decoupled model: the sign of dF_i/dq_i on each leg (Orthoglide
        (+1, +1, +1) is rho_i = x_i + sqrt(L^2 - ...)).
    start : dict, optional
        The configuration at t0 defining the branch: joint (+ passive) values for a pose
        path, pose (+ passive) values for a joint path.
    tol : float
        Width of the singular time enclosures, 0 < tol <= 1e-6.
    max_pieces : int
        Limit on sheets and analysed sub-intervals per branch; the result is undecided
        where it stopped.
    eps : float, optional
        Minimum width of a sub-interval before it is reported undecided (default ``tol``).
    spurious : bool
        Also track every other working mode (decoupled pose paths) for spurious roots.

    Returns
    -------
    TrajectoryResult

    Raises
    ------
    ModelError (a ValueError)
        Unknown or missing coordinate, unparsable expression, bad time range, a working
        mode that is not one sign per leg (or on a coupled model), a start that is not a
        configuration, a start pose outside the working mode's workspace.
    InputError (a ValueError)
        Missing or inconsistent options (pose= and joints=, working_mode= and start=).

    Examples
    --------
    >>> import intervalws as iw
    >>> from intervalws.trajectory import check_trajectory
    >>> m = iw.load_model("orthoglide")
    >>> r = check_trajectory(m, pose={"x": "8/7*sin(t)^3",
    ...     "y": "13/14*cos(t) - 5/14*cos(2*t) - 1/10*cos(3*t) - 1/14*cos(4*t)", "z": "1"},
    ...     t=("-pi", "pi"), working_mode=(1, 1, 1))
    >>> [round(lo, 6) for lo, hi in r.singular_times]
    [0.977817, 1.511913]
    >>> [(round(s.lo, 6), s.branch, s.within_limits) for s in r.spurious]
    [(-1.511913, (-1, 1, 1), False), (-0.977817, (-1, 1, 1), False)]
    """
    with one_thread():
        return _check(model, pose, joints, t, working_mode, start, tol, max_pieces, eps,
                      spurious)



def _check(model, pose, joints, t, working_mode, start, tol, max_pieces, eps, spurious):
    if (pose is None) == (joints is None):
        raise InputError("give exactly one of pose= (a pose path) or joints= (a joint path)")
    if not (isinstance(tol, (int, float)) and 0 < tol <= 1e-6):
        raise InputError(f"tol must be in (0, 1e-6], got {tol!r}")
    eps = tol if eps is None else float(eps)
    kind = "pose" if pose is not None else "joints"
    st = SimpleNamespace(**path_start(model, kind, pose if kind == "pose" else joints, t,
                                      working_mode, start)._asdict(), tol=tol, eps=eps)
    br = track(st.kin, st.path, st.t0, st.t1, st.u0, st.wm, st.check_start, wm=st.wm,
               max_pieces=max_pieces)
    wm = st.wm
    if wm is None and st.kin.legs is not None and len(br.a):
        # the working mode of a branch given by start=: its certified signs, if any
        ev = br.enclose(br.a[:1], br.b[:1], np.array([0]))
        sg = sign_of(ev.diag[0][:, 0], ev.diag[1][:, 0])
        wm = tuple(int(v) for v in sg) if np.all(sg != 0) else None
    an = analyse(br, st.tol, st.eps, max_items=max_pieces)
    v = _verdict(st, br, an, wm)
    spur, spur_und = [], []
    if spurious and st.kind == "pose" and st.kin.legs is not None and wm is not None:
        blocked = v.singular + v.clusters + list(an.crossings)
        spur, spur_und = _spurious(st, br, wm, blocked, max_pieces, v.rows)
    return TrajectoryResult(
        kind=st.kind, t=(float(st.t0), float(st.t1)), singularity_free=v.free,
        singular_times=v.singular, crossings=merge_intervals(an.crossings),
        clusters=v.clusters, undecided=v.undecided, joint_limit_violations=v.violations,
        within_limits=v.within, serial=merge_intervals(an.serial), spurious=spur,
        spurious_undecided=spur_und, working_mode=wm, pieces=len(br.a), analysed=an.items,
        _rows=v.rows, tol=st.tol, eps=st.eps)


#: Step 1 of a certified path: the kinematics, the parsed path, the float root ``u0`` at
#: ``t0`` and ``check_start(branch, clo, chi)``, the test that accepts the first sheet (it
#: must hold the given start, or: always, the working mode's signs being certified on every
#: sheet). ``wm`` is the working mode given (None for ``start=``).
PathStart = namedtuple("PathStart", "kind kin exprs path t0 t1 d0 u0 wm check_start")


def path_start(model, kind, spec, t, working_mode=None, start=None, file=_FILE):
    """The start of a certified branch along a path (step 1 of :func:`check_trajectory`,
    also that of :func:`intervalws.accuracy`): the inputs checked and parsed, and the root
    at t0 on the branch given by ``working_mode`` (decoupled pose paths: one sign of
    dF_i/dq_i per leg) or by ``start`` (a configuration at t0, which Newton must keep).

    ``kind`` is ``"pose"`` (``spec`` a pose path) or ``"joints"`` (a joint path, followed
    from ``start``, pose values). A wrong value of ``t``, the path, ``working_mode`` or
    ``start`` is a :class:`ModelError` naming it (``file`` names the caller); a missing or
    conflicting option an :class:`InputError`. Returns a :data:`PathStart`.

    >>> import intervalws as iw
    >>> m = iw.load_model("orthoglide")
    >>> st = path_start(m, "pose", {"x": "t/10", "y": "0", "z": "0"}, (0, 1),
    ...                 working_mode=(1, 1, 1))
    >>> [round(float(v), 6) for v in st.u0], st.wm
    ([2.0, 2.0, 2.0], (1, 1, 1))
    """
    if not (isinstance(t, (tuple, list)) and len(t) == 2):
        raise ModelError(file, "t", f"expected (t0, t1), got {t!r}")
    (e0, (t0, _)), (e1, (_, t1)) = parse_time(t[0], "t[0]"), parse_time(t[1], "t[1]")
    if not (t0 < t1) or enclose_constant(e1 - e0)[0] <= 0:      # t0 < t1 proven exactly
        raise ModelError(file, "t", f"t0 must be below t1, got t0 = {t[0]}, t1 = {t[1]}")
    kin = kinematics(model, kind)
    names = model.pose_names if kind == "pose" else model.joint_names
    exprs = parse_path(model, spec, list(names), kind)
    if kind == "joints" and working_mode is not None:
        raise InputError("working_mode applies to pose paths; a joint path follows the "
                         "assembly mode through start= (pose values at t0)")
    if start is not None and working_mode is not None:
        raise InputError("give working_mode or start, not both")
    path = TimePath(exprs)
    d0, bad0 = path.point(t0)
    if bad0[0]:
        raise ModelError(file, kind, f"the trajectory is not defined at t0 = {t0}")
    d0 = d0[:, 0]
    if start is not None:
        u0, check_start = _given_start(kin, d0, start, t0, file)
        return PathStart(kind, kin, exprs, path, t0, t1, d0, u0, None, check_start)
    if kind == "joints":
        raise InputError("a joint path needs start= (the pose values at t0)")
    if working_mode is None:
        raise InputError("give working_mode= (decoupled legs) or start= (joint values at t0)")
    wm = _working_mode(model, kin, working_mode, file)
    try:
        u0 = leg_roots(kin, d0, wm)
    except ValueError as exc:
        raise ModelError(file, "pose", f"the start pose {format_values(kin.D_names, d0)} is "
                         f"outside the workspace of working mode {wm}: {exc}") from None
    return PathStart(kind, kin, exprs, path, t0, t1, d0, u0, wm,
                     lambda br, clo, chi: True)  # the signs are certified on every sheet


def _working_mode(model, kin, working_mode, file):
    """``working_mode`` as a tuple of one sign +1/-1 per leg of a decoupled model."""
    if kin.legs is None:
        raise ModelError(file, "working_mode", f"working_mode needs a decoupled model; "
                         f"{model.name} is not: give start= (joint values at t0)")
    try:
        wm = tuple(int(v) for v in working_mode)
        exact = all(float(v) == w for v, w in zip(working_mode, wm))
    except (TypeError, ValueError):
        wm, exact = (), False
    if not exact or len(wm) != kin.m or any(v not in (1, -1) for v in wm):
        raise ModelError(file, "working_mode", f"working_mode must be {kin.m} signs +1/-1 "
                         f"(a working mode: one sign per leg), got {working_mode!r}")
    return wm


def _given_start(kin, d0, start, t0, file):
    """The root at t0 from start= (Newton must stay on it) and the test of the first sheet:
    its box must hold the given configuration."""
    u_start = start_vector(start, kin.U_names, "start")
    x, ok, _ = kin.problem.newton(d0[:, None], u_start[:, None])
    if not ok[0]:
        raise ModelError(file, "start", f"Newton from {format_values(kin.U_names, u_start)} "
                         f"does not converge to a configuration at t0 = {t0}")
    u0 = x[:, 0]
    if np.max(np.abs(u0 - u_start) / (1 + np.abs(u_start))) > 1e-6:
        raise ModelError(file, "start", f"{format_values(kin.U_names, u_start)} is not a "
                         f"configuration at t0 = {t0} (nearest root "
                         f"{format_values(kin.U_names, u0)})")

    def check_start(br, clo, chi):
        return bool(np.all(u_start >= clo) and np.all(u_start <= chi))
    return u0, check_start


def _verdict(st, br, an, wm):
    """Step 2: the verdict on the followed branch from its :class:`Analysis`, and the table
    rows at its singular times."""
    undecided = []
    if br.fail is not None:
        tf = br.b[-1] if len(br.b) else st.t0
        undecided.append((float(tf), float(st.t1), br.fail[1]))
    for found, why in ((an.clusters, "cluster: det A encloses 0, no simple root proved "
                        "(possible tangency or multiple root)"),
                       (an.crossings, "det A changes sign (a root exists) but is not proved "
                        "simple"),
                       (an.serial, "det B encloses 0 (possible serial singularity)"),
                       (an.limits_undecided, "joint limits undecided"),
                       (an.not_analysed, "not analysed (domain or max_pieces)")):
        undecided += [(lo, hi, why) for lo, hi in merge_intervals(found)]
    undecided.sort()
    singular = [(lo, hi) for lo, hi, _ in an.roots]
    if an.limit_violations:
        within = False
    elif an.limits_undecided or br.fail is not None or an.not_analysed:
        within = None
    else:
        within = True
    if singular or an.crossings:
        free = False
    elif (not undecided) and within is True:
        free = True
    else:
        free = None
    rows = [_row(st, br, 0.5 * (lo + hi), "singular", wm) for lo, hi in singular]
    return SimpleNamespace(
        undecided=undecided, singular=singular, within=within, free=free, rows=rows,
        violations=merge_intervals(an.limit_violations + an.limits_undecided),
        clusters=merge_intervals(an.clusters))


def _row(st, br, tm, kind, branch):
    """A table row at time tm: the path's values and the root of ``br`` there."""
    klo, khi = root_at(br, tm)
    dm, _ = st.path.point(tm)
    row = {"t": tm, "kind": kind, "branch": branch}
    row.update({n: float(v) for n, v in zip(st.kin.D_names, dm[:, 0])})
    row.update({n: float(v) for n, v in zip(st.kin.U_names, 0.5 * klo + 0.5 * khi)})
    return row


def _spurious(st, br, wm, blocked, max_pieces, rows):
    """Step 3: the same continuation on every other working mode; its certified roots away
    from the followed branch's ``blocked`` times are spurious (a row of the followed
    branch is added to ``rows`` at each)."""
    kin, t0, t1 = st.kin, st.t0, st.t1
    spur, spur_und = [], []
    for other in itertools.product((1, -1), repeat=kin.m):
        if other == wm:
            continue
        try:
            uo = leg_roots(kin, st.d0, other)
        except ValueError as exc:
            spur_und.append((float(t0), float(t1), other, str(exc)))
            continue
        bo = track(kin, st.path, t0, t1, uo, other, lambda *a: True, wm=other,
                   max_pieces=max_pieces)
        if bo.fail is not None:
            tf = bo.b[-1] if len(bo.b) else t0
            spur_und.append((float(tf), float(t1), other, bo.fail[1]))
        ao = analyse(bo, st.tol, st.eps, need_limits=False, need_B=False, max_items=max_pieces)
        for lo, hi in merge_intervals(ao.clusters + ao.crossings):
            spur_und.append((lo, hi, other, "cluster on this branch"))
        for lo, hi, _ in ao.roots:
            if any(not (hi < a or lo > b) for a, b in blocked):
                continue
            tm = 0.5 * (lo + hi)
            klo, khi = root_at(bo, tm)
            jo = dict(zip(kin.U_names, (0.5 * klo + 0.5 * khi).tolist()))
            spur.append(Spurious(lo, hi, other, within_limits(kin, klo, khi), jo))
            # the followed branch's configuration at that time (seed 001's table)
            if len(br.a) and br.a[0] <= tm <= br.b[-1]:
                rows.append(_row(st, br, tm, "spurious", other))
    spur.sort(key=lambda s: s.lo)
    return spur, spur_und
