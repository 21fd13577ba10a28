"""Independent review of "Sigma by images" (intervalws/images.py, the default of the regions
engine where the system separates): a box with no marked fine cell is declared regular, so
every certified count must be the oracle's at every point of its closed box.

CI (3-RPR and 3-PPPS kernels only, no new compiled kernel; 7.4 s of calls warm):
* slices rho1 = 3, 24, 31.9, 32 (32: the pose box's faces x = +-32 reach Sigma) at eps 0.5
  and a 3-D box across the folds at eps 0.1: at random points, the corners and points of
  the faces of every certified box, the float DKP count of ``tests/oracles_maps.py`` (numpy,
  not the package's kernels) equals the box's count and (n+, n-) its sign pair; every
  disagreement and a random sample are decided by the FLINT oracle of ``tests/oracles.py``
  (exact polynomial roots), which must agree;
* the pieces of the certificate against exact or brute-force references: the block
  (searchsorted on sorted enclosures, both directions, empty cells at the ends), the
  outward dot products, the marking kernel's slab test (against exact rationals), the
  mean-value radius of the slabs (points of random boxes of D land in their slabs), the
  fine cells of coarse boxes (bit-identical faces) and the exact "signed determinant is
  +-det dG/dU" test;
* fold points of three slices (numpy) lie in no certified box; a window of the reduced
  3-PPPS against its quaternion oracle.

``INTERVALWS_SLOW=1`` (new kernels: toy systems and another 3-RPR design; 205 s at load
~2.5, 130 s of it the toys' kernels cold): toy
separable systems with closed-form counts (a fold whose image is the faces' image, a fold on
a face, a periodic unknown, parameters 1e8 with cells 5e-10 relative, equations listed
against the parameter order with a decreasing parameter part, a signed determinant that is
not det dG/dU), another 3-RPR design (A2 = (10, 0), A3 = (4, 12), d = 8, 9, 7; its cuspidality
not checked), and the whole 3-D joint box at eps
31.5/64 (304,579 certified boxes, 4.6 million points).
"""

import itertools
import os
import types
from fractions import Fraction

import numpy as np
import pytest
import sympy

import intervalws as iw
import intervalws.regions as R
from intervalws.images import DOT_REL, SigmaImages, _dot, _mark_kernel
from intervalws.maps import dkp_problem

from oracles import rpr3_dkp
from oracles_maps import rpr3_float_counts

SLOW = os.environ.get("INTERVALWS_SLOW") == "1"


# -- the maps against the oracles -----------------------------------------------------------
def _points(p, k, rng):
    """k random points, the corners and one random point on each face of every certified
    box of the paving ``p`` (closed boxes: all of them must carry the box's count)."""
    sel = np.nonzero(p.count >= 0)[0]
    lo, hi = p.lower[sel], p.upper[sel]
    d = lo.shape[1]
    pts, own = [], []
    for _ in range(k):
        pts.append(lo + rng.uniform(0, 1, lo.shape) * (hi - lo))
    for c in itertools.product((0, 1), repeat=d):
        pts.append(np.where(np.array(c, bool), hi, lo))
    for a in range(d):
        for side in (lo, hi):
            q = lo + rng.uniform(0, 1, lo.shape) * (hi - lo)
            q[:, a] = side[:, a]
            pts.append(q)
    own = np.tile(sel, len(pts))
    return np.vstack(pts), own


def _exact(rho, design=None):
    sols = rpr3_dkp(*rho, design=design)
    return (len(sols), sum(s[3] > 0 for s in sols), sum(s[3] < 0 for s in sols))


def check_rpr3_map(p, fixed, design=None, k=2, seed=0, n_exact=40):
    """The checks of the module docstring on a 3-RPR joint-space paving; returns the number
    of points checked. ``fixed``: {joint index: value} of a slice."""
    rng = np.random.default_rng(seed)
    P, own = _points(p, k, rng)
    rho = np.empty((P.shape[0], 3))
    free = [i for i in range(3) if i not in fixed]
    rho[:, free] = P
    for i, v in fixed.items():
        rho[:, i] = v
    n, npos, nneg = rpr3_float_counts(rho, design)
    sc = p.sign_counts[own]
    has = sc[:, 0] >= 0
    off = (n != p.count[own]) | (has & ((npos != sc[:, 0]) | (nneg != sc[:, 1])))
    todo = np.union1d(np.nonzero(off)[0], rng.choice(P.shape[0], n_exact, replace=False))
    assert todo.size < 200, todo.size          # float trouble would be near Sigma only
    for i in todo:
        c, cp, cn = _exact(rho[i], design)
        b = own[i]
        assert c == p.count[b], (rho[i].tolist(), c, p.count[b], p.lower[b], p.upper[b])
        if sc[i, 0] >= 0:
            assert (cp, cn) == tuple(sc[i]), (rho[i].tolist(), (cp, cn), sc[i])
    return P.shape[0]


