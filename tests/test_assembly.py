"""Non-singular assembly-mode changing paths of the cuspidal 3-RPR (find_assembly_mode_path).

The cusp is located without the library (``rpr3_slice_cusps`` below); the path found in the
certified joint-space map is checked against the independent oracle ``rpr3_dkp`` (FLINT root
isolation of the degree-6 DKP polynomial): followed along the polyline by nearest-solution
tracking, the oracle's solution keeps its det A sign and ends at the goal, not at the start.
"""
import math
import os

import numpy as np
import pytest
import sympy as sp

import intervalws as iw

from oracles import rpr3_dkp

RHO1 = 14.98
HERE = os.path.dirname(os.path.abspath(__file__))
SLOW = os.environ.get("INTERVALWS_SLOW") == "1"


# ----------------------------------------------------------------------------------------
# the cusps of the slice rho1 = 14.98, without the library
# ----------------------------------------------------------------------------------------

def rpr3_slice_cusps(rho1="14.98", n=181):
    """Cusps (rho2, rho3, x, y, alpha) of the joint-space slice rho1 = const of the default
    3-RPR, sorted by rho2.

    B1 = rho1 (cos phi, sin phi) parametrizes the poses of the slice by the torus
    (phi, alpha), and f(phi, alpha) = (rho2^2, rho3^2) maps it onto the slice. The critical
    curve det J = 0 of f (J = df/d(phi, alpha)) holds the singular poses, its image the fold
    curves; a cusp is a critical point where the kernel k of J is tangent to the critical
    curve: grad(det J) . k = 0 (for both rows' kernel formulas, which excludes the points
    where a row of J vanishes). Seeds: grid cells of an n x n grid of the torus where both
    functions change sign; then Newton with the exact (sympy) Jacobian."""
    ph, al = sp.symbols("phi alpha", real=True)
    R = sp.Rational
    r1, a2x, a3y = R(rho1), R("15.91"), 10
    d1, d2, d3 = R("17.04"), R("16.54"), R("20.84")
    cb = (d1**2 + d3**2 - d2**2) / (2 * d1 * d3)
    sb = sp.sqrt(1 - cb**2)
    x, y = r1 * sp.cos(ph), r1 * sp.sin(ph)
    s2 = (x + d1 * sp.cos(al) - a2x)**2 + (y + d1 * sp.sin(al))**2
    s3 = (x + d3 * (cb * sp.cos(al) - sb * sp.sin(al)))**2 \
        + (y + d3 * (sb * sp.cos(al) + cb * sp.sin(al)) - a3y)**2
    J = sp.Matrix([s2, s3]).jacobian([ph, al])
    D = J.det()
    gD = sp.Matrix([[sp.diff(D, ph), sp.diff(D, al)]])
    tang = [(gD * sp.Matrix([-J[i, 1], J[i, 0]]))[0] for i in (0, 1)]
    F = sp.Matrix([D, tang[0]])
    fF = sp.lambdify((ph, al), F, "numpy")
    fJF = sp.lambdify((ph, al), F.jacobian([ph, al]), "numpy")
    fchk = sp.lambdify((ph, al), [tang[1], J[0, 0], J[0, 1], J[1, 0], J[1, 1],
                                  sp.sqrt(s2), sp.sqrt(s3)], "numpy")
    g = np.linspace(-np.pi, np.pi, n)
    P, A = np.meshgrid(g, g, indexing="ij")
    Fg = np.asarray(fF(P, A), float).reshape(2, n, n)

    def change(s):
        return ((s[:-1, :-1] != s[1:, :-1]) | (s[:-1, :-1] != s[:-1, 1:])
                | (s[:-1, :-1] != s[1:, 1:]))

    seeds = np.argwhere(change(np.sign(Fg[0])) & change(np.sign(Fg[1])))
    v = np.stack([P[seeds[:, 0], seeds[:, 1]], A[seeds[:, 0], seeds[:, 1]]])
    for _ in range(40):
        Fv = np.asarray(fF(v[0], v[1]), float).reshape(2, -1)
        Jv = np.asarray(fJF(v[0], v[1]), float).reshape(2, 2, -1)
        det = Jv[0, 0] * Jv[1, 1] - Jv[0, 1] * Jv[1, 0]
        with np.errstate(all="ignore"):
            step = np.stack([(Jv[1, 1] * Fv[0] - Jv[0, 1] * Fv[1]) / det,
                             (Jv[0, 0] * Fv[1] - Jv[1, 0] * Fv[0]) / det])
        v = v - np.where(np.isfinite(step), step, 0.0)
    Fv = np.abs(np.asarray(fF(v[0], v[1]), float).reshape(2, -1))
    t1, j00, j01, j10, j11, r2, r3 = (np.broadcast_to(np.asarray(c, float), v[0].shape)
                                      for c in fchk(v[0], v[1]))
    rows = np.minimum(np.hypot(j00, j01), np.hypot(j10, j11))
    scale = 1.0 + np.hypot(j10, j11)
    good = ((Fv[0] < 1e-6 * scale**2) & (Fv[1] < 1e-6 * scale**3) & (rows > 1e-3)
            & (np.abs(t1) < 1e-6 * scale**3))
    out = []
    for k in np.nonzero(good)[0]:
        pf = math.atan2(math.sin(v[0, k]), math.cos(v[0, k]))
        af = math.atan2(math.sin(v[1, k]), math.cos(v[1, k]))
        if any(abs(r2[k] - c[0]) < 1e-7 and abs(r3[k] - c[1]) < 1e-7 for c in out):
            continue
        out.append((float(r2[k]), float(r3[k]), float(r1) * math.cos(pf),
                    float(r1) * math.sin(pf), af))
    return sorted(out)


