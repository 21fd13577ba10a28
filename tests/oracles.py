"""Independent oracles for checking certified results of ``intervalws``.

This module deliberately does NOT import ``intervalws``: every geometric model below is
re-derived from the robot descriptions (the robots of the source documents: the seeds in
``/work/shared/seeds/``) with exact rational arithmetic (``fractions.Fraction``,
python-flint ``fmpq_poly``), certified real-root isolation (FLINT/Arb) and mpmath at high
precision.  Float inputs are always converted *exactly* (``Fraction(float)``, ``mpf(float)``).

Contents
--------
1. Orthoglide IKP counts, decided exactly:   ``orthoglide_ikp_count``, ``orthoglide_ikp``.
2. 3-RPR direct kinematics (certified):     ``rpr3_dkp``, ``rpr3_dkp_count``, ``rpr3_ikp``,
   ``RPR3_DEFAULT``, ``RPR3_SLICE_EXAMPLES``.
3. Generic helper:                          ``mp_eval``.
4. Orthoglide trajectories of seed 001:     ``TRAJECTORIES``, ``orthoglide_traj_detA``,
   ``orthoglide_traj_singular_times``, ``orthoglide_traj_min_abs_detA``,
   ``orthoglide_traj_all_branch_roots``, ``orthoglide_traj_rho``, ``orthoglide_xi``.
"""
from __future__ import annotations

import functools
import itertools
import math
from fractions import Fraction

import flint
import mpmath
import numpy as np
import sympy

__all__ = [
    "orthoglide_ikp_count", "orthoglide_ikp",
    "RPR3_DEFAULT", "rpr3_dkp", "rpr3_dkp_count", "rpr3_ikp", "rpr3_polynomial",
    "RPR3_SLICE_EXAMPLES", "rpr3_slice_search",
    "mp_eval",
    "TRAJECTORIES", "ORTHOGLIDE_BRANCHES", "orthoglide_traj_point", "orthoglide_traj_rho",
    "orthoglide_traj_detA", "orthoglide_traj_singular_times", "orthoglide_traj_min_abs_detA",
    "orthoglide_traj_all_branch_roots", "orthoglide_xi",
]


def _Q(v) -> Fraction:
    """Exact rational value of an int / float / Fraction / decimal string / sympy Rational."""
    if isinstance(v, Fraction):
        return v
    if isinstance(v, (int, float, str)):
        return Fraction(v)
    if isinstance(v, (np.floating, np.integer)):
        return Fraction(v.item())
    if isinstance(v, sympy.Rational):
        return Fraction(int(v.p), int(v.q))
    if isinstance(v, flint.fmpq):
        return Fraction(int(v.p), int(v.q))
    raise TypeError(f"cannot convert {v!r} exactly to a rational")


def _fq(v) -> flint.fmpq:
    q = _Q(v)
    return flint.fmpq(q.numerator, q.denominator)


def _mpf_exact(v):
    """mpf holding the exact value of v (exact for floats; rationals rounded at current dps)."""
    if isinstance(v, mpmath.mpf):
        return v
    if isinstance(v, (float, int, np.floating, np.integer)):
        return mpmath.mpf(float(v)) if isinstance(v, (float, np.floating)) else mpmath.mpf(int(v))
    q = _Q(v)
    return mpmath.mpf(q.numerator) / q.denominator


# =====================================================================================
# 1. Orthoglide IKP count, exact
# =====================================================================================

def _leg_count_exact(a, S, lo, hi) -> int:
    """Number of distinct real rho = a +- sqrt(S) in [lo, hi]; all arguments Fractions."""
    if S < 0:
        return 0
    if S == 0:
        return int(lo <= a <= hi)
    # rho+ = a + sqrt(S):  >= lo  <=>  lo - a <= 0  or  S >= (lo - a)^2
    #                      <= hi  <=>  hi - a >= 0  and S <= (hi - a)^2
    plus_ok = ((lo - a <= 0) or (S >= (lo - a) ** 2)) and ((hi - a >= 0) and (S <= (hi - a) ** 2))
    # rho- = a - sqrt(S):  >= lo  <=>  a - lo >= 0  and (a - lo)^2 >= S
    #                      <= hi  <=>  a - hi <= 0  or  S >= (a - hi)^2
    minus_ok = ((a - lo >= 0) and ((a - lo) ** 2 >= S)) and ((a - hi <= 0) or (S >= (a - hi) ** 2))
    return int(plus_ok) + int(minus_ok)


def _orthoglide_count_exact_point(p, L, lo, hi) -> int:
    x, y, z = (_Q(c) for c in p)
    L2 = L * L
    legs = ((x, L2 - y * y - z * z), (y, L2 - x * x - z * z), (z, L2 - x * x - y * y))
    n = 1
    for a, S in legs:
        n *= _leg_count_exact(a, S, lo, hi)
        if n == 0:
            return 0
    return n