@pytest.mark.parametrize("rho1", [3.0, 24.0, 31.9, 32.0])
def test_slices_agree_with_the_oracles(rho1):
    p = iw.map_joint_space("3rpr", eps=0.5, slice={"rho1": rho1})
    assert p.meta["regions"]["sigma"]["method"] == "images"
    v = p.box_volumes()
    assert v[p.count >= 0].sum() > 0.85 * v.sum()
    assert len(set(p.count[p.count >= 0])) >= 3
    assert check_rpr3_map(p, {0: rho1}) > 20000


def test_a_3d_box_across_the_folds_agrees_with_the_oracles():
    box = {"rho1": (14.0, 16.0), "rho2": (13.0, 17.0), "rho3": (21.0, 24.0)}
    p = iw.map_joint_space("3rpr", eps=0.1, box=box)
    assert p.meta["regions"]["sigma"]["method"] == "images"
    assert {2, 4, 6} <= set(p.count[p.count >= 0])
    assert check_rpr3_map(p, {}, k=1) > 50000


def _slice_sigma(rho1, n_t=1000, n_a=720):
    """Points (rho2, rho3) of Sigma in the slice rho1: DKP solutions with det dF/dpose = 0
    (B1 on the circle |B1| = rho1, sign changes of det along alpha refined by bisection;
    numpy on the 3-RPR's own formulas)."""
    th = np.linspace(-np.pi, np.pi, n_t, endpoint=False)
    a = np.linspace(-np.pi, np.pi, n_a)
    T, A = np.meshgrid(th, a, indexing="ij")
    X, Y = rho1 * np.cos(T), rho1 * np.sin(T)
    d = np.linalg.det(_legs_jacobian(X, Y, A))
    i, j = np.nonzero(np.sign(d[:, :-1]) * np.sign(d[:, 1:]) < 0)
    lo, hi, x, y, dlo = a[j].copy(), a[j + 1].copy(), X[i, 0], Y[i, 0], d[i, j]
    for _ in range(55):
        mid = 0.5 * (lo + hi)
        dm = np.linalg.det(_legs_jacobian(x, y, mid))
        left = np.sign(dm) == np.sign(dlo)
        lo, hi, dlo = np.where(left, mid, lo), np.where(left, hi, mid), np.where(left, dm, dlo)
    return np.sqrt(_legs(x, y, 0.5 * (lo + hi))[1:].T)


@pytest.mark.parametrize("rho1", [3.0, 14.98, 31.9])
def test_no_certified_box_holds_a_point_of_sigma(rho1):
    """The direct test of a false "regular": thousands of fold points of the slice (computed
    by numpy, not by the package) lie in no certified box (points within 1e-9 of a box face
    are skipped as ambiguous: none are, in practice)."""
    p = iw.map_joint_space("3rpr", eps=0.25, slice={"rho1": rho1})
    s = _slice_sigma(rho1)
    s = s[np.all((s >= 0.5) & (s <= 32.0), axis=1)]
    k = p.locate(s)
    near = np.any((np.abs(s - p.lower[k]) < 1e-9) | (np.abs(s - p.upper[k]) < 1e-9), axis=1)
    assert s.shape[0] > 500 and near.mean() < 0.01
    assert not np.any((k >= 0) & ~near & (p.count[k] >= 0))