def _oracle_counts(p):
    return len(rpr3_dkp(RHO1, *p))


@pytest.fixture(scope="module")
def cusp():
    """The cusp of the slice rho1 = 14.98 at (rho2, rho3) ~ (16.0277, 29.5667), pose
    (x, y, alpha) ~ (14.437, 3.995, -0.0104).

    ``rpr3_slice_cusps`` finds six cusps on the slice (rho2 ~ 0.85, 13.85, 16.03, 17.99,
    30.45, 31.28); this one is taken because it is inside the joint limits with room around
    it and its cusp wedge (4 DKP solutions, against 2 around it) is wide: about 0.8 across
    at distance 1 from the cusp. Checked here with the oracle: 3 of the 4 solutions at a
    point of the wedge are the ones merging at the cusp (alpha near -0.0104)."""
    cs = [c for c in rpr3_slice_cusps() if 15 < c[0] < 17 and 28 < c[1] < 31]
    assert len(cs) == 1, cs
    c = cs[0]
    assert abs(c[0] - 16.0277) < 1e-3 and abs(c[1] - 29.5667) < 1e-3
    return c


# The joint point: in the wedge, 1 from the cusp along its axis (direction (0.45, -0.9)),
# rounded to 2 decimals (exact decimals: the slice and the polyline use them as rationals).
OFFSET = (0.45, -0.9)


def _joint_point(c):
    return (round(c[0] + OFFSET[0], 2), round(c[1] + OFFSET[1], 2))


@pytest.fixture(scope="module")
def setup(cusp):
    p = _joint_point(cusp)
    sols = rpr3_dkp(RHO1, *p)
    # behind the tip (the mirror point) the cusp's three solutions are reduced to one
    q = (2 * cusp[0] - p[0], 2 * cusp[1] - p[1])
    assert len(sols) == 4 and _oracle_counts(q) == 2
    near = sorted(sols, key=lambda s: abs(s[2] - cusp[4]))[:3]   # the cusp's triple
    pos = sorted([s for s in near if s[3] > 0], key=lambda s: s[2])
    neg = [s for s in near if s[3] < 0]
    assert len(pos) == 2 and len(neg) == 1
    return dict(p=p, pos=pos, neg=neg[0], sols=sols)


def _pose(s):
    return {"x": s[0], "y": s[1], "alpha": s[2]}


def _joints(p):
    return {"rho1": RHO1, "rho2": p[0], "rho3": p[1]}


# ----------------------------------------------------------------------------------------
# the map of the region of interest
# ----------------------------------------------------------------------------------------

# A box around the cusp (16.03, 29.57): 0.7 to 0.9 of room on every side. Near the cusp the
# branch that survives outside the wedge is badly conditioned (|dX/drho| ~ 8 / distance
# behind the tip, by the oracle), and Krawczyk needs joint boxes of about 0.015 there to
# prove its sheet. With eps = 0.025 the 1.7 x 1.7 box is split into cells of 1.7 / 128 =
# 0.0133 (measured: with a 1.2-wide box, cells of 0.019, the surviving branch has no sheet
# on a band behind the tip and no chain exists). Mapping this box costs about 285 s of CPU
# (measured, one thread), too much for the test budget, so the map is stored in tests/data,
# made by exactly this call (``map_joint_space(model, eps=EPS, slice=SLICE, box=BOX,
# signs=["detA"])``, 6000 boxes); INTERVALWS_SLOW=1 recomputes it. The proof of the path
# does not depend on the stored map: it only guides the search (see intervalws.assembly).
SLICE = {"rho1": RHO1}
BOX = {"rho2": (15.2, 16.9), "rho3": (28.6, 30.3)}
EPS = 0.025
STORED = os.path.join(HERE, "data", "rpr3_cusp_slice_paving.npz")


