"""Scalar interval kernels with outward rounding (numba ``@njit``).

Every function takes the bounds of its operands as plain floats and returns the bounds of an
enclosure as a tuple ``(lo, hi)``. An interval is the closed set ``{x : lo <= x <= hi}``;
``-inf``/``+inf`` bounds are allowed. The empty set never occurs as an operand; ``i_intersect``
may return ``lo > hi`` to say "empty".

Outward rounding
----------------
Numba has no control of the rounding mode, and LLVM assumes round-to-nearest. Each computed
bound is therefore widened after the fact (DESIGN §2): a lower bound ``x`` becomes
``x - (|x| + 1e-300) * 2**-51`` (FLINT's ``double_interval`` rule), which moves it down by at
least one ulp, covers the half-ulp rounding error of the operation that produced ``x``, the
rounding of the correction itself, and underflow. A NaN bound (``inf - inf``) becomes
``-inf``/``+inf``; an overflowed ``+inf`` lower bound becomes ``DBL_MAX``.

Elementary functions (``sin``, ``cos``, ``exp``, ``log``) are not correctly rounded by libm: their
bounds get a wider pad (``2**-48`` relative, i.e. several ulps). ``sqrt`` is correctly rounded
by IEEE 754, so it gets the ordinary widening.

Domains
-------
``i_sqrt`` and ``i_log`` return a third value, a domain flag: 0 when the whole operand lies in
the domain, 1 when part of it lies outside (the result then encloses the function on the part
inside the domain), 2 when all of it lies outside (the result is meaningless). Generated
kernels report the largest flag of a box, so a caller never mistakes a clipped result for a
proof.

The module-level switch ``ROUNDING`` exists only for the test that shows the widening is
needed: ``set_rounding(False)`` is never used by the library.
"""

import math

import numpy as np

from ._numba import njit

__all__ = [
    "dn", "up", "dn_elem", "up_elem", "i_add", "i_sub", "i_neg", "i_mul", "i_sqr",
    "i_pown", "i_inv", "i_div", "i_sqrt", "i_exp", "i_log", "i_sin", "i_cos", "i_abs",
    "i_min", "i_max", "i_hull", "i_intersect", "i_add_const", "i_mul_const", "i_mid",
    "raw_kernels",
]

_REL = 2.0 ** -51          # widening of every computed bound (>= 1 ulp)
_REL_ELEM = 2.0 ** -48     # elementary functions: several ulps
_TINY = 1e-290            # _TINY * _REL is a normal number: no subnormal (slow) bounds
_MAX = 1.7976931348623157e308
_INF = math.inf
_TWO_PI = 6.283185307179586
_PI = 3.141592653589793
_HALF_PI = 1.5707963267948966


@njit
def dn(x):
    """Round a computed lower bound down (outward)."""
    if x != x:
        return -_INF
    if x == _INF:
        return _MAX
    return x - (abs(x) + _TINY) * _REL


@njit
def up(x):
    """Round a computed upper bound up (outward)."""
    if x != x:
        return _INF
    if x == -_INF:
        return -_MAX
    return x + (abs(x) + _TINY) * _REL


@njit
def dn_elem(x):
    if x != x:
        return -_INF
    if x == _INF:
        return _MAX
    return x - (abs(x) + _TINY) * _REL_ELEM


@njit
def up_elem(x):
    if x != x:
        return _INF
    if x == -_INF:
        return -_MAX
    return x + (abs(x) + _TINY) * _REL_ELEM


@njit
def i_add(a, b, c, d):
    return dn(a + c), up(b + d)


@njit
def i_add_const(a, b, clo, chi):
    return dn(a + clo), up(b + chi)


@njit
def i_sub(a, b, c, d):
    return dn(a - d), up(b - c)


@njit
def i_neg(a, b):
    return -b, -a


@njit
def _p(x, y):
    # product of two bounds; 0 * inf is 0 for interval endpoints
    r = x * y
    if r != r:
        return 0.0
    return r


