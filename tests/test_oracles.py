"""Self-tests of the independent oracles in tests/oracles.py (no intervalws import)."""
import math
from fractions import Fraction

import mpmath
import numpy as np
import pytest
import sympy

from oracles import (
    ORTHOGLIDE_BRANCHES, RPR3_DEFAULT, RPR3_SLICE_EXAMPLES, TRAJECTORIES, mp_eval,
    orthoglide_ikp, orthoglide_ikp_count, orthoglide_traj_all_branch_roots,
    orthoglide_traj_detA, orthoglide_traj_min_abs_detA, orthoglide_traj_point,
    orthoglide_traj_rho, orthoglide_traj_singular_times, orthoglide_xi, rpr3_dkp,
    rpr3_dkp_count, rpr3_ikp, rpr3_polynomial, rpr3_slice_search,
)


# ----------------------------------------------------------------------------------------
# 1. Orthoglide IKP count
# ----------------------------------------------------------------------------------------

def _count_mp(p, L=2, lo=0, hi=4):
    """Plain mpmath count (only valid away from the boundaries)."""
    with mpmath.workdps(50):
        x, y, z = (mpmath.mpf(float(c)) for c in p)
        n = 1
        for a, S in ((x, L**2 - y**2 - z**2), (y, L**2 - x**2 - z**2), (z, L**2 - x**2 - y**2)):
            if S < 0:
                return 0
            n *= sum(1 for r in (a + mpmath.sqrt(S), a - mpmath.sqrt(S)) if lo <= r <= hi)
        return n


def test_orthoglide_count_random_matches_mpmath():
    rng = np.random.default_rng(0)
    pts = rng.uniform(-2.5, 2.5, size=(3000, 3))
    got = orthoglide_ikp_count(pts)
    ref = np.array([_count_mp(p) for p in pts])
    assert np.array_equal(got, ref)
    # with limits [0, 2L] a leg has 2 roots iff |X| >= L and its coordinate is >= 0, and 0
    # roots if |X| > L and the coordinate is < 0: off the boundaries the count is 0, 1 or 8
    assert set(np.unique(got)) == {0, 1, 8}
    inside = (pts ** 2).sum(axis=1) < 4
    assert (got[inside] == 1).all()
    got2 = orthoglide_ikp_count(pts, lo=-1)
    assert np.array_equal(got2, np.array([_count_mp(p, lo=-1) for p in pts]))
    assert {1, 2, 4, 8} <= set(np.unique(got2))


def test_orthoglide_count_fast_path_equals_exact_path():
    rng = np.random.default_rng(1)
    pts = rng.uniform(-2.2, 2.2, size=(400, 3))
    # add points on the boundaries: leg-1 sphere x^2... and joint limits
    pts[:50, 2] = np.sqrt(np.maximum(0, 4 - pts[:50, 0] ** 2 - pts[:50, 1] ** 2))
    for L, lo, hi in ((2, 0, None), (2, 0.5, 3.0), (3, -1, 6)):
        fast = orthoglide_ikp_count(pts, L=L, lo=lo, hi=hi)
        exact, mask = orthoglide_ikp_count(pts, L=L, lo=lo, hi=hi, rel_margin=np.inf,
                                           return_exact_mask=True)
        assert mask.all()
        assert np.array_equal(fast, exact)


def test_orthoglide_count_exact_boundaries():
    # L = 5, point (3, 4, 0): rho1 = 3 +- 3 = {6, 0}, rho2 = 4 +- 4 = {8, 0}, rho3 = 0 (double)
    p = np.array([[3.0, 4.0, 0.0]])
    assert orthoglide_ikp_count(p, L=5, lo=0, hi=10)[0] == 2 * 2 * 1
    assert orthoglide_ikp_count(p, L=5, lo=1e-300, hi=10)[0] == 0      # rho3 = 0 excluded
    assert orthoglide_ikp_count(p, L=5, lo=0, hi=8)[0] == 4             # rho2 = 8 = hi kept
    assert orthoglide_ikp_count(p, L=5, lo=0, hi=math.nextafter(8, 0))[0] == 2
    # x one ulp below 3: rho1- = x - sqrt(25 - 16) < 0 is excluded, exactly
    q = np.array([[math.nextafter(3.0, 0), 4.0, 0.0], [math.nextafter(3.0, 4), 4.0, 0.0]])
    c, mask = orthoglide_ikp_count(q, L=5, lo=0, hi=10, return_exact_mask=True)
    assert mask.all()
    # x < 3: rho1 = x +- 3 (one < 0), rho2 = 4 +- sqrt(S2), S2 > 16 (one < 0), leg 3:
    # S3 = 9 - x^2 > 0, rho3 = +-sqrt(S3) (one < 0) -> 1;  x > 3: S3 < 0 -> 0
    assert list(c) == [1, 0]
    # origin, L = 2: rho_i = +-2, one in [0, 4] per leg; hi = 2 closed
    o = np.zeros((1, 3))
    assert orthoglide_ikp_count(o)[0] == 1
    assert orthoglide_ikp_count(o, hi=2)[0] == 1
    assert orthoglide_ikp_count(o, hi=1.999)[0] == 0
    assert orthoglide_ikp_count(o, lo=-2)[0] == 8


