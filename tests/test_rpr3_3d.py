"""3-RPR (default cuspidal design): a certified 3-D joint-space map checked against the
independent degree-6 DKP oracle (tests/oracles.py: rpr3_dkp, FLINT root isolation).

Region of interest (all three joints vary)::

    rho1 in [14.955, 15.005],  rho2 in [13.6, 17.6],  rho3 in [22.475, 22.525]

Why this region. Along rho2 at (rho1, rho3) ~ (14.98, 22.5) the DKP count goes 2 -> 4 -> 6:
the oracle gives 2 solutions up to rho2 ~ 14.1, 4 solutions up to rho2 ~ 16.2 and 6 beyond
(two fold surfaces of the joint space, det A = 0 images, are crossed). Near a fold the two
solutions born there are ill-conditioned, and the parametric Krawczyk test over a 3-D joint
box only certifies them in small boxes: measured on this region, 2 solutions certify in
boxes of width 0.05, 4 solutions from rho2 ~ 14.5 in width 0.025, 6 solutions from
rho2 ~ 16.75 in width 0.0125-0.025. The folds lie about 2 apart, so a cube holding all three
counts would have a side >= 2 and need ~10^5 boxes of width 0.025 (hours on this machine);
the bar above crosses both folds with a 2 x 2 cross-section of such boxes and maps in about
20 s. Every certified count holds for every (rho1, rho2, rho3) of its 3-D box.
"""
import math

import numpy as np
import pytest

import intervalws as iw

BOX = {"rho1": (14.955, 15.005), "rho2": (13.6, 17.6), "rho3": (22.475, 22.525)}
EPS = 0.025
TWO_PI = 2 * math.pi


@pytest.fixture(scope="module")
def js3d():
    return iw.map_joint_space(iw.load_model("3rpr"), eps=EPS, box=BOX, signs=True)


def _volume():
    return float(np.prod([b - a for a, b in BOX.values()]))


def _in_K(p, s, sol, tol=1e-9):
    """Oracle solution (x, y, alpha) inside sheet s's root enclosure (alpha modulo 2 pi)."""
    klo, khi = p.sheets["klo"][s], p.sheets["khi"][s]
    x, y, a = sol
    if not (klo[0] - tol <= x <= khi[0] + tol and klo[1] - tol <= y <= khi[1] + tol):
        return False
    return any(klo[2] - tol <= a + k * TWO_PI <= khi[2] + tol for k in (-1, 0, 1))


def test_3d_map_is_complete_and_holds_counts_2_4_6(js3d):
    p = js3d
    assert p.complete and p.variables == ["rho1", "rho2", "rho3"]
    assert p.meta["slice"] == {} and p.unknowns == ["x", "y", "alpha"]
    # every box is 3-D (no slice): all three widths are positive
    assert np.all(p.widths > 0)
    counts = p.counts()
    V = _volume()
    for c in (2, 4, 6):
        assert counts.get(c, 0.0) > 0.1 * V, counts
    assert set(counts) <= {2, 4, 6}, counts
    # every sheet of a box with a certified count has a decided det A sign here
    cert = p.count >= 0
    sh_box = p.sheets["box"]
    assert np.all(p.sheets["detA"][cert[sh_box]] != 0)
    # sheets per box = certified count
    assert np.array_equal(np.bincount(sh_box, minlength=len(p))[cert], p.count[cert])


def test_3d_counts_and_signs_match_degree6_oracle(js3d):
    """>= 200 random (rho1, rho2, rho3) inside certified 3-D boxes: the certified count is the
    number of real DKP solutions of the degree-6 polynomial; every oracle solution lies in
    exactly one certified sheet's enclosure K, every sheet's K holds exactly one oracle
    solution, and the sheet's certified det A sign is the oracle's sign."""
    from oracles import rpr3_dkp
    p = js3d
    rng = np.random.default_rng(11)
    ok = np.nonzero(p.count >= 0)[0]
    checked = {2: 0, 4: 0, 6: 0}
    # stratified by count so that each count gets its share of the points
    for c in (2, 4, 6):
        boxes = ok[p.count[ok] == c]
        for b in rng.choice(boxes, size=80, replace=boxes.size < 80):
            rho = rng.uniform(p.lower[b], p.upper[b])
            sols = rpr3_dkp(*rho)
            assert len(sols) == p.count[b], (rho.tolist(), len(sols), int(p.count[b]))
            sh = np.nonzero(p.sheets["box"] == b)[0]
            assert sh.size == len(sols)
            hits = [[s for s in sh if _in_K(p, s, sol[:3])] for sol in sols]
            for sol, hit in zip(sols, hits):
                assert len(hit) == 1, (rho.tolist(), sol)
                assert p.sheets["detA"][hit[0]] == sol[3], (rho.tolist(), sol)
            # each sheet is hit exactly once: the sheets and the solutions correspond 1:1
            assert sorted(h[0] for h in hits) == sorted(sh.tolist())
            checked[c] += 1
    assert sum(checked.values()) >= 200 and min(checked.values()) >= 60, checked


def test_3d_sign_balance_and_uncertified_boxes_are_sound(js3d):
    """Degree argument (tests/test_oracles.py): at every regular joint point the 3-RPR has as
    many DKP solutions with det A > 0 as with det A < 0; the certified signs of each box agree.
    Boxes without a certified count are checked too: an INSIDE box has >= 1 solution at
    every point, an OUTSIDE box none."""
    from oracles import rpr3_dkp
    p = js3d
    sh_box, dA = p.sheets["box"], p.sheets["detA"]
    cert = np.nonzero(p.count >= 0)[0]
    npos = np.bincount(sh_box[dA > 0], minlength=len(p))
    nneg = np.bincount(sh_box[dA < 0], minlength=len(p))
    assert np.array_equal(npos[cert], nneg[cert])
    rng = np.random.default_rng(12)
    rest = np.nonzero(p.count < 0)[0]
    assert rest.size > 0          # the folds are crossed: some boxes stay uncounted
    for b in rng.choice(rest, size=min(40, rest.size), replace=False):
        rho = rng.uniform(p.lower[b], p.upper[b])
        n = len(rpr3_dkp(*rho))
        if p.status[b] == iw.INSIDE:
            assert n >= 1
        if p.status[b] == iw.OUTSIDE:
            assert n == 0
        # certified sheets of an uncounted box still hold one solution each
        for s in np.nonzero(sh_box == b)[0]:
            assert sum(_in_K(p, s, sol[:3]) for sol in rpr3_dkp(*rho)) == 1