def orthoglide_ikp_count(points, L=2, lo=0, hi=None, *, rel_margin=1e-9, return_exact_mask=False):
    """Exact number of Orthoglide IKP solutions at each point.

    Legs: (x-rho1)^2+y^2+z^2 = L^2, x^2+(y-rho2)^2+z^2 = L^2, x^2+y^2+(z-rho3)^2 = L^2,
    joint limits lo <= rho_i <= hi (closed; hi defaults to 2L).  The count is the product
    over legs of the number of distinct real rho_i = x_i +- sqrt(L^2 - ...) in [lo, hi].

    Points whose float margins (discriminant, rho - lo, hi - rho) all exceed
    ``rel_margin * scale`` are decided in floats (those decisions are exact, the float
    error being ~1e-15 * scale); every other point is decided with exact rationals
    (each float coordinate converted exactly with Fraction).

    Returns an (M,) int array (and the boolean mask of points decided exactly if
    ``return_exact_mask``).
    """
    P = np.asarray(points, dtype=float)
    if P.ndim == 1:
        P = P[None, :]
    if P.shape[-1] != 3:
        raise ValueError("points must have shape (M, 3)")
    Lq, loq = _Q(L), _Q(lo)
    hiq = 2 * Lq if hi is None else _Q(hi)
    Lf, lof, hif = float(Lq), float(loq), float(hiq)
    x, y, z = P[:, 0], P[:, 1], P[:, 2]
    scale = 1.0 + Lf * Lf + x * x + y * y + z * z + abs(lof) + abs(hif)
    tol = rel_margin * scale
    L2 = Lf * Lf
    counts = np.ones(len(P), dtype=np.int64)
    unsure = ~np.isfinite(P).all(axis=1)
    with np.errstate(invalid="ignore"):
        for a, S in ((x, L2 - y * y - z * z), (y, L2 - x * x - z * z), (z, L2 - x * x - y * y)):
            r = np.sqrt(np.where(S > 0, S, 0.0))
            unsure |= np.abs(S) <= tol
            leg = np.zeros(len(P), dtype=np.int64)
            for rho in (a + r, a - r):
                unsure |= (np.abs(rho - lof) <= tol) | (np.abs(rho - hif) <= tol)
                leg += ((S > 0) & (rho >= lof) & (rho <= hif)).astype(np.int64)
            counts *= leg
    idx = np.nonzero(unsure)[0]
    for i in idx:
        if not np.isfinite(P[i]).all():
            raise ValueError(f"non-finite point {P[i]}")
        counts[i] = _orthoglide_count_exact_point(P[i], Lq, loq, hiq)
    if return_exact_mask:
        return counts, unsure
    return counts


def orthoglide_ikp(point, L=2, branch=(1, 1, 1), dps=50):
    """rho_i = x_i + branch_i * sqrt(L^2 - (other two)^2) at mpmath ``dps`` digits.

    ``point`` coordinates are converted exactly to mpf. Raises ValueError if a leg cannot
    reach the point (negative discriminant).
    """
    with mpmath.workdps(dps):
        x, y, z = (_mpf_exact(c) for c in point)
        Lm = _mpf_exact(L)
        out = []
        for b, a, S in zip(branch, (x, y, z),
                           (Lm**2 - y**2 - z**2, Lm**2 - x**2 - z**2, Lm**2 - x**2 - y**2)):
            if S < 0:
                raise ValueError(f"point {point} not reachable by a leg (discriminant {S})")
            out.append(a + (1 if b > 0 else -1) * mpmath.sqrt(S))
        return tuple(+v for v in out)


# =====================================================================================
# 2. 3-RPR direct kinematics, certified
# =====================================================================================

# Innocenti / Parenti-Castelli design used by Zein, Wenger, Chablat (MMT 2008).
RPR3_DEFAULT = dict(a2x=15.91, a3x=0.0, a3y=10.0, d1=17.04, d2=16.54, d3=20.84)


def rpr3_leg_vectors(x, y, a, design=None):
    """Float numpy (proves nothing): the leg vectors B2 - A2 = (u2, v2), B3 - A3 = (u3, v3)
    of the 3-RPR at poses (x, y, alpha) (B1 - A1 = (x, y)) and their alpha derivatives:
    (u2, v2, du2, dv2, u3, v3, du3, dv3)."""
    d = dict(RPR3_DEFAULT, **(design or {}))
    cb = (d["d1"] ** 2 + d["d3"] ** 2 - d["d2"] ** 2) / (2 * d["d1"] * d["d3"])
    sb = np.sqrt(1 - cb ** 2)
    c, s = np.cos(a), np.sin(a)
    u2, v2 = x + d["d1"] * c - d["a2x"], y + d["d1"] * s
    c3, s3 = cb * c - sb * s, sb * c + cb * s
    u3, v3 = x + d["d3"] * c3 - d["a3x"], y + d["d3"] * s3 - d["a3y"]
    return u2, v2, -d["d1"] * s, d["d1"] * c, u3, v3, -d["d3"] * s3, d["d3"] * c3