def test_orthoglide_ikp_residual_and_branches():
    p = (0.3, -0.4, 0.5)
    for br in ORTHOGLIDE_BRANCHES:
        rho = orthoglide_ikp(p, 2, br)
        with mpmath.workdps(50):
            x, y, z = (mpmath.mpf(c) for c in p)
            res = [(x - rho[0]) ** 2 + y**2 + z**2 - 4, x**2 + (y - rho[1]) ** 2 + z**2 - 4,
                   x**2 + y**2 + (z - rho[2]) ** 2 - 4]
            assert max(abs(r) for r in res) < mpmath.mpf(10) ** -45
            for b, r, a in zip(br, rho, (x, y, z)):
                assert (r - a) * b > 0
    with pytest.raises(ValueError):
        orthoglide_ikp((0, 2.5, 0), 2, (1, 1, 1))


# ----------------------------------------------------------------------------------------
# 2. 3-RPR DKP
# ----------------------------------------------------------------------------------------

def test_rpr3_polynomial_degree_six():
    P0, P1, f2, q = rpr3_polynomial(14.98, 16.0, 17.0)
    assert max(P0.degree(), P1.degree()) == 6
    assert q["f2"] > 0


def test_rpr3_round_trip_parity_and_degree_zero():
    rng = np.random.default_rng(2)
    seen = set()
    for _ in range(60):
        x, y = rng.uniform(-15, 25, 2)
        a = rng.uniform(-math.pi, math.pi)
        rho = [float(r) for r in rpr3_ikp(x, y, a)]
        sols = rpr3_dkp(*rho)
        n = len(sols)
        seen.add(n)
        assert n % 2 == 0 and 2 <= n <= 6
        best = min(abs(s[0] - x) + abs(s[1] - y) + abs(math.remainder(s[2] - a, 2 * math.pi))
                   for s in sols)
        assert best < 1e-9
        assert all(-math.pi < s[2] <= math.pi for s in sols)
        # the map (x, y, alpha) -> rho^2 is proper with empty fibres, so its degree is 0:
        # as many solutions with det A > 0 as with det A < 0 at every regular value
        signs = [s[3] for s in sols]
        assert 0 not in signs and sum(signs) == 0
    assert {2, 4} <= seen


def test_rpr3_alpha_pi_and_rational_platform():
    # right-angle 3-4-5 platform (f rational), base A2 = (2, 0), A3 = (0, 5):
    # pose (3, 4, pi) gives B2 = (-1, 4), B3 = (3, 1) and rho = (5, 5, 5) exactly.
    design = dict(a2x=2, a3x=0, a3y=5, d1=4, d2=5, d3=3)
    sols = rpr3_dkp(5, 5, 5, design)
    assert len(sols) % 2 == 0
    assert any(abs(s[0] - 3) < 1e-12 and abs(s[1] - 4) < 1e-12 and s[2] == math.pi for s in sols)
    rng = np.random.default_rng(3)
    for _ in range(10):
        x, y, a = rng.uniform(-4, 8), rng.uniform(-4, 8), rng.uniform(-3, 3)
        rho = [float(r) for r in rpr3_ikp(x, y, a, design)]
        sols = rpr3_dkp(*rho, design)
        assert min(abs(s[0] - x) + abs(s[1] - y) + abs(s[2] - a) for s in sols) < 1e-9


