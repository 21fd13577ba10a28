"""Soundness tests of the scalar interval kernels (``intervalws.interval``)."""

import math
from fractions import Fraction

from intervalws import interval as I

INF = math.inf


def _encloses(r, v):
    lo, hi = r
    assert not (math.isnan(lo) or math.isnan(hi)) and lo <= hi
    return (lo == -INF or Fraction(lo) <= v) and (hi == INF or Fraction(hi) >= v)


def test_div_nan_corner_regression():
    """inf / inf corners (NaN in IEEE) must not be dropped: [1, inf] / [-inf, -1] holds
    1e300 / -1 = -1e300 (the kernel used to return about [-1, 0])."""
    cases = [
        ((1.0, INF), (-INF, -1.0), (1e300, -1.0)),
        ((1.0, INF), (-INF, -1.0), (1.0, -1e300)),
        ((0.0, INF), (-INF, -1.0), (1e300, -1.0)),
        ((-805.0, INF), (-INF, -1.7976931348623157e308), (1e220, -1.7976931348623157e308)),
        ((-INF, -1.0), (1.0, INF), (-1e300, 1.0)),
        ((1.0, INF), (1.0, INF), (1e300, 1.0)),
        ((1.0, INF), (1.0, INF), (1.0, 1e300)),
        ((-INF, -1.0), (-INF, -1.0), (-1e300, -1.0)),
        ((-INF, -1.0), (-INF, -1.0), (-1.0, -1e300)),
        ((-INF, INF), (1.0, INF), (-1e300, 1.0)),
        ((2.0, INF), (3.0, INF), (1e308, 3.0)),
    ]
    for (a, b), (c, d), (u, v) in cases:
        assert _encloses(I.i_div(a, b, c, d), Fraction(u) / Fraction(v)), (a, b, c, d, u, v)
    # and still tight where the quotient set is a half-line
    lo, hi = I.i_div(-INF, -1.0, -INF, -1.0)
    assert -1e-300 < lo <= 0.0 and hi == INF
    lo, hi = I.i_div(1.0, INF, -INF, -1.0)
    assert lo == -INF and 0.0 <= hi < 1e-300