def test_3ppps_reduced_window_agrees_with_its_oracle():
    """A window of the reduced 3-PPPS with counts 2 to 8 (theta in [0, pi]: faces of D):
    random points, corners and face points of certified boxes against the quaternion
    solver of tests/oracle_3ppps.py (counts and (n+, n-))."""
    from oracle_3ppps import dkp
    box = {"X3": (-0.32, 0.18), "Y1": (-0.68, -0.18), "Z2": (-0.74, -0.24)}
    p = iw.map_joint_space("3ppps_reduced", eps=0.05, box=box)
    assert p.meta["regions"]["sigma"]["method"] == "images"
    assert {4, 6, 8} <= set(p.count[p.count >= 0])
    P, own = _points(p, 1, np.random.default_rng(6))
    pick = np.random.default_rng(7).choice(P.shape[0], 90, replace=False)
    for q, b in zip(P[pick], own[pick]):
        sols, _ = dkp(*q, starts=300)
        pos = sum(1 for s in sols if s["detA"] > 0)
        assert len(sols) == p.count[b], (q.tolist(), len(sols), p.count[b])
        if p.sign_counts[b, 0] >= 0:
            assert (pos, len(sols) - pos) == tuple(p.sign_counts[b]), q.tolist()


# -- the pieces of the certificate ----------------------------------------------------------
def _fake_images(tlo, thi, valid, flip):
    im = object.__new__(SigmaImages)
    im.shape = (tlo.size,)
    im.valid = [valid]
    im.eq_axis = np.array([0], np.int64)
    im.tlo, im.thi = tlo[None, :], thi[None, :]
    im.flip = np.array([flip])
    return im


@pytest.mark.parametrize("flip", [False, True])
def test_the_block_is_exactly_the_cells_meeting_the_image(flip):
    rng = np.random.default_rng(11 + flip)
    n = 60
    valid = np.ones(n, bool)
    valid[:3] = valid[-2:] = False                 # cells clipped away at both ends
    # overlapping enclosures (a cell's hi beyond the next cell's lo), sorted both
    tl = np.cumsum(rng.uniform(0, 1, n))
    th = tl + rng.uniform(0, 3, n)
    th = np.maximum.accumulate(th)
    if flip:
        tl, th = -th, -tl                          # both decreasing
    tl[~valid], th[~valid] = tl[valid][0], th[valid][0]
    im = _fake_images(tl, th, valid, flip)
    slo = rng.uniform(tl.min() - 2, th.max() + 2, 500)
    shi = slo + rng.exponential(2, 500)
    slo[:5] = shi[:5] = tl[valid][7]               # degenerate images on a cell face
    j0, j1, ok = im._block(slo[None, :], shi[None, :])
    for b in range(500):
        meet = np.nonzero(valid & (th >= slo[b]) & (tl <= shi[b]))[0]
        assert ok[b] == (meet.size > 0)
        if meet.size:
            assert (j0[b, 0], j1[b, 0]) == (meet[0], meet[-1])


def _q(x):
    return Fraction(float(x))


def test_dot_products_enclose_the_exact_range():
    rng = np.random.default_rng(5)
    K, n, m = 40, 3, 3
    V = rng.normal(size=(K, n, m)) * 10.0 ** rng.integers(-8, 8, (K, n, m))
    lo = rng.normal(size=(m, K)) * 10.0 ** rng.integers(-8, 8, (m, K))
    hi = lo + np.abs(rng.normal(size=(m, K))) * 10.0 ** rng.integers(-12, 4, (m, K))
    hi[:, :5] = lo[:, :5]                          # points
    slo, shi = _dot(V, lo, hi)
    for b in range(K):
        for r in range(n):
            terms = [(_q(V[b, r, j]) * _q(lo[j, b]), _q(V[b, r, j]) * _q(hi[j, b]))
                     for j in range(m)]
            assert _q(slo[r, b]) <= sum(min(t) for t in terms)
            assert _q(shi[r, b]) >= sum(max(t) for t in terms)


