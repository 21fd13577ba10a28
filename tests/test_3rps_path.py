"""3-RPS (seed 001, g = h = 1), operation mode OM1: a non-singular assembly-mode changing path
on the joint-space slice rho1 = 3, through several basic regions, certified.

Seed 001 (slides 43-44, 54: "Non-singular assembly mode changing trajectories", "a path is
defined through several basic regions ... with 8 solutions for the DKP") draws such paths
without numbers; this file makes one on the slice of its slide 37. The slice has a cusp of
OM1 at (rho2, rho3) ~ (1.6036, 3.0): its wedge, opening towards larger rho2, is part of the
region where OM1 has 8 DKP solutions (4 with det A > 0, 4 with det A < 0); left of the tip it
has 4 (2 + 2). At the joint point P = (3, 1.9, 3) in the wedge, the two det A > 0 solutions
START (px ~ 0.467, pz ~ 2.001) and GOAL (px ~ -0.490, pz ~ 2.001) are joined by a loop
around the tip: ``find_assembly_mode_path(..., search="branch")`` follows START's branch
over cells of width 0.0025 (the complete map of this box would need every DKP solution of
every box proved, which Krawczyk on the 6 pose unknowns only achieves on joint boxes of a
few thousandths, far beyond this file's budget), then the proof follows the polyline by
certified continuation.

Checked without the library: the independent leg-angle DKP solver (tests/oracle_3rps.py)
followed along the returned polyline by Newton at joint steps <= 0.002: its leg-angle
Jacobian never changes sign, det A of the reduced model (mpmath, 40 digits) keeps the sign +
at the samples, and the branch ends at GOAL, not at START; the oracle's counts at the
polyline's vertices show both basic regions (4 + 4 and 2 + 2).
"""
import math

import mpmath
import numpy as np
import pytest
import sympy

import intervalws as iw

from oracle_3rps import _F, _legs, _quat, rps3_dkp

P = (3.0, 1.9, 3.0)
JOINTS = {"rho1": 3, "rho2": "1.9", "rho3": 3}
SLICE = {"rho1": 3}
BOX = {"rho2": (1.25, 1.95), "rho3": (2.8, 3.2)}
EPS = 0.0025
CUSP = (1.6036, 3.0)
NAMES = ["px", "py", "pz", "q2", "q3", "q4"]


def _pose(s):
    return dict(zip(NAMES, [s["P"][0], s["P"][1], s["P"][2], s["q"][1], s["q"][2],
                            s["q"][3]]))


def _vec(s):
    return np.array([_pose(s)[n] for n in NAMES])


@pytest.fixture(scope="module")
def model():
    return iw.load_model("3rps").operation_mode("OM1")


_A = {}


def _det_A(model, x, rho):
    """det A of the reduced model at a point, mpmath at 40 digits."""
    if "f" not in _A:
        _A["f"] = sympy.lambdify(list(model.pose) + list(model.joints), model.A, "mpmath")
    with mpmath.workdps(40):
        return mpmath.det(mpmath.matrix(_A["f"](*[mpmath.mpf(float(v))
                                                 for v in list(x) + list(rho)])))


@pytest.fixture(scope="module")
def sols(model):
    """The 8 OM1 solutions at P (oracle) with their det A signs; START and GOAL."""
    out = [s for s in rps3_dkp(P) if s["mode"] == "OM1"]
    assert len(out) == 8
    for s in out:
        d = _det_A(model, _vec(s), P)
        assert abs(d) > 1e-6
        s["sign"] = 1 if d > 0 else -1
    assert sorted(s["sign"] for s in out) == [-1] * 4 + [1] * 4

    def near(px, pz):
        return min(out, key=lambda s: abs(s["P"][0] - px) + abs(s["P"][2] - pz))
    start, goal = near(0.467, 2.001), near(-0.490, 2.001)
    assert start["sign"] == goal["sign"] == 1 and start is not goal
    neg = [s for s in out if s["sign"] < 0]
    return dict(all=out, start=start, goal=goal, neg=neg)


