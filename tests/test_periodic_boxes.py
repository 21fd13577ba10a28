"""The one modulo-2 pi box test (``intervalws.solve_kernels``): ``disjoint_mod``,
``inside_mod`` and ``shift_inside``, used by the solver (distinct sheets, covered boxes),
by the sheet graph of ``aspects`` and by ``assembly``.

The oracle is exact: float bounds are rationals (``Fraction``), and 2 pi is enclosed by two
rationals 1e-60 apart (mpmath at 80 digits), so every answer about ``B + 2 pi k`` is decided
exactly (no float bound of these tests lies within 1e-50 of a multiple of 2 pi from another).
A "disjoint" or "inside" answer of the function must be true for the oracle (soundness); an
answer left unproven must be a case within ``SHIFT_TOL``-ish distance of the boundary
(tightness).
"""

import math
from fractions import Fraction

import mpmath
import numpy as np
import pytest

from intervalws.solve_kernels import (SHIFT_TOL, covered_by_sheets, disjoint_mod,
                                      distinct_sheets, inside_mod, shift_inside, shift_tol)

TWO_PI = 2 * math.pi
with mpmath.workdps(80):
    _tp = mpmath.mpf(2) * mpmath.pi
    TP_LO = Fraction(str(mpmath.nstr(_tp - mpmath.mpf(10) ** -62, 75)))
    TP_HI = Fraction(str(mpmath.nstr(_tp + mpmath.mpf(10) ** -62, 75)))
assert Fraction(TWO_PI) < TP_LO < TP_HI < TP_LO + Fraction(1, 10 ** 60)  # float 2 pi: below


def _k_range(num_lo, num_hi):
    """Integers k with num_lo / (2 pi) <= k <= num_hi / (2 pi), decided with the rational
    enclosure of 2 pi: (kmin, kmax), empty when kmin > kmax."""
    def q_bounds(num):
        if num == 0:
            return Fraction(0), Fraction(0)
        a, b = num / TP_LO, num / TP_HI
        return min(a, b), max(a, b)
    lo_a, lo_b = q_bounds(num_lo)
    hi_a, hi_b = q_bounds(num_hi)
    kmin = math.ceil(lo_a)
    kmax = math.floor(hi_b)
    # undecided only when an endpoint quotient straddles an integer (never in these tests)
    assert math.ceil(lo_a) == math.ceil(lo_b) or lo_a == lo_b, "oracle undecided"
    assert math.floor(hi_a) == math.floor(hi_b) or hi_a == hi_b, "oracle undecided"
    return kmin, kmax


def meets_exact(alo, ahi, blo, bhi, periodic):
    """[alo, ahi] meets [blo, bhi] + 2 pi k for some integer k (k = 0 when not periodic)."""
    alo, ahi, blo, bhi = (Fraction(float(v)) for v in (alo, ahi, blo, bhi))
    if not periodic:
        return blo <= ahi and alo <= bhi
    kmin, kmax = _k_range(alo - bhi, ahi - blo)
    return kmin <= kmax


def inside_exact(alo, ahi, blo, bhi, periodic):
    """[alo, ahi] ⊂ [blo, bhi] + 2 pi k for some integer k (k = 0 when not periodic)."""
    alo, ahi, blo, bhi = (Fraction(float(v)) for v in (alo, ahi, blo, bhi))
    if not periodic:
        return blo <= alo and ahi <= bhi
    kmin, kmax = _k_range(ahi - bhi, alo - blo)
    return kmin <= kmax


def gap_exact(alo, ahi, blo, bhi, periodic):
    """Distance between [alo, ahi] and the nearest [blo, bhi] + 2 pi k (0 when they meet),
    in rationals (2 pi taken as TP_LO: 1e-60 off, far below the 1e-8 it is compared with)."""
    if meets_exact(alo, ahi, blo, bhi, periodic):
        return 0.0
    alo, ahi, blo, bhi = (Fraction(float(v)) for v in (alo, ahi, blo, bhi))
    ks = [0] if not periodic else range(-8, 9)
    return float(min(max(blo + k * TP_LO - ahi, alo - (bhi + k * TP_LO)) for k in ks))


