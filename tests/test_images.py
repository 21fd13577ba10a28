"""Sigma as an image (intervalws/images.py): the marked cells hold the images of singular
points and face points computed independently (numpy root finding on the 3-RPR's own
formulas, not the generated kernels), the regions maps it gives agree with the nested-box
search, the separation test, the summed-area queries and the fallback."""

import types

import numpy as np
import pytest
import sympy

import intervalws as iw
import intervalws.regions as R
from intervalws.images import NotApplicable, SigmaImages, separation
from intervalws.maps import dkp_problem
from oracles import rpr3_leg_vectors

def _legs(x, y, a):
    """Squared leg lengths f_i(x, y, alpha) of the default design and their Jacobian
    (..., 3, 3), from the oracle's leg vectors."""
    u2, v2, du2, dv2, u3, v3, du3, dv3 = rpr3_leg_vectors(x, y, a)
    f = np.stack([x * x + y * y, u2 * u2 + v2 * v2, u3 * u3 + v3 * v3], -1)
    z = np.zeros_like(x)
    J = np.stack([
        np.stack([2 * x, 2 * y, z], -1),
        np.stack([2 * u2, 2 * v2, 2 * (u2 * du2 + v2 * dv2)], -1),
        np.stack([2 * u3, 2 * v3, 2 * (u3 * du3 + v3 * dv3)], -1)], -2)
    return f, J


def _singular_points(n_xy=3000, n_a=720, seed=0):
    """Points (x, y, alpha) of the pose box where det J = 0: sign changes of det J along
    alpha on random (x, y) lines, refined by bisection."""
    rng = np.random.default_rng(seed)
    x, y = rng.uniform(-32, 32, (2, n_xy))
    a = np.linspace(-np.pi, np.pi, n_a)
    X, Y, A = np.broadcast_arrays(x[:, None], y[:, None], a[None, :])
    d = np.linalg.det(_legs(X, Y, A)[1])
    i, j = np.nonzero(np.sign(d[:, :-1]) * np.sign(d[:, 1:]) < 0)
    lo, hi = a[j].copy(), a[j + 1].copy()
    dlo = d[i, j]
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        dm = np.linalg.det(_legs(x[i], y[i], mid)[1])
        left = np.sign(dm) == np.sign(dlo)
        lo, hi = np.where(left, mid, lo), np.where(left, hi, mid)
        dlo = np.where(left, dm, dlo)
    return x[i], y[i], 0.5 * (lo + hi)


@pytest.fixture(scope="module")
def run64():
    """A regions run of the whole 3-D joint box at eps 31.5/64, its images built."""
    sy, (lo, hi), _, _ = dkp_problem("3rpr")
    run = R.RegionsRun(sy, lo, hi, 31.5 / 64, ("count",), 2.0, 20000, [],
                       ["rho1", "rho2", "rho3"], {}, fixed={}, rel_scale=hi - lo,
                       sign_name="detA")
    run._setup_sigma()
    assert run.sigma_used == "images", run.sigma_info
    return run


def _cell_of(run, p, tol=1e-8):
    """Fine-cell index of each point (rows of p), -1 where a coordinate is within tol of a
    cell edge or outside the box (ambiguous points are skipped)."""
    out = np.zeros(p.shape, np.int64)
    for a, (clo, chi) in enumerate(run._fine_cells()):
        v = chi > clo
        k = np.searchsorted(chi, p[:, a], side="left")
        k = np.clip(k, 0, clo.size - 1)
        inside = (p[:, a] >= clo[k]) & (p[:, a] <= chi[k]) & v[k]
        near = (np.abs(p[:, a] - clo[k]) < tol) | (np.abs(p[:, a] - chi[k]) < tol)
        out[:, a] = np.where(inside & ~near, k, -1)
    return out


def test_marks_hold_the_images_of_singular_and_face_points(run64):
    im = run64._images
    mark = im.mark.reshape(im.shape)
    x, y, a = _singular_points()
    # face points of the pose box that reach the joint box (|B1| = rho1 <= 32: x = +-32
    # with y = 0, y = +-32 with x = 0), alpha anywhere
    t = np.linspace(-np.pi, np.pi, 400)
    fx = np.concatenate([np.full(t.size, 32.0), np.full(t.size, -32.0), np.zeros(2 * t.size)])
    fy = np.concatenate([np.zeros(2 * t.size), np.full(t.size, 32.0), np.full(t.size, -32.0)])
    fa = np.tile(t, 4)
    checked = {}
    for name, (px, py, pa) in (("singular", (x, y, a)), ("face", (fx, fy, fa))):
        rho = np.sqrt(_legs(px, py, pa)[0])
        if name == "face":
            rho[:, 0] = 32.0           # exactly on the joint box's face rho1 = 32
        inb = np.all((rho >= 0.5) & (rho <= 32.0), axis=1)
        c = _cell_of(run64, rho[inb])
        if name == "face":
            # rho1 = 32 lies in the last cell of the axis only (its upper edge)
            last = np.nonzero(np.diff(run64._fine_cells()[0], axis=0)[0] > 0)[0][-1]
            c[:, 0] = last
        ok = np.all(c >= 0, axis=1)
        c = c[ok]
        hit = mark[c[:, 0], c[:, 1], c[:, 2]]
        assert np.all(hit == 1), (name, rho[inb][ok][hit == 0][:5])
        checked[name] = c.shape[0]
    # the oracle does reach Sigma: thousands of singular points, hundreds on the face
    assert checked["singular"] > 2000 and checked["face"] > 50, checked
    # and the marks are a thin set, not the whole box
    assert 0.05 < im.mark.mean() < 0.5


