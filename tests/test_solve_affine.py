"""The affine sheet test (``Problem.affine_sheets``): Krawczyk on the deviation of a root from
its first-order motion over the parameter box, plus a regularity proof on the sheet box.

Checked against independent solvers: every accepted sheet must hold exactly one solution, and
that solution must lie in its root enclosure, at random parameters of its box (3-RPR: the
certified degree-6 FLINT oracle; Orthoglide: the closed-form inverse kinematics at 50
digits).
"""

import math

import numpy as np
import pytest

import intervalws as iw
from intervalws.maps import dkp_problem, ikp_problem
from oracles import orthoglide_ikp, rpr3_dkp

RHO1 = 14.98


@pytest.fixture(scope="module")
def rpr_block():
    pb, _, _, _ = dkp_problem(iw.load_model("3rpr"), {"rho1": RHO1})
    assert len(pb.blocks) == 1
    return pb.blocks[0][0]


def _in(v, lo, hi, period=None):
    """v inside [lo, hi], also after a shift by +-2 pi for the angle (last coordinate)."""
    shifts = (0.0,) if period is None else (0.0, 2 * math.pi, -2 * math.pi)
    for s in shifts:
        w = np.array(v, float)
        if period is not None:
            w[-1] += s
        if np.all(lo <= w) and np.all(w <= hi):
            return True
    return False


def _rpr_box(r2, r3, w):
    plo = np.array([[RHO1], [r2], [r3]])
    phi = np.array([[RHO1], [r2 + w], [r3 + w]])
    return plo, phi


def test_affine_sheets_hold_exactly_one_3rpr_solution(rpr_block):
    """Random joint boxes of widths 0.02-0.12 on the slice: each accepted sheet holds one
    oracle solution (in its root enclosure K) at every sampled joint point of its box."""
    rng = np.random.default_rng(11)
    accepted = tested = 0
    while tested < 60:
        r2, r3 = rng.uniform(4, 28, 2)
        w = rng.choice([0.02, 0.05, 0.12])
        plo, phi = _rpr_box(r2, r3, w)
        pm = 0.5 * (plo + phi)
        sols = rpr3_dkp(RHO1, pm[1, 0], pm[2, 0])
        if not sols:
            continue
        x0 = np.array([[s[0], s[1], s[2]] for s in sols], float).T
        n = x0.shape[1]
        ok, clo, chi, klo, khi = rpr_block.affine_sheets(
            np.repeat(plo, n, axis=1), np.repeat(phi, n, axis=1), x0)
        tested += n
        for j in np.nonzero(ok)[0]:
            accepted += 1
            assert np.all(clo[:, j] < klo[:, j]) and np.all(khi[:, j] < chi[:, j])
            for _ in range(4):
                q2, q3 = rng.uniform([r2, r3], [r2 + w, r3 + w])
                other = rpr3_dkp(RHO1, q2, q3)
                inC = [s for s in other if _in(s[:3], clo[:, j], chi[:, j], 2 * math.pi)]
                assert len(inC) == 1, (r2, r3, w, q2, q3, len(inC))
                assert _in(inC[0][:3], klo[:, j], khi[:, j], 2 * math.pi)
    # the test does real work on most of these boxes
    assert accepted >= tested // 2, (accepted, tested)


def test_affine_sheet_where_the_plain_test_fails(rpr_block):
    """Joint box [12, 12.0615] x [14, 14.0615]: the solution near (x, y, alpha) =
    (-2.42, -14.78, 1.19) moves by 0.29 in x over the box; the plain Krawczyk test fails on
    every box around it (the inflation radii of ``advance``), the affine test proves it."""
    plo, phi = _rpr_box(12.0, 14.0, 0.0615)
    pm = 0.5 * (plo + phi)
    x, ok, S = rpr_block.newton(pm, np.array([[-2.4], [-14.79], [1.19]]))
    assert ok[0]
    spread = S[0] @ (0.5 * (phi - plo))[:, 0]
    for f in (1.25, 2.5, 5.0, 10.0):
        st, _, _ = rpr_block.test(plo, phi, x - f * spread[:, None], x + f * spread[:, None])
        assert st[0] != 1
    ok, clo, chi, klo, khi = rpr_block.affine_sheets(plo, phi, x)
    assert ok[0]
    for q2, q3 in [(12.0, 14.0), (12.0615, 14.0), (12.0, 14.0615), (12.0615, 14.0615),
                   (12.03, 14.03)]:
        inC = [s for s in rpr3_dkp(RHO1, q2, q3) if _in(s[:3], clo[:, 0], chi[:, 0])]
        assert len(inC) == 1 and _in(inC[0][:3], klo[:, 0], khi[:, 0])


def test_affine_sheets_refuse_a_box_across_a_fold(rpr_block):
    """At a fold two solutions merge: no box can hold exactly one for every parameter of a
    box that crosses it. Along rho3 = 14 the count goes 2 -> 4 near rho2 = 10.25."""
    lo_n = len(rpr3_dkp(RHO1, 10.0, 14.0))
    hi_n = len(rpr3_dkp(RHO1, 10.5, 14.0))
    assert (lo_n, hi_n) == (2, 4)
    plo = np.array([[RHO1], [10.0], [14.0]])
    phi = np.array([[RHO1], [10.5], [14.02]])
    pm = 0.5 * (plo + phi)
    sols = rpr3_dkp(RHO1, pm[1, 0], pm[2, 0])
    x0 = np.array([[s[0], s[1], s[2]] for s in sols], float).T
    n = x0.shape[1]
    ok, clo, chi, klo, khi = rpr_block.affine_sheets(
        np.repeat(plo, n, axis=1), np.repeat(phi, n, axis=1), x0)
    # the solutions born at the fold (absent at rho2 = 10) cannot be certified on the box
    born = [j for j in range(n)
            if not any(_in(s[:3], clo[:, j], chi[:, j], 2 * math.pi)
                       for s in rpr3_dkp(RHO1, 10.0, 14.0))]
    assert all(not ok[j] for j in born)