def slack_exact(alo, ahi, blo, bhi, periodic):
    """How much [alo, ahi] could grow on each side and stay inside some [blo, bhi] + 2 pi k
    (negative when it is inside none), in rationals as ``gap_exact``."""
    alo, ahi, blo, bhi = (Fraction(float(v)) for v in (alo, ahi, blo, bhi))
    ks = [0] if not periodic else range(-8, 9)
    return float(max(min(alo - (blo + k * TP_LO), (bhi + k * TP_LO) - ahi) for k in ks))


def _periodic_pairs(rng, n):
    """Interval pairs on a circle: near the seam (+-pi), straddling it, exactly one or
    several turns apart (the float 2 pi k added), and random."""
    pairs = []
    for _ in range(n):
        kind = rng.integers(6)
        w1, w2 = rng.uniform(0, 1.0, 2) * rng.choice([1e-12, 1e-9, 1e-6, 1e-3, 1.0])
        turns = float(rng.integers(-3, 4))
        if kind == 0:          # a box ending at +pi, the other starting at -pi (touching)
            a = (math.pi - w1, math.pi)
            b = (-math.pi, -math.pi + w2)
        elif kind == 1:        # straddling the seam
            c = math.pi + rng.uniform(-0.2, 0.2)
            a = (c - w1, c + w1)
            c2 = c - TWO_PI + rng.uniform(-1, 1) * rng.choice([1e-12, 1e-8, 1e-4, 0.3])
            b = (c2 - w2, c2 + w2)
        elif kind == 2:        # the same box several turns away, moved a little
            lo = rng.uniform(-4, 4)
            d = rng.uniform(-1, 1) * rng.choice([0.0, 1e-13, 1e-10, 1e-7, 1e-3])
            a = (lo, lo + w1)
            b = (lo + turns * TWO_PI + d, lo + turns * TWO_PI + d + w2)
        elif kind == 3:        # a small box inside a larger one, some turns away
            lo = rng.uniform(-4, 4)
            a = (lo, lo + w1)
            e1, e2 = rng.uniform(-1, 1, 2) * rng.choice([1e-12, 1e-9, 1e-6, 1e-2])
            b = (lo + turns * TWO_PI - abs(e1), lo + w1 + turns * TWO_PI + e2)
        elif kind == 4:        # touching after one turn
            lo = rng.uniform(-4, 4)
            a = (lo, lo + w1)
            b = (lo + w1 + TWO_PI, lo + w1 + TWO_PI + w2)
        else:
            a = tuple(sorted(rng.uniform(-12, 12, 2)))
            b = tuple(sorted(rng.uniform(-12, 12, 2)))
        a = (min(a), max(a))
        b = (min(b), max(b))
        if rng.integers(2):
            a, b = b, a
        pairs.append((a, b))
    return pairs


def test_one_coordinate_against_the_exact_oracle():
    """Random interval pairs on a circle (touching the seam, straddling it, several turns
    apart): "disjoint" and "inside" hold exactly whenever claimed, and are claimed whenever
    the exact gap (or slack) exceeds 1e-8."""
    rng = np.random.default_rng(5)
    pairs = _periodic_pairs(rng, 3000)
    A = np.array([p[0] for p in pairs])
    Bx = np.array([p[1] for p in pairs])
    t = [TWO_PI]
    dis = disjoint_mod(A[:, :1], A[:, 1:], Bx[:, :1], Bx[:, 1:], t)
    ins = inside_mod(A[:, :1], A[:, 1:], Bx[:, :1], Bx[:, 1:], t)
    n_dis = n_ins = n_close = 0
    for r, ((alo, ahi), (blo, bhi)) in enumerate(pairs):
        meets = meets_exact(alo, ahi, blo, bhi, True)
        inside = inside_exact(alo, ahi, blo, bhi, True)
        assert not (dis[r] and meets), (r, alo, ahi, blo, bhi)          # sound
        assert not (ins[r] and not inside), (r, alo, ahi, blo, bhi)     # sound
        if not meets:
            if gap_exact(alo, ahi, blo, bhi, True) > 1e-8:
                assert dis[r], (r, alo, ahi, blo, bhi)                  # tight
            else:
                n_close += 1
        if inside and slack_exact(alo, ahi, blo, bhi, True) > 1e-8:
            assert ins[r], (r, alo, ahi, blo, bhi)
        n_dis += bool(dis[r])
        n_ins += bool(ins[r])
    # every kind of case occurs
    assert n_dis > 300 and n_ins > 300 and n_close > 30, (n_dis, n_ins, n_close)


