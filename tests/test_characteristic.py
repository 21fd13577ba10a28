"""Characteristic surfaces per det A sign (issue 13, Build item 4), checked against an
independent numpy oracle on the 3-RPR slice rho1 = 14.98.

Oracle (no intervalws): the configurations of the slice are (t, alpha) with B1 = rho1 (cos t,
sin t). Singular configurations are sampled as sign changes of det A (the 3x3 Jacobian of
the leg equations in (x, y, alpha), written out by hand) along alpha on a grid of t, refined
by bisection; their joint values q* = (rho2, rho3) follow from the leg lengths. Every DKP
solution at q* is found by a sweep in t: leg 2 gives alpha = phi +- acos(k / R) in closed
form, and the sign changes of the leg-3 residual along each branch are refined by bisection.
Each solution other than the singular one, with a clearly nonzero det A of sign s, is a point
of the characteristic surface of the aspect of sign s (the 3-RPR has one aspect per sign,
bounded by the singular set), so it must lie in ``surface(s)`` in the configuration space,
its pose in ``surface(s, "workspace")`` and q* in ``surface(s, "joint")``.
"""
import os

import numpy as np
import pytest

import intervalws as iw
from intervalws.characteristic import det_sign_factor
from intervalws.cusps import CuspSystem
from oracles import rpr3_leg_vectors as _legs

SLOW = os.environ.get("INTERVALWS_SLOW") == "1"
RHO1 = 14.98
A2X = 15.91                 # the default design (tests/oracles.py RPR3_DEFAULT)
D1 = 17.04


# ------------------------------------------------------------------------------------------
# the independent oracle (numpy)
# ------------------------------------------------------------------------------------------

def det_a(x, y, a):
    """det dF/d(x, y, alpha) of F = (|B1|^2 - rho1^2, |B2 - A2|^2 - rho2^2, |B3 - A3|^2 -
    rho3^2), rows (2x, 2y, 0), (2u2, 2v2, 2(u2 u2' + v2 v2')), (2u3, 2v3, ...)."""
    u2, v2, du2, dv2, u3, v3, du3, dv3 = _legs(x, y, a)
    r = np.array([[2 * x, 2 * y, 0 * x],
                  [2 * u2, 2 * v2, 2 * (u2 * du2 + v2 * dv2)],
                  [2 * u3, 2 * v3, 2 * (u3 * du3 + v3 * dv3)]])
    return np.linalg.det(np.moveaxis(r, (0, 1), (-2, -1)))


def joints(x, y, a):
    u2, v2, _, _, u3, v3, _, _ = _legs(x, y, a)
    return np.hypot(u2, v2), np.hypot(u3, v3)


def singular_points(nt):
    """(x, y, alpha) of singular configurations of the slice: det A sign changes along alpha
    (4096 steps) at nt values of t, refined by 60 bisections."""
    t = np.linspace(-np.pi, np.pi, nt, endpoint=False) + 0.0137
    a = np.linspace(-np.pi, np.pi, 4097)
    T, A = np.meshgrid(t, a, indexing="ij")
    d = det_a(RHO1 * np.cos(T), RHO1 * np.sin(T), A)
    i, j = np.nonzero(np.sign(d[:, :-1]) * np.sign(d[:, 1:]) < 0)
    lo, hi, tt = a[j], a[j + 1], t[i]
    x, y = RHO1 * np.cos(tt), RHO1 * np.sin(tt)
    dlo = det_a(x, y, lo)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        dm = det_a(x, y, mid)
        left = np.sign(dm) == np.sign(dlo)
        lo, dlo, hi = np.where(left, mid, lo), np.where(left, dm, dlo), np.where(left, hi, mid)
    return x, y, 0.5 * (lo + hi)


def _alpha(x, y, rho2, branch):
    """alpha from leg 2 at B1 = (x, y): u cos a + v sin a = k; nan where no solution."""
    u, v = x - A2X, y
    k = (rho2 ** 2 - u ** 2 - v ** 2 - D1 ** 2) / (2 * D1)
    c = k / np.hypot(u, v)
    a = np.arctan2(v, u) + branch * np.arccos(np.where(np.abs(c) <= 1, c, np.nan))
    return np.mod(a + np.pi, 2 * np.pi) - np.pi