def test_affine_sheets_orthoglide_ikp():
    """Pose boxes (the parameters) of the Orthoglide, decoupled legs: each accepted sheet of
    leg i holds exactly the closed-form rho_i of one branch at sampled poses."""
    m = iw.load_model("orthoglide")
    pb, _, _, _ = ikp_problem(m)
    rng = np.random.default_rng(5)
    accepted = 0
    for bp, cols in pb.blocks:
        assert bp.m == 1
        leg = int(np.asarray(cols)[0])
        for _ in range(40):
            c = rng.uniform(-1.2, 1.2, 3)
            w = rng.choice([0.01, 0.05, 0.1])
            plo, phi = (c - w / 2)[:, None], (c + w / 2)[:, None]
            for branch in (1, -1):
                br = [1, 1, 1]
                br[leg] = branch
                try:
                    r0 = float(orthoglide_ikp(c, branch=br)[leg])
                except ValueError:
                    continue
                ok, clo, chi, klo, khi = bp.affine_sheets(plo, phi, np.array([[r0]]))
                if not ok[0]:
                    continue
                accepted += 1
                for _ in range(4):
                    q = rng.uniform(plo[:, 0], phi[:, 0])
                    roots = []
                    for b in (1, -1):
                        bb = [1, 1, 1]
                        bb[leg] = b
                        roots.append(float(orthoglide_ikp(q, branch=bb)[leg]))
                    inC = [r for r in roots if clo[0, 0] <= r <= chi[0, 0]]
                    assert len(inC) == 1 or roots[0] == roots[1]
                    assert klo[0, 0] <= inC[0] <= khi[0, 0]
    assert accepted >= 100


def test_regularity_check_refuses_interval_matrices_holding_a_singular_one():
    """``affine_krawczyk`` with R = 0 is the uniqueness proof on the sheet box: it must pass
    only when every matrix of the interval Jacobian is regular."""
    from intervalws.solve import affine_krawczyk

    def check(jlo, jhi, r=(1.0, 1.0)):
        jlo = np.array(jlo, float).reshape(4, 1)
        jhi = np.array(jhi, float).reshape(4, 1)
        mid = 0.5 * (jlo + jhi).reshape(2, 2)
        # any float Y is sound; the inverse of the midpoint when it exists
        Y = np.linalg.inv(mid) if abs(np.linalg.det(mid)) > 1e-12 else np.eye(2)
        y = np.ascontiguousarray(Y.reshape(4, 1))
        z = np.zeros((2, 1))
        kl, kh = np.empty((2, 1)), np.empty((2, 1))
        ok = np.zeros(1, dtype=np.bool_)
        affine_krawczyk(z, z, y, jlo, jhi, np.array(r, float).reshape(2, 1), kl, kh, ok)
        return bool(ok[0])

    # diag(1, [0.5, 1.5]) and a mildly coupled matrix: regular
    assert check([1, 0, 0, 0.5], [1, 0, 0, 1.5])
    assert check([2, 0.2, -0.1, 1], [2, 0.4, 0.1, 1])
    # [[1, [0.9, 1.1]], [[0.9, 1.1], 1]] holds [[1, 1], [1, 1]], singular
    assert not check([1, 0.9, 0.9, 1], [1, 1.1, 1.1, 1])
    assert not check([1, 0.95, 0.9, 1], [1, 1.2, 1.1, 1])      # regular midpoint, too
    # diag(1, [-0.5, 0.5]) holds diag(1, 0)
    assert not check([1, 0, 0, -0.5], [1, 0, 0, 0.5])


def test_regularity_weights_other_than_the_box_radii():
    """``Problem.regular`` retries with an approximate Perron vector as weights: for
    A in [[1, 0], [[9, 11], 1]] (all regular, det = 1), |I - Y A| = [[0, 0], [[0, 1], 0]]
    fails with the weights (1, 0.5) of a box thin in its second coordinate and passes with
    weights near (0, 1); a singular member is still refused."""
    import types
    from intervalws.solve import Problem, affine_krawczyk
    jlo = np.array([1.0, 0.0, 9.0, 1.0]).reshape(4, 1)
    jhi = np.array([1.0, 0.0, 11.0, 1.0]).reshape(4, 1)
    y = np.ascontiguousarray(np.linalg.inv(np.array([[1.0, 0.0], [10.0, 1.0]])).reshape(4, 1))
    r = np.array([[1.0], [0.5]])
    z = np.zeros((2, 1))
    kl, kh, ok = np.empty((2, 1)), np.empty((2, 1)), np.zeros(1, dtype=np.bool_)
    affine_krawczyk(z, z, y, jlo, jhi, r, kl, kh, ok)
    assert not ok[0]
    fake = types.SimpleNamespace(m=2)
    assert Problem.regular(fake, y, jlo, jhi, r)[0]
    # [[1, [-1, 1]], [[-1, 1], 1]] holds [[1, 1], [1, 1]]: no weights can prove it regular
    jlo2 = np.array([1.0, -1.0, -1.0, 1.0]).reshape(4, 1)
    jhi2 = np.array([1.0, 1.0, 1.0, 1.0]).reshape(4, 1)
    eye = np.ascontiguousarray(np.eye(2).reshape(4, 1))
    assert not Problem.regular(fake, eye, jlo2, jhi2, r)[0]