def test_the_marking_kernel_marks_every_cell_meeting_a_slab():
    """_mark_kernel against exact rationals: a cell whose exact V T(c) meets the slab is
    marked (the soundness direction), on random 2-D blocks, one equation on a fixed
    parameter (axis -1)."""
    rng = np.random.default_rng(8)
    d, m, n = 2, 3, 12
    eq_axis = np.array([1, -1, 0], np.int64)
    tlo = np.cumsum(rng.uniform(0, 1, (m, n)), axis=1)
    thi = tlo + rng.uniform(0, 1.5, (m, n))
    K = 30
    j0 = rng.integers(0, n - 4, (K, d))
    j1 = j0 + rng.integers(0, 4, (K, d))
    V = rng.normal(size=(K, m, m))
    # slabs centred on the image of a random cell of the block, of random thickness
    ci = np.stack([rng.integers(j0[:, a], j1[:, a] + 1) for a in range(d)], 1)
    centre = np.zeros((m, K))
    for b in range(K):
        t = [0.5 * (tlo[i, ci[b, eq_axis[i]] if eq_axis[i] >= 0 else 0] +
                    thi[i, ci[b, eq_axis[i]] if eq_axis[i] >= 0 else 0]) for i in range(m)]
        centre[:, b] = V[b] @ np.array(t)
    half = rng.exponential(0.3, (m, K))
    clo, chi = centre - half, centre + half
    slab = rng.uniform(size=K) < 0.8
    mark = np.zeros(n * n, np.uint8)
    strides = np.array([n, 1], np.int64)
    _mark_kernel(mark, strides, j0, j1, slab, np.ascontiguousarray(V), clo, chi,
                 np.ascontiguousarray(tlo), np.ascontiguousarray(thi), eq_axis)
    want = np.zeros(n * n, bool)
    for b in range(K):
        for c0 in range(j0[b, 0], j1[b, 0] + 1):
            for c1 in range(j0[b, 1], j1[b, 1] + 1):
                hit = True
                if slab[b]:
                    for k in range(m):
                        lo = hi = Fraction(0)
                        for i in range(m):
                            c = (c0, c1)[eq_axis[i]] if eq_axis[i] >= 0 else 0
                            p, q = (_q(V[b, k, i]) * _q(t) for t in (tlo[i, c], thi[i, c]))
                            lo, hi = lo + min(p, q), hi + max(p, q)
                        if hi < _q(clo[k, b]) or lo > _q(chi[k, b]):
                            hit = False
                want[c0 * n + c1] |= hit
    assert np.all(mark[want] == 1)
    assert want.sum() > 20 and (mark == 1).sum() <= want.sum() + 5   # not all marked


def _legs(x, y, a, design=(15.91, 0.0, 10.0, 17.04, 16.54, 20.84)):
    """Squared leg lengths of the default 3-RPR (as tests/test_images.py's oracle)."""
    a2x, a3x, a3y, d1, d2, d3 = design
    cb = (d1 ** 2 + d3 ** 2 - d2 ** 2) / (2 * d1 * d3)
    sb = np.sqrt(1 - cb ** 2)
    c, s = np.cos(a), np.sin(a)
    u2, v2 = x + d1 * c - a2x, y + d1 * s
    u3, v3 = x + d3 * (cb * c - sb * s) - a3x, y + d3 * (sb * c + cb * s) - a3y
    return np.stack([x * x + y * y, u2 * u2 + v2 * v2, u3 * u3 + v3 * v3])


def _legs_jacobian(x, y, a, design=(15.91, 0.0, 10.0, 17.04, 16.54, 20.84)):
    """d(squared leg lengths)/d(x, y, alpha) of the default 3-RPR, (..., 3, 3)."""
    a2x, a3x, a3y, d1, d2, d3 = design
    cb = (d1 ** 2 + d3 ** 2 - d2 ** 2) / (2 * d1 * d3)
    sb = np.sqrt(1 - cb ** 2)
    c, s = np.cos(a), np.sin(a)
    c3, s3 = cb * c - sb * s, sb * c + cb * s
    u2, v2 = x + d1 * c - a2x, y + d1 * s
    u3, v3 = x + d3 * c3 - a3x, y + d3 * s3 - a3y
    z = np.zeros_like(x)
    return np.stack([np.stack([2 * x, 2 * y, z], -1),
                     np.stack([2 * u2, 2 * v2, 2 * d1 * (-u2 * s + v2 * c)], -1),
                     np.stack([2 * u3, 2 * v3, 2 * d3 * (-u3 * s3 + v3 * c3)], -1)], -2)


