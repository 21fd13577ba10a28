"""check_trajectory against independent oracles (mpmath dense evaluation of det A along the
branch, exact sympy expansions), on seed 001's Orthoglide trajectories and on our own."""
import json
import math

import mpmath
import numpy as np
import pytest
import sympy

import intervalws as iw
from intervalws.errors import ModelError
from intervalws.trajectory import check_trajectory

from oracles import (
    orthoglide_traj_all_branch_roots, orthoglide_traj_detA, orthoglide_traj_min_abs_detA,
    orthoglide_traj_rho, orthoglide_traj_singular_times,
)

T1 = {"x": "8/7*sin(t)^3",
      "y": "13/14*cos(t) - 5/14*cos(2*t) - 1/10*cos(3*t) - 1/14*cos(4*t)", "z": "1"}
T2 = {"x": "4/5*sin(t)^3",
      "y": "13/20*cos(t) - 1/4*cos(2*t) - 1/20*cos(3*t) - 1/20*cos(4*t)", "z": "1"}
T3 = {"x": "sin(t)", "y": "cos(t)", "z": "t/20"}
# our own: a straight segment crossing the singular surface, a circle far from it
SEG = {"x": "3/10 + 9/10*t", "y": "2/5 + 7/10*t", "z": "1/2 + 3/5*t"}
CIRC = {"x": "1/2*cos(t)", "y": "1/2*sin(t)", "z": "1/5"}
# tangent to the singular surface at X* = (s, s, s), s = sqrt(6)/3 (rho = 3s: singular);
# by symmetry grad det A(X, rho(X)) is along (1, 1, 1) there, so v = (1, -1, 0) is tangent
TAN = {"x": "sqrt(6)/3 + t", "y": "sqrt(6)/3 - t", "z": "sqrt(6)/3"}


def seg_fn(t, m):
    return (mpmath.mpf(3) / 10 + 9 * t / 10 if m is mpmath else 0.3 + 0.9 * t,
            mpmath.mpf(2) / 5 + 7 * t / 10 if m is mpmath else 0.4 + 0.7 * t,
            mpmath.mpf(1) / 2 + 3 * t / 5 if m is mpmath else 0.5 + 0.6 * t)


def circ_fn(t, m):
    return (m.cos(t) / 2, m.sin(t) / 2, 1 / mpmath.mpf(5) + 0 * t if m is mpmath else
            0.2 + 0 * t)


def tan_fn(t, m):
    s = m.sqrt(6) / 3
    return (s + t, s - t, s + 0 * t)


@pytest.fixture(scope="module")
def model():
    return iw.load_model("orthoglide")


_CACHE = {}


def run(model, name, spec, t):
    if name not in _CACHE:
        _CACHE[name] = check_trajectory(model, pose=spec, t=t, working_mode=(1, 1, 1))
    return _CACHE[name]


# ----------------------------------------------------------------------------------------
# seed 001: T1, T2, T3
# ----------------------------------------------------------------------------------------

def test_T1_singular_exactly_twice(model):
    res = run(model, "T1", T1, ("-pi", "pi"))
    assert res.singularity_free is False
    assert res.clusters == [] and res.undecided == []
    assert res.within_limits is True
    oracle = orthoglide_traj_singular_times("T1", (1, 1, 1))
    assert len(oracle) == 2 and len(res.singular_times) == 2
    for (lo, hi), r, given in zip(res.singular_times, oracle,
                                  (0.97781693715250406, 1.51191309257449455)):
        assert lo <= r <= hi and lo <= given <= hi
        assert 0 < hi - lo <= 1e-6
        assert hi - lo <= res.tol
        # the oracle sees a sign change across the enclosure, at 50 digits
        assert orthoglide_traj_detA("T1", lo) * orthoglide_traj_detA("T1", hi) < 0
    assert "singular" in repr(res)
    json.dumps(res.to_dict())