@pytest.fixture(scope="module")
def model():
    return iw.load_model("3rpr")


@pytest.fixture(scope="module")
def paving(model, cusp):
    assert BOX["rho2"][0] + 0.5 < cusp[0] < BOX["rho2"][1] - 0.5
    assert BOX["rho3"][0] + 0.5 < cusp[1] < BOX["rho3"][1] - 0.5
    if SLOW or not os.path.exists(STORED):
        js = iw.map_joint_space(model, eps=EPS, slice=SLICE, box=BOX, signs=["detA"])
    else:
        js = iw.Paving.load(STORED)
    assert js.meta["model"] == "3rpr" and js.meta["kind"] == "joint space"
    assert js.meta["slice"] == {"rho1": "749/50"} and js.meta["eps_requested"] == EPS
    assert js.box_lo.tolist() == [BOX["rho2"][0], BOX["rho3"][0]]
    assert js.box_hi.tolist() == [BOX["rho2"][1], BOX["rho3"][1]]
    assert js.complete
    return js


@pytest.fixture(scope="module")
def found(model, paving, setup):
    return iw.find_assembly_mode_path(model, _joints(setup["p"]), start=_pose(setup["pos"][0]),
                                      goal=_pose(setup["pos"][1]), paving=paving)


# ----------------------------------------------------------------------------------------
# helpers
# ----------------------------------------------------------------------------------------

def _winding(poly, c):
    """Winding number of the closed polyline (rows (rho2, rho3)) around c."""
    d = poly - np.asarray(c)
    ang = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
    return (ang[-1] - ang[0]) / (2 * np.pi)


def _oracle_follow(poly, start, step=0.01):
    """Follow an oracle DKP solution along the polyline (rows (rho1, rho2, rho3)) by nearest
    solution at joint steps <= ``step``; returns the visited (x, y, alpha, sign) tuples and
    the largest ratio (distance to the chosen solution / to the next nearest): well below 1
    when the tracking is unambiguous."""
    cur = np.array(start[:3])
    visited = [start]
    worst = 0.0
    for a, b in zip(poly[:-1], poly[1:]):
        n = max(1, int(math.ceil(np.linalg.norm(b - a) / step)))
        for s in np.linspace(0, 1, n + 1)[1:]:
            q = a + s * (b - a)
            sols = rpr3_dkp(*q)
            X = np.array([r[:3] for r in sols])
            d = np.linalg.norm((X - cur) * [1, 1, 20], axis=1)
            o = np.argsort(d)
            if len(o) > 1:
                worst = max(worst, d[o[0]] / d[o[1]])
            cur = X[o[0]]
            visited.append(sols[o[0]])
    return visited, worst


def _holds(enc, s):
    lo, hi = enc
    return bool(np.all(lo <= np.array(s[:3])) and np.all(np.array(s[:3]) <= hi))


# ----------------------------------------------------------------------------------------
# tests
# ----------------------------------------------------------------------------------------

def test_cusp_and_wedge(cusp, setup):
    """The cusp search finds the cusp, and the oracle sees its wedge (see the fixtures)."""
    assert abs(cusp[4] - (-0.0104)) < 1e-3
    assert setup["p"] == (16.48, 28.67)