def test_slabs_hold_the_images_of_their_boxes():
    """The mean-value slabs of random boxes of D (frames from the midpoint Jacobians): the
    image s(u) = b(u) - b(u*) of random points u of each box, computed by numpy, lies in
    V s(u_c) +- R (with a float tolerance far below the slabs' widths)."""
    sy, (lo, hi), _, _ = dkp_problem("3rpr")
    run = R.RegionsRun(sy, lo, hi, 31.5 / 16, ("count",), 2.0, 20000, [],
                       ["rho1", "rho2", "rho3"], {}, fixed={}, rel_scale=hi - lo)
    im = SigmaImages(sy, run.free_idx, {}, run._fine_cells())
    rng = np.random.default_rng(3)
    K = 400
    c = rng.uniform(im.dlo, im.dhi, (K, 3)).T
    w = (im.dhi - im.dlo)[:, None] * 10.0 ** rng.uniform(-5, -1.5, (3, K))
    blo, bhi = c - w / 2, c + w / 2
    _, jl, jh, _ = im._singular(np.repeat(im.pbox_lo[:, None], K, 1),
                                np.repeat(im.pbox_hi[:, None], K, 1), blo, bhi)
    V, Rad, ok = im._slabs(blo, bhi, jl, jh)
    assert ok.all()
    uc = 0.5 * blo + 0.5 * bhi
    centre = np.einsum("kij,jk->ik", V, _legs(*uc))
    for _ in range(5):
        u = blo + rng.uniform(0, 1, (3, K)) * (bhi - blo)
        # b(u) = |leg(u)|^2 (G = b(u) - rho^2): s(u) - s(u_c) = b(u) - b(u_c)
        got = np.einsum("kij,jk->ik", V, _legs(*u)) - centre
        tol = 1e-9 * (1 + np.abs(centre))
        assert np.all(np.abs(got) <= Rad + tol)
    # the frame makes the normal slab thin: first row well below the others
    assert np.median(Rad[0] / Rad[1]) < 0.5


def test_coarse_boxes_are_exactly_their_fine_cells():
    """The fine-cell ranges of paving boxes: a box's faces are bit-identical to its first
    and last fine cells' (so its closed cells cover it exactly)."""
    sy, (lo, hi), subs, fixed = dkp_problem("3rpr", {"rho1": sympy.Rational(1498, 100)})
    run = R.RegionsRun(sy, lo, hi, 0.3, ("count",), 2.0, 20000, [], ["rho2", "rho3"], {},
                       fixed=fixed, rel_scale=hi - lo)
    cells = run._fine_cells()
    L = run._fine_depth()
    run._images = types.SimpleNamespace(shape=tuple(len(c[0]) for c in cells))
    rng = np.random.default_rng(2)
    depth = np.stack([rng.integers(0, l + 1, 2000) for l in L], 1)
    index = np.stack([rng.integers(0, 1 << depth[:, a]) for a in range(2)], 1)
    blo, bhi = run.bounds(depth, index)
    first, stop = run._cell_ranges(depth, index)
    for a in range(2):
        clo, chi = cells[a]
        assert np.array_equal(blo[:, a], clo[first[:, a]])
        assert np.array_equal(bhi[:, a], chi[stop[:, a] - 1])
        # the cells in between tile: each cell's hi is the next one's lo (cells clipped
        # away by the box, hi <= lo, only at the ends)
        v = np.nonzero(chi > clo)[0]
        assert np.array_equal(v, np.arange(v[0], v[-1] + 1))
        assert np.array_equal(chi[v][:-1], clo[v][1:])


def test_the_signed_determinant_test_is_exact():
    """_sign_is_det accepts +-det dG/dU expanded and refuses anything else (a term of
    1e-30, a factor 2, another determinant form)."""
    x, y, p = sympy.symbols("x y p")
    eqs = [x ** 2 + y - p, x * y ** 2 - p]
    det = sympy.expand(sympy.Matrix(eqs).jacobian([x, y]).det())

    def fake(ex, kind="list"):
        sy = types.SimpleNamespace(m=2, equations=eqs, unknowns=[x, y],
                                   extras_fn=types.SimpleNamespace(exprs=[ex]),
                                   extra_names=[("s", 0, 1, kind)])
        return types.SimpleNamespace(system=sy, sign_name="s")

    assert SigmaImages._sign_is_det(fake(det))
    assert SigmaImages._sign_is_det(fake(-det))
    assert SigmaImages._sign_is_det(fake(sympy.factor(det)))
    assert not SigmaImages._sign_is_det(fake(det + sympy.Rational(1, 10 ** 30) * x))
    assert not SigmaImages._sign_is_det(fake(2 * det))
    assert not SigmaImages._sign_is_det(fake(det, kind="det"))
    # the 3-RPR's det A is its det dG/dU: one test serves both
    sy = dkp_problem("3rpr")[0]
    im = types.SimpleNamespace(system=sy, sign_name="detA")
    assert SigmaImages._sign_is_det(im)
    assert DOT_REL > 30 * 2.0 ** -52


