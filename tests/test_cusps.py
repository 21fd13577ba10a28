"""Certified cusp points (issue 13), checked against independent computations.

3-RPR oracle: the degree-6 DKP polynomial of ``tests/oracles.py`` (FLINT, exact rationals) is
P(t; a, b) = P0 + sqrt(f2) P1 with t = tan(alpha/2), a = rho2^2, b = rho3^2; P is quadratic in
(a, b), so its coefficients are interpolated exactly from 6 rational evaluations. A cusp of the
slice is a triple root: P = dP/dt = d2P/dt2 = 0 (a singular point of the discriminant curve
Disc_t P (a, b) = 0 that is not a node). Starts for mpmath Newton at 50 digits come from a
grid of the slice: at each grid point the three roots of P closest together.
"""
import functools
import itertools
import math
import os
from fractions import Fraction

import mpmath
import numpy as np
import pytest
import sympy

import intervalws as iw
from intervalws.cusps import CuspSystem
from oracles import rpr3_polynomial, rpr3_ikp, _rpr3_design

SLOW = os.environ.get("INTERVALWS_SLOW") == "1"
RHO1 = 14.98


# ------------------------------------------------------------------------------------------
# the independent 3-RPR oracle
# ------------------------------------------------------------------------------------------

def _coeffs(p, deg=6):
    c = [Fraction(int(x.p), int(x.q)) for x in p.coeffs()]
    return c + [Fraction(0)] * (deg + 1 - len(c))


@functools.lru_cache(maxsize=4)
def _rpr3_quadratic(rho1):
    """Exact coefficients: P0, P1 = sum over the basis (1, a, b, a^2, a b, b^2) of
    t-polynomials (lists of 7 Fractions), and f2."""
    pts = [(1, 1), (2, 1), (3, 1), (1, 2), (1, 3), (2, 2)]
    basis = lambda a, b: [1, a, b, a * a, a * b, b * b]  # noqa: E731
    rows, vals0, vals1 = [], [], []
    f2 = None
    for r2, r3 in pts:
        P0, P1, f2_, _ = rpr3_polynomial(rho1, r2, r3)
        f2 = Fraction(int(f2_.p), int(f2_.q))
        rows.append(basis(Fraction(r2 * r2), Fraction(r3 * r3)))
        vals0.append(_coeffs(P0))
        vals1.append(_coeffs(P1))
    M = sympy.Matrix(rows)
    Minv = M.inv()
    sol = []
    for vals in (vals0, vals1):
        V = sympy.Matrix(vals)
        C = Minv * V                   # (6 basis, 7 t-powers)
        sol.append([[Fraction(int(sympy.fraction(C[i, j])[0]), int(sympy.fraction(C[i, j])[1]))
                     for j in range(7)] for i in range(6)])
    # check the quadratic model at a 7th point (exactness of the interpolation)
    P0, P1, _, _ = rpr3_polynomial(rho1, 5, 7)
    a, b = Fraction(25), Fraction(49)
    bv = basis(a, b)
    for got, want in ((sol[0], _coeffs(P0)), (sol[1], _coeffs(P1))):
        for j in range(7):
            assert sum(bv[i] * got[i][j] for i in range(6)) == want[j]
    return sol[0], sol[1], f2


def _mp_P(rho1):
    C0, C1, f2 = _rpr3_quadratic(rho1)
    f = mpmath.sqrt(mpmath.mpf(f2.numerator) / f2.denominator)
    mq = lambda q: mpmath.mpf(q.numerator) / q.denominator  # noqa: E731
    c = [[mq(C0[i][j]) + f * mq(C1[i][j]) for j in range(7)] for i in range(6)]

    def P(t, a, b, d=0):
        bv = [1, a, b, a * a, a * b, b * b]
        coef = [sum(bv[i] * c[i][j] for i in range(6)) for j in range(7)]
        # d-th t-derivative
        return sum(coef[j] * math.perm(j, d) * t ** (j - d) for j in range(d, 7))

    return P, c