def _count_by_alpha_scan(rho, n=200000):
    """Independent count: with alpha fixed, (x, y) from the two linear equations, then the
    sign changes in alpha of G = Nx^2 + Ny^2 - rho1^2 D^2 (plain numpy trig)."""
    d = RPR3_DEFAULT
    cb = (d["d1"] ** 2 + d["d3"] ** 2 - d["d2"] ** 2) / (2 * d["d1"] * d["d3"])
    beta = math.acos(cb)
    a = np.linspace(-math.pi, math.pi, n + 1)
    c, s = np.cos(a), np.sin(a)
    u, v = d["d3"] * np.cos(a + beta), d["d3"] * np.sin(a + beta)
    r1, r2, r3 = rho
    m11, m12 = 2 * (d["d1"] * c - d["a2x"]), 2 * d["d1"] * s
    m21, m22 = 2 * (u - d["a3x"]), 2 * (v - d["a3y"])
    k2 = (d["d1"] * c - d["a2x"]) ** 2 + (d["d1"] * s) ** 2 - r2**2 + r1**2
    k3 = (u - d["a3x"]) ** 2 + (v - d["a3y"]) ** 2 - r3**2 + r1**2
    D = m11 * m22 - m12 * m21
    Nx = -k2 * m22 + m12 * k3
    Ny = -m11 * k3 + k2 * m21
    G = Nx**2 + Ny**2 - r1**2 * D**2
    return int(np.sum(np.sign(G[1:]) != np.sign(G[:-1])))


@pytest.mark.parametrize("count", [0, 2, 4, 6])
def test_rpr3_slice_examples(count):
    for rho in RPR3_SLICE_EXAMPLES[count]:
        assert rho[0] == 14.98
        sols = rpr3_dkp(*rho)
        assert len(sols) == count == rpr3_dkp_count(*rho)
        assert _count_by_alpha_scan(rho) == count
        for x, y, a, _ in sols:        # each solution maps back onto rho
            back = rpr3_ikp(x, y, a)
            assert max(abs(float(b) - r) for b, r in zip(back, rho)) < 1e-9


def test_rpr3_slice_coarse_grid():
    res = rpr3_slice_search(14.98, n=13)              # step 8/3 on [0, 32]
    assert set(res) == {0, 2, 4, 6}
    rng = np.random.default_rng(4)
    for k, pts in res.items():
        for i in rng.choice(len(pts), size=min(3, len(pts)), replace=False):
            assert _count_by_alpha_scan(pts[i]) == k


# ----------------------------------------------------------------------------------------
# 3. mp_eval
# ----------------------------------------------------------------------------------------

def test_mp_eval_exact_inputs_and_precision():
    x, y = sympy.symbols("x y")
    v = mp_eval(3 * x - 1, (x,), (1 / 3,))
    exact = 3 * Fraction(1 / 3) - 1                   # floats are taken exactly
    assert v != 0 and abs(v - mpmath.mpf(exact.numerator) / exact.denominator) < 1e-60
    assert abs(mp_eval(x - sympy.Rational(1, 3), (x,), (Fraction(1, 3),))) < 1e-49
    assert abs(mp_eval(sympy.sin(x) ** 2 + sympy.cos(x) ** 2 - 1, (x,), (0.7,))) < 1e-48
    with mpmath.workdps(60):
        ref = mpmath.sqrt(2) * mpmath.pi
    assert abs(mp_eval(sympy.sqrt(2) * sympy.pi * y, (x, y), (0.0, 1.0), dps=40) - ref) < 1e-38


# ----------------------------------------------------------------------------------------
# 4. Orthoglide trajectories of seed 001
# ----------------------------------------------------------------------------------------

def _trunc2(v):
    """The seed's tables truncate to 2 decimals (toward zero)."""
    return math.trunc(float(v) * 100) / 100


def test_T1_singular_times_and_seed_table():
    roots = orthoglide_traj_singular_times("T1", (1, 1, 1), -math.pi, math.pi)
    assert len(roots) == 2
    assert abs(roots[0] - mpmath.mpf("0.977816937152504")) < 1e-12
    assert abs(roots[1] - mpmath.mpf("1.51191309257449")) < 1e-12
    assert [_trunc2(r) for r in roots] == [0.97, 1.51]                 # seed: t = [0.97, 1.51]
    for r in roots:
        assert abs(orthoglide_traj_detA("T1", r)) < 1e-15
        d0 = orthoglide_traj_detA("T1", r - mpmath.mpf(1e-9))
        d1 = orthoglide_traj_detA("T1", r + mpmath.mpf(1e-9))
        assert d0 * d1 < 0
    seed = {"S3": (0.65, 0.80, 1.00, 2.18, 2.40, 2.71), "S4": (1.13, 0.35, 1.00, 2.83, 1.66, 2.60)}
    for name, r in zip(("S3", "S4"), roots):
        vals = orthoglide_traj_point("T1", r) + orthoglide_traj_rho("T1", r, (1, 1, 1))
        assert tuple(_trunc2(v) for v in vals) == seed[name]
        # rho on the working mode agrees with the generic IKP oracle
        ik = orthoglide_ikp(orthoglide_traj_point("T1", r), 2, (1, 1, 1))
        assert max(abs(a - b) for a, b in zip(ik, vals[3:])) < 1e-40
        assert all(0 < v <= 4 for v in vals[3:])