# -- SLOW: toy systems and another design (new kernels) --------------------------------------
def _check_toy(sy, blo, bhi, eps, oracle, sign=None, sign_oracle=None, k=2, fixed=None):
    pv = R.pave_regions(sy, blo, bhi, eps, fixed=fixed, sign_name=sign, sigma="images")
    assert pv.meta["regions"]["sigma"]["method"] == "images"
    P, own = _points(pv, k, np.random.default_rng(0))
    c = oracle(P)
    bad = np.nonzero(c != pv.count[own])[0]
    assert bad.size == 0, (P[bad[:5]], c[bad[:5]], pv.count[own[bad[:5]]])
    if sign_oracle is not None:
        sc = pv.sign_counts[own]
        has = sc[:, 0] >= 0
        assert has.mean() > 0.8
        assert np.array_equal(sign_oracle(P)[has], sc[has])
    v = pv.box_volumes()
    assert v[pv.count >= 0].sum() > 0.9 * v.sum()
    return pv


def _quartic(P, lim=2.0, sign=lambda r, v: 4 * r * v - 1):
    """Solutions of u1^2 + u2 = a, u2^2 + u1 = b in [-lim, lim]^2 (u2 = a - u1^2, a quartic
    in u1): counts and (n+, n-) of ``sign``."""
    out, pairs = [], []
    for a, b in P:
        r = np.roots([1, 0, -2 * a, 1, a * a - b])
        r = r[np.abs(r.imag) < 1e-7].real
        v = a - r * r
        ok = (np.abs(r) <= lim) & (np.abs(v) <= lim)
        s = sign(r, v)
        out.append(ok.sum())
        pairs.append([np.sum(ok & (s > 0)), np.sum(ok & (s < 0))])
    return np.array(out), np.array(pairs)


@pytest.mark.skipif(not SLOW, reason="new kernels (toy systems); set INTERVALWS_SLOW=1")
def test_toy_systems_agree_with_closed_forms():
    from intervalws.problem import System
    p1, p2, u1, u2 = sympy.symbols("p1 p2 u1 u2")
    # a fold whose image is also the faces' image (m = 1)
    sy = System([p1 ** 3 + p1 - (u1 ** 3 - 3 * u1)], [p1], [u1], ([-2.0], [2.0]))

    def cubic(P):
        a = P[:, 0] ** 3 + P[:, 0]
        return np.array([np.sum(np.abs(r[np.abs(r.imag) < 1e-7].real) <= 2)
                         for r in (np.roots([1, 0, -3, -v]) for v in a)])
    _check_toy(sy, [-2.0], [2.0], 0.01, cubic, k=4)
    # the singular set on a face of D
    sy = System([p1 - u1 ** 2 - u2, p2 - u2], [p1, p2], [u1, u2], ([0.0, -1.0], [1.0, 1.0]))
    _check_toy(sy, [-2.0, -2.0], [2.0, 2.0], 0.02, lambda P: (
        (P[:, 0] - P[:, 1] >= 0) & (P[:, 0] - P[:, 1] <= 1) & (np.abs(P[:, 1]) <= 1)))
    # m = 2 with a signed determinant equal to det dG/dU, and one that is not
    eqs = [p1 - (u1 ** 2 + u2), p2 - (u2 ** 2 + u1)]
    sy = System(eqs, [p1, p2], [u1, u2], ([-2.0, -2.0], [2.0, 2.0]),
                extras={"det": [4 * u1 * u2 - 1]})
    _check_toy(sy, [-3.0, -3.0], [6.0, 6.0], 0.03, lambda P: _quartic(P)[0], sign="det",
               sign_oracle=lambda P: _quartic(P)[1])
    sy = System(eqs, [p1, p2], [u1, u2], ([-2.0, -2.0], [2.0, 2.0]),
                extras={"s": [u1 - sympy.Rational(3, 10)]})
    _check_toy(sy, [-3.0, -3.0], [6.0, 6.0], 0.03, lambda P: _quartic(P)[0], sign="s",
               sign_oracle=lambda P: _quartic(P, sign=lambda r, v: r - 0.3)[1])
    # equations against the parameter order, a decreasing parameter part
    sy = System([p2 ** 3 + p2 + (u1 ** 2 + u2), p1 - (u2 ** 2 + u1)], [p1, p2], [u1, u2],
                ([-2.0, -2.0], [2.0, 2.0]))
    _check_toy(sy, [-3.0, -2.0], [6.0, 2.0], 0.03, lambda P: _quartic(
        np.stack([-(P[:, 1] ** 3 + P[:, 1]), P[:, 0]], 1))[0])
    # parameters near 1e8: cells 5e-10 relative to them
    B = 1e8
    sy = System([p1 - B - (u1 ** 2 - u2 ** 2), p2 + B - 2 * u1 * u2], [p1, p2], [u1, u2],
                ([-3.0, -3.0], [3.0, 3.0]))

    def root(P):
        w = (P[:, 0] - B) + 1j * (P[:, 1] + B)
        z = np.sqrt(w)
        return np.where(w == 0, 1, 2 * ((np.abs(z.real) <= 3) & (np.abs(z.imag) <= 3)))
    _check_toy(sy, [B - 12, -B - 12], [B + 12, -B + 12], 0.05, root)