class _QF:
    """Polynomial in Q(f)[t] with f = sqrt(f2): value A(t) + f B(t), A, B fmpq_poly."""

    __slots__ = ("A", "B", "f2")

    def __init__(self, A, B, f2):
        self.A, self.B, self.f2 = A, B, f2

    def __add__(self, o):
        return _QF(self.A + o.A, self.B + o.B, self.f2)

    def __sub__(self, o):
        return _QF(self.A - o.A, self.B - o.B, self.f2)

    def __mul__(self, o):
        if isinstance(o, _QF):
            return _QF(self.A * o.A + self.f2 * self.B * o.B, self.A * o.B + self.B * o.A, self.f2)
        return _QF(self.A * o, self.B * o, self.f2)

    __rmul__ = __mul__

    def __neg__(self):
        return _QF(-self.A, -self.B, self.f2)


def _rpr3_design(design):
    d = dict(RPR3_DEFAULT)
    if design is not None:
        unknown = set(design) - set(d)
        if unknown:
            raise KeyError(f"unknown 3-RPR design parameters {sorted(unknown)}")
        d.update(design)
    q = {k: _Q(v) for k, v in d.items()}
    d1, d2, d3 = q["d1"], q["d2"], q["d3"]
    if min(d1, d2, d3) <= 0:
        raise ValueError("platform sides must be positive")
    cb = (d1 * d1 + d3 * d3 - d2 * d2) / (2 * d1 * d3)
    if not (-1 < cb < 1):
        raise ValueError("platform sides violate the strict triangle inequality")
    q["e"] = d3 * cb                      # B3 in the platform frame: (e, f)
    q["f2"] = d3 * d3 - q["e"] ** 2       # f = d3 sin(beta) > 0
    q["cb"] = cb
    return q


def _sqrt_rational(q: Fraction):
    """Exact sqrt of a non-negative Fraction if it is rational, else None."""
    n, d = q.numerator, q.denominator
    rn, rd = math.isqrt(n), math.isqrt(d)
    if rn * rn == n and rd * rd == d:
        return Fraction(rn, rd)
    return None


def rpr3_polynomial(rho1, rho2, rho3, design=None):
    """The classical degree-6 polynomial of the 3-RPR DKP, exactly.

    With c = cos(alpha), s = sin(alpha) the differences F2-F1, F3-F1 are linear in (x, y):
    M(alpha) (x, y)^T = -(k2, k3)^T; with D = det M, x = Nx/D, y = Ny/D and
    F1 = 0 becomes G = Nx^2 + Ny^2 - rho1^2 D^2 = 0. With t = tan(alpha/2) (c = (1-t^2)/W,
    s = 2t/W, W = 1+t^2), W^4 G is a degree-8 polynomial divisible by W, leaving degree 6.

    Returns (P0, P1, f2, design) with fmpq_poly P0, P1: polynomial = P0 + sqrt(f2) P1.
    """
    q = _rpr3_design(design)
    f2 = _fq(q["f2"])
    r1s, r2s, r3s = (_fq(_Q(r) ** 2) for r in (rho1, rho2, rho3))
    a2x, a3x, a3y, d1, e = (_fq(q[k]) for k in ("a2x", "a3x", "a3y", "d1", "e"))
    P = flint.fmpq_poly
    zero = P([])
    C, S, W = P([1, 0, -1]), P([0, 2]), P([1, 0, 1])

    def K(a, b=None):  # element a + f*b of Q(f)[t]
        return _QF(a, zero if b is None else b, f2)

    # all numerators below are the true quantities times W
    m11 = K(2 * (d1 * C - a2x * W))
    m12 = K(2 * d1 * S)
    m21 = K(2 * (e * C - a3x * W), -2 * S)            # 2 (u - a3x),  u = e c - f s
    m22 = K(2 * (e * S - a3y * W), 2 * C)             # 2 (v - a3y),  v = e s + f c
    K2 = d1 * d1 + a2x * a2x - r2s + r1s
    k2 = K(K2 * W - 2 * a2x * d1 * C)
    K3 = e * e + f2 + a3x * a3x + a3y * a3y - r3s + r1s
    k3 = K(K3 * W - 2 * (a3x * e * C + a3y * e * S), -2 * (-a3x * S + a3y * C))
    Dn = m11 * m22 - m12 * m21
    Nx = m12 * k3 - k2 * m22
    Ny = k2 * m21 - m11 * k3
    G = Nx * Nx + Ny * Ny - Dn * Dn * r1s
    P0, rem0 = divmod(G.A, W)
    P1, rem1 = divmod(G.B, W)
    if not (rem0.is_zero() and rem1.is_zero()):
        raise AssertionError("3-RPR elimination: W = 1+t^2 does not divide W^4 G")
    if max(P0.degree(), P1.degree()) > 6:
        raise AssertionError("3-RPR elimination: degree > 6")
    return P0, P1, f2, q