def dkp(rho2, rho3, n=6000):
    """Every DKP solution (x, y, alpha) of the slice at each (rho2[i], rho3[i]) found by the
    sweep: sign changes of the leg-3 residual along each leg-2 branch (n steps of t),
    refined by 60 bisections. Returns (index i, x, y, alpha) arrays."""
    rho2, rho3 = np.atleast_1d(rho2)[:, None], np.atleast_1d(rho3)[:, None]
    t = np.linspace(-np.pi, np.pi, n + 1)[None, :]
    out = []
    for branch in (1, -1):
        def g(tt, r2, r3):
            x, y = RHO1 * np.cos(tt), RHO1 * np.sin(tt)
            a = _alpha(x, y, r2, branch)
            return joints(x, y, a)[1] ** 2 - r3 ** 2
        gv = g(t, rho2, rho3)
        i, k = np.nonzero(np.sign(gv[:, :-1]) * np.sign(gv[:, 1:]) < 0)
        r2, r3 = rho2[i, 0], rho3[i, 0]
        lo, hi, glo = t[0, k], t[0, k + 1], gv[i, k]
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            gm = g(mid, r2, r3)
            left = np.sign(gm) == np.sign(glo)
            lo, glo, hi = np.where(left, mid, lo), np.where(left, gm, glo), np.where(left, hi, mid)
        tt = 0.5 * (lo + hi)
        x, y = RHO1 * np.cos(tt), RHO1 * np.sin(tt)
        a = _alpha(x, y, r2, branch)
        j2, j3 = joints(x, y, a)
        ok = (np.abs(j2 - r2) < 1e-8 * r2) & (np.abs(j3 - r3) < 1e-8 * r3)
        out.append((i[ok], x[ok], y[ok], a[ok]))
    return tuple(np.concatenate(z) for z in zip(*out))


def characteristic_points(nt):
    """(rho2, rho3, x, y, alpha, sign det A) of the other DKP solutions at the joint values
    of singular configurations inside the joint box: points of the characteristic surface
    of the aspect of that sign."""
    xs, ys, als = singular_points(nt)
    r2s, r3s = joints(xs, ys, als)
    keep = (0.6 < r2s) & (r2s < 31.9) & (0.6 < r3s) & (r3s < 31.9)
    xs, ys, als, r2s, r3s = xs[keep], ys[keep], als[keep], r2s[keep], r3s[keep]
    i, x, y, a = dkp(r2s, r3s)
    da = np.mod(a - als[i] + np.pi, 2 * np.pi) - np.pi
    other = np.hypot(x - xs[i], y - ys[i]) + 20 * np.abs(da) >= 1e-3   # not the singular one
    d = det_a(x, y, a)
    clear = np.abs(d) >= 1e-6 * 8 * RHO1 * r2s[i] * r3s[i] * D1       # sign clear in floats
    sel = other & clear
    return np.column_stack([r2s[i], r3s[i], x, y, a, np.sign(d)])[sel]


def _inside_union(points, lo, hi, tol=1e-9):
    """Mask: each point (rows) lies in some box, the boxes widened by tol relative."""
    pad = tol * (1 + np.maximum(np.abs(lo), np.abs(hi)))
    lo, hi = lo - pad, hi + pad
    return np.array([np.any(np.all((lo <= p) & (p <= hi), axis=1)) for p in points])


# ------------------------------------------------------------------------------------------
# tests
# ------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def rpr3_char():
    return iw.characteristic_surfaces(iw.load_model("3rpr"), slice={"rho1": RHO1},
                                      eps=1 / 64 if SLOW else 1 / 32)


@pytest.fixture(scope="module")
def oracle_points():
    return characteristic_points(600 if SLOW else 160)


def test_oracle_is_consistent():
    """The oracle's pieces agree with each other: singular points have det A = 0 to float
    accuracy, and the sweep finds the singular configuration among the DKP solutions at a
    generic nonsingular pose's joints (here a pose and its own leg lengths)."""
    x, y, a = singular_points(12)
    assert len(x) > 12
    assert np.all(np.abs(det_a(x, y, a)) < 1e-6 * np.abs(det_a(x, y, a + 0.1)).max())
    t0, a0 = 0.7, 0.3
    x0, y0 = RHO1 * np.cos(t0), RHO1 * np.sin(t0)
    _, xs, ys, als = dkp(*joints(x0, y0, a0))
    assert len(xs) >= 2 and np.min(np.hypot(xs - x0, ys - y0) + np.abs(als - a0)) < 1e-7