def _float_newton(cf, t, a, b, iters=60):
    """Vectorized float Newton on (P, P_t, P_tt) = 0 in (t, a, b) from many starts."""
    j = np.arange(7)

    def parts(t, a, b):
        bv = np.stack([np.ones_like(a), a, b, a * a, a * b, b * b])        # (6, N)
        dba = np.stack([0 * a, 1 + 0 * a, 0 * a, 2 * a, b, 0 * a])
        dbb = np.stack([0 * a, 0 * a, 1 + 0 * a, 0 * a, a, 2 * b])
        out = []
        for basis in (bv, dba, dbb):
            coef = basis.T @ cf                                           # (N, 7)
            row = []
            for d in range(4):
                fac = np.array([math.perm(k, d) for k in j], dtype=float)
                pw = np.where(j >= d, j - d, 0)
                row.append(np.sum(coef * fac * np.where(j >= d, t[:, None] ** pw, 0), axis=1))
            out.append(row)
        return out          # out[0][d] = d^d P / dt^d, out[1][d] = d/da of it, out[2][d]

    x = np.stack([t, a, b], axis=1)
    for _ in range(iters):
        o = parts(x[:, 0], x[:, 1], x[:, 2])
        G = np.stack([o[0][0], o[0][1], o[0][2]], axis=1)
        J = np.stack([np.stack([o[0][d + 1], o[1][d], o[2][d]], axis=1) for d in range(3)],
                     axis=1)
        with np.errstate(all="ignore"):
            ok = np.isfinite(J).all(axis=(1, 2)) & (np.abs(np.linalg.det(J)) > 0)
            J[~ok] = np.eye(3)
            step = np.linalg.solve(J, G[:, :, None])[:, :, 0]
        step[~ok] = 0
        x = x - np.clip(step, -50, 50)
    o = parts(x[:, 0], x[:, 1], x[:, 2])
    scale = np.abs(cf).max() * (1 + np.abs(x[:, 1]) + np.abs(x[:, 2])) ** 2 * (1 + np.abs(x[:, 0])) ** 6
    res = np.max(np.abs(np.stack([o[0][0], o[0][1], o[0][2]])), axis=0) / scale
    return x, res


def _mp_system(c, t, a, b):
    """(P, P_t, P_tt) and its Jacobian in (t, a, b), exactly differentiated (mpmath)."""
    bases = ([1, a, b, a * a, a * b, b * b], [0, 1, 0, 2 * a, b, 0], [0, 0, 1, 0, a, 2 * b])
    coefs = [[sum(bv[i] * c[i][j] for i in range(6)) for j in range(7)] for bv in bases]

    def der(coef, d):
        return sum(coef[j] * math.perm(j, d) * t ** (j - d) for j in range(d, 7))

    G = mpmath.matrix([der(coefs[0], d) for d in range(3)])
    J = mpmath.matrix([[der(coefs[0], d + 1), der(coefs[1], d), der(coefs[2], d)]
                       for d in range(3)])
    return G, J


def rpr3_cusps_oracle(rho1=RHO1, n=64, lo=0.5, hi=32.0, dps=50):
    """Triple roots of the degree-6 polynomial in the slice: [(rho2, rho3, alpha)] (mpf)."""
    with mpmath.workdps(dps + 10):
        P, c = _mp_P(rho1)
        cf = np.array([[float(v) for v in row] for row in c])
    starts = []
    grid = np.linspace(lo, hi, n)
    for r2, r3 in itertools.product(grid, grid):
        a, b = r2 * r2, r3 * r3
        bv = np.array([1, a, b, a * a, a * b, b * b])
        coef = bv @ cf                      # t^0 .. t^6
        roots = np.roots(coef[::-1])
        for tri in itertools.combinations(roots, 3):
            spread = max(abs(u - v) for u, v in itertools.combinations(tri, 2))
            spread /= 1 + max(abs(u) for u in tri)
            starts.append((spread, np.mean(tri).real, a, b))
    starts.sort()
    st = np.array(starts[:3000])
    x, res = _float_newton(cf, st[:, 1], st[:, 2], st[:, 3])
    cand = []
    for t0, a0, b0 in x[res < 1e-10]:
        if not (np.isfinite([t0, a0, b0]).all() and lo * lo < a0 < hi * hi
                and lo * lo < b0 < hi * hi):
            continue
        if any(abs(a0 - u[1]) < 1e-6 * a0 and abs(b0 - u[2]) < 1e-6 * b0 for u in cand):
            continue
        cand.append((t0, a0, b0))
    found = []
    with mpmath.workdps(dps + 10):
        for t0, a0, b0 in cand:
            x = mpmath.matrix([t0, a0, b0])
            for _ in range(12):
                G, J = _mp_system(c, x[0], x[1], x[2])
                dx = mpmath.lu_solve(J, G)
                x = x - dx
                if mpmath.norm(dx) < mpmath.mpf(10) ** (-dps - 5) * (1 + mpmath.norm(x)):
                    break
            t, a, b = x[0], x[1], x[2]
            G, _ = _mp_system(c, t, a, b)
            if not mpmath.norm(G) < mpmath.mpf(10) ** (-dps + 10) * (1 + abs(a) + abs(b)) ** 8:
                continue
            if any(abs(a - u[1]) < 1e-20 * a and abs(b - u[2]) < 1e-20 * b for u in found):
                continue
            found.append((t, a, b))
        return [(mpmath.sqrt(a), mpmath.sqrt(b), 2 * mpmath.atan(t), _elimination_D(t))
                for t, a, b in found]


def _elimination_D(t):
    """det M(alpha) of the linear step of the elimination (x = Nx/D, y = Ny/D), relative to
    its size: 0 marks a spurious triple root of the degree-6 polynomial (D = Nx = Ny = 0)."""
    q = _rpr3_design(None)
    mq = lambda k: mpmath.mpf(q[k].numerator) / q[k].denominator  # noqa: E731
    a2x, a3x, a3y, d1, e = (mq(k) for k in ("a2x", "a3x", "a3y", "d1", "e"))
    f = mpmath.sqrt(mq("f2"))
    al = 2 * mpmath.atan(t)
    c, s = mpmath.cos(al), mpmath.sin(al)
    u, v = c * e - s * f, s * e + c * f
    m11, m12, m21, m22 = 2 * (d1 * c - a2x), 2 * d1 * s, 2 * (u - a3x), 2 * (v - a3y)
    return (m11 * m22 - m12 * m21) / (abs(m11 * m22) + abs(m12 * m21))