def test_boxes_touching_the_period():
    """A box ending at pi and one starting at -pi touch on the circle (the float pi is below
    pi, so they are in fact 2.4e-16 apart): never called disjoint; a box ending 1e-6 short
    of the seam is."""
    t = [TWO_PI]
    assert not disjoint_mod([3.0], [math.pi], [-math.pi], [-3.0], t)
    assert not meets_exact(3.0, math.pi, -math.pi, -3.0, True)     # exactly: a tiny gap
    assert disjoint_mod([3.0], [math.pi - 1e-6], [-math.pi], [-3.0], t)
    # touching after exactly one float turn: lo + 2 pi is within 1e-15 of the other's bound
    lo = 1.25
    assert not disjoint_mod([lo - 0.5], [lo], [lo + TWO_PI], [lo + TWO_PI + 0.5], t)
    assert not inside_mod([lo - 0.5], [lo], [lo + TWO_PI - 0.5], [lo + TWO_PI], t)
    assert inside_mod([lo - 0.5], [lo], [lo + TWO_PI - 0.6], [lo + TWO_PI + 0.1], t)


def test_boxes_straddling_the_period():
    """[3.0, 3.3] straddles pi; [-3.2, -3.0] + 2 pi = [3.08.., 3.28..] lies inside it."""
    t = [TWO_PI]
    assert not disjoint_mod([3.0], [3.3], [-3.2], [-3.0], t)
    assert inside_mod([-3.2], [-3.0], [3.0], [3.3], t)
    assert not inside_mod([3.0], [3.3], [-3.2], [-3.0], t)
    assert inside_exact(-3.2, -3.0, 3.0, 3.3, True)


def test_boxes_several_turns_away():
    """Boxes 2, 3 and 5 turns apart are the same boxes modulo 2 pi (a test with shifts by
    -1, 0, +1 turn only would call them disjoint)."""
    t = [TWO_PI]
    for k in (2, -3, 5):
        s = k * TWO_PI
        assert not disjoint_mod([0.1], [0.2], [0.1 + s], [0.2 + s], t)
        assert inside_mod([0.1], [0.2], [0.05 + s], [0.25 + s], t)
        assert not inside_mod([0.1], [0.2], [0.1 + s], [0.2 + s], t)  # no room for rounding
        assert disjoint_mod([0.1], [0.2], [0.3 + s], [0.4 + s], t)


def test_non_periodic_coordinates_compare_exactly():
    """Period 0: only k = 0, no tolerance: touching intervals meet, the next double apart
    does not; containment is exact."""
    z = [0.0]
    assert not disjoint_mod([0.0], [1.0], [1.0], [2.0], z)
    assert disjoint_mod([0.0], [1.0], [np.nextafter(1.0, 2.0)], [2.0], z)
    assert inside_mod([0.5], [1.0], [0.0], [1.0], z)
    assert not inside_mod([0.5], [np.nextafter(1.0, 2.0)], [0.0], [1.0], z)
    # far apart by one period: not the same on a line
    assert disjoint_mod([0.1], [0.2], [0.1 + TWO_PI], [0.2 + TWO_PI], z)


def test_boxes_are_products_each_coordinate_with_its_own_turn():
    """Two periodic coordinates and a length: the boxes meet when every coordinate meets for
    some turn of its own, here +1 turn in the first and -2 in the second."""
    t = [TWO_PI, TWO_PI, 0.0]
    alo, ahi = np.array([0.1, 0.1, 0.0]), np.array([0.2, 0.2, 1.0])
    blo = alo + [TWO_PI, -2 * TWO_PI, 0.5]
    bhi = ahi + [TWO_PI, -2 * TWO_PI, 0.5]
    assert not disjoint_mod(alo, ahi, blo, bhi, t)
    assert disjoint_mod(alo, ahi, blo, bhi + [0, 0, 0], [TWO_PI, 0.0, 0.0])
    assert inside_mod(alo + 0.01, ahi - [0.01, 0.01, 0.6], blo - [0, 0, 0.5], bhi, t)
    # rows are boxes, broadcast against one box
    rows = np.vstack([alo, alo + [0, 0, 5.0]])
    res = disjoint_mod(rows, rows + [0.1, 0.1, 1.0], blo, bhi, t)
    assert res.tolist() == [False, True]


