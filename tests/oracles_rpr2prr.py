"""Independent oracle for the RPR-2PRR direct kinematics (seed 000 case study).

Like ``oracles.py``, this module does NOT import ``intervalws``: the robot is re-derived from
the five equations of the source (slide "Case study: kinematic definition"),

    F1 = rho2 + l2 cos(alpha2) - x                F4 = l3 cos(alpha3) - b cos(phi) - x
    F2 = l2 sin(alpha2) - y                       F5 = rho3 + l3 sin(alpha3) - b sin(phi) - y
    F3 = (x - a cos(phi))^2 + (y - a sin(phi))^2 - rho1^2

with a = b = 1, l2 = l3 = 3. Given the joints, F2 gives y and F4 gives x as a function of
phi; F3 becomes ``(l3 cos(alpha3) - (a + b) cos(phi))^2 + (y - a sin(phi))^2 = rho1^2``, a
polynomial of degree 4 in ``t = tan(phi / 2)`` (phi = pi when its t^4 coefficient vanishes);
F1 and F5 then give the passive joints.

Exact inputs: the joint angles are given by their tangent half-angles ``u = tan(alpha / 2)``
as rationals, so that cos and sin are rational and the polynomial has rational coefficients;
its distinct real roots are isolated with FLINT (certified). Every solution is checked at
50 digits (residuals of F1..F5) and det A = det dF/d(x, y, phi, rho2, rho3) is evaluated
from the Jacobian written out by hand.
"""
from __future__ import annotations

import math
from fractions import Fraction

import flint
import mpmath

__all__ = ["RPR2PRR", "rpr2prr_dkp", "rational_angle_in", "angle_of"]

RPR2PRR = dict(a=1, b=1, l2=3, l3=3)


def _fq(q: Fraction) -> flint.fmpq:
    return flint.fmpq(q.numerator, q.denominator)


def _cos_sin(u: Fraction):
    d = 1 + u * u
    return (1 - u * u) / d, 2 * u / d


def angle_of(u, dps=50):
    """alpha = 2 atan(u) as an mpmath number (u a Fraction)."""
    with mpmath.workdps(dps):
        return 2 * mpmath.atan(mpmath.mpf(u.numerator) / u.denominator)


def rational_angle_in(lo, hi, rng, max_den=10 ** 6):
    """A rational u with 2 atan(u) in [lo, hi] (floats, within (-pi, pi)), drawn near a
    uniform point of the interval."""
    for _ in range(100):
        a = rng.uniform(lo, hi)
        u = Fraction(math.tan(a / 2)).limit_denominator(max_den)
        al = angle_of(u)
        if lo <= al <= hi:
            return u
    raise RuntimeError(f"no rational tangent half-angle found in [{lo}, {hi}]")