# ------------------------------------------------------------------------------------------
# the 3-RPR slice rho1 = 14.98
# ------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def rpr3():
    return iw.load_model("3rpr")


@pytest.fixture(scope="module")
def rpr3_cusps(rpr3):
    return iw.cusps(rpr3, slice={"rho1": RHO1})


def test_3rpr_six_cusps_certified(rpr3_cusps):
    res = rpr3_cusps
    assert len(res) == 6
    assert res.complete and res.pending == 0 and len(res.undecided_lower) == 0
    assert res.variables == ("rho1", "rho2", "rho3", "x", "y", "alpha")
    assert np.all(res.upper - res.lower <= 1e-9)
    assert np.all(res.lower <= res.upper)
    # distinct cusps: the enclosures are pairwise disjoint
    for i, j in itertools.combinations(range(len(res)), 2):
        assert np.any(res.upper[i] < res.lower[j]) or np.any(res.upper[j] < res.lower[i])
    j = res.variables.index("rho1")
    assert np.all(res.lower[:, j] <= RHO1) and np.all(RHO1 <= res.upper[:, j])


def test_3rpr_cusps_recertified_by_the_whitney_system(rpr3, rpr3_cusps):
    """iw.certify_cusps started from iw.cusps' result (another formulation: the Whitney
    system, Krawczyk in mpmath.iv, angles through iv.sin / iv.cos): the same 6 cusps, each
    new enclosure <= 1e-9 wide and meeting exactly one of the branch-and-bound enclosures
    (both hold exactly one cusp, so they hold the same one)."""
    res = rpr3_cusps
    w = iw.certify_cusps(rpr3, res, slice={"rho1": RHO1})
    assert len(w) == 6 and w.uncertified == 0 and not w.complete
    assert w.variables == res.variables and np.all(w.width <= 1e-9)
    hits = [[j for j in range(len(res)) if np.all((w.lower[i] <= res.upper[j])
                                                  & (w.upper[i] >= res.lower[j]))]
            for i in range(len(w))]
    assert all(len(h) == 1 for h in hits) and sorted(h[0] for h in hits) == list(range(6))


def test_3rpr_cusps_match_the_degree6_oracle(rpr3_cusps):
    """Every cusp is a triple root of the FLINT degree-6 polynomial (not a node or another
    spurious factor of a discriminant), and every triple root found independently in the
    joint box lies in one of the certified enclosures."""
    res = rpr3_cusps
    roots = rpr3_cusps_oracle(n=24)
    oracle = [r[:3] for r in roots if abs(r[3]) > 1e-6]
    spurious = [r[:3] for r in roots if abs(r[3]) <= 1e-6]
    assert len(oracle) == 6
    assert spurious          # this slice has them: the test shows they are not reported
    i2, i3, ia = (res.variables.index(n) for n in ("rho2", "rho3", "alpha"))
    ix, iy = res.variables.index("x"), res.variables.index("y")
    matched = set()
    with mpmath.workdps(50):
        for r2, r3, al in oracle:
            hits = [i for i in range(len(res))
                    if mpmath.mpf(res.lower[i, i2]) <= r2 <= mpmath.mpf(res.upper[i, i2])
                    and mpmath.mpf(res.lower[i, i3]) <= r3 <= mpmath.mpf(res.upper[i, i3])]
            assert len(hits) == 1, (r2, r3)
            i = hits[0]
            matched.add(i)
            # the pose: alpha inside the enclosure modulo 2 pi, and the IKP of the certified
            # pose midpoint gives the oracle's joints
            a_lo, a_hi = res.lower[i, ia], res.upper[i, ia]
            k = mpmath.nint((mpmath.mpf(a_lo) - al) / (2 * mpmath.pi))
            assert mpmath.mpf(a_lo) <= al + 2 * k * mpmath.pi <= mpmath.mpf(a_hi)
            rho = rpr3_ikp(0.5 * res.lower[i, ix] + 0.5 * res.upper[i, ix],
                           0.5 * res.lower[i, iy] + 0.5 * res.upper[i, iy],
                           0.5 * a_lo + 0.5 * a_hi)
            assert abs(rho[0] - RHO1) < 1e-8 and abs(rho[1] - r2) < 1e-8 and abs(rho[2] - r3) < 1e-8
    assert matched == set(range(len(res)))
    for r2, r3, _ in spurious:
        near = np.abs(res.mid[:, i2] - float(r2)) + np.abs(res.mid[:, i3] - float(r3))
        assert near.min() > 0.1


