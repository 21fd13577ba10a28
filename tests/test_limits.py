"""``kinematics.Limits.test`` (joint and pose limits of trajectories, angles modulo 2 pi) runs
the project's one modulo-2 pi box test (``solve_kernels.inside_mod`` / ``disjoint_mod``).

The oracle is exact: float bounds are rationals (``Fraction``), a limit ``c + p pi`` (``c``,
``p`` rational) is compared through a rational enclosure of pi 1e-70 wide, and every
comparison the oracle makes is asserted decided by it. Cases: limits straddling the seam
+-pi, enclosures on both sides of it and across it, the same enclosures many turns away
(up to 10^6 turns), one-turn ranges, huge, infinite and NaN bounds.
"""

import math
from fractions import Fraction

import mpmath
import numpy as np
import sympy

from intervalws.kinematics import Limits

with mpmath.workdps(90):
    PI_LO = Fraction(str(mpmath.nstr(mpmath.pi - mpmath.mpf(10) ** -75, 85)))
    PI_HI = Fraction(str(mpmath.nstr(mpmath.pi + mpmath.mpf(10) ** -75, 85)))
assert PI_LO < Fraction(math.pi) + Fraction(1, 10 ** 15) and PI_HI - PI_LO < Fraction(1, 10 ** 70)


def _sign(x, c, p):
    """Sign of ``x - (c + p pi)`` (x, c, p rationals), decided by the enclosure of pi."""
    a, b = x - c - p * PI_LO, x - c - p * PI_HI
    assert (a > 0) == (b > 0) and (a < 0) == (b < 0), "oracle undecided"
    return (a > 0) - (a < 0)


def _k_near(x, c, p):
    """The integers k that can put ``x`` within a turn of ``c + p pi + 2 pi k``."""
    k = math.floor((x - c - p * PI_LO) / (2 * PI_LO))
    return range(k - 2, k + 3)


def exact(a, b, L, H, periodic):
    """(inside, meets) of [a, b] and the limits [L, H] (each a pair (c, p): c + p pi),
    modulo 2 pi when periodic: inside at every point, or at some point."""
    a, b = Fraction(a), Fraction(b)
    (cl, pl), (ch, ph) = L, H
    if periodic and _sign(ch - cl, 0, pl - ph + 2) >= 0:     # H - L >= 2 pi: a whole turn
        return True, True
    ks = sorted(set(_k_near(a, cl, pl)) | set(_k_near(b, ch, ph))) if periodic else [0]
    inside = any(_sign(a, cl, pl + 2 * k) >= 0 and _sign(b, ch, ph + 2 * k) <= 0 for k in ks)
    meets = any(_sign(a, ch, ph + 2 * k) <= 0 and _sign(b, cl, pl + 2 * k) >= 0 for k in ks)
    return inside, meets


def _limits(lo, hi, periodic=True):
    """Limits of one coordinate ``q`` between the sympy constants ``lo`` and ``hi``, and
    their exact (c, p) forms."""
    lim = Limits(["q"], {"q": (sympy.sympify(lo), sympy.sympify(hi))}, {"q"} if periodic else ())
    forms = []
    for s in (lo, hi):
        e = sympy.sympify(s)
        p = e.coeff(sympy.pi)
        c = sympy.nsimplify(e - p * sympy.pi)
        forms.append((Fraction(str(sympy.Rational(c))), Fraction(str(sympy.Rational(p)))))
    return lim, forms


def _seam_enclosures(rng, n):
    """Enclosures near +-pi, across it, near the limit ends, and the same shifted by whole
    float turns (up to 10^6)."""
    c = rng.choice([math.pi, -math.pi, 3 * math.pi / 4, 5 * math.pi / 4, -3 * math.pi / 4,
                    -5 * math.pi / 4, 0.0], n) + rng.uniform(-1, 1, n) * rng.choice(
        [0.0, 1e-12, 1e-9, 1e-6, 1e-2, 0.5], n)
    w = rng.choice([0.0, 1e-12, 1e-8, 1e-3, 0.3, 2.0], n) * rng.uniform(0, 1, n)
    turns = rng.choice([0, 1, -1, 3, -7, 1000, -10 ** 6], n)
    a = c - w * rng.uniform(0, 1, n) + turns * 2 * math.pi
    return a, a + w


def _check(lim, forms, periodic, a, b):
    ins, out = lim.test(a[None, :], b[None, :])
    n_in = n_out = 0
    for i in range(a.size):
        inside, meets = exact(a[i], b[i], forms[0], forms[1], periodic)
        assert not (ins[i] and not inside), (forms, a[i], b[i])       # sound
        assert not (out[i] and meets), (forms, a[i], b[i])            # sound
        n_in += bool(ins[i])
        n_out += bool(out[i])
    return ins, out, n_in, n_out