def rpr2prr_dkp(rho1, u2, u3, design=None, dps=50):
    """All real DKP solutions of the RPR-2PRR at rho1 (exact rational), alpha2 = 2 atan(u2),
    alpha3 = 2 atan(u3) (u2, u3 rationals).

    Returns [(x, y, phi, rho2, rho3, sign_detA)] as floats, phi in (-pi, pi], sorted by phi;
    sign_detA is 0 when |det A| < 1e-30 (a singular configuration).
    """
    q = {k: Fraction(v) for k, v in dict(RPR2PRR, **(design or {})).items()}
    a, b, l2, l3 = q["a"], q["b"], q["l2"], q["l3"]
    r1 = Fraction(rho1)
    c2, s2 = _cos_sin(Fraction(u2))
    c3, s3 = _cos_sin(Fraction(u3))
    y = l2 * s2
    C = l3 * c3
    A = a + b
    P = flint.fmpq_poly
    one_p = P([1, 0, 1])                       # 1 + t^2
    one_m = P([1, 0, -1])                      # 1 - t^2
    e1 = _fq(C) * one_p - _fq(A) * one_m
    e2 = _fq(y) * one_p - _fq(2 * a) * P([0, 1])
    poly = e1 * e1 + e2 * e2 - _fq(r1 * r1) * one_p * one_p
    if poly.is_zero():
        raise ValueError("degenerate input: the DKP polynomial vanishes identically")
    roots = []
    if poly.degree() > 0:
        g = poly.gcd(poly.derivative())
        sq = poly if g.degree() <= 0 else divmod(poly, g)[0]
        old = flint.ctx.prec
        flint.ctx.prec = 4 * dps
        try:
            balls = [c.real for c, _ in sq.complex_roots() if c.imag.is_zero()]
        finally:
            flint.ctx.prec = old
        # polish each certified isolating ball with Newton at dps + 20 digits; the result
        # must stay in its ball (the ball holds exactly one root)
        coeffs = [Fraction(int(c.p), int(c.q)) for c in sq.coeffs()]
        with mpmath.workdps(dps + 20):
            cf = [mpmath.mpf(c.numerator) / c.denominator for c in reversed(coeffs)]
            dcf = [c * k for c, k in zip(cf[:-1], range(len(cf) - 1, 0, -1))]
            for r in balls:
                m, e = r.mid().man_exp()
                rad = mpmath.mpf(r.rad().mid().str(30, radius=False))
                t0 = mpmath.mpf((int(m), int(e)))
                t = t0
                for _ in range(8):
                    t = t - mpmath.polyval(cf, t) / mpmath.polyval(dcf, t)
                if not abs(t - t0) <= rad + mpmath.mpf(10) ** -(dps + 10) * (1 + abs(t0)):
                    raise AssertionError("Newton left the isolating ball")
                roots.append(t)
    lead = poly.coeffs()[4] if poly.degree() >= 4 else flint.fmpq(0)
    sols = []
    with mpmath.workdps(dps):
        mp = lambda v: mpmath.mpf(v.numerator) / v.denominator  # noqa: E731
        a_, b_, l2_, l3_, r1_ = mp(a), mp(b), mp(l2), mp(l3), mp(r1)
        c2_, s2_, c3_, s3_ = mp(c2), mp(s2), mp(c3), mp(s3)
        phis = [2 * mpmath.atan(t) for t in roots] + ([+mpmath.pi] if lead == 0 else [])
        for ph in phis:
            cp, sp = mpmath.cos(ph), mpmath.sin(ph)
            yy = l2_ * s2_
            xx = l3_ * c3_ - b_ * cp
            rho2 = xx - l2_ * c2_
            rho3 = yy + b_ * sp - l3_ * s3_
            F = [rho2 + l2_ * c2_ - xx, l2_ * s2_ - yy,
                 (xx - a_ * cp) ** 2 + (yy - a_ * sp) ** 2 - r1_ ** 2,
                 l3_ * c3_ - b_ * cp - xx, rho3 + l3_ * s3_ - b_ * sp - yy]
            res = max(abs(f) for f in F)
            if not res < mpmath.mpf(10) ** (-(dps // 2)):
                raise AssertionError(f"RPR-2PRR DKP residual {res} at phi = {ph}")
            # dF/d(x, y, phi, rho2, rho3), row by row
            J = mpmath.matrix([
                [-1, 0, 0, 1, 0],
                [0, -1, 0, 0, 0],
                [2 * (xx - a_ * cp), 2 * (yy - a_ * sp),
                 2 * (xx - a_ * cp) * a_ * sp - 2 * (yy - a_ * sp) * a_ * cp, 0, 0],
                [-1, 0, b_ * sp, 0, 0],
                [0, -1, -b_ * cp, 0, 1]])
            d = mpmath.det(J)
            sg = 0 if abs(d) < mpmath.mpf(10) ** -30 else (1 if d > 0 else -1)
            sols.append((float(xx), float(yy), float(ph), float(rho2), float(rho3), sg))
    sols.sort(key=lambda s: s[2])
    return sols