def _real_roots_balls(p):
    """Certified real roots of a squarefree rational polynomial: list of arb balls."""
    if p.degree() <= 0:
        return []
    return [c.real for c, m in p.complex_roots() if c.imag.is_zero()]


def _squarefree(p):
    if p.degree() <= 0:
        return p
    g = p.gcd(p.derivative())
    return p if g.degree() <= 0 else divmod(p, g)[0]


def _arb_eval(p, x):
    return flint.arb_poly(p)(x)


def _ball_to_mpf(b):
    m, e = b.mid().man_exp()
    return mpmath.mpf((int(m), int(e)))


def _rpr3_t_roots(P0, P1, f2):
    """Certified distinct real roots t of P0 + sqrt(f2) P1 as arb balls (at ctx.prec)."""
    f = _sqrt_rational(Fraction(int(f2.p), int(f2.q)))
    if f is not None:
        Pf = P0 + _fq(f) * P1
        if Pf.is_zero():
            raise ValueError("DKP polynomial vanishes identically (degenerate input)")
        return _real_roots_balls(_squarefree(Pf))
    if P0.is_zero() and P1.is_zero():
        raise ValueError("DKP polynomial vanishes identically (degenerate input)")
    # Norm N = P0^2 - f2 P1^2 in Q[t]: its real roots are the roots of P = P0 + f P1 and of
    # the conjugate P0 - f P1 (the mirrored platform).  A root of both is a root of
    # g = gcd(P0, P1).  Elsewhere P1 != 0 and P(t)=0 <=> P0/P1 = -f < 0.
    N = _squarefree(P0 * P0 - f2 * P1 * P1)
    g = P0.gcd(P1)
    h = N.gcd(g) if g.degree() > 0 else flint.fmpq_poly([1])
    roots = list(_real_roots_balls(h)) if h.degree() > 0 else []
    rest = divmod(N, h)[0] if h.degree() > 0 else N
    for r in _real_roots_balls(rest):
        v0, v1 = _arb_eval(P0, r), _arb_eval(P1, r)
        if (v0 > 0 or v0 < 0) and (v1 > 0 or v1 < 0):
            if (v0 > 0) != (v1 > 0):
                roots.append(r)
        else:
            raise _NeedPrecision
    roots.sort(key=lambda b: float(b.mid()))
    return roots


class _NeedPrecision(Exception):
    pass


def rpr3_ikp(x, y, alpha, design=None, dps=50):
    """(rho1, rho2, rho3) of the 3-RPR pose (x, y, alpha), at mpmath ``dps`` digits."""
    q = _rpr3_design(design)
    with mpmath.workdps(dps + 10):
        B, A = _rpr3_points(_mpf_exact(x), _mpf_exact(y), _mpf_exact(alpha), q)
        out = tuple(mpmath.sqrt((B[i][0] - A[i][0]) ** 2 + (B[i][1] - A[i][1]) ** 2) for i in range(3))
    with mpmath.workdps(dps):
        return tuple(+r for r in out)


def _rpr3_points(x, y, a, q):
    """B_i and A_i (mpmath) from the trigonometric description, independent of the poly."""
    mq = lambda k: mpmath.mpf(q[k].numerator) / q[k].denominator  # noqa: E731
    d1, d3, cb = mq("d1"), mq("d3"), mq("cb")
    beta = mpmath.acos(cb)
    B1 = (x, y)
    B2 = (x + d1 * mpmath.cos(a), y + d1 * mpmath.sin(a))
    B3 = (x + d3 * mpmath.cos(a + beta), y + d3 * mpmath.sin(a + beta))
    A = ((mpmath.mpf(0), mpmath.mpf(0)), (mq("a2x"), mpmath.mpf(0)), (mq("a3x"), mq("a3y")))
    return (B1, B2, B3), A