def test_assembly_mode_change_certified(found, setup, cusp, paving):
    """3-RPR default design, slice rho1 = 14.98, joint point (16.48, 28.67) in the wedge of
    the cusp (16.03, 29.57): the two det A > 0 solutions of the cusp's triple,
    (14.156, -4.900, -0.0822) and (10.214, 10.958, 0.0602), are joined by a path of one
    aspect that goes once around the cusp, certified segment by segment, and the oracle,
    followed along the same polyline, keeps its det A sign and ends at the goal."""
    res = found
    assert res.found, res.reason
    assert res.certified, res.reason
    assert res.sign == 1
    p = setup["p"]
    poly = res.polyline
    assert res.joint_names == ["rho1", "rho2", "rho3"]
    assert np.all(poly[:, 0] == RHO1)
    assert poly[0].tolist() == [RHO1, *p] and poly[-1].tolist() == [RHO1, *p]
    wind = _winding(poly[:, 1:], cusp[:2])
    assert abs(round(wind)) == 1 and abs(wind - round(wind)) < 1e-9
    # every segment proved singularity-free by check_trajectory, on one chained branch
    assert len(res.segments) == len(poly) - 1 == len(res.proofs)
    assert all(s.singularity_free is True for s in res.segments)
    assert all(s.kind == "joints" and s.within_limits is True for s in res.segments)
    assert all(pr["ok"] for pr in res.proofs)
    # the sheets of the chain: det A > 0, from the start's sheet to the goal's
    assert np.all(paving.sheets["detA"][res.sheets] == 1)
    assert res.sheets[0] == res.start.sheet and res.sheets[-1] == res.goal.sheet
    # the certified enclosures hold the oracle's solutions (50-digit FLINT/mpmath)
    start, goal = setup["pos"]
    assert _holds(res.start.enclosure, start) and _holds(res.goal.enclosure, goal)
    assert _holds(res.end, goal) and not _holds(res.end, start)
    for s in setup["sols"]:
        if s is not goal:
            assert not _holds(res.end, s)
    # the oracle followed along the polyline: det A keeps its sign, ends at the goal
    visited, worst = _oracle_follow(poly, start)
    assert worst < 0.5
    assert {v[3] for v in visited} == {1}
    assert np.allclose(visited[-1][:3], goal[:3], atol=1e-9)
    assert not np.allclose(visited[-1][:3], start[:3], atol=1e-3)


def test_opposite_signs_no_path(model, paving, setup):
    """A det A > 0 and a det A < 0 solution at the same joint point: no path inside one
    aspect (reported, not raised)."""
    res = iw.find_assembly_mode_path(model, _joints(setup["p"]), start=_pose(setup["pos"][0]),
                                     goal=_pose(setup["neg"]), paving=paving)
    assert res.found is False and res.certified is False
    assert "opposite det A signs" in res.reason
    assert res.sign == 0 and res.polyline is None
    assert res.start.sign == 1 and res.goal.sign == -1
    assert "not found" in repr(res)


def test_solutions_by_index(model, paving, setup):
    """start/goal as indices into the certified solutions at the joint point (sorted by
    pose values): same solutions, same chain (certify=False: search only)."""
    p = setup["p"]
    res = iw.find_assembly_mode_path(model, _joints(p), start=0, goal=1, paving=paving,
                                     certify=False)
    # the oracle's solutions sorted the same way (x first)
    cert = sorted(setup["sols"], key=lambda s: s[:3])
    assert _holds(res.start.enclosure, cert[0]) and _holds(res.goal.enclosure, cert[1])
    assert res.certified is False and res.segments == []


@pytest.mark.parametrize("change,match", [
    (dict(goal="start"), "same DKP solution"),
    (dict(joints={"rho1": RHO1, "rho2": 17.0, "rho3": 29.0}), "outside the mapped box"),
    (dict(joints={"rho1": 15.0, "rho2": 16.48, "rho3": 28.67}), "not on the slice"),
    (dict(joints={"rho1": RHO1, "rho2": 16.48}), "no value for"),
    (dict(joints={"rho1": RHO1, "rho2": 16.48, "rho3": 28.67, "rho4": 1}), "not a joint"),
    (dict(start={"x": 14.0, "y": 0.0, "alpha": 0.0}), "not a DKP solution"),
    (dict(start={"x": 14.0, "y": 0.0}), "no value for"),
    (dict(start=99), "not an index"),
])
def test_bad_input(model, paving, setup, change, match):
    kw = dict(joints=_joints(setup["p"]), start=_pose(setup["pos"][0]),
              goal=_pose(setup["pos"][1]), paving=paving, certify=False)
    if change.get("goal") == "start":
        change = dict(goal=kw["start"])
    kw.update(change)
    joints = kw.pop("joints")
    with pytest.raises(ValueError, match=match):
        iw.find_assembly_mode_path(model, joints, **kw)


def test_paving_must_fit(model, paving, setup):
    with pytest.raises(ValueError, match="not of"):
        iw.find_assembly_mode_path("orthoglide", {"rho1": 1, "rho2": 1, "rho3": 1},
                                   start={"x": 0, "y": 0, "z": 0}, goal=0, paving=paving)