def test_wide_huge_and_non_finite_bounds_stay_unproven():
    """An interval as wide as the period covers the circle; huge or infinite bounds are not
    compared modulo 2 pi (no answer is proved, nothing raises)."""
    t = [TWO_PI]
    assert not disjoint_mod([-4.0], [4.0], [10.0], [10.1], t)
    assert not inside_mod([-4.0], [4.0], [-4.0 + TWO_PI], [3.0 + TWO_PI], t)
    for v in (1e300, np.inf, np.nan):
        assert not disjoint_mod([0.0], [0.1], [v], [v], t)
        assert not inside_mod([v], [v], [0.0], [1.0], t)
    # a huge but finite box is still compared exactly without the period shift
    assert disjoint_mod([0.0], [0.1], [1e300], [2e300], [0.0])


def test_shift_tol_bounds_the_rounding_of_a_shifted_bound():
    """|fl(x + fl(k * fl(2 pi))) - (x + 2 pi k)| < shift_tol(x, s) / 2 for magnitudes up to
    1e12 and |k| up to 1e6 (exact rational check)."""
    rng = np.random.default_rng(3)
    xs = rng.uniform(-1, 1, 400) * 10.0 ** rng.integers(-3, 13, 400)
    ks = rng.integers(-10 ** rng.integers(0, 7, 400), 10 ** rng.integers(0, 7, 400) + 1)
    worst = 0.0
    for x, k in zip(xs, ks):
        s = float(k) * TWO_PI
        y = x + s
        err = max(abs(Fraction(y) - (Fraction(x) + int(k) * TP_LO)),
                  abs(Fraction(y) - (Fraction(x) + int(k) * TP_HI)))
        tol = float(shift_tol(x, s))
        assert err < Fraction(tol) / 2, (x, k, float(err), tol)
        worst = max(worst, float(err) / tol)
    assert float(shift_tol(3.0, TWO_PI)) == SHIFT_TOL
    assert worst > 0


def test_shift_inside_lies_inside_the_exact_shifted_box():
    """The inward-rounded shift of [lo, hi] by k turns lies inside [lo, hi] + 2 pi k
    exactly, within 2 SHIFT_TOL of it; k = 0 leaves the box unchanged."""
    rng = np.random.default_rng(8)
    lo = rng.uniform(-4, 4, (200, 2))
    hi = lo + rng.uniform(0, 1, (200, 2))
    k = rng.integers(-3, 4, (200, 2))
    slo, shi = shift_inside(lo, hi, k, [TWO_PI, 0.0])
    assert np.array_equal(slo[:, 1], lo[:, 1]) and np.array_equal(shi[:, 1], hi[:, 1])
    for r in range(200):
        a, b, kk = lo[r, 0], hi[r, 0], int(k[r, 0])
        if kk == 0:
            assert slo[r, 0] == a and shi[r, 0] == b
            continue
        # [kk TP_LO, kk TP_HI] (or the reverse for kk < 0) encloses 2 pi kk
        assert Fraction(slo[r, 0]) > Fraction(a) + max(kk * TP_LO, kk * TP_HI)
        assert Fraction(shi[r, 0]) < Fraction(b) + min(kk * TP_LO, kk * TP_HI)
        assert slo[r, 0] - (a + kk * TWO_PI) < 2 * SHIFT_TOL
        assert (b + kk * TWO_PI) - shi[r, 0] < 2 * SHIFT_TOL