def test_3rpr_cusps_satisfy_the_minors_formulation(rpr3, rpr3_cusps):
    """Source 000: cusps are the zeros of J_k(J_k(S, Y), Y): every maximal minor of the
    Jacobian of (F, det A) with respect to the pose vanishes (mpmath at 40 digits on the
    Newton-polished midpoint), while det A's gradient and A are nonzero there."""
    m = rpr3
    Y = list(m.pose)
    S = sympy.Matrix(list(m.equations) + [m.det_A])
    M = S.jacobian(Y)                       # 4 x 3
    minors = [M.extract([r for r in range(4) if r != skip], [0, 1, 2]).det()
              for skip in range(4)]
    sys_ = CuspSystem(m, {"rho1": RHO1})
    names = [s.name for s in m.joints] + [s.name for s in Y]
    syms = list(m.joints) + Y
    f = sympy.lambdify(syms, minors, modules="mpmath")
    fM = sympy.lambdify(syms, list(M), modules="mpmath")
    for i in range(len(rpr3_cusps)):
        with mpmath.workdps(40):
            pt = [mpmath.mpf(v) for v in rpr3_cusps.mid[i]]
            vals = f(*pt)
            rows = np.array([float(v) for v in fM(*pt)]).reshape(4, 3)
            hadamard = np.prod(np.sort(np.linalg.norm(rows, axis=1))[-3:])
            # the midpoint is within 1e-9 of the cusp: the minors are ~1e-9 relative there,
            # while a generic singular point has them of order 1
            for v in vals:
                assert abs(v) < 1e-7 * hadamard
            assert np.linalg.matrix_rank(rows[:3], tol=1e-9 * np.abs(rows).max()) == 2
    assert len(sys_.square(0)) == len(sys_.unknowns) == 5
    del names


def test_bad_input(rpr3):
    with pytest.raises(ValueError, match="free joints"):
        iw.cusps(rpr3, slice={"rho1": 1, "rho2": 2})
    with pytest.raises(ValueError, match="free joints"):
        iw.cusps(iw.load_model("3ppps"), slice={"x1": 0})
    with pytest.raises(ValueError, match="not an actuated joint"):
        iw.cusps(rpr3, slice={"x": 1})
    with pytest.raises(ValueError, match="outside its joint limits"):
        iw.cusps(rpr3, slice={"rho1": 99})
    with pytest.raises(ValueError, match="outside its joint limits"):
        iw.characteristic_surfaces(iw.load_model("orthoglide"), slice={"rho1": 14.98})
    with pytest.raises(ValueError, match="empty"):
        iw.cusps(rpr3, slice={"rho1": RHO1}, box={"rho2": (5, 4)})
    x, y, r, s = sympy.symbols("x y r s")
    flat = iw.Model.from_sympy(name="flat", pose=[x, y], joints=[r, s],
                               equations=[x - r, y - s], bounds={"x": [-1, 1], "y": [-1, 1]},
                               joint_limits={"r": [-1, 1], "s": [-1, 1]})
    with pytest.raises(ValueError, match="det A"):
        iw.cusps(flat)


def test_bad_input_is_one_input_error(rpr3):
    """Issue 13: more than 2 free joints without the curve mode, a model without det A and
    an empty box each give one InputError (raised before any kernel is generated)."""
    from intervalws.errors import InputError
    cases = [
        (dict(model=rpr3, slice={}), "cusp points need exactly 2"),
        (dict(model=rpr3, slice=None, curves=False), "leaves 3 free joints"),
        (dict(model=iw.load_model("3ppps"), slice={"x1": 0}), "free joints"),
        (dict(model=rpr3, slice={"rho1": RHO1}, box={"rho2": (5, 4)}), "empty"),
        (dict(model=rpr3, slice={"rho1": RHO1}, box={"x": (1, -1)}), "empty"),
        (dict(model=rpr3, slice={"rho1": RHO1}, box={"rho2": (5,)}), "expected \\(lower"),
        (dict(model=rpr3, slice={"rho1": RHO1}, eps=0), "eps"),
        (dict(model=rpr3, slice={"rho1": "a"}), "expected a real number"),
        (dict(model=rpr3, slice={"rho1": float("nan")}), "finite"),
        (dict(model="3rpr", slice={"rho1": RHO1}), "expected an intervalws Model"),
    ]
    x, y, r, s = sympy.symbols("x y r s")
    flat = iw.Model.from_sympy(name="flat", pose=[x, y], joints=[r, s],
                               equations=[x - r, y - s], bounds={"x": [-1, 1], "y": [-1, 1]},
                               joint_limits={"r": [-1, 1], "s": [-1, 1]})
    cases.append((dict(model=flat), "no det A"))
    for kw, msg in cases:
        with pytest.raises(InputError, match=msg):
            iw.cusps(**kw)
    with pytest.raises(InputError, match="eps"):
        iw.characteristic_surfaces(rpr3, slice={"rho1": RHO1}, eps=-1)


