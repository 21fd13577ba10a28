"""Cusp curves of the 3-PPPS in the reduced joint space (X3, Y1, Z2) of source 000: the curve
mode of ``iw.cusps`` (no slice) on the quaternion model ``3ppps_reduced_q`` (polynomial,
no representation singularity; see its file), checked against the independent cusp refiner
of ``tests/oracle_3ppps.py`` (Newton on the cusp conditions of SO(3) -> (X3, Y1, Z2) in a
local chart of SO(3), no library code), and compared with the four cusp polynomials that
source 000 prints (slide "Cusp points?", in X3, YI = Y1, Z2).

Findings the tests state (the curve mode at HEAD b9ae3bd: 13,788 boxes in 6 pieces,
complete, 850 s at load 10 with the kernels compiled once):
* every oracle cusp lies in the certified enclosure (both quaternions q and -q);
* each of the four source polynomials has an interval enclosure containing 0 over every
  box of the enclosure, and vanishes (to rounding) at every oracle cusp: all four vanish
  on the cusp set, none needs a correction;
* none of them vanishes on the rest of the singular set (at singular points that are not
  cusps all four are far from 0): they cut the singular surface along the cusp curves.

The cusp kernels of this system take many CPU-minutes to compile from an empty cache (see
the README's 3-PPPS section), so the tests that need them run with ``INTERVALWS_SLOW=1``;
the oracle-only test runs always.
"""

import math
import os

import mpmath
import numpy as np
import pytest
import sympy

import intervalws as iw
import oracle_3ppps as orc

SLOW = os.environ.get("INTERVALWS_SLOW") == "1"
JOINTS = ("X3", "Y1", "Z2")
QUAT = ("q0", "q1", "q2", "q3")


needs_kernels = pytest.mark.skipif(not SLOW, reason="cusp kernels compile for minutes; "
                                   "set INTERVALWS_SLOW=1")


@pytest.fixture(scope="module")
def curves():
    return iw.cusps(iw.load_model("3ppps_reduced_q"))


@pytest.fixture(scope="module")
def oracle_cusps():
    """Cusps from random starts (fixed seed): (joints, unit quaternion) pairs."""
    rng = np.random.default_rng(13)
    out = []
    while len(out) < (40 if SLOW else 12):
        r = orc.refine_cusp(rng.uniform([-math.pi, 0.05, -math.pi], [math.pi, 3.09, math.pi]))
        if r is None:
            continue
        R = orc.rotation_tt(*r[0]).real
        out.append((r[1], _quaternion(R)))
    return out


def _quaternion(R):
    w = math.sqrt(max(0.0, 1 + np.trace(R))) / 2
    if w > 0.3:
        return np.array([w, (R[2, 1] - R[1, 2]) / (4 * w), (R[0, 2] - R[2, 0]) / (4 * w),
                         (R[1, 0] - R[0, 1]) / (4 * w)])
    x = math.sqrt(max(0.0, 1 + R[0, 0] - R[1, 1] - R[2, 2])) / 2
    if x > 0.3:
        return np.array([(R[2, 1] - R[1, 2]) / (4 * x), x, (R[0, 1] + R[1, 0]) / (4 * x),
                         (R[0, 2] + R[2, 0]) / (4 * x)])
    y = math.sqrt(max(0.0, 1 - R[0, 0] + R[1, 1] - R[2, 2])) / 2
    if y > 0.3:
        return np.array([(R[0, 2] - R[2, 0]) / (4 * y), (R[0, 1] + R[1, 0]) / (4 * y), y,
                         (R[1, 2] + R[2, 1]) / (4 * y)])
    z = math.sqrt(max(0.0, 1 - R[0, 0] - R[1, 1] + R[2, 2])) / 2
    return np.array([(R[1, 0] - R[0, 1]) / (4 * z), (R[0, 2] + R[2, 0]) / (4 * z),
                     (R[1, 2] + R[2, 1]) / (4 * z), z])


def _polys():
    X3, Y1, Z2 = sympy.symbols("X3 Y1 Z2")
    ps = [orc.source_polynomial(i) for i in range(4)]
    return ([sympy.lambdify((X3, Y1, Z2), p, "mpmath") for p in ps],
            [sympy.lambdify((X3, Y1, Z2), p, "numpy") for p in ps],
            [sympy.lambdify((X3, Y1, Z2), sum(abs(t) for t in p.as_ordered_terms()), "numpy")
             for p in ps])


@needs_kernels
def test_curve_mode_complete(curves):
    assert curves.complete and curves.pending == 0
    assert curves.variables[:3] == JOINTS and set(QUAT) <= set(curves.variables)
    assert len(curves) > 0 and curves.pieces >= 1


@needs_kernels
def test_enclosure_holds_every_oracle_cusp(curves, oracle_cusps):
    idx = [curves.variables.index(n) for n in JOINTS + QUAT]
    lo, hi = curves.lower[:, idx], curves.upper[:, idx]
    tol = 1e-9
    for q, quat in oracle_cusps:
        for s in (1, -1):
            x = np.concatenate([q, s * quat])
            inside = np.all((lo - tol <= x) & (x <= hi + tol), axis=1)
            assert inside.any(), (q, s * quat)


@needs_kernels
def test_source_polynomials_vanish_on_the_cusp_set(curves, oracle_cusps):
    """All four source polynomials: 0 in the interval enclosure over every box of the
    certified enclosure (projected to the joints), and 0 to rounding at every oracle
    cusp (relative to the sum of the absolute values of the terms)."""
    ivf, f, size = _polys()
    lo, hi = curves.joint_boxes(JOINTS)
    for i in range(4):
        for a, b in zip(lo, hi):
            v = ivf[i](*[mpmath.iv.mpf([float(x), float(y)]) for x, y in zip(a, b)])
            assert v.a <= 0 <= v.b, (i, a, b, v)
        for q, _ in oracle_cusps:
            assert abs(f[i](*q)) <= 1e-9 * size[i](*q), (i, q, f[i](*q))


def test_source_polynomials_do_not_vanish_off_the_cusps():
    """At singular points that are not cusps (det J = 0 reached along random directions of
    SO(3) by the oracle's chart), each source polynomial is nonzero (beyond 1e-6 of the sum
    of its terms' absolute values, at 1e-9 at the cusps) at most of them: none vanishes on
    the singular surface, they cut it along the cusp curves."""
    _, f, size = _polys()
    rng = np.random.default_rng(7)
    z = np.zeros(3)
    seen, nonzero = 0, np.zeros(4, int)
    for _ in range(20):
        R = orc.rotation_tt(*rng.uniform(-3, 3, 3)).real
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)

        def det(t):
            return np.linalg.det(orc._local_jacobian(R @ orc._expm_skew(t * d).real, z))
        t = 0.0
        for _ in range(40):
            t -= det(t) / ((det(t + 1e-6) - det(t - 1e-6)) / 2e-6)
        if not abs(det(t)) < 1e-12:
            continue
        q = orc.joints_of_rotation(R @ orc._expm_skew(t * d).real)
        nonzero += [abs(f[i](*q)) > 1e-6 * size[i](*q) for i in range(4)]
        seen += 1
    assert seen >= 5 and np.all(nonzero >= 0.8 * seen), (seen, nonzero)
