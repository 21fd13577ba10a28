"""RPR-2PRR (seed 000): certified DKP counts on a joint-space slice, checked against an
independent oracle (tests/oracles_rpr2prr.py: quartic in tan(phi/2), FLINT root isolation).

The slice rho1 = 3/2 over (alpha2, alpha3) holds 0, 2 and 4 DKP solutions (a numpy scan of
the quartic; the 4-solution region lies near alpha2 = pi, alpha3 = pi/2). The direct
kinematics of this robot is sensitive: near the 2 | 4 boundary the orientation phi moves
about 5 times faster than alpha2, so eps = 0.01 is needed for most boxes to be certified;
two zooms keep the test short (about 15 s of CPU).
"""

import math
from fractions import Fraction

import numpy as np
import pytest

import intervalws as iw
from oracles_rpr2prr import rational_angle_in, rpr2prr_dkp

RHO1 = Fraction(3, 2)
ZOOMS = {  # expected certified counts in each zoom
    (0, 2): {"alpha2": (2.1, 2.4), "alpha3": (1.3, 1.9)},
    (2, 4): {"alpha2": (2.85, math.pi), "alpha3": (1.3, 1.9)},
}
EPS = 0.01


@pytest.fixture(scope="module")
def zooms():
    return {k: iw.map_joint_space("rpr2prr", eps=EPS, slice={"rho1": float(RHO1)},
                                  box=box, signs=["detA"])
            for k, box in ZOOMS.items()}


def test_zoom_counts(zooms):
    for expected, p in zooms.items():
        assert p.complete and p.variables == ["alpha2", "alpha3"]
        assert p.meta["periodic_unknowns"] == ["phi"]
        c = p.counts()
        area = np.prod(p.box_hi - p.box_lo)
        for n in expected:
            assert c.get(n, 0) > 0.05 * area, (expected, c)
        assert set(c) <= {0, 2, 4}, c
        # most of the zoom is certified
        assert sum(c.values()) > 0.7 * area, (c, area)


def _in_mod_2pi(v, lo, hi, tol=1e-9):
    return any(lo - tol <= v + k * 2 * math.pi <= hi + tol for k in (-1, 0, 1))


def test_counts_match_oracle(zooms):
    """>= 200 random joint points (rational tangent half-angles) inside certified boxes:
    the certified count equals the oracle's number of real DKP solutions, every oracle
    solution lies in exactly one sheet's root enclosure (phi modulo 2 pi), and decided
    det A signs agree."""
    rng = np.random.default_rng(11)
    checked = 0
    seen = set()
    for p in zooms.values():
        ok = np.nonzero(p.count >= 0)[0]
        box = p.sheets["box"]
        for b in np.repeat(rng.choice(ok, size=min(60, ok.size), replace=False), 2):
            u2 = rational_angle_in(p.lower[b, 0], p.upper[b, 0], rng)
            u3 = rational_angle_in(p.lower[b, 1], p.upper[b, 1], rng)
            sols = rpr2prr_dkp(RHO1, u2, u3)
            assert len(sols) == p.count[b], (b, u2, u3, len(sols), p.count[b])
            seen.add(len(sols))
            sh = np.nonzero(box == b)[0]
            for s in sols:
                x, y, phi, r2, r3, sg = s
                v = (x, y, phi, r2, r3)
                hit = [k for k in sh
                       if all(p.sheets["klo"][k, i] - 1e-9 <= v[i] <= p.sheets["khi"][k, i]
                              + 1e-9 for i in (0, 1, 3, 4))
                       and _in_mod_2pi(phi, p.sheets["klo"][k, 2], p.sheets["khi"][k, 2])]
                assert len(hit) == 1, (b, u2, u3, s)
                if p.sheets["detA"][hit[0]] != 0:
                    assert p.sheets["detA"][hit[0]] == sg, (b, s)
            checked += 1
    assert checked >= 200
    assert seen == {0, 2, 4}


def test_outside_boxes_have_no_solution(zooms):
    rng = np.random.default_rng(12)
    for p in zooms.values():
        out = np.nonzero(p.status == iw.OUTSIDE)[0]
        for b in rng.choice(out, size=min(20, out.size), replace=False):
            u2 = rational_angle_in(p.lower[b, 0], p.upper[b, 0], rng)
            u3 = rational_angle_in(p.lower[b, 1], p.upper[b, 1], rng)
            assert rpr2prr_dkp(RHO1, u2, u3) == []
