"""3-RPR (default design) in 3-D counted by regions (issue 12, "3-RPR in 3-D"): the default
engine of ``map_joint_space`` on joint boxes where all three joints vary, checked against the
independent degree-6 DKP oracle (tests/oracles.py ``rpr3_dkp``, FLINT root isolation).

CI (about half a minute): the cube BOX = [13.5, 16.5] x [13, 16] x [21, 24] at eps 0.25
(the folds 2 -> 4 -> 6 cross it): the map with a progress bar, stopped by ``time_limit``
and resumed (in memory and through a file) gives the uninterrupted arrays; certified
counts n and (n+, n-) agree with the oracle at random points; the 3-D basic regions
(face-connected, constant (n+, n-)) are read from it.

``INTERVALWS_SLOW=1``: the whole joint box [0.5, 32]^3 at eps 31.5/64 (the map of
benchmarks/bench_rpr3_3d.py; ``INTERVALWS_3D_MAP=FILE`` reuses one it saved with
``--save FILE``): complete, counts 0, 2, 4 and 6 certified, at most 15 % of the volume
uncounted, zero disagreements with the oracle at >= 1,000 random points (n) and >= 1,000
(n+, n-), and the four kinds of 3-D basic regions (0, 0), (1, 1), (2, 2), (3, 3).
"""
import os

import numpy as np
import pytest

import intervalws as iw
from oracles import rpr3_dkp

SLOW = os.environ.get("INTERVALWS_SLOW") == "1"
BOX = {"rho1": (13.5, 16.5), "rho2": (13.0, 16.0), "rho3": (21.0, 24.0)}
EPS = 0.25
ARRAYS = ("lower", "upper", "status", "count", "depth", "index", "sign_counts")


def oracle(rho):
    """(n, n+, n-) of the oracle at one joint point."""
    sols = rpr3_dkp(*rho)
    return (len(sols), sum(1 for s in sols if s[3] > 0), sum(1 for s in sols if s[3] < 0))


def check_points(p, n, seed):
    """n random points in boxes with a certified count and n in boxes with a certified
    (n+, n-) (each value stratified): the paving's numbers equal the oracle's. Returns the
    oracle counts seen."""
    rng = np.random.default_rng(seed)
    seen = set()
    checked = {"n": 0, "pairs": 0}
    for key, name in ((p.count[:, None], "n"), (np.asarray(p.sign_counts), "pairs")):
        ok = np.nonzero(np.all(key >= 0, axis=1))[0]
        vals, which = np.unique(key[ok], axis=0, return_inverse=True)
        which = which.ravel()
        per = -(-n // len(vals))
        for v in range(len(vals)):
            for b in rng.choice(ok[which == v], size=per, replace=True):
                rho = rng.uniform(p.lower[b], p.upper[b])
                ref = oracle(rho)
                if name == "n":
                    assert p.count[b] == ref[0], (rho.tolist(), ref, int(p.count[b]))
                else:
                    assert tuple(p.sign_counts[b]) == ref[1:], (rho.tolist(), ref)
                seen.add(ref[0])
                checked[name] += 1
    assert min(checked.values()) >= n, checked
    return seen


def same(a, b):
    for name in ARRAYS:
        assert np.array_equal(getattr(a, name), getattr(b, name)), name


@pytest.fixture(scope="module")
def cube():
    return iw.map_joint_space("3rpr", eps=EPS, box=BOX)


def test_cube_map_counts_agree_with_the_oracle(cube):
    p = cube
    assert p.complete and p.meta["method"] == "regions"
    assert p.variables == ["rho1", "rho2", "rho3"] and np.all(p.widths > 0)
    seen = check_points(p, 150, seed=3)
    assert {2, 4, 6} <= seen, seen
    assert {2, 4, 6} <= set(p.counts())
    # some boxes stay uncounted (the folds cross the cube), the rest is counted
    vol = float(np.prod(p.box_hi - p.box_lo))
    assert 0 < p.uncounted_volume() < 0.5 * vol


def test_progress_time_limit_and_resume_through_a_file(cube, tmp_path, capsys):
    part = iw.map_joint_space("3rpr", eps=EPS, box=BOX, time_limit=0.0, progress=True)
    assert not part.complete and part.run_status == "time_limit"
    assert "paving 3rpr" in capsys.readouterr().err
    part = iw.resume(part, time_limit=0.5)
    path = tmp_path / "part.npz"
    part.save(path)
    q = iw.Paving.load(path)
    while not q.complete:
        q = iw.resume(q, time_limit=2.0)
    same(q, cube)


def test_basic_regions_in_3d(cube):
    """Face-connected 3-D regions of constant certified (n+, n-): every box of a region
    carries its pair, the pair is the oracle's at the centre of the region's largest box,
    and the cube holds the kinds (1, 1), (2, 2) and (3, 3)."""
    regions = iw.basic_regions(cube)
    assert len(regions) >= 3
    kinds = {(r.counts[1], r.counts[-1]) for r in regions}
    assert {(1, 1), (2, 2), (3, 3)} <= kinds, kinds
    vol = cube.box_volumes()
    for r in regions:
        assert np.all(regions.pairs[r.boxes] == (r.counts[1], r.counts[-1]))
        assert np.all(regions.labels[r.boxes] == r.index)
        b = r.boxes[np.argmax(vol[r.boxes])]
        ref = oracle(0.5 * (cube.lower[b] + cube.upper[b]))
        assert ref == (r.total, r.counts[1], r.counts[-1]), (r, ref)


@pytest.fixture(scope="module")
def whole():
    f = os.environ.get("INTERVALWS_3D_MAP")
    if f and os.path.exists(f):
        return iw.Paving.load(f)
    return iw.map_joint_space("3rpr", eps=31.5 / 64, progress=True)


@pytest.mark.skipif(not SLOW, reason="whole 3-D joint box; set INTERVALWS_SLOW=1")
def test_whole_joint_box(whole):
    p = whole
    assert p.complete and p.variables == ["rho1", "rho2", "rho3"]
    assert np.allclose(p.box_lo, 0.5) and np.allclose(p.box_hi, 32.0)
    assert p.meta["eps"] == [31.5 / 64] * 3
    vol = float(np.prod(p.box_hi - p.box_lo))
    share = p.uncounted_volume() / vol
    assert share <= 0.15, f"uncounted {share:.2%} of the joint box"
    assert {0, 2, 4, 6} <= set(p.counts())
    seen = check_points(p, 1000, seed=64)
    assert {0, 2, 4, 6} <= seen, seen
    kinds = {(r.counts[1], r.counts[-1]) for r in iw.basic_regions(p)}
    assert {(0, 0), (1, 1), (2, 2), (3, 3)} <= kinds, kinds