@njit
def i_mul(a, b, c, d):
    p1 = _p(a, c)
    p2 = _p(a, d)
    p3 = _p(b, c)
    p4 = _p(b, d)
    lo = min(min(p1, p2), min(p3, p4))
    hi = max(max(p1, p2), max(p3, p4))
    return dn(lo), up(hi)


@njit
def i_mul_const(a, b, clo, chi):
    return i_mul(a, b, clo, chi)


@njit
def i_sqr(a, b):
    if a >= 0.0:
        return max(0.0, dn(a * a)), up(b * b)
    if b <= 0.0:
        return max(0.0, dn(b * b)), up(a * a)
    return 0.0, up(max(a * a, b * b))


@njit
def _pow_dn(x, n):
    # x >= 0, n >= 1: a lower bound of x**n
    r = x
    for _ in range(n - 1):
        r = max(0.0, dn(r * x))
    return r


@njit
def _pow_up(x, n):
    # x >= 0, n >= 1: an upper bound of x**n
    r = x
    for _ in range(n - 1):
        r = up(r * x)
    return r


@njit
def i_pown(a, b, n):
    """Integer power x**n, n >= 0."""
    if n == 0:
        return 1.0, 1.0
    if n == 1:
        return a, b
    if n == 2:
        return i_sqr(a, b)
    if n % 2 == 0:
        if a >= 0.0:
            return _pow_dn(a, n), _pow_up(b, n)
        if b <= 0.0:
            return _pow_dn(-b, n), _pow_up(-a, n)
        return 0.0, _pow_up(max(-a, b), n)
    if a >= 0.0:
        lo = _pow_dn(a, n)
    else:
        lo = -_pow_up(-a, n)
    if b >= 0.0:
        hi = _pow_up(b, n)
    else:
        hi = -_pow_dn(-b, n)
    return lo, hi


@njit
def _q_lo(x, y):
    # quotient of two bounds, for a lower bound; inf / inf (NaN) stands for quotients of
    # every magnitude in (0, inf) with the sign of x * y: its lower end is 0 or -inf
    r = x / y
    if r != r:
        return 0.0 if (x > 0.0) == (y > 0.0) else -_INF
    return r


@njit
def _q_hi(x, y):
    r = x / y
    if r != r:
        return _INF if (x > 0.0) == (y > 0.0) else 0.0
    return r


@njit
def i_div(a, b, c, d):
    """[a, b] / [c, d]; a divisor containing 0 gives the hull of the quotient set."""
    if c > 0.0 or d < 0.0:
        lo = min(min(_q_lo(a, c), _q_lo(a, d)), min(_q_lo(b, c), _q_lo(b, d)))
        hi = max(max(_q_hi(a, c), _q_hi(a, d)), max(_q_hi(b, c), _q_hi(b, d)))
        return dn(lo), up(hi)
    if a == 0.0 and b == 0.0 and not (c == 0.0 and d == 0.0):
        return 0.0, 0.0
    if c == 0.0 and d > 0.0:
        if a >= 0.0:
            return dn(a / d), _INF
        if b <= 0.0:
            return -_INF, up(b / d)
        return -_INF, _INF
    if d == 0.0 and c < 0.0:
        if a >= 0.0:
            return -_INF, up(a / c)
        if b <= 0.0:
            return dn(b / c), _INF
        return -_INF, _INF
    return -_INF, _INF


@njit
def i_inv(a, b):
    return i_div(1.0, 1.0, a, b)


@njit
def i_sqrt(a, b):
    """Square root; returns (lo, hi, flag), flag 1 when part of [a, b] is negative, 2 when all."""
    if b < 0.0:
        return 0.0, 0.0, 2
    if a < 0.0:
        return 0.0, up(math.sqrt(b)), 1
    return max(0.0, dn(math.sqrt(a))), up(math.sqrt(b)), 0


@njit
def i_exp(a, b):
    return max(0.0, dn_elem(math.exp(a))), up_elem(math.exp(b))