@pytest.fixture(scope="module")
def found(model, sols):
    return iw.find_assembly_mode_path(model, JOINTS, start=_pose(sols["start"]),
                                      goal=_pose(sols["goal"]), slice=SLICE, box=BOX,
                                      eps=EPS, search="branch")


# ----------------------------------------------------------------------------------------
# the oracle followed along the polyline
# ----------------------------------------------------------------------------------------

def _newton_th(th, rho):
    """Float Newton on the leg-angle system (oracle_3rps._F); (th, det of dF/dth)."""
    th = np.array(th, float)
    for _ in range(30):
        F = np.array(_F(list(th), rho, 1.0, 1.0))
        J = np.empty((3, 3))
        for j in range(3):
            e = np.zeros(3)
            e[j] = 1e-7
            J[:, j] = (np.array(_F(list(th + e), rho, 1.0, 1.0))
                       - np.array(_F(list(th - e), rho, 1.0, 1.0))) / 2e-7
        step = np.linalg.solve(J, F)
        th = th - step
        if np.max(np.abs(step)) < 1e-13:
            break
    return th, float(np.linalg.det(J))


def _th_pose(th, rho):
    with mpmath.workdps(30):
        B = _legs([mpmath.mpf(float(v)) for v in th], [mpmath.mpf(float(r)) for r in rho],
                  mpmath.mpf(1))
        Pc, q = _quat(B, mpmath.mpf(1))
    q = [float(v) for v in q]
    if q[3] < 0:
        q = [-v for v in q]
    assert abs(q[0]) < 1e-9          # stays in OM1
    return np.array([float(Pc[0]), float(Pc[1]), float(Pc[2]), q[1], q[2], q[3]])


def _same_th(a, b, tol):
    return np.max(np.abs(np.mod(np.asarray(a) - b + math.pi, 2 * math.pi) - math.pi)) < tol


def _follow(model, poly, th0, step=0.002, det_every=25):
    """Follow the oracle's branch from th0 along the polyline (rows rho1, rho2, rho3)."""
    th = np.array(th0, float)
    _, d0 = _newton_th(th, list(poly[0]))
    jac_signs, detA_signs, worst = set(), set(), 0.0
    k = 0
    for a, b in zip(poly[:-1], poly[1:]):
        n = max(1, int(math.ceil(np.linalg.norm(b - a) / step)))
        for s in np.linspace(0, 1, n + 1)[1:]:
            rho = list(a + s * (b - a))
            new, d = _newton_th(th, rho)
            worst = max(worst, float(np.max(np.abs(new - th))))
            th = new
            jac_signs.add(int(np.sign(d)))
            k += 1
            if k % det_every == 0:
                detA_signs.add(int(mpmath.sign(_det_A(model, _th_pose(th, rho), rho))))
    return th, jac_signs, detA_signs, worst, np.sign(d0)


def _holds(enc, x, tol=0.0):
    lo, hi = enc
    return bool(np.all(lo - tol <= x) and np.all(x <= hi + tol))


# ----------------------------------------------------------------------------------------
# tests
# ----------------------------------------------------------------------------------------

def test_path_found_and_certified(found, sols):
    res = found
    assert res.found, res.reason
    assert res.certified, res.reason
    assert res.sign == 1
    poly = res.polyline
    assert res.joint_names == ["rho1", "rho2", "rho3"]
    assert np.all(poly[:, 0] == 3.0)
    assert poly[0].tolist() == list(P) and poly[-1].tolist() == list(P)
    assert np.all(poly[:, 1] >= BOX["rho2"][0]) and np.all(poly[:, 1] <= BOX["rho2"][1])
    assert np.all(poly[:, 2] >= BOX["rho3"][0]) and np.all(poly[:, 2] <= BOX["rho3"][1])
    # a loop once around the cusp
    dv = poly[:, 1:] - np.array(CUSP)
    ang = np.unwrap(np.arctan2(dv[:, 1], dv[:, 0]))
    wind = (ang[-1] - ang[0]) / (2 * np.pi)
    assert abs(abs(wind) - 1) < 1e-9
    # every segment proved singularity-free on one chained branch
    assert len(res.segments) == len(poly) - 1 == len(res.proofs)
    assert all(s.singularity_free is True for s in res.segments)
    assert all(s.kind == "joints" and s.within_limits is True for s in res.segments)
    assert all(pr["ok"] for pr in res.proofs)
    # the certified enclosures hold the oracle's solutions; the end is the goal
    assert _holds(res.start.enclosure, _vec(sols["start"]), 1e-12)
    assert _holds(res.goal.enclosure, _vec(sols["goal"]), 1e-12)
    assert _holds(res.end, _vec(sols["goal"]), 1e-12)
    for s in sols["all"]:
        if s is not sols["goal"]:
            assert not _holds(res.end, _vec(s), 1e-9)
    assert res.start.sign == res.goal.sign == 1