def test_sheet_kernels_use_the_same_tests():
    """``distinct_sheets`` accepts a candidate exactly when its K and C are disjoint modulo
    2 pi from every existing sheet's C and K; ``covered_by_sheets`` flags a box exactly when
    it is inside some sheet's C modulo 2 pi."""
    rng = np.random.default_rng(21)
    period = np.array([0.0, TWO_PI])
    m, S, n = 2, 5, 300
    slo = np.vstack([rng.uniform(0, 10, S), rng.uniform(-3.5, 3.0, S)])
    shi = slo + np.vstack([rng.uniform(0.5, 2, S), rng.uniform(0.1, 0.8, S)])
    sklo, skhi = slo + 0.1 * (shi - slo), shi - 0.1 * (shi - slo)
    start, stop = np.array([0]), np.array([S])
    for trial in range(n):
        clo = np.vstack([rng.uniform(0, 10, 1), rng.uniform(-3.5, 3.5, 1)])
        clo[1] += TWO_PI * rng.integers(-1, 2)
        chi = clo + np.vstack([rng.uniform(0.01, 1, 1), rng.uniform(0.01, 0.5, 1)])
        cklo, ckhi = clo + 0.25 * (chi - clo), chi - 0.25 * (chi - clo)
        acc = np.zeros(1, np.bool_)
        distinct_sheets(np.zeros(1, np.int64), clo, chi, cklo, ckhi, start, stop, slo, shi,
                        sklo, skhi, acc, period)
        want = all(disjoint_mod(cklo[:, 0], ckhi[:, 0], slo[:, s], shi[:, s], period)
                   and disjoint_mod(sklo[:, s], skhi[:, s], clo[:, 0], chi[:, 0], period)
                   for s in range(S))
        assert acc[0] == want
        cov = np.zeros(1, np.bool_)
        covered_by_sheets(np.zeros(1, np.int64), cklo, ckhi, start, stop, slo, shi, cov,
                          period)
        assert cov[0] == any(inside_mod(cklo[:, 0], ckhi[:, 0], slo[:, s], shi[:, s], period)
                             for s in range(S))


@pytest.mark.parametrize("k", [-1, 1])
def test_the_old_one_turn_tests_give_the_same_answers(k):
    """In the solver's domain (the circle widened by pi/16 each side) the new tests answer as
    the former ``solve._disj`` / ``solve._covered`` (shifts by -1, 0, +1 turn, SHIFT_TOL):
    the maps stay bit-identical."""
    rng = np.random.default_rng(40 + k)
    D = math.pi + math.pi / 16
    t = TWO_PI

    def old_apart(alo, ahi, blo, bhi):
        if ahi < blo or alo > bhi:
            return ((ahi < blo + t - SHIFT_TOL or alo > bhi + t + SHIFT_TOL)
                    and (ahi < blo - t - SHIFT_TOL or alo > bhi - t + SHIFT_TOL))
        return False

    def old_within(plo, phi, slo, shi):
        if not (plo < slo or phi > shi):
            return True
        return ((plo >= slo + t + SHIFT_TOL and phi <= shi + t - SHIFT_TOL)
                or (plo >= slo - t + SHIFT_TOL and phi <= shi - t - SHIFT_TOL))

    for _ in range(4000):
        a = np.sort(rng.uniform(-D, D, 2))
        b = np.sort(rng.uniform(-D, D, 2))
        if rng.integers(3) == 0:        # near-touching across the seam
            b = np.array([a[1] + k * t, a[1] + k * t + rng.uniform(0, 0.3)])
            b += rng.choice([0.0, 1e-16, -1e-16, 1e-9, -1e-9, 2e-9])
            b = np.clip(b, -D, D)
        assert disjoint_mod(a[:1], a[1:], b[:1], b[1:], [t]) == old_apart(*a, *b)
        assert inside_mod(a[:1], a[1:], b[:1], b[1:], [t]) == old_within(*a, *b)


def test_single_box_gives_no_numpy_warning():
    """One box against many, or one against one: the wrappers hand numba copies, not
    broadcast views (numpy warns, FutureWarning, when numba types a broadcast view)."""
    import warnings
    from intervalws.solve_kernels import disjoint_mod, inside_mod
    two_pi = 2 * np.pi
    with warnings.catch_warnings():
        warnings.simplefilter("error", FutureWarning)
        d = disjoint_mod(np.array([0.0, 0.0]), np.array([1.0, 1.0]),
                         np.array([[2.0, 2.0]]), np.array([[3.0, 3.0]]), np.array([0.0, two_pi]))
        i = inside_mod([0.0, 0.0], [1.0, 1.0], [-1.0, -1.0], [2.0, 2.0], 0.0)
    assert d.tolist() == [True]
    assert bool(i)