def test_every_other_solution_lies_in_its_signs_surface(rpr3_char, oracle_points):
    c = rpr3_char
    assert c.complete and c.variables == ("rho2", "rho3", "x", "y", "alpha")
    assert c.pose == ("x", "y", "alpha")
    pts = oracle_points
    assert len(pts) >= (2000 if SLOW else 600)
    assert {1.0, -1.0} <= set(pts[:, 5].tolist())
    outside_other = []
    for s in (1, -1):
        mine, other = pts[pts[:, 5] == s, :5], pts[pts[:, 5] == -s, :5]
        lo, hi = c.surface(s)
        assert _inside_union(mine, lo, hi).all()
        wlo, whi = c.surface(s, "workspace")
        assert _inside_union(mine[:, 2:], wlo, whi).all()
        jlo, jhi = c.surface(s, "joint")
        assert _inside_union(mine[:, :2], jlo, jhi).all()
        outside_other.append(1 - _inside_union(other, lo, hi).mean())
    # the split is not the trivial one: most points of one sign are outside the other set
    assert min(outside_other) > 0.5, outside_other


def test_signs_are_proven(rpr3_char):
    """A box of certified sign holds no point (on F = 0 or not) of the other sign of det A:
    random points of every such box, det A by the oracle's formula; the undecided boxes are
    a small share of the volume, and every characteristic box's material is kept."""
    c = rpr3_char
    rng = np.random.default_rng(1)
    for s in (1, -1):
        sel = c.split_sign == s
        lo, hi = c.split_lower[sel], c.split_upper[sel]
        assert len(lo) > 100
        u = rng.random((8,) + lo.shape)
        p = lo + u * (hi - lo)
        d = det_a(p[..., 2], p[..., 3], p[..., 4])
        assert np.all(s * d >= -1e-9 * np.abs(d).max())
    vol = np.prod(c.split_upper - c.split_lower, axis=1)
    assert vol[c.split_sign == 0].sum() < 0.1 * vol.sum()
    # the split boxes lie inside the characteristic boxes they came from (volume does not
    # grow) and both signs' sets together are the split boxes
    cvol = np.prod(c.characteristic_upper - c.characteristic_lower, axis=1).sum()
    assert vol.sum() <= cvol * (1 + 1e-12)
    n_pos, n_neg = len(c.surface(1)[0]), len(c.surface(-1)[0])
    assert n_pos + n_neg == len(vol) + np.sum(c.split_sign == 0)


def test_pavings_and_plot(rpr3_char):
    import matplotlib
    matplotlib.use("Agg")
    from intervalws.plotting import plot_characteristic
    c = rpr3_char
    w = c.paving(1, "workspace")
    assert w.variables == ["x", "y", "alpha"] and len(w) == len(c.surface(1)[0])
    assert w.meta["characteristic"] == {"sign": 1, "space": "workspace"}
    assert np.array_equal(w.status == iw.UNDECIDED, c.split_sign[c.split_sign >= 0] == 0)
    assert np.all((w.lower[:, :2] >= -RHO1 - 1e-6) & (w.upper[:, :2] <= RHO1 + 1e-6))
    j = c.paving(-1, "joint")
    assert j.variables == ["rho2", "rho3"]
    # the joint-space boxes are projection boxes (they cover g of the surfaces)
    plo, phi = c.surface(-1, "joint")
    assert len(plo) <= len(c.projection_lower)
    assert all(np.any(np.all((c.projection_lower == a) & (c.projection_upper == b), axis=1))
               for a, b in zip(plo[:50], phi[:50]))
    arts = plot_characteristic(c)
    ax = arts[0].axes
    assert ax.get_xlabel().startswith("rho2") and ax.get_ylabel().startswith("rho3")
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert any("det A > 0" in t for t in labels) and any("det A < 0" in t for t in labels)
    from matplotlib.figure import Figure
    ax3 = Figure().add_subplot(projection="3d")
    arts = plot_characteristic(c, space="workspace", ax=ax3, sign=1)
    assert ax3.get_zlabel().startswith("alpha")


