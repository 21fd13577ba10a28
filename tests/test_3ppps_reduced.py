"""3-PPPS of source 000 in the reduced 3-D joint space (X3, Y1, Z2): the built-in model
``3ppps_reduced``, its DKP at the source's trajectory point and the certified 3-D count map
of the regions engine with its basic regions, checked against the independent quaternion
solver of ``tests/oracle_3ppps.py`` (numpy Newton from many starts; complete when it finds
the Bezout bound of 8 rotations).

CI maps the box X3 in [0.25, 0.65], Y1 in [-0.2, 0.2], Z2 in [-0.175, 0.225] around the
source's point (regions with 4, 6 and 8 solutions meet there) at eps 0.05;
``INTERVALWS_SLOW=1`` maps X3 in [0, 3/2], Y1, Z2 in [-3/4, 3/4] (out to the end of the
reachable set) at eps 0.1: 3,413 boxes, counts 0 to 8, 33 basic regions, 49 CPU s warm.
"""

import math
import os

import numpy as np
import pytest
import sympy

import intervalws as iw
from oracle_3ppps import (SOURCE_POINT, dkp, follow, full_configuration, joints_of_rotation,
                          quaternion_matrix)

SLOW = os.environ.get("INTERVALWS_SLOW") == "1"
H = 0.2
WINDOW = {"X3": (0.45 - H, 0.45 + H), "Y1": (-H, H), "Z2": (0.025 - H, 0.025 + H)}
EPS = 0.05
SLOW_BOX = {"X3": (0.0, 1.5), "Y1": (-0.75, 0.75), "Z2": (-0.75, 0.75)}


@pytest.fixture(scope="module")
def model():
    return iw.load_model("3ppps_reduced")


def _angle_close(a, b, tol=1e-6):
    return abs(math.remainder(a - b, 2 * math.pi)) < tol


def test_model_reduced_space(model):
    assert list(model.joint_names) == ["X3", "Y1", "Z2"]
    assert model.periodic == {"phi", "sigma"} and model.bounds["theta"] == (0, sympy.pi)
    r = sympy.Rational(3, 2)
    assert all(model.joint_limits[q] == (-r, r) for q in ("X3", "Y1", "Z2"))
    # the joint box holds the reachable set: |X3|, |Y1|, |Z2| <= sqrt(2) for any rotation
    rng = np.random.default_rng(3)
    q = np.array([joints_of_rotation(quaternion_matrix(v)) for v in rng.normal(size=(2000, 4))])
    assert np.abs(q).max() <= math.sqrt(2) + 1e-12 < 1.5


def test_dkp_at_the_source_point(model):
    """(Y1, X3, Z2) = (0, 9/20, 1/40): 8 solutions with theta > 0 (source 000: 16 in T&T
    angles, keep only theta > 0), 4 of each det A sign; same angles and signs as the
    oracle, whose 8 rotations reach the Bezout bound (its list is complete)."""
    sols = iw.solve_dkp(model, {"X3": "9/20", "Y1": 0, "Z2": "1/40"})
    ref, complete = dkp(**SOURCE_POINT)
    assert complete and len(ref) == 8
    assert sols.complete and len(sols) == 8
    assert sorted(s.detA for s in sols) == [-1] * 4 + [1] * 4
    assert all(0 < s.values["theta"] < math.pi for s in sols)
    for s in sols:
        match = [o for o in ref if all(_angle_close(s.values[k], o[k])
                                       for k in ("phi", "theta", "sigma"))]
        assert len(match) == 1, s.values
        assert match[0]["detA"] == s.detA


def test_reduced_solutions_solve_the_full_3ppps():
    """The variable change of source 000: each reduced solution, completed by the explicit
    position and passive joints (any X1, Y2, Z3), solves the 9 equations of 3ppps.toml."""
    full = iw.load_model("3ppps")
    f = sympy.lambdify([full.symbols[n] for n in (*full.joint_names, *full.pose_names,
                                                   *full.passive_names)], full.F)
    ref, _ = dkp(**SOURCE_POINT)
    for X1, Y2, Z3 in ((0, 0, 0), (0.1, -0.2, 0.15)):
        for s in ref:
            c = full_configuration(s, X1, Y2, Z3, **SOURCE_POINT)
            args = [c[n] for n in (*full.joint_names, *full.pose_names, *full.passive_names)]
            assert max(abs(v) for v in f(*args)) < 1e-12


@pytest.fixture(scope="module")
def js(model):
    box = SLOW_BOX if SLOW else WINDOW
    return iw.map_joint_space(model, eps=0.1 if SLOW else EPS, box=box)


@pytest.fixture(scope="module")
def regions(js):
    return iw.basic_regions(js)


def test_map_is_complete_and_counts_by_regions(js, regions):
    assert js.complete and js.meta["method"] == "regions"
    counts = js.counts()
    assert {4, 6, 8} <= set(counts), counts
    kinds = {(r.counts[1], r.counts[-1]) for r in regions}
    # solutions are born and die in pairs of opposite det A sign at the folds
    assert {(2, 2), (3, 3), (4, 4)} <= kinds and all(a == b for a, b in kinds), kinds
    if SLOW:
        assert {(0, 0), (1, 1)} <= kinds, kinds


