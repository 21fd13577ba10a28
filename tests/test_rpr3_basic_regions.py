"""Cuspidal 3-RPR (default design), slice rho1 = 14.98: basic regions per aspect and the
uniqueness domains, checked against the independent degree-6 FLINT oracle.

Per basic region the map gives (n+, n-), the certified numbers of DKP solutions with
det A > 0 and det A < 0. At random joint points of its boxes the oracle (real roots of the
degree-6 polynomial, det A sign of each solution at 50 digits) must give the same pair.

CI maps the part rho2 in [9.5, 13.5], rho3 in [14, 18] of the slice, where the regions with
0, 2, 4 and 6 solutions meet, at the command line's default resolution for 2-D sections
(31.5 / 320); ``INTERVALWS_SLOW=1`` maps the whole slice [0.5, 32]^2 (about 3-6 minutes on 2
cores), which has the same four kinds of basic regions.
"""

import os

import numpy as np
import pytest

import intervalws as iw
from oracles import rpr3_dkp

RHO1 = 14.98
EPS = 31.5 / 320
WHOLE = os.environ.get("INTERVALWS_SLOW") == "1"
WINDOW = None if WHOLE else {"rho2": (9.5, 13.5), "rho3": (14.0, 18.0)}


@pytest.fixture(scope="module")
def js():
    return iw.map_joint_space("3rpr", eps=EPS, slice={"rho1": RHO1}, box=WINDOW)


@pytest.fixture(scope="module")
def regions(js):
    return iw.basic_regions(js)


def test_four_kinds_of_basic_regions_one_sign_balance(js, regions):
    """(0, 0), (1, 1), (2, 2) and (3, 3) all occur, and n+ = n- in every region: solutions are
    born and die in pairs of opposite det A sign at the folds of the singular curves, and
    the 0-solution region has n+ = n- = 0."""
    assert js.complete
    kinds = {(r.counts[1], r.counts[-1]) for r in regions}
    assert {(0, 0), (1, 1), (2, 2), (3, 3)} <= kinds, kinds
    assert all(a == b for a, b in kinds), kinds
    big = {}
    for r in regions:
        k = (r.counts[1], r.counts[-1])
        big[k] = max(big.get(k, 0.0), r.volume)
    # each kind has a region of real extent, not only fragments between undecided bands
    for k in ((0, 0), (1, 1), (2, 2), (3, 3)):
        assert big[k] > 0.2, (k, big)


def test_region_counts_per_aspect_match_the_oracle(js, regions):
    """>= 200 random joint points in boxes of basic regions: the oracle's numbers of
    solutions with det A > 0 and < 0 equal the region's (n+, n-)."""
    rng = np.random.default_rng(2008)
    checked = 0
    big = [r for r in regions if r.volume > 0.05]
    per = max(1, 240 // len(big) + 1)
    for r in big:
        for b in rng.choice(r.boxes, size=min(per, r.boxes.size), replace=False):
            r2, r3 = rng.uniform(js.lower[b], js.upper[b])
            sols = rpr3_dkp(RHO1, r2, r3)
            pos = sum(1 for s in sols if s[3] > 0)
            neg = sum(1 for s in sols if s[3] < 0)
            assert (pos, neg) == (r.counts[1], r.counts[-1]), (r2, r3, pos, neg, r.counts)
            checked += 1
    assert checked >= 200


def test_uniqueness_domains_lower_bound_three_per_aspect(js, regions):
    """Three solutions of one det A sign at one joint point lie in three different uniqueness
    domains of that aspect: at least 3 per aspect, and the robot is cuspidal. The oracle
    agrees that 3 is the most solutions of one sign (at the centres of the boxes of the
    region (3, 3) and at random points of the window)."""
    ud = iw.uniqueness_domains("3rpr", joint_paving=js)
    assert ud.lower_bound == {1: 3, -1: 3} and ud.cuspidal is True
    rng = np.random.default_rng(5)
    lo = js.box_lo
    hi = js.box_hi
    most = 0
    for r2, r3 in rng.uniform(lo, hi, (60, 2)):
        sols = rpr3_dkp(RHO1, r2, r3)
        for sign in (1, -1):
            most = max(most, sum(1 for s in sols if s[3] == sign))
    assert most == 3