def test_T1_spurious_roots(model):
    res = run(model, "T1", T1, ("-pi", "pi"))
    assert res.working_mode == (1, 1, 1)
    allr = orthoglide_traj_all_branch_roots("T1")
    expected = [(r, br) for r, br in allr if br != (1, 1, 1)]
    assert len(res.spurious) == len(expected) == 2
    for sp, (r, br) in zip(res.spurious, expected):
        assert sp.branch == br == (-1, 1, 1)
        assert sp.lo <= r <= sp.hi and sp.hi - sp.lo <= 1e-6 and sp.hi < 0
        # rho1 < 0 there: outside the joint limits [0, 4]
        assert sp.within_limits is False
        rho = orthoglide_traj_rho("T1", (sp.lo + sp.hi) / 2, br)
        assert rho[0] < 0 and abs(float(rho[0]) - sp.joints["rho1"]) < 1e-6
    assert any(abs(sp.lo + 1.51191309257449) < 1e-6 for sp in res.spurious)
    assert any(abs(sp.lo + 0.977816937152504) < 1e-6 for sp in res.spurious)


def test_T1_table_S1_S4(model):
    """Seed 001, slide "Singularity Analysis": x y z rho1 rho2 rho3, truncated as printed."""
    res = run(model, "T1", T1, ("-pi", "pi"))
    printed = {
        "S1": (-1.13, 0.35, 1.00, 0.55, 1.66, 2.60),
        "S2": (-0.65, 0.80, 1.00, 0.88, 2.40, 2.71),
        "S3": (0.65, 0.80, 1.00, 2.18, 2.40, 2.71),
        "S4": (1.13, 0.35, 1.00, 2.83, 1.66, 2.60),
    }

    def trunc2(v):
        return math.trunc(v * 100 + math.copysign(1e-7, v)) / 100

    rows = res.table()
    assert [r["label"] for r in rows] == ["S1", "S2", "S3", "S4"]
    assert [r["kind"] for r in rows] == ["spurious", "spurious", "singular", "singular"]
    for r in rows:
        got = tuple(trunc2(r[k]) for k in ("x", "y", "z", "rho1", "rho2", "rho3"))
        assert got == pytest.approx(printed[r["label"]], abs=1e-9), r
        # joints of the followed branch (+,+,+) at that time, against the oracle
        rho = orthoglide_traj_rho("T1", r["t"], (1, 1, 1))
        assert np.allclose([r["rho1"], r["rho2"], r["rho3"]], [float(v) for v in rho],
                           atol=1e-9)


@pytest.mark.parametrize("name,spec,t,tt,minabs", [
    ("T2", T2, ("-pi", "pi"), None, 15.49),
    ("T3", T3, (0, 20), None, 2.64),
])
def test_T2_T3_singularity_free(model, name, spec, t, tt, minabs):
    res = run(model, name, spec, t)
    assert res.singularity_free is True, res
    assert res.singular_times == [] and res.clusters == [] and res.undecided == []
    assert res.joint_limit_violations == [] and res.within_limits is True
    assert res.spurious == []
    # the oracle agrees: no sign change on any branch, |det A| bounded away from 0
    assert orthoglide_traj_singular_times(name, (1, 1, 1)) == []
    assert orthoglide_traj_all_branch_roots(name) == []
    mn, _ = orthoglide_traj_min_abs_detA(name, (1, 1, 1))
    assert mn > minabs - 0.01


# ----------------------------------------------------------------------------------------
# our own trajectories
# ----------------------------------------------------------------------------------------

def test_segment_crossing_transversally(model):
    res = run(model, "SEG", SEG, (0, 1))
    oracle = orthoglide_traj_singular_times(seg_fn, (1, 1, 1), 0, 1)
    assert len(oracle) == 1
    assert res.singularity_free is False and len(res.singular_times) == 1
    lo, hi = res.singular_times[0]
    assert lo <= oracle[0] <= hi and hi - lo <= 1e-9
    assert orthoglide_traj_detA(seg_fn, lo) * orthoglide_traj_detA(seg_fn, hi) < 0
    # spurious roots equal the oracle's roots on the other branches (none are expected to
    # coincide with the followed one)
    other = [(r, br) for r, br in orthoglide_traj_all_branch_roots(seg_fn, 0, 1)
             if br != (1, 1, 1)]
    assert len(res.spurious) == len(other)
    for sp, (r, br) in zip(res.spurious, other):
        assert sp.branch == br and sp.lo <= r <= sp.hi