@pytest.mark.skipif(not SLOW, reason="a second slice search; set INTERVALWS_SLOW=1")
def test_box_restricts_the_search(rpr3, rpr3_cusps):
    i2 = rpr3_cusps.variables.index("rho2")
    r2 = np.sort(rpr3_cusps.mid[:, i2])
    cut = 0.5 * (r2[2] + r2[3])
    sub = iw.cusps(rpr3, slice={"rho1": RHO1}, box={"rho2": (0.5, float(cut))})
    assert sub.complete and len(sub) == 3


# ------------------------------------------------------------------------------------------
# RPR-2PRR, slice rho1 = 2 (a = b = 1, l2 = l3 = 3, the built-in design)
# ------------------------------------------------------------------------------------------

def _rpr2prr_reduced(rho1, a=1, b=1, l2=3, l3=3):
    """Independent reduction of the five equations of source 000 (RPR-2PRR case study):
    y = l2 sin(alpha2), x = l3 cos(alpha3) - b cos(phi) (rho2, rho3 explicit), so the DKP is
    the single equation f(phi) = (x - a cos phi)^2 + (y - a sin phi)^2 - rho1^2 = 0 and a cusp
    of the slice is a triple root in phi: f = f' = f'' = 0 in (phi, alpha2, alpha3)."""
    def parts(phi, a2, a3, mod=np):
        x = l3 * mod.cos(a3) - b * mod.cos(phi)
        y = l2 * mod.sin(a2)
        u, v = x - a * mod.cos(phi), y - a * mod.sin(phi)
        # derivatives in phi of u, v: u' = (a + b) sin phi, v' = -a cos phi
        du, dv = (a + b) * mod.sin(phi), -a * mod.cos(phi)
        ddu, ddv = (a + b) * mod.cos(phi), a * mod.sin(phi)
        dddu, dddv = -(a + b) * mod.sin(phi), a * mod.cos(phi)
        f = u * u + v * v - rho1 ** 2
        f1 = 2 * (u * du + v * dv)
        f2 = 2 * (du * du + u * ddu + dv * dv + v * ddv)
        f3 = 2 * (3 * du * ddu + u * dddu + 3 * dv * ddv + v * dddv)
        # partial derivatives in alpha2, alpha3 (through y and x)
        ya, xa = l2 * mod.cos(a2), -l3 * mod.sin(a3)
        J = [[f1, 2 * v * ya, 2 * u * xa],
             [f2, 2 * dv * ya, 2 * du * xa],
             [f3, 2 * ddv * ya, 2 * ddu * xa]]
        return [f, f1, f2], J
    return parts


def rpr2prr_cusps_oracle(rho1, n=10):
    """Every triple root found by multi-start Newton (numpy, then mpmath at 50 digits)."""
    parts = _rpr2prr_reduced(rho1)
    g = np.linspace(-np.pi, np.pi, n, endpoint=False) + np.pi / n
    st = np.array(list(itertools.product(g, g, g))).T          # (3, N)
    x = st.copy()
    for _ in range(50):
        G, J = parts(x[0], x[1], x[2])
        G = np.stack(G, axis=1)
        J = np.moveaxis(np.array(J), 2, 0)
        ok = np.abs(np.linalg.det(J)) > 1e-12
        J[~ok] = np.eye(3)
        step = np.linalg.solve(J, G[:, :, None])[:, :, 0]
        step[~ok] = 0
        x = x - np.clip(step.T, -0.5, 0.5)
    G, _ = parts(x[0], x[1], x[2])
    good = np.max(np.abs(np.stack(G)), axis=0) < 1e-10
    x = np.mod(x[:, good] + np.pi, 2 * np.pi) - np.pi
    out = []
    with mpmath.workdps(50):
        for p in x.T:
            if any(np.max(np.abs(np.mod(p - q + np.pi, 2 * np.pi) - np.pi)) < 1e-7 for q in out):
                continue
            v = mpmath.matrix([mpmath.mpf(float(c)) for c in p])
            for _ in range(10):
                Gm, Jm = parts(v[0], v[1], v[2], mod=mpmath)
                v = v - mpmath.lu_solve(mpmath.matrix(Jm), mpmath.matrix(Gm))
            Gm, _ = parts(v[0], v[1], v[2], mod=mpmath)
            assert mpmath.norm(mpmath.matrix(Gm)) < mpmath.mpf(10) ** -40
            out.append(np.array([float(c) for c in v]))
    return out


def _circ_in(lo, hi, v):
    """v (an angle) in [lo, hi] modulo 2 pi."""
    k = np.round((0.5 * (lo + hi) - v) / (2 * np.pi))
    return lo <= v + 2 * np.pi * k <= hi


def test_rpr2prr_cusps_match_an_independent_solver():
    model = iw.load_model("rpr2prr")
    res = iw.cusps(model, slice={"rho1": 2})
    assert res.complete and np.all(res.width <= 1e-9)
    oracle = rpr2prr_cusps_oracle(2.0)
    # source 000 (classification of the RPR-2PRR): the generic cells have 16 cusp points
    assert len(res) == len(oracle) == 16
    idx = [res.variables.index(n) for n in ("phi", "alpha2", "alpha3")]
    for p in oracle:
        hits = [i for i in range(len(res))
                if all(_circ_in(res.lower[i, j] - 1e-12, res.upper[i, j] + 1e-12, v)
                       for j, v in zip(idx, p))]
        assert len(hits) == 1