def test_sign_factor_after_elimination():
    """After eliminating the explicit unknowns (the RPR-2PRR: x, y and the passive joints),
    det A of the model and det J of the reduced system differ by a constant factor whose
    sign det_sign_factor reads: checked here in floats at random points (sympy lambdify)."""
    m = iw.load_model("rpr2prr")
    s = CuspSystem(m, {"rho1": 2})
    assert s.eliminated
    f = det_sign_factor(s)
    assert f in (1, -1)
    rng = np.random.default_rng(3)
    V = list(s.variables)
    for _ in range(5):
        vals = dict(zip(V, rng.uniform(-2, 2, len(V))))
        full = dict(vals)
        for u, e in s.eliminated:
            full[u] = float(e.subs(vals))
        da = float(m.A.subs(full).det())
        dj = float(s.J.subs(vals).det())
        assert np.sign(da) * np.sign(dj) == f
    assert det_sign_factor(CuspSystem(iw.load_model("3rpr"), {"rho1": RHO1})) == 1


def test_bad_input(rpr3_char):
    with pytest.raises(iw.InputError, match="sign_splits"):
        iw.characteristic_surfaces(iw.load_model("3rpr"), slice={"rho1": RHO1},
                                   sign_splits=-1)
    with pytest.raises(iw.InputError, match="sign"):
        rpr3_char.surface(0)
    with pytest.raises(iw.InputError, match="space"):
        rpr3_char.surface(1, "pose")
    js_like = iw.Paving.from_boxes([[0, 0]], [[1, 1]], variables=["a", "b"])
    with pytest.raises(iw.InputError, match="needs a model"):
        iw.characteristic_surfaces(js_like).surface(1)


def test_report_section(rpr3_char, tmp_path):
    import json
    p = iw.Paving.from_boxes([[0.5, 0.5]], [[32, 32]], variables=["rho2", "rho3"])
    path = iw.report(p, str(tmp_path), characteristic=rpr3_char)
    page = open(path, encoding="utf-8").read()
    sec = page[page.index("<h2>Characteristic surfaces</h2>"):]
    assert sec.count("data:image/png") >= 2 and "det A &gt; 0" in sec
    s = json.load(open(tmp_path / "summary.json"))["characteristic"]
    for sign in (1, -1):
        for space in ("configuration", "workspace", "joint"):
            assert s[f"sign {sign:+d}"][space] == len(rpr3_char.surface(sign, space)[0])
    assert s["undecided_boxes"] == int(np.sum(rpr3_char.split_sign == 0))
    with pytest.raises(TypeError, match="CharacteristicSets"):
        iw.report(p, str(tmp_path), characteristic="no")


# ------------------------------------------------------------------------------------------
# RPR-2PRR, slice rho1 = 2: eliminated unknowns (x, y, rho2, rho3), det A = c det J with c < 0
# ------------------------------------------------------------------------------------------

def _wrap(a):
    return np.mod(a + np.pi, 2 * np.pi) - np.pi


def rpr2prr_det_a(a2, a3, ph):
    """det dF/d(x, y, phi, rho2, rho3) of the source's F1..F5 (a = b = 1, l2 = l3 = 3),
    rows written out by hand (as tests/oracles_rpr2prr.py does), x and y from F4 and F2."""
    x, y = 3 * np.cos(a3) - np.cos(ph), 3 * np.sin(a2)
    cp, sp = np.cos(ph), np.sin(ph)
    z, o = np.zeros_like(x), np.ones_like(x)
    J = np.array([[-o, z, z, o, z], [z, -o, z, z, z],
                  [2 * (x - cp), 2 * (y - sp), 2 * (x - cp) * sp - 2 * (y - sp) * cp, z, z],
                  [-o, z, sp, z, z], [z, -o, -cp, z, o]])
    with np.errstate(invalid="ignore"):          # nan where no configuration (branch ends)
        return np.linalg.det(np.moveaxis(J, (0, 1), (-2, -1)))


def _rpr2prr_alpha2(a3, ph, branch, rho1=2.0):
    """alpha2 of the configurations at (alpha3, phi): F3 with x, y eliminated gives
    3 sin(alpha2) = sin(phi) +- sqrt(rho1^2 - (3 cos(alpha3) - 2 cos(phi))^2); branch in
    0..3 picks the sign and asin / pi - asin. nan where none."""
    R = rho1 ** 2 - (3 * np.cos(a3) - 2 * np.cos(ph)) ** 2
    s = (np.sin(ph) + (1 if branch & 1 else -1) * np.sqrt(np.where(R >= 0, R, np.nan))) / 3
    a = np.arcsin(np.where(np.abs(s) <= 1, s, np.nan))
    return _wrap(np.pi - a) if branch & 2 else a