def _rpr3_F_and_detA(x, y, a, rhos, q):
    (B1, B2, B3), A = _rpr3_points(x, y, a, q)
    Bs = (B1, B2, B3)
    F = [(Bs[i][0] - A[i][0]) ** 2 + (Bs[i][1] - A[i][1]) ** 2 - rhos[i] ** 2 for i in range(3)]
    rows = []
    for i in range(3):
        dx, dy = Bs[i][0] - A[i][0], Bs[i][1] - A[i][1]
        # d B_i / d alpha = rotation by +90 deg of (B_i - B1)
        ex, ey = -(Bs[i][1] - y), Bs[i][0] - x
        rows.append([2 * dx, 2 * dy, 2 * (dx * ex + dy * ey)])
    (a, b, c), (d, e, f), (g, h, i) = rows
    det = a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)
    return F, det


def rpr3_dkp(rho1, rho2, rho3, design=None, *, dps=50, residual_tol=1e-20, as_mpf=False):
    """All real DKP solutions of the 3-RPR: [(x, y, alpha, sign_detA)], alpha in (-pi, pi].

    Base A1=(0,0), A2=(a2x,0), A3=(a3x,a3y); B2 = B1 + d1 (cos a, sin a),
    B3 = B1 + d3 (cos(a+beta), sin(a+beta)), cos beta = (d1^2+d3^2-d2^2)/(2 d1 d3),
    beta in (0, pi); F_i = |B_i - A_i|^2 - rho_i^2; sign_detA = sign det dF/d(x,y,alpha)
    (0 when |det| is below 1e-30 relative, i.e. on a singularity).

    Inputs are converted exactly to rationals, the real roots of the degree-6 polynomial in
    t = tan(alpha/2) are isolated with FLINT (certified), alpha = pi is detected from the
    vanishing of the t^6 coefficient, and every solution is verified: residual of F at
    ``dps`` digits < ``residual_tol`` (relative to rho^2 scale).  Sorted by alpha.
    """
    P0, P1, f2, q = rpr3_polynomial(rho1, rho2, rho3, design)
    rhos_f = (rho1, rho2, rho3)
    old_prec = flint.ctx.prec
    prec = max(4 * dps, 128)
    try:
        while True:
            flint.ctx.prec = prec
            try:
                roots = _rpr3_t_roots(P0, P1, f2)
                break
            except _NeedPrecision:
                prec *= 2
                if prec > 1 << 15:
                    raise RuntimeError("3-RPR DKP: could not separate conjugate roots")
        with mpmath.workdps(dps + 20):
            t_vals = [_ball_to_mpf(r) for r in roots]
    finally:
        flint.ctx.prec = old_prec
    # alpha = pi  <=>  t = infinity  <=>  the t^6 coefficient of P0 + f P1 vanishes
    c0 = P0.coeffs()[6] if P0.degree() >= 6 else flint.fmpq(0)
    c1 = P1.coeffs()[6] if P1.degree() >= 6 else flint.fmpq(0)
    fr = _sqrt_rational(Fraction(int(f2.p), int(f2.q)))
    at_pi = (c0 + _fq(fr) * c1 == 0) if fr is not None else (c0 == 0 and c1 == 0)

    sols = []
    with mpmath.workdps(dps + 20):
        rhos = tuple(_mpf_exact(r) for r in rhos_f)
        alphas = [2 * mpmath.atan(t) for t in t_vals] + ([+mpmath.pi] if at_pi else [])
        mq = lambda k: mpmath.mpf(q[k].numerator) / q[k].denominator  # noqa: E731
        a2x, a3x, a3y, d1, e = (mq(k) for k in ("a2x", "a3x", "a3y", "d1", "e"))
        fm = mpmath.sqrt(mq("f2"))
        scale = 1 + max(r * r for r in rhos)
        for a in alphas:
            c, s = mpmath.cos(a), mpmath.sin(a)
            u, v = c * e - s * fm, s * e + c * fm
            m11, m12 = 2 * (d1 * c - a2x), 2 * d1 * s
            m21, m22 = 2 * (u - a3x), 2 * (v - a3y)
            k2 = d1 ** 2 - 2 * a2x * d1 * c + a2x ** 2 - rhos[1] ** 2 + rhos[0] ** 2
            k3 = (e ** 2 + fm ** 2 - 2 * (a3x * u + a3y * v) + a3x ** 2 + a3y ** 2
                  - rhos[2] ** 2 + rhos[0] ** 2)
            D = m11 * m22 - m12 * m21
            if abs(D) < mpmath.mpf(10) ** (-dps) * scale:
                raise RuntimeError(f"3-RPR DKP: degenerate linear system at alpha={a}")
            x = (-k2 * m22 + m12 * k3) / D          # Cramer's rule
            y = (-m11 * k3 + k2 * m21) / D
            F, det = _rpr3_F_and_detA(x, y, a, rhos, q)
            res = max(abs(Fi) for Fi in F) / scale
            if not res < residual_tol:
                raise AssertionError(f"3-RPR DKP solution residual {res} >= {residual_tol}")
            dscale = scale ** mpmath.mpf(1.5) * (1 + max(abs(x), abs(y)))
            sgn = 0 if abs(det) < mpmath.mpf(10) ** (-30) * dscale else (1 if det > 0 else -1)
            if as_mpf:
                with mpmath.workdps(dps):
                    sols.append((+x, +y, +a, sgn))
            else:
                sols.append((float(x), float(y), float(a), sgn))
    sols.sort(key=lambda r: r[2])
    return sols