def test_seam_cases_against_exact_rationals():
    """Limits straddling +pi ([3 pi/4, 5 pi/4]) and -pi, a limit ending on the seam, a
    whole turn: every answer holds exactly; enclosures clear of the limit ends by 1e-7 (after
    their turns are removed exactly) are decided."""
    rng = np.random.default_rng(11)
    a, b = _seam_enclosures(rng, 600)
    for lo, hi in (("3*pi/4", "5*pi/4"), ("-5*pi/4", "-3*pi/4"), ("-pi/2", "pi"),
                   ("1", "5"), ("-pi", "pi")):
        lim, forms = _limits(lo, hi)
        ins, out, n_in, n_out = _check(lim, forms, True, a, b)
        L = forms[0][0] + forms[0][1] * PI_LO
        H = forms[1][0] + forms[1][1] * PI_LO
        for i in range(a.size):
            k = round((a[i] + b[i]) / 2 / (2 * math.pi))
            # the enclosure brought back near 0 with the exact 2 pi k (1e-60 error)
            x0 = Fraction(a[i]) - 2 * k * PI_LO
            x1 = Fraction(b[i]) - 2 * k * PI_LO
            if abs(x1 - x0) > 4:
                continue
            d = min(abs(x - e - 2 * j * PI_LO) for x in (x0, x1) for e in (L, H)
                    for j in (-1, 0, 1))
            if d > Fraction(1, 10 ** 7):
                inside, meets = exact(a[i], b[i], forms[0], forms[1], True)
                assert ins[i] == inside and out[i] == (not meets), (lo, hi, a[i], b[i])
        if hi == "pi" and lo == "-pi":
            assert ins.all() and not out.any()
        else:
            assert n_in > 50 and n_out > 50, (lo, hi, n_in, n_out)


def test_touching_the_seam_and_many_turns():
    """Limits [-pi, 0], enclosures ending on the seam (the float pi is 1.2e-16 below pi:
    exactly, [3, float pi] misses the limits by that much) are never decided the wrong way;
    1, 12 and 10^6 turns away the clear cases get the answers they get without a turn."""
    lim, forms = _limits("-pi", "0")
    cases = [(-3.0, -2.0), (1.0, 2.0), (-math.pi, -3.0), (3.0, math.pi), (-0.1, 0.1),
             (math.pi - 1e-6, math.pi), (-math.pi, -math.pi + 1e-12)]
    for k in (0, 1, -1, 12, 10 ** 6, -10 ** 6):
        s = k * 2 * math.pi
        a = np.array([c[0] + s for c in cases])
        b = np.array([c[1] + s for c in cases])
        ins, out, _, _ = _check(lim, forms, True, a, b)
        assert ins[0] and out[1], k                # clear: inside, outside after k turns
        assert not out[4] and not ins[4]           # across 0: meets, not inside


def test_huge_infinite_and_nan_bounds():
    """An angle's enclosure with huge (>= 2^50), infinite or NaN bounds is never proven
    inside nor outside; a length's is compared exactly (a huge value is outside)."""
    lim, forms = _limits("-pi/2", "pi/2")
    bad = [(1e15, 1e15 + 1.0), (2.0 ** 52, 2.0 ** 52), (1e300, 1e300), (-np.inf, 0.1),
           (0.0, np.inf), (np.nan, 0.1), (0.1, np.nan), (-np.inf, np.inf)]
    a = np.array([v[0] for v in bad])
    b = np.array([v[1] for v in bad])
    ins, out = lim.test(a[None, :], b[None, :])
    assert not ins.any() and not out.any(), (ins, out)
    lin, lforms = _limits("0", "2", periodic=False)
    ins, out = lin.test(np.array([[1e300, 0.5, 2.5, np.nan]]), np.array([[2e300, 1.0, 3.0, 1.0]]))
    assert ins.tolist() == [False, True, False, False]
    assert out.tolist() == [True, False, True, False]
    _check(lin, lforms, False, np.array([1e300, 0.5, 2.5]), np.array([2e300, 1.0, 3.0]))


def test_several_coordinates_inside_all_outside_any():
    """(n, N) enclosures: inside when every coordinate is, outside when one is."""
    lim = Limits(["q", "r"], {"q": (-sympy.pi / 2, sympy.pi / 2), "r": (0, 1)}, {"q"})
    lo = np.array([[0.1, 0.1 + 2 * math.pi, 2.0, 0.1], [0.2, 0.2, 0.2, 1.5]])
    hi = lo + 0.1
    ins, out = lim.test(lo, hi)
    assert ins.tolist() == [True, True, False, False]
    assert out.tolist() == [False, False, True, True]
    e_in, e_out = lim.test(np.empty((2, 0)), np.empty((2, 0)))
    assert e_in.shape == (0,) and e_out.shape == (0,)


def test_one_enclosure_no_warning():
    """One enclosure (N = 1, as ``continuation.within_limits`` asks): the answer, and no
    numpy FutureWarning about broadcast views handed to numba."""
    import warnings
    lim = Limits(["q", "r"], {"q": (-sympy.pi / 2, sympy.pi / 2), "r": (0, 1)}, {"q"})
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ins, out = lim.test(np.array([[0.1], [0.2]]), np.array([[0.2], [0.3]]))
    assert ins.tolist() == [True] and out.tolist() == [False]