def rpr2prr_characteristic_points(n3, rho1=2.0):
    """(alpha2, alpha3, phi, x, y, sign det A) of the other DKP solutions at the joints of
    singular configurations (det A sign changes along phi on each branch, bisected)."""
    a3 = np.linspace(-np.pi, np.pi, n3, endpoint=False) + 0.011
    ph = np.linspace(-np.pi, np.pi, 2049)
    sing = []
    for br in range(4):
        A3, PH = np.meshgrid(a3, ph, indexing="ij")
        d = rpr2prr_det_a(_rpr2prr_alpha2(A3, PH, br), A3, PH)
        i, j = np.nonzero(np.sign(d[:, :-1]) * np.sign(d[:, 1:]) < 0)
        lo, hi, t3 = ph[j], ph[j + 1], a3[i]
        dlo = d[i, j]
        for _ in range(50):
            mid = 0.5 * (lo + hi)
            dm = rpr2prr_det_a(_rpr2prr_alpha2(t3, mid, br), t3, mid)
            left = np.sign(dm) == np.sign(dlo)
            lo, dlo, hi = np.where(left, mid, lo), np.where(left, dm, dlo), np.where(left, hi, mid)
        p = 0.5 * (lo + hi)
        a2 = _rpr2prr_alpha2(t3, p, br)
        ok = np.isfinite(a2) & (np.abs(rpr2prr_det_a(a2, t3, p)) < 1e-6)
        sing.append(np.column_stack([a2, t3, p])[ok])
    sing = np.concatenate(sing)
    a2s, a3s, phs = sing[:, :1], sing[:, 1:2], sing[:, 2]
    grid = np.linspace(-np.pi, np.pi, 4097)[None, :]

    def G(p, a2, a3):
        return (3 * np.cos(a3) - 2 * np.cos(p)) ** 2 + (3 * np.sin(a2) - np.sin(p)) ** 2 - rho1 ** 2
    g = G(grid, a2s, a3s)
    i, k = np.nonzero(np.sign(g[:, :-1]) * np.sign(g[:, 1:]) < 0)
    lo, hi, glo = grid[0, k], grid[0, k + 1], g[i, k]
    for _ in range(55):
        mid = 0.5 * (lo + hi)
        gm = G(mid, a2s[i, 0], a3s[i, 0])
        left = np.sign(gm) == np.sign(glo)
        lo, glo, hi = np.where(left, mid, lo), np.where(left, gm, glo), np.where(left, hi, mid)
    p = 0.5 * (lo + hi)
    a2, a3 = a2s[i, 0], a3s[i, 0]
    d = rpr2prr_det_a(a2, a3, p)
    sel = (np.abs(_wrap(p - phs[i])) > 1e-3) & (np.abs(d) > 1e-5)
    x, y = 3 * np.cos(a3) - np.cos(p), 3 * np.sin(a2)
    return np.column_stack([a2, a3, p, x, y, np.sign(d)])[sel]


def test_rpr2prr_surfaces_after_elimination():
    """The RPR-2PRR slice rho1 = 2: the cusp system eliminates x, y, rho2, rho3, so its det J
    is det A times a negative constant, and the pose coordinates x, y come from their
    interval kernels. Every other DKP solution at a singular configuration's joints (numpy
    oracle above, det A of the source's Jacobian) lies in its sign's set, in the
    configuration space (alpha2, alpha3, phi) and in the workspace (x, y, phi)."""
    c = iw.characteristic_surfaces(iw.load_model("rpr2prr"), slice={"rho1": 2},
                                   eps=1 / 64 if SLOW else 1 / 32)
    assert c.variables == ("alpha2", "alpha3", "phi") and c.pose == ("x", "y", "phi")
    pts = rpr2prr_characteristic_points(600 if SLOW else 200)
    assert len(pts) >= (1000 if SLOW else 300) and {1.0, -1.0} <= set(pts[:, 5].tolist())
    outside_other = []
    for s in (1, -1):
        mine, other = pts[pts[:, 5] == s], pts[pts[:, 5] == -s]
        lo, hi = c.surface(s)
        assert _inside_union(mine[:, :3], lo, hi).all()
        wlo, whi = c.surface(s, "workspace")
        assert _inside_union(mine[:, [3, 4, 2]], wlo, whi).all()
        outside_other.append(1 - _inside_union(other[:, :3], lo, hi).mean())
    assert min(outside_other) > 0.5, outside_other