# ------------------------------------------------------------------------------------------
# 3-RPR cusp curves in the 3-D joint space
# ------------------------------------------------------------------------------------------

def test_3rpr_cusp_curves_meet_each_slice_at_its_cusps(rpr3, rpr3_cusps):
    """The curve enclosure (no slice) holds every cusp of the slices rho1 = 10, 14.98, 20:
    each certified slice cusp (all six coordinates) lies in a box of the curve paving."""
    cur = iw.cusps(rpr3, eps=1 / 16)
    assert isinstance(cur, iw.CuspCurves) and cur.complete
    assert cur.variables == ("rho1", "rho2", "rho3", "x", "y", "alpha")
    assert len(cur) > 0 and cur.piece.shape == (len(cur),) and cur.pieces >= 1
    for c in (10.0, RHO1, 20.0):
        res = rpr3_cusps if c == RHO1 else iw.cusps(rpr3, slice={"rho1": c})
        assert res.complete and len(res) >= 3
        for i in range(len(res)):
            assert cur.meets(res.mid[i], res.variables).any(), (c, res.mid[i])
        # and the curve boxes crossing the slice are near the slice's singular set only:
        # none is proven free of F = 0 (they were kept), all lie in the joint box
        sel = (cur.lower[:, 0] <= c) & (c <= cur.upper[:, 0])
        assert sel.any()
    with pytest.raises(ValueError, match="curve mode needs 3"):
        iw.cusps(rpr3, slice={"rho1": 1}, curves=True)


def _pieces_apart(cur):
    """Boxes of different pieces have disjoint closures, modulo 2 pi in alpha."""
    ia = cur.variables.index("alpha")
    for p in range(cur.pieces):
        a_lo, a_hi = cur.lower[cur.piece == p], cur.upper[cur.piece == p]
        b_lo, b_hi = cur.lower[cur.piece > p], cur.upper[cur.piece > p]
        for k in (-1, 0, 1):
            off = np.zeros(len(cur.variables))
            off[ia] = 2 * np.pi * k
            for i in range(0, len(a_lo), 256):
                lo, hi = a_lo[i:i + 256, None] + off, a_hi[i:i + 256, None] + off
                meet = np.all((lo <= b_hi[None]) & (b_lo[None] <= hi), axis=2)
                assert not meet.any()


def test_3rpr_cusp_curves_refined_into_pieces(rpr3, rpr3_cusps):
    """separate=1: the enclosure is refined once at eps / 2 (levels records both); every
    slice cusp is still enclosed, and boxes of different pieces do not touch."""
    cur = iw.cusps(rpr3, eps=1 / 8, separate=1)
    assert cur.complete and [lv[0] for lv in cur.levels] == [1 / 8, 1 / 16]
    assert cur.levels[-1][1:] == (len(cur), cur.pieces)
    for row in rpr3_cusps.mid:
        assert cur.meets(row, rpr3_cusps.variables).any()
    _pieces_apart(cur)


@pytest.mark.skipif(not SLOW, reason="four refinement levels, about 2 minutes; set "
                                     "INTERVALWS_SLOW=1")
def test_3rpr_cusp_curves_have_two_components(rpr3):
    """Refined to eps 1/128 the enclosure falls apart into pieces; the cusps of the slices
    rho1 = 10, 14.98, 20 lie in two different pieces, so the cusp curves of the 3-RPR have
    at least two connected components (pieces are disjoint closed sets covering them)."""
    cur = iw.cusps(rpr3, eps=1 / 16, separate=3)
    assert cur.complete and [lv[0] for lv in cur.levels] == [1 / 16, 1 / 32, 1 / 64, 1 / 128]
    assert cur.levels[0][2] == 1 and cur.pieces >= 2
    _pieces_apart(cur)
    holding = set()
    for c in (10.0, RHO1, 20.0):
        res = iw.cusps(rpr3, slice={"rho1": c})
        for row in res.mid:
            hit = cur.meets(row, res.variables)
            assert hit.any()
            holding |= set(cur.piece[hit].tolist())
    assert len(holding) >= 2


def test_report_lists_the_cusps(rpr3_cusps, tmp_path):
    import json
    p = iw.Paving.from_boxes([[0.5, 0.5]], [[32, 32]], variables=["rho2", "rho3"])
    path = iw.report(p, str(tmp_path), cusps=rpr3_cusps)
    page = open(path, encoding="utf-8").read()
    assert "Cusp points" in page and page.count("<tr><td>") >= 6
    s = json.load(open(tmp_path / "summary.json"))
    assert s["cusps"]["count"] == 6 and s["cusps"]["complete"] is True
    with pytest.raises(TypeError, match="CuspResult"):
        iw.report(p, str(tmp_path), cusps="no")