def test_regular_boxes_hold_one_count_of_the_oracle(run64):
    """Two random points of one unmarked fine cell have the same float DKP count (the
    cells' counts are constant: a necessary condition the test can fail)."""
    from oracles_maps import rpr3_float_counts
    im = run64._images
    cells = run64._fine_cells()
    mark = im.mark.reshape(im.shape)
    rng = np.random.default_rng(4)
    idx = np.stack([rng.integers(1, n - 1, 3000) for n in im.shape], 1)
    free = mark[idx[:, 0], idx[:, 1], idx[:, 2]] == 0
    idx = idx[free]
    lo = np.stack([cells[a][0][idx[:, a]] for a in range(3)], 1)
    hi = np.stack([cells[a][1][idx[:, a]] for a in range(3)], 1)
    p, q = (lo + rng.uniform(0, 1, lo.shape) * (hi - lo) for _ in range(2))
    cp, cq = rpr3_float_counts(p)[0], rpr3_float_counts(q)[0]
    assert idx.shape[0] > 1500
    assert np.mean(cp != cq) < 1e-3, np.mean(cp != cq)   # float roots near double roots


def test_images_and_search_agree_on_a_cube():
    """The regions map of a 3-D cube across two folds by images and by the nested-box
    search: equal counts and (n+, n-) wherever both certify, at random points."""
    pb, (lo, hi), _, _ = dkp_problem(iw.load_model("3rpr"), None)
    full = np.asarray(hi, float) - np.asarray(lo, float)
    blo, bhi = np.array([14.5, 13.5, 22.0]), np.array([15.5, 16.5, 23.0])
    maps = {s: R.pave_regions(pb, blo, bhi, 0.3, variables=["rho1", "rho2", "rho3"],
                              rel_scale=full, sign_name="detA", sigma=s)
            for s in ("images", "search")}
    a, b = maps["images"], maps["search"]
    assert a.meta["regions"]["sigma"]["method"] == "images"
    assert b.meta["regions"]["sigma"]["method"] == "search"
    pts = np.random.default_rng(9).uniform(blo, bhi, (4000, 3))
    ca, cb = a.count[a.locate(pts)], b.count[b.locate(pts)]
    both = (ca >= 0) & (cb >= 0)
    assert both.mean() > 0.5 and len(set(ca[both])) >= 2
    assert np.array_equal(ca[both], cb[both])
    sa, sb = a.sign_counts[a.locate(pts)], b.sign_counts[b.locate(pts)]
    bp = (sa[:, 0] >= 0) & (sb[:, 0] >= 0)
    assert bp.mean() > 0.5 and np.array_equal(sa[bp], sb[bp])


def test_separation_is_checked_exactly():
    p1, p2, u1, u2 = sympy.symbols("p1 p2 u1 u2")

    def system(eqs):
        return types.SimpleNamespace(params=[p1, p2], unknowns=[u1, u2], equations=eqs)

    assert list(separation(system([p1 ** 2 - u1 ** 2 - u2, -p2 + u1 * u2]), [])) == [0, 1]
    # a slice: the fixed parameter may serve several equations
    assert list(separation(system([p1 - u1, p1 ** 2 - u2, p2 - u1]), [0])) == [0, 0, 1]
    with pytest.raises(NotApplicable, match="not of the form"):
        separation(system([p1 * u1 - 1, p2 - u2]), [])
    # a constraint on the unknowns alone (no parameter) keeps the nested-box search
    with pytest.raises(NotApplicable, match="involves no parameter"):
        separation(system([p1 - u1, p2 - u2, u1 ** 2 + u2 ** 2 - 1]), [])
    with pytest.raises(NotApplicable, match="involves 2 parameters"):
        separation(system([p1 + p2 - u1, p2 - u2]), [])
    with pytest.raises(NotApplicable, match="in 2 equations"):
        separation(system([p1 - u1, p1 ** 2 - u2]), [])