def test_oracle_follows_polyline_to_goal(found, sols, model):
    """The independent solver, followed along the polyline, never meets a singularity (its
    leg-angle Jacobian keeps one sign, det A stays > 0) and ends at GOAL, not at START."""
    res = found
    assert res.certified
    th, jac, dets, worst, s0 = _follow(model, res.polyline, sols["start"]["th"])
    assert worst < 0.05                     # small, unambiguous steps
    assert jac == {int(s0)}
    assert dets == {1}
    assert _same_th(th, sols["goal"]["th"], 1e-8)
    assert not _same_th(th, sols["start"]["th"], 1e-3)
    x = _th_pose(th, P)
    assert np.allclose(x, _vec(sols["goal"]), atol=1e-8)
    assert _holds(res.end, x, 1e-9)


def test_path_crosses_basic_regions(found, model):
    """At the polyline's vertices the oracle's OM1 counts per det A sign are (4, 4) in the
    wedge and (2, 2) left of the tip: the path goes through several basic regions."""
    seen = set()
    for row in found.polyline:
        om = [s for s in rps3_dkp(tuple(row)) if s["mode"] == "OM1"]
        sg = [1 if _det_A(model, _vec(s), row) > 0 else -1 for s in om]
        seen.add((sg.count(1), sg.count(-1)))
    assert {(4, 4), (2, 2)} <= seen, seen


def test_opposite_signs_no_path(model, sols):
    res = iw.find_assembly_mode_path(model, JOINTS, start=_pose(sols["start"]),
                                     goal=_pose(sols["neg"][0]), slice=SLICE, box=BOX,
                                     eps=EPS, search="branch")
    assert res.found is False and res.certified is False
    assert "opposite det A signs" in res.reason
    assert res.sign == 0 and res.polyline is None
    assert res.start.sign == 1 and res.goal.sign == -1


def test_no_path_without_the_cusp(model, sols):
    """A box that does not contain the cusp: the start's branch cannot turn into the goal
    (its loop must go around the tip), so the search says so."""
    res = iw.find_assembly_mode_path(model, JOINTS, start=_pose(sols["start"]),
                                     goal=_pose(sols["goal"]), slice=SLICE,
                                     box={"rho2": (1.75, 1.95), "rho3": (2.9, 3.1)},
                                     eps=EPS, search="branch")
    assert res.found is False and res.certified is False
    assert "does not reach the goal" in res.reason


@pytest.mark.parametrize("change,match", [
    (dict(box={"rho2": (1.25, 1.95)}), "box = "),
    (dict(eps=0), "eps must be positive"),
    (dict(start=0), "must be a dict"),
    (dict(joints={"rho1": 3, "rho2": 2.5, "rho3": 3}), "outside the mapped box"),
    (dict(joints={"rho1": 2.9, "rho2": 1.9, "rho3": 3}), "not on the slice"),
    (dict(search="grid"), "search must be"),
])
def test_bad_input(model, sols, change, match):
    kw = dict(joints=JOINTS, start=_pose(sols["start"]), goal=_pose(sols["goal"]),
              slice=SLICE, box=BOX, eps=EPS, search="branch", certify=False)
    kw.update(change)
    joints = kw.pop("joints")
    with pytest.raises(ValueError, match=match):
        iw.find_assembly_mode_path(model, joints, **kw)