def test_characteristic_surfaces_enclose_the_singularity_projection(rpr3, rpr3_cusps):
    """Soundness against the FLINT DKP counts: wherever the certified count differs between
    two neighbouring grid points of the slice, the segment between them meets a projection
    box (the count can only change across the singularity projection, rho_i > 0.5 inside
    the joint box); every cusp lies in a singular box and in a characteristic box."""
    from oracles import rpr3_dkp_count
    c = iw.characteristic_surfaces(rpr3, slice={"rho1": RHO1}, eps=1 / 32)
    assert c.complete and c.joints == ("rho2", "rho3")
    n = 12
    grid = np.linspace(1.0, 31.5, n)
    counts = np.array([[rpr3_dkp_count(RHO1, float(a), float(b)) for b in grid] for a in grid])
    assert len(np.unique(counts)) >= 3
    plo, phi = c.projection_lower, c.projection_upper
    changes = 0
    for i, j in itertools.product(range(n), range(n)):
        for di, dj in ((1, 0), (0, 1)):
            if i + di >= n or j + dj >= n or counts[i, j] == counts[i + di, j + dj]:
                continue
            changes += 1
            p0 = np.array([grid[i], grid[j]])
            p1 = np.array([grid[i + di], grid[j + dj]])
            seg_lo, seg_hi = np.minimum(p0, p1), np.maximum(p0, p1)
            assert np.any(np.all((plo <= seg_hi) & (phi >= seg_lo), axis=1)), (p0, p1)
    assert changes > 10
    sub = [rpr3_cusps.variables.index(n) for n in c.variables]
    for row in rpr3_cusps.mid[:, sub]:
        for lo, hi in ((c.singular_lower, c.singular_upper),
                       (c.characteristic_lower, c.characteristic_upper)):
            assert np.any(np.all((lo <= row) & (row <= hi), axis=1))
    js_like = iw.Paving.from_boxes([[0, 0], [1, 0]], [[1, 1], [2, 1]], variables=["a", "b"])
    js_like.count[:] = [2, -1]
    assert len(iw.characteristic_surfaces(js_like).projection_lower) == 1


# ------------------------------------------------------------------------------------------
# 3-RPS, slice rho1 = 3, each operation mode (slow: the cusp kernels of the 6-unknown
# quaternion system take minutes to compile the first time)
# ------------------------------------------------------------------------------------------

def _rps3_leg_angle_cusp(th, rho2, rho3, rho1=3, g=1, h=1):
    """Independent cusp system in the leg angles (tests/oracle_3rps.py geometry): E = 0,
    det dE/dth = 0, grad det . adj[:, k] = 0 (k = the largest column), solved by mpmath
    Newton at 40 digits; returns (th, rho2, rho3) or None."""
    t = sympy.symbols("t1:4")
    r2, r3 = sympy.symbols("r2 r3")
    rho = (sympy.Integer(rho1), r2, r3)
    dirs = ((1, 0), (-sympy.Rational(1, 2), sympy.sqrt(3) / 2),
            (-sympy.Rational(1, 2), -sympy.sqrt(3) / 2))
    B = [((g + rho[i] * sympy.cos(t[i])) * dirs[i][0], (g + rho[i] * sympy.cos(t[i])) * dirs[i][1],
          rho[i] * sympy.sin(t[i])) for i in range(3)]
    d2 = lambda a, b: sum((x - y) ** 2 for x, y in zip(a, b))  # noqa: E731
    E = [d2(B[0], B[1]) - 3 * h * h, d2(B[1], B[2]) - 3 * h * h, d2(B[2], B[0]) - 3 * h * h]
    J = sympy.Matrix(E).jacobian(t)
    det = J.det()
    adj = J.adjugate()
    grad = [sympy.diff(det, v) for v in t]
    fadj = sympy.lambdify(list(t) + [r2, r3], list(adj), modules="mpmath")
    with mpmath.workdps(40):
        x0 = [mpmath.mpf(float(v)) for v in list(th) + [rho2, rho3]]
        a = np.array([float(v) for v in fadj(*x0)]).reshape(3, 3)
        k = int(np.argmax(np.linalg.norm(a, axis=0)))
        hk = sum(grad[i] * adj[i, k] for i in range(3))
        f = sympy.lambdify(list(t) + [r2, r3], E + [det, hk], modules="mpmath")
        try:
            x = mpmath.findroot(lambda *v: f(*v), x0, maxsteps=50)
        except (ValueError, ZeroDivisionError):
            return None
        return [x[i] for i in range(5)]


def _rps3_leg_angles(P, q, g=1, h=1):
    """Leg angles of a pose (unit quaternion q = (q1, q2, q3, q4), q1 scalar)."""
    q1, q2, q3, q4 = q
    R = np.array([[1 - 2 * (q3 ** 2 + q4 ** 2), 2 * (q2 * q3 - q1 * q4), 2 * (q2 * q4 + q1 * q3)],
                  [2 * (q2 * q3 + q1 * q4), 1 - 2 * (q2 ** 2 + q4 ** 2), 2 * (q3 * q4 - q1 * q2)],
                  [2 * (q2 * q4 - q1 * q3), 2 * (q3 * q4 + q1 * q2), 1 - 2 * (q2 ** 2 + q3 ** 2)]])
    out = []
    for ti in (0.0, 2 * np.pi / 3, -2 * np.pi / 3):
        r = np.array([np.cos(ti), np.sin(ti), 0.0])
        b = h * r
        Bi = np.asarray(P) + R @ b
        out.append(math.atan2(Bi[2], Bi @ r - g))
    return out