def test_circle_far_from_singularities(model):
    res = run(model, "CIRC", CIRC, (0, "2*pi"))
    assert res.singularity_free is True, res
    assert orthoglide_traj_singular_times(circ_fn, (1, 1, 1), 0, 2 * math.pi) == []
    mn, _ = orthoglide_traj_min_abs_detA(circ_fn, (1, 1, 1), 0, 2 * math.pi)
    assert mn > 1
    other = orthoglide_traj_all_branch_roots(circ_fn, 0, 2 * math.pi)
    assert len(res.spurious) == len(other)


def test_tangent_trajectory_is_never_called_free(model):
    # exact check that g(t) = det A(X(t), rho(X(t))) has a double root at t = 0
    tt = sympy.Symbol("t")
    s = sympy.sqrt(6) / 3
    x, y, z = s + tt, s - tt, s
    r1 = x + sympy.sqrt(4 - y**2 - z**2)
    r2 = y + sympy.sqrt(4 - x**2 - z**2)
    r3 = z + sympy.sqrt(4 - x**2 - y**2)
    g = 8 * (-r1 * r2 * r3 + r1 * r2 * z + r1 * r3 * y + r2 * r3 * x)
    assert sympy.simplify(g.subs(tt, 0)) == 0
    assert sympy.simplify(sympy.diff(g, tt).subs(tt, 0)) == 0
    c2 = sympy.N(sympy.diff(g, tt, 2).subs(tt, 0), 30)
    assert abs(c2) > 1
    # mpmath: det A keeps its sign on both sides (touches 0 without crossing)
    vals = [orthoglide_traj_detA(tan_fn, v) for v in (-0.3, -1e-3, -1e-6, 1e-6, 1e-3, 0.4)]
    assert all(v * c2 > 0 for v in vals)
    assert orthoglide_traj_singular_times(tan_fn, (1, 1, 1), -0.3, 0.4) == []

    res = run(model, "TAN", TAN, ("-3/10", "2/5"))
    assert res.singularity_free is not True
    assert res.singular_times or res.clusters
    hits = res.singular_times + res.clusters
    assert any(lo <= 0 <= hi for lo, hi in hits)
    assert all(hi - lo < 1e-5 for lo, hi in hits)
    assert "cluster" in repr(res) or "singular" in repr(res)


def test_joint_path_followed_through_start(model):
    """A joint path near the isotropic posture, on the assembly mode of (0.3, 0.1, 0.1);
    oracle: mpmath DKP continuation on a grid and det A there."""
    joints = {"rho1": "3/10 + sqrt(398)/10 + 3/10*sin(t)",
              "rho2": "1/10 + sqrt(390)/10 + 1/5*(cos(t) - 1)",
              "rho3": "1/10 + sqrt(390)/10"}
    res = check_trajectory(model, joints=joints, t=(0, "2*pi"),
                           start={"x": 0.3, "y": 0.1, "z": 0.1})
    assert res.kind == "joints"
    assert res.singularity_free is True, res
    mpmath.mp.dps = 30
    X = mpmath.matrix([0.3, 0.1, 0.1])
    signs = set()
    for tv in np.linspace(0, 2 * np.pi, 121):
        tv = mpmath.mpf(tv)
        r1 = mpmath.mpf(3) / 10 + mpmath.sqrt(398) / 10 + 3 * mpmath.sin(tv) / 10
        r2 = mpmath.mpf(1) / 10 + mpmath.sqrt(390) / 10 + (mpmath.cos(tv) - 1) / 5
        r3 = mpmath.mpf(1) / 10 + mpmath.sqrt(390) / 10
        X = mpmath.findroot(lambda a, b, c: [(a - r1)**2 + b**2 + c**2 - 4,
                                             a**2 + (b - r2)**2 + c**2 - 4,
                                             a**2 + b**2 + (c - r3)**2 - 4], list(X))
        a, b, c = X
        det = 8 * (-r1 * r2 * r3 + r1 * r2 * c + r1 * r3 * b + r2 * r3 * a)
        assert abs(det) > 1
        signs.add(mpmath.sign(det))
    assert len(signs) == 1
    mpmath.mp.dps = 15


# ----------------------------------------------------------------------------------------
# bad input
# ----------------------------------------------------------------------------------------