def rpr3_dkp_count(rho1, rho2, rho3, design=None):
    """Number of distinct real DKP solutions of the 3-RPR (see ``rpr3_dkp``)."""
    return len(rpr3_dkp(rho1, rho2, rho3, design))


def rpr3_slice_search(rho1=14.98, n=65, lo=0.0, hi=32.0, design=None):
    """Certified DKP counts on the grid rho2, rho3 in linspace(lo, hi, n) (both > 0):
    {count: [(rho1, rho2, rho3), ...]}."""
    out = {}
    grid = [float(v) for v in np.linspace(lo, hi, n) if v > 0]
    for r2 in grid:
        for r3 in grid:
            out.setdefault(rpr3_dkp_count(rho1, r2, r3, design), []).append((rho1, r2, r3))
    return out


# Points (rho1, rho2, rho3) on the slice rho1 = 14.98 of the default design with 0, 2, 4, 6
# DKP solutions.  Found with rpr3_slice_search(14.98, n=65) (step 0.5 on [0, 32]^2: 1110 grid
# points with 0 solutions, 1651 with 2, 1018 with 4, 317 with 6); each point listed here has
# its whole 5x5 grid neighbourhood (+-1 in rho2 and rho3) in the same count.
RPR3_SLICE_EXAMPLES = {
    0: ((14.98, 7.5, 13.5), (14.98, 2.0, 31.0)),
    2: ((14.98, 14.5, 27.0), (14.98, 23.5, 8.5)),
    4: ((14.98, 17.0, 11.0), (14.98, 24.5, 24.5)),
    6: ((14.98, 16.0, 17.0), (14.98, 14.0, 12.0)),
}


# =====================================================================================
# 3. mpmath evaluation of sympy expressions
# =====================================================================================

@functools.lru_cache(maxsize=256)
def _mp_lambdify(expr, symbols):
    return sympy.lambdify(symbols, expr, modules="mpmath")


def mp_eval(expr_sympy, symbols, point, dps=50):
    """Evaluate a sympy expression at ``point`` with mpmath at ``dps`` digits.

    ``point`` entries (floats, ints, Fractions, strings, mpf) are converted exactly to mpf
    (rationals and strings rounded at dps + 10 digits). Returns an mpf/mpc at dps digits.
    """
    symbols = tuple(symbols)
    expr = sympy.sympify(expr_sympy)
    fn = _mp_lambdify(expr, symbols)
    if len(point) != len(symbols):
        raise ValueError("point and symbols differ in length")
    with mpmath.workdps(dps + 10):
        args = []
        for v in point:
            if isinstance(v, (mpmath.mpf, mpmath.mpc)):
                args.append(v)
            elif isinstance(v, str):
                args.append(mpmath.mpf(v))
            else:
                args.append(_mpf_exact(v))
        val = fn(*args)
    with mpmath.workdps(dps):
        return +val


# =====================================================================================
# 4. Orthoglide trajectories of seed 001
# =====================================================================================

def _T1(t, m):
    return (8 * m.sin(t) ** 3 / 7,
            13 * m.cos(t) / 14 - 5 * m.cos(2 * t) / 14 - m.cos(3 * t) / 10 - m.cos(4 * t) / 14,
            1 + 0 * t)


def _T2(t, m):
    return (4 * m.sin(t) ** 3 / 5,
            13 * m.cos(t) / 20 - m.cos(2 * t) / 4 - m.cos(3 * t) / 20 - m.cos(4 * t) / 20,
            1 + 0 * t)


def _T3(t, m):
    return (m.sin(t), m.cos(t), t / 20)


# name -> (function(t, lib) with lib = numpy or mpmath, parameter interval)
TRAJECTORIES = {
    "T1": (_T1, (-math.pi, math.pi)),
    "T2": (_T2, (-math.pi, math.pi)),
    "T3": (_T3, (0.0, 20.0)),
}

ORTHOGLIDE_BRANCHES = tuple(itertools.product((1, -1), repeat=3))


def _traj_fn(traj):
    if callable(traj):
        return traj
    return TRAJECTORIES[traj][0]