@pytest.mark.skipif(not SLOW, reason="new kernels (periodic toy); set INTERVALWS_SLOW=1")
def test_a_periodic_unknown_agrees_with_its_closed_form():
    from intervalws.problem import System
    p1, p2, u1, u2 = sympy.symbols("p1 p2 u1 u2")
    sy = System([p1 - (3 * sympy.cos(u1) + u2), p2 - (sympy.sin(u1) + u2 ** 2)], [p1, p2],
                [u1, u2], ([-np.pi, -2.0], [np.pi, 2.0]), periodic=["u1"])
    T = np.polynomial.polynomial

    def count(P):
        out = []
        W, C, S = np.array([1, 0, 1.0]), np.array([1, 0, -1.0]), np.array([0, 2.0])
        for a, b in P:
            # t = tan(u1 / 2): 2t (1 + t^2) + (a (1 + t^2) - 3 (1 - t^2))^2 - b (1 + t^2)^2
            e = T.polysub(a * W, 3 * C)
            q = T.polyadd(T.polymul(S, W), T.polysub(T.polymul(e, e), b * T.polymul(W, W)))
            r = np.roots(q[::-1])
            r = r[np.abs(r.imag) < 1e-7].real
            out.append(np.sum(np.abs(a - 3 * (1 - r * r) / (1 + r * r)) <= 2))
        return np.array(out)
    _check_toy(sy, [-5.0, -3.0], [5.0, 6.0], 0.04, count)


@pytest.mark.skipif(not SLOW, reason="another 3-RPR design (new kernels); INTERVALWS_SLOW=1")
def test_another_design_agrees_with_the_oracles(tmp_path):
    src = open(os.path.join(os.path.dirname(__file__), "..", "models", "3rpr.toml")).read()
    values = dict(A2x="10", A3x="4", A3y="12", d1="8", d2="9", d3="7")
    lines = []
    for line in src.splitlines():
        key = line.split(" = ")[0]
        if key in values:
            line = f"{key} = {values[key]}"
        elif key == "name":
            line = 'name = "3rpr_review"'
        lines.append(line)
    path = tmp_path / "3rpr_review.toml"
    path.write_text("\n".join(lines) + "\n")
    model = iw.load_model(str(path))
    design = {k.lower(): v for k, v in values.items()}
    for rho1 in (5.0, 15.0):
        p = iw.map_joint_space(model, eps=0.25, slice={"rho1": rho1})
        assert p.meta["regions"]["sigma"]["method"] == "images"
        check_rpr3_map(p, {0: rho1}, design=design)
    p = iw.map_joint_space(model, eps=0.1, box={"rho1": (6.5, 9.5), "rho2": (8.5, 11.5),
                                                "rho3": (10.5, 13.5)})
    assert {2, 4} <= set(p.count[p.count >= 0])
    check_rpr3_map(p, {}, design=design, k=1)


@pytest.mark.skipif(not SLOW, reason="whole 3-D joint box; set INTERVALWS_SLOW=1")
def test_the_whole_3d_map_agrees_with_the_oracles():
    p = iw.map_joint_space("3rpr", eps=31.5 / 64)
    assert p.meta["regions"]["sigma"]["method"] == "images"
    assert check_rpr3_map(p, {}, k=1, n_exact=100) > 4_000_000