def test_regions_match_the_oracle(js, regions):
    """Random joint points in the boxes of every basic region of some extent: the oracle's
    numbers of solutions with det A > 0 and < 0 equal the region's (n+, n-)."""
    rng = np.random.default_rng(2026)
    big = [r for r in regions if r.volume > 1e-4]
    checked = 0
    for r in big:
        # 20 random points per region (a region of few boxes gets several points per box:
        # the images engine's regular leaves are coarser than the search's)
        for b in rng.choice(r.boxes, size=20, replace=r.boxes.size < 20):
            p = rng.uniform(js.lower[b], js.upper[b])
            sols, _ = dkp(*p, starts=300)
            pos = sum(1 for s in sols if s["detA"] > 0)
            neg = sum(1 for s in sols if s["detA"] < 0)
            assert (pos, neg) == (r.counts[1], r.counts[-1]), (p, pos, neg, r.counts)
            checked += 1
    assert checked >= 60


def test_theta_faces_stay_uncounted(js, model):
    """The representation singularities theta = 0 and theta = pi reach the joint segments
    (t, -t, 0) and (t, t, 0): solutions on a face of the search domain, so part of Sigma.
    Every box holding a point of them is uncounted (never proved regular); around them
    the count is certified and, by the oracle, the same on both sides (a segment does not
    cut a 3-D region)."""
    t = np.linspace(-1, 1, 801)
    pts = np.concatenate([np.stack([t, -t, 0 * t], 1), np.stack([t, t, 0 * t], 1)])
    box = {"X3": (0.3, 0.5), "Y1": (0.3, 0.5), "Z2": (-0.1, 0.1)}
    # the nested-box search (method="regions-search") certifies one count in this box; the
    # images (the default here) also certify the 8-solution corner at (0.3, 0.3, +-0.1)
    # that the search leaves uncounted: test_theta_faces_by_images checks those against
    # the oracle
    near = iw.map_joint_space(model, eps=EPS, box=box, method="regions-search")
    for paving in (js, near):
        idx = paving.locate(pts)
        idx = idx[idx >= 0]
        assert np.all(paving.count[idx] < 0)
    assert near.locate(pts).max() >= 0
    ok = near.count >= 0
    assert ok.any() and len(set(near.count[ok].tolist())) == 1
    c = 0.5 * near.lower[ok] + 0.5 * near.upper[ok]
    for p in c[np.random.default_rng(1).choice(len(c), 10, replace=False)]:
        assert len(dkp(*p)[0]) == near.count[ok][0]


def test_theta_faces_by_images(model):
    """The same box by the default engine (Sigma by images): the theta faces are uncounted,
    and every certified count equals the oracle's at random points (6 around the segment,
    8 in a corner the nested-box search leaves uncounted)."""
    t = np.linspace(-1, 1, 801)
    pts = np.stack([t, t, 0 * t], 1)
    near = iw.map_joint_space(model, eps=EPS, box={"X3": (0.3, 0.5), "Y1": (0.3, 0.5),
                                                   "Z2": (-0.1, 0.1)})
    assert near.meta["regions"]["sigma"]["method"] == "images"
    idx = near.locate(pts)
    assert (idx >= 0).any() and np.all(near.count[idx[idx >= 0]] < 0)
    ok = np.nonzero(near.count >= 0)[0]
    rng = np.random.default_rng(3)
    seen = set()
    for b in rng.choice(ok, 20, replace=False):
        p = rng.uniform(near.lower[b], near.upper[b])
        assert len(dkp(*p, starts=300)[0]) == near.count[b], (p, near.count[b])
        seen.add(int(near.count[b]))
    assert 6 in seen


# closed joint triangles P -> A -> B -> P found by the oracle (numpy Newton from the
# solutions at the source's point P, random vertices): each takes one det A < 0 assembly
# mode (numbered by phi) to another without meeting a singularity
LOOPS_NEG = [((1.179, -0.303, -0.905), (1.018, 1.066, -1.22), 0, 1),
             ((-0.731, 0.527, 0.528), (-0.822, 1.274, 0.462), 0, 2),
             ((-0.038, 1.052, 1.172), (-0.384, 0.193, -0.481), 3, 0)]


def test_oracle_loops_join_the_four_assembly_modes_of_one_aspect():
    """Source 000, "Define the trajectory": a path at (Y1, X3, Z2) = (0, 9/20, 1/40)
    joining the 4 assembly modes of one aspect. Followed by the oracle (not certified: see
    the README), the three loops join the 4 modes with det A < 0 (0 -> 1, 0 -> 2, 3 -> 0)."""
    P = np.array([SOURCE_POINT[k] for k in ("X3", "Y1", "Z2")])
    sols, complete = dkp(*P)
    neg = [s["q"] for s in sols if s["detA"] < 0]
    assert complete and len(neg) == 4
    joined = set()
    for A, B, i, j in LOOPS_NEG:
        end = follow(neg[i], [P, A, B, P])
        assert end is not None
        hit = [k for k, u in enumerate(neg) if min(np.linalg.norm(end - u),
                                                   np.linalg.norm(end + u)) < 1e-8]
        assert hit == [j]
        joined |= {i, j}
    assert joined == {0, 1, 2, 3}