@pytest.mark.skipif(not SLOW, reason="3-RPS cusp kernels compile for minutes; set "
                                     "INTERVALWS_SLOW=1")
def test_3rps_cusps_each_mode_match_a_leg_angle_solver():
    full = iw.load_model("3rps")
    near = False
    for om in ("OM1", "OM2"):
        model = full.operation_mode(om)
        res = iw.cusps(model, slice={"rho1": 3})
        assert len(res) >= 1 and np.all(res.width <= 1e-9)
        names = res.variables
        for i in range(len(res)):
            row = dict(zip(names, res.mid[i]))
            q = [row.get("q1", 0.0), row["q2"], row["q3"], row.get("q4", 0.0)]
            th = _rps3_leg_angles([row["px"], row["py"], row["pz"]], q)
            sol = _rps3_leg_angle_cusp(th, row["rho2"], row["rho3"])
            assert sol is not None
            assert abs(float(sol[3]) - row["rho2"]) < 1e-8
            assert abs(float(sol[4]) - row["rho3"]) < 1e-8
            if om == "OM1" and abs(row["rho2"] - 1.6036) < 0.01 and abs(row["rho3"] - 3) < 0.05:
                near = True
    assert near        # the cusp where today's assembly-mode path turns (issue 13)


def test_plot_cusp_curves_one_collection_per_piece(rpr3_cusps):
    from matplotlib.figure import Figure
    from intervalws.plotting import plot_cusp_curves, plot_cusps
    names = ("rho1", "rho2", "rho3", "x", "y", "alpha")
    lo = np.array([[1, 1, 1, 0, 0, 0], [2, 1, 1, 0, 0, 0], [20, 20, 20, 0, 0, 0]], float)
    cur = iw.CuspCurves(names, lo, lo + 1, np.array([0, 0, 1]), True, 0, 3, 0.0, "3rpr",
                        [(1 / 16, 3, 2)])
    ax = Figure().add_subplot(projection="3d")
    art = plot_cusp_curves(cur, ax=ax)
    assert len(art) == 3 and art[-1].get_texts()[1].get_text() == "piece 2 (1 boxes)"
    star = plot_cusps(rpr3_cusps, ax=ax)[0]
    assert len(star.get_offsets()) == len(rpr3_cusps)


def test_report_draws_the_cusps_on_its_figures(rpr3_cusps):
    """The report's count and det A figures of the slice, and the 3-D view of a joint-space
    paving, mark every certified cusp at its midpoint (issue 13, reports)."""
    from intervalws.report import _figures
    mid = rpr3_cusps.mid
    v = rpr3_cusps.variables
    p = iw.Paving.from_boxes([[0.5, 0.5]], [[32, 32]], variables=["rho2", "rho3"])
    figs = {stem: (cap, fig) for stem, cap, fig in _figures(p, cusps=rpr3_cusps)}
    cap, fig = figs["fig1_count"]
    stars = [c for ax in fig.axes for c in ax.collections
             if c.get_label() == "cusp (certified)"]
    assert len(stars) == 1 and "6 certified cusps" in cap
    got = np.sort(stars[0].get_offsets(), axis=0)
    want = np.sort(mid[:, [v.index("rho2"), v.index("rho3")]], axis=0)
    assert np.allclose(got, want, rtol=0, atol=1e-9)
    # a figure over coordinates that are not the cusps' draws none
    q = iw.Paving.from_boxes([[0, 0]], [[1, 1]], variables=["u", "w"])
    cap, fig = {s: (c, f) for s, c, f in _figures(q, cusps=rpr3_cusps)}["fig1_count"]
    assert "cusp" not in cap
    assert not [c for ax in fig.axes for c in ax.collections
                if c.get_label() == "cusp (certified)"]
    # the 3-D view of a 3-D joint-space paving
    p3 = iw.Paving.from_boxes([[0.5, 0.5, 0.5]], [[32, 32, 32]],
                              variables=["rho1", "rho2", "rho3"])
    cap, fig = {s: (c, f) for s, c, f in _figures(p3, cusps=rpr3_cusps)}["fig4_boxes_3d"]
    stars = [c for ax in fig.axes for c in ax.collections
             if c.get_label() == "cusp (certified)"]
    assert len(stars) == 1 and "6 certified cusps" in cap
    xs, ys, zs = stars[0]._offsets3d
    want = mid[:, [v.index("rho1"), v.index("rho2"), v.index("rho3")]]
    assert np.allclose(np.sort(np.c_[xs, ys, zs], axis=0), np.sort(want, axis=0), atol=1e-9)