def orthoglide_traj_point(traj, t, dps=50):
    """(x, y, z) of a trajectory at t (t converted exactly to mpf), mpmath dps digits."""
    fn = _traj_fn(traj)
    with mpmath.workdps(dps + 10):
        p = fn(_mpf_exact(t) if not isinstance(t, mpmath.mpf) else t, mpmath)
    with mpmath.workdps(dps):
        return tuple(+mpmath.mpf(c) for c in p)


def _rho_detA(x, y, z, branch, L, m):
    L2 = L * L
    b1, b2, b3 = branch
    r1 = x + b1 * m.sqrt(L2 - y * y - z * z)
    r2 = y + b2 * m.sqrt(L2 - x * x - z * z)
    r3 = z + b3 * m.sqrt(L2 - x * x - y * y)
    det = 8 * (-r1 * r2 * r3 + r1 * r2 * z + r1 * r3 * y + r2 * r3 * x)
    return (r1, r2, r3), det


def orthoglide_traj_rho(traj, t, branch=(1, 1, 1), L=2, dps=50):
    """Joint values (rho1, rho2, rho3) on the given working-mode branch at time t."""
    with mpmath.workdps(dps + 10):
        x, y, z = orthoglide_traj_point(traj, t, dps + 10)
        rho, _ = _rho_detA(x, y, z, branch, _mpf_exact(L), mpmath)
    with mpmath.workdps(dps):
        return tuple(+r for r in rho)


def orthoglide_traj_detA(traj, t, branch=(1, 1, 1), dps=50, L=2):
    """det A = 8(-r1 r2 r3 + r1 r2 z + r1 r3 y + r2 r3 x) along the trajectory at time t,
    rho on ``branch`` (rho_i = x_i + branch_i sqrt(L^2 - others^2)), mpmath dps digits."""
    with mpmath.workdps(dps + 10):
        tt = t if isinstance(t, mpmath.mpf) else _mpf_exact(t)
        x, y, z = _traj_fn(traj)(tt, mpmath)
        _, det = _rho_detA(x, y, z, branch, _mpf_exact(L), mpmath)
    with mpmath.workdps(dps):
        return +det


def _grid_detA(traj, branch, t0, t1, n, L):
    ts = np.linspace(float(t0), float(t1), int(n) + 1)
    x, y, z = _traj_fn(traj)(ts, np)
    with np.errstate(invalid="ignore"):
        _, det = _rho_detA(x, y, z, branch, float(L), np)
    return ts, np.broadcast_to(det, ts.shape)