@pytest.mark.parametrize("kwargs,match", [
    (dict(pose={"x": "t", "y": "0", "z": "0", "w": "1"}), "unknown pose coordinate 'w'"),
    (dict(pose={"x": "t", "y": "0"}), "missing pose coordinate"),
    (dict(pose={"x": "t", "y": "0", "z": "0"}, t=(1, 1)), "t0 must be below t1"),
    (dict(pose={"x": "t", "y": "0", "z": "0"}, t=("pi", "0")), "t0 must be below t1"),
    (dict(pose={"x": "t +* 2", "y": "0", "z": "0"}), "pose.x"),
    (dict(pose={"x": "foo(t)", "y": "0", "z": "0"}), "pose.x"),
    (dict(pose={"x": "s", "y": "0", "z": "0"}), "pose.x"),
    (dict(pose={"x": "t", "y": "0", "z": "0"}, t=("pi/", 1)), "t\\[0\\]"),
])
def test_bad_input_model_error(model, kwargs, match):
    kwargs.setdefault("t", (0, 1))
    with pytest.raises(ModelError, match=match):
        check_trajectory(model, working_mode=(1, 1, 1), **kwargs)


def test_bad_options(model):
    p = {"x": "t/10", "y": "0", "z": "0"}
    with pytest.raises(ValueError, match="exactly one of"):
        check_trajectory(model, t=(0, 1), working_mode=(1, 1, 1))
    with pytest.raises(ValueError, match="working_mode must be"):
        check_trajectory(model, pose=p, t=(0, 1), working_mode=(1, 1))
    with pytest.raises(ValueError, match="tol"):
        check_trajectory(model, pose=p, t=(0, 1), working_mode=(1, 1, 1), tol=1e-3)
    with pytest.raises(ValueError, match="configuration"):
        check_trajectory(model, pose=p, t=(0, 1), start={"rho1": 1, "rho2": 1, "rho3": 1})
    with pytest.raises(ValueError, match="unknown name"):
        check_trajectory(model, pose=p, t=(0, 1), start={"q": 1, "rho2": 1, "rho3": 1})


def test_path_start_is_shared_by_check_trajectory_and_accuracy(model):
    """One start step (trajectory.path_start) for both: the same ModelError for a working
    mode that is not one integer sign per leg (1.5 is not rounded to 1), and for a start
    pose out of reach; the same root at t0."""
    from intervalws.trajectory import path_start
    p = {"x": "t/10", "y": "0", "z": "0"}
    for bad in [(1.5, 1, 1), ("a", 1, 1), (1, 1), (1, 1, 0)]:
        with pytest.raises(ModelError, match="working_mode must be"):
            check_trajectory(model, pose=p, t=(0, 1), working_mode=bad)
        with pytest.raises(ModelError, match="working_mode must be"):
            iw.accuracy(model, p, t=(0, 1), joint_error=1e-5, working_mode=bad)
    far = {"x": "3 + t", "y": "0", "z": "0"}
    with pytest.raises(ModelError, match="outside the workspace"):
        check_trajectory(model, pose=far, t=(0, 1), working_mode=(1, 1, 1))
    with pytest.raises(ModelError, match="t0 must be below t1"):
        iw.accuracy(model, p, t=("pi", 3), joint_error=1e-5, working_mode=(1, 1, 1))
    a = path_start(model, "pose", p, (0, 1), working_mode=(1, 1, 1))
    b = path_start(model, "pose", p, (0, 1), start=dict(zip(a.kin.U_names, a.u0)))
    assert np.allclose(a.u0, b.u0) and a.wm == (1, 1, 1) and b.wm is None


def test_joint_limit_crossing(model):
    """rho1 = x + sqrt(4 - y^2 - z^2) crosses 0 at t* = 10 (sqrt(7/2) - 9/5)."""
    res = check_trajectory(model, pose={"x": "-9/5 - t/10", "y": "1/2", "z": "1/2"},
                           t=(0, 1), working_mode=(1, 1, 1), spurious=False)
    ts = float(10 * (mpmath.sqrt(mpmath.mpf(7) / 2) - mpmath.mpf(9) / 5))
    assert res.within_limits is False
    assert res.singular_times == [] and res.clusters == []
    assert res.singularity_free is None        # limits not ok: never "free"
    [(lo, hi)] = res.joint_limit_violations
    assert lo <= ts and hi == 1.0 and ts - lo < 1e-8
    assert "limits violated" in repr(res)