@pytest.mark.parametrize("traj", ["T2", "T3"])
def test_T2_T3_singularity_free(traj):
    t0, t1 = TRAJECTORIES[traj][1]
    assert orthoglide_traj_singular_times(traj, (1, 1, 1), t0, t1) == []
    m, _ = orthoglide_traj_min_abs_detA(traj, (1, 1, 1), t0, t1)
    assert m > 1                                  # T2: ~15.49 at t ~ 1.2656; T3: ~2.637 at t ~ 19.66
    # joints stay inside the limits (0, 4] along the path
    for t in np.linspace(t0, t1, 41):
        assert all(0 < r <= 4 for r in orthoglide_traj_rho(traj, float(t), (1, 1, 1), dps=20))


def test_T1_projected_singularity_spurious_roots():
    allr = orthoglide_traj_all_branch_roots("T1", -math.pi, math.pi)
    ts = [r for r, _ in allr]
    assert [_trunc2(t) for t in ts] == [-1.51, -0.97, 0.97, 1.51]   # seed: roots of mu1
    assert [b for _, b in allr] == [(-1, 1, 1), (-1, 1, 1), (1, 1, 1), (1, 1, 1)]
    real = orthoglide_traj_singular_times("T1", (1, 1, 1), -math.pi, math.pi)
    # x -> -x symmetry of T1 maps rho1 -> -rho1: the negative roots mirror the real ones
    assert abs(ts[0] + real[1]) < 1e-12 and abs(ts[1] + real[0]) < 1e-12
    for t, br in allr[:2]:
        rho = orthoglide_traj_rho("T1", t, br)
        assert rho[0] < 0                         # rho1 = x - sqrt(...) ~ -2.83, -2.19:
        assert not (0 <= rho[0] <= 4)             # outside the joint limits -> spurious
        # on the working mode (+,+,+) these times are regular
        assert abs(orthoglide_traj_detA("T1", t, (1, 1, 1))) > 1
    # seed's S1, S2 rows list the (+,+,+) joint values at the spurious times
    for t, row in zip(ts[:2], ((-1.13, 0.35, 1.00, 0.55, 1.66, 2.60),
                               (-0.65, 0.80, 1.00, 0.88, 2.40, 2.71))):
        vals = orthoglide_traj_point("T1", t) + orthoglide_traj_rho("T1", t, (1, 1, 1))
        assert tuple(_trunc2(v) for v in vals) == row
    for traj in ("T2", "T3"):
        assert orthoglide_traj_all_branch_roots(traj) == []


def test_xi_vanishes_exactly_at_the_branch_roots():
    xi, (x, y, z) = orthoglide_xi(2)
    assert sympy.Poly(xi, x, y, z).total_degree() == 24
    fn, _ = TRAJECTORIES["T1"]
    allr = orthoglide_traj_all_branch_roots("T1", -math.pi, math.pi)
    for r, _ in allr:
        # |xi| ~ 1e8 elsewhere on the path
        assert abs(mp_eval(xi, (x, y, z), orthoglide_traj_point("T1", r))) < 1e-6
    # xi(T1(t)) changes sign exactly at those 4 times, nowhere else on the grid
    g = np.linspace(-math.pi, math.pi, 20001)
    vals = sympy.lambdify((x, y, z), xi, "numpy")(*fn(g, np))
    assert int(np.sum(np.sign(vals[1:]) != np.sign(vals[:-1]))) == len(allr) == 4
    # xi is the product of det A over the 8 branches (up to a constant factor)
    p = (0.31, -0.27, 0.45)
    prod = mpmath.mpf(1)
    with mpmath.workdps(50):
        X = tuple(mpmath.mpf(c) for c in p)
        for br in ORTHOGLIDE_BRANCHES:
            rho = orthoglide_ikp(p, 2, br)
            prod *= 8 * (-rho[0] * rho[1] * rho[2] + rho[0] * rho[1] * X[2]
                         + rho[0] * rho[2] * X[1] + rho[1] * rho[2] * X[0])
    ratio = mp_eval(xi, (x, y, z), p) / prod
    assert abs(ratio - mpmath.nint(ratio)) < 1e-30 and mpmath.nint(ratio) != 0