def _refine_root(traj, branch, a, b, L, tol=1e-12, dps=30):
    """Root of det A in [a, b] (sign change) with mpmath: anderson, bisection fallback."""
    with mpmath.workdps(dps):
        f = lambda s: orthoglide_traj_detA(traj, s, branch, dps=dps, L=L)  # noqa: E731
        a, b = mpmath.mpf(a), mpmath.mpf(b)
        fa, fb = f(a), f(b)
        if fa == 0:
            return a
        if fb == 0:
            return b
        assert fa * fb < 0
        try:
            r = mpmath.findroot(f, (a, b), solver="anderson", tol=mpmath.mpf(10) ** (-2 * dps // 3))
            if a <= r <= b:
                # certify the sign change around r at +-tol
                if f(r - tol) * f(r + tol) <= 0 or abs(f(r)) < mpmath.mpf(10) ** (-dps // 2):
                    return r
        except (ValueError, ZeroDivisionError):
            pass
        while b - a > tol / 4:
            mid = (a + b) / 2
            fm = f(mid)
            if fm == 0:
                return mid
            if (fm > 0) == (fa > 0):
                a, fa = mid, fm
            else:
                b = mid
        return (a + b) / 2


def orthoglide_traj_singular_times(traj, branch=(1, 1, 1), t0=None, t1=None, n=20000, L=2):
    """Times in [t0, t1] where det A changes sign along the trajectory on ``branch``.

    Dense grid of n intervals (float), each sign change refined with mpmath.findroot
    (anderson, bisection fallback) to <= 1e-12.  Returns a sorted list of mpf.
    Tangential zeros (no sign change) are not reported: use
    ``orthoglide_traj_min_abs_detA`` to check det A stays away from 0.
    Grid intervals where the branch is undefined (a leg discriminant < 0) are skipped.
    """
    if t0 is None or t1 is None:
        t0, t1 = TRAJECTORIES[traj][1]
    ts, det = _grid_detA(traj, branch, t0, t1, n, L)
    roots = []
    fin = np.isfinite(det)
    sg = np.where(fin, np.sign(det), np.nan)
    both = fin[:-1] & fin[1:]
    for k in np.nonzero(both & (sg[:-1] * sg[1:] < 0))[0]:
        roots.append(_refine_root(traj, branch, ts[k], ts[k + 1], L))
    for k in np.nonzero(fin & (sg == 0))[0]:
        # float zero on a grid node: exact zero, or a sign change across the node
        if orthoglide_traj_detA(traj, ts[k], branch, L=L) == 0:
            roots.append(mpmath.mpf(ts[k]))
            continue
        a, b = max(k - 1, 0), min(k + 1, len(ts) - 1)
        if fin[a] and fin[b] and sg[a] * sg[b] < 0:
            roots.append(_refine_root(traj, branch, ts[a], ts[b], L))
    out = []
    for r in sorted(roots):
        if not out or abs(r - out[-1]) > 1e-10:
            out.append(r)
    return out


def orthoglide_traj_min_abs_detA(traj, branch=(1, 1, 1), t0=None, t1=None, n=20000, L=2):
    """(min |det A|, argmin t) along the trajectory: dense float grid, the best cell then
    refined with a golden-section search in mpmath."""
    if t0 is None or t1 is None:
        t0, t1 = TRAJECTORIES[traj][1]
    ts, det = _grid_detA(traj, branch, t0, t1, n, L)
    k = int(np.nanargmin(np.abs(det)))
    a, b = ts[max(k - 1, 0)], ts[min(k + 1, len(ts) - 1)]
    g = lambda s: abs(orthoglide_traj_detA(traj, s, branch, dps=30, L=L))  # noqa: E731
    with mpmath.workdps(30):
        a, b = mpmath.mpf(a), mpmath.mpf(b)
        phi = (mpmath.sqrt(5) - 1) / 2
        c, d = b - phi * (b - a), a + phi * (b - a)
        for _ in range(80):
            if g(c) < g(d):
                b = d
            else:
                a = c
            c, d = b - phi * (b - a), a + phi * (b - a)
        tm = (a + b) / 2
        vals = [(g(tm), tm), (g(mpmath.mpf(ts[k])), mpmath.mpf(ts[k]))]
    return min(vals)


def orthoglide_traj_all_branch_roots(traj, t0=None, t1=None, n=20000, L=2):
    """Roots of the projected singularity xi(X(t)) = prod over the 8 branches of det A:
    [(t, branch)] for every branch with a sign change of det A, sorted by t."""
    out = []
    for br in ORTHOGLIDE_BRANCHES:
        for r in orthoglide_traj_singular_times(traj, br, t0, t1, n=n, L=L):
            out.append((r, br))
    out.sort(key=lambda p: p[0])
    return out


@functools.lru_cache(maxsize=8)
def orthoglide_xi(L=2):
    """xi(x, y, z): det A with rho eliminated (product of det A over the 8 branches), as a
    sympy polynomial in x, y, z (via resultants with the leg equations)."""
    x, y, z, r1, r2, r3 = sympy.symbols("x y z rho1 rho2 rho3")
    L = sympy.nsimplify(L)
    det = 8 * (-r1 * r2 * r3 + r1 * r2 * z + r1 * r3 * y + r2 * r3 * x)
    legs = [(x - r1) ** 2 + y ** 2 + z ** 2 - L ** 2,
            x ** 2 + (y - r2) ** 2 + z ** 2 - L ** 2,
            x ** 2 + y ** 2 + (z - r3) ** 2 - L ** 2]
    e = det
    for F, r in zip(legs, (r1, r2, r3)):
        # F is monic in r: Res_r(F, e) = Res_r(F, e mod F), and with e mod F = p r + q,
        # Res_r(r^2 + b r + c, p r + q) = q^2 - b p q + c p^2
        a, b, c = (sympy.expand(F).coeff(r, k) for k in (2, 1, 0))
        assert a == 1
        gens = (x, y, z, r1, r2, r3)
        P = sympy.Poly(e, *gens)
        k = gens.index(r)
        parts = {}
        for mon, co in P.terms():          # split e = sum_j e_j r^j
            m = list(mon)
            j, m[k] = m[k], 0
            parts[j] = parts.get(j, 0) + sympy.Poly.from_dict({tuple(m): co}, *gens)
        zero = sympy.Poly(0, *gens)
        co = [parts.get(j, zero) for j in range(max(max(parts), 1) + 1)]
        bP, cP = sympy.Poly(b, *gens), sympy.Poly(c, *gens)
        for j in range(len(co) - 1, 1, -1):          # r^j = -r^(j-2) (b r + c) mod F
            co[j - 1] -= co[j] * bP
            co[j - 2] -= co[j] * cP
        p, q = co[1], co[0]                           # e mod F = p r + q
        e = (q**2 - bP * p * q + cP * p**2).as_expr()
    return e, (x, y, z)