@pytest.mark.parametrize("shape", [(7,), (5, 6), (4, 3, 5)])
def test_marked_counts_match_a_brute_force_sum(shape):
    rng = np.random.default_rng(len(shape))
    im = object.__new__(SigmaImages)
    im.shape = shape
    im.mark = (rng.uniform(size=int(np.prod(shape))) < 0.3).astype(np.uint8)
    im.table()
    M = im.mark.reshape(shape)
    first = np.stack([rng.integers(0, n, 50) for n in shape], 1)
    stop = np.stack([rng.integers(f + 1, n + 1) for f, n in zip(first.T, shape)], 1)
    got = im.marked(first, stop)
    want = [M[tuple(slice(f, s) for f, s in zip(fr, st))].sum() for fr, st in zip(first, stop)]
    assert np.array_equal(got, want)


def test_a_system_that_does_not_separate_falls_back_with_the_reason():
    ws = iw.map_workspace("orthoglide", eps=0.5, method="regions")
    sig = ws.meta["regions"]["sigma"]
    assert sig["method"] == "search" and "involves 3 parameters" in sig["reason"], sig
    from intervalws.maps import ikp_problem
    pb, (lo, hi), _, _ = ikp_problem(iw.load_model("orthoglide"))
    with pytest.raises(ValueError, match="sigma='images' does not apply"):
        R.pave_regions(pb, lo, hi, 0.5, sigma="images")
    with pytest.raises(ValueError, match="sigma must be one of"):
        R.pave_regions(pb, lo, hi, 0.5, sigma="grid")


def test_regions_search_is_reachable_from_the_map_functions():
    box = {"rho2": (10.0, 12.0), "rho3": (15.0, 17.0)}
    p = iw.map_joint_space("3rpr", eps=0.5, slice={"rho1": 14.98}, box=box,
                           method="regions-search")
    q = iw.map_joint_space("3rpr", eps=0.5, slice={"rho1": 14.98}, box=box)
    assert p.meta["regions"]["sigma"]["method"] == "search"
    assert q.meta["regions"]["sigma"]["method"] == "images"
    assert p.meta["method"] == q.meta["method"] == "regions"


def test_whole_slice_at_eps_quarter_certifies_every_count():
    """Issue 12: the whole slice rho1 = 14.98 at eps 0.25 by the default engine certifies
    the counts 0, 2, 4 and 6 (n and (n+, n-)), leaves at most 5 % uncounted, and agrees with
    the FLINT degree-6 oracle (n+ and n- apart) at 300 random points of certified boxes."""
    from oracles import rpr3_dkp
    p = iw.map_joint_space("3rpr", eps=0.25, slice={"rho1": 14.98})
    assert p.meta["regions"]["sigma"]["method"] == "images"
    assert {0, 2, 4, 6} <= set(p.counts())
    vol = p.box_volumes()
    assert vol[p.count < 0].sum() <= 0.05 * vol.sum()
    rng = np.random.default_rng(25)
    pts = rng.uniform(p.box_lo, p.box_hi, (1200, 2))
    k = p.locate(pts)
    good = np.nonzero(p.sign_counts[k, 0] >= 0)[0][:300]
    assert good.size == 300
    for i in good:
        sols = rpr3_dkp(14.98, *pts[i])
        pos = sum(1 for s in sols if s[3] > 0)
        neg = sum(1 for s in sols if s[3] < 0)
        assert (pos, neg) == tuple(p.sign_counts[k[i]]), (pts[i], pos, neg)
        assert pos + neg == p.count[k[i]]


def test_sign_is_det_is_refused_on_float_constants():
    """With sympy Floats the expanded products are compared after rounding, so the exact
    equality of the signed determinant and det dG/dU is not claimed (found by the review:
    0.1 * 0.2 * 2 rounded equals 0.04000000000000001)."""
    x, y, p = sympy.symbols("x y p")
    eqs = [sympy.Float(0.1) * x ** 2 + y - p, sympy.Float(0.2) * x * y - p]
    ex = sympy.Float(0.1 * 0.2 * 2) * x ** 2 - sympy.Float(0.2) * y
    sy = types.SimpleNamespace(m=2, equations=eqs, unknowns=[x, y],
                               extras_fn=types.SimpleNamespace(exprs=[ex]),
                               extra_names=[("s", 0, 1, "list")])
    im = types.SimpleNamespace(system=sy, sign_name="s")
    assert SigmaImages._sign_is_det(im) is False
    # the same system with exact rationals: the equality is proved
    q = sympy.Rational
    sy.equations = [q(1, 10) * x ** 2 + y - p, q(1, 5) * x * y - p]
    sy.extras_fn.exprs = [q(1, 25) * x ** 2 - q(1, 5) * y]
    assert SigmaImages._sign_is_det(im) is True


def test_too_many_fine_cells_fall_back(monkeypatch):
    import intervalws.images as I
    sy, _, _, _ = dkp_problem("3rpr")
    cells = [(np.arange(8.0), np.arange(8.0) + 1)] * 3
    monkeypatch.setattr(I, "MAX_CELLS", 500)
    with pytest.raises(NotApplicable, match="512 fine cells"):
        SigmaImages(sy, [0, 1, 2], {}, cells, "detA")