@njit
def i_log(a, b):
    """Natural logarithm; returns (lo, hi, flag) like ``i_sqrt`` (domain x > 0)."""
    if b <= 0.0:
        return 0.0, 0.0, 2
    if a <= 0.0:
        return -_INF, up_elem(math.log(b)), 1
    return dn_elem(math.log(a)), up_elem(math.log(b)), 0


@njit
def _contains_shift(a, b, shift):
    # is there an integer k with shift + 2 pi k in [a, b] (with a safety margin)?
    tol = (abs(a) + abs(b)) * 1e-14 + _TINY
    k = math.floor((b + tol - shift) / _TWO_PI)
    return shift + _TWO_PI * k >= a - tol


@njit
def i_cos(a, b):
    if not (b - a < 6.0):          # wide, infinite or NaN bounds
        return -1.0, 1.0
    ca = math.cos(a)
    cb = math.cos(b)
    lo = max(-1.0, dn_elem(min(ca, cb)))
    hi = min(1.0, up_elem(max(ca, cb)))
    if _contains_shift(a, b, 0.0):
        hi = 1.0
    if _contains_shift(a, b, _PI):
        lo = -1.0
    return lo, hi


@njit
def i_sin(a, b):
    if not (b - a < 6.0):
        return -1.0, 1.0
    sa = math.sin(a)
    sb = math.sin(b)
    lo = max(-1.0, dn_elem(min(sa, sb)))
    hi = min(1.0, up_elem(max(sa, sb)))
    if _contains_shift(a, b, _HALF_PI):
        hi = 1.0
    if _contains_shift(a, b, -_HALF_PI):
        lo = -1.0
    return lo, hi


@njit
def i_abs(a, b):
    if a >= 0.0:
        return a, b
    if b <= 0.0:
        return -b, -a
    return 0.0, max(-a, b)


@njit
def i_min(a, b, c, d):
    return min(a, c), min(b, d)


@njit
def i_max(a, b, c, d):
    return max(a, c), max(b, d)


@njit
def i_hull(a, b, c, d):
    return min(a, c), max(b, d)


@njit
def i_intersect(a, b, c, d):
    """Intersection; ``lo > hi`` means empty."""
    return max(a, c), min(b, d)


@njit
def i_mid(a, b):
    """A point of [a, b] (finite when possible), used by mean-value forms and Krawczyk."""
    if a == -_INF and b == _INF:
        return 0.0
    if a == -_INF:
        return b - abs(b) - 1.0
    if b == _INF:
        return a + abs(a) + 1.0
    m = 0.5 * a + 0.5 * b
    if m < a:
        return a
    if m > b:
        return b
    return m


def raw_kernels():
    """Pure-Python versions of the arithmetic kernels WITHOUT outward rounding.

    Only for the test that shows the widening does real work: they must fail some enclosure
    checks that the real kernels pass.
    """
    def r_add(a, b, c, d):
        return a + c, b + d

    def r_sub(a, b, c, d):
        return a - d, b - c

    def r_mul(a, b, c, d):
        ps = [a * c, a * d, b * c, b * d]
        ps = [0.0 if p != p else p for p in ps]
        return min(ps), max(ps)

    def r_sqr(a, b):
        if a >= 0:
            return a * a, b * b
        if b <= 0:
            return b * b, a * a
        return 0.0, max(a * a, b * b)

    def r_div(a, b, c, d):
        if c > 0 or d < 0:
            qs = [a / c, a / d, b / c, b / d]
            return min(qs), max(qs)
        return -_INF, _INF

    def r_sqrt(a, b):
        return math.sqrt(max(a, 0.0)), math.sqrt(max(b, 0.0)), 0

    return {"add": r_add, "sub": r_sub, "mul": r_mul, "sqr": r_sqr, "div": r_div,
            "sqrt": r_sqrt}


# numpy constants kept for callers that build boxes
NEG_INF = -np.inf
POS_INF = np.inf
