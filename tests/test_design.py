"""iw.design_map (issue 14): certified cusp counts over the RPR-2PRR design space.

Independent oracle (not the cusp system the map solves): for a fixed design, the DKP of
``rpr2prr_design`` reduces to one equation in phi,
    g(phi) = (L2 cos a3 - cos phi)^2 + (L2 sin a2 - b sin phi)^2 - rho1^2 = 0
(x = L2 cos a3 - cos phi, y = L2 sin a2 - b sin phi). A cusp is a triple root:
g = g' = g'' = 0. g' and g'' are linear in (u, w) = (L2 cos a3, L2 b sin a2), whose solution
is u = -(b^2 - 1) cos^3 phi, w = (b^2 - 1) sin^3 phi; then g = 0 is one equation
G(phi) = 0. Each root phi with |u| < L2 and |w| < b L2 gives four cusps
(a3 = +-acos(u / L2), a2 = asin(w / (b L2)) or pi - asin(...)). The roots of G are found on a
dense grid (sign changes), refined with mpmath at 30 digits; a design whose G has a near
double root, or a root near |u| = L2 / |w| = b L2, is "inconclusive" and skipped (counted).
The oracle's cusps are checked against the model's own equations and source 000's cusp_bis
minors at 30 digits.
"""

import os
import time

import mpmath
import numpy as np
import pytest

import intervalws as iw
from intervalws.design import design_map, task_results
from intervalws.errors import InputError

SLOW = os.environ.get("INTERVALWS_SLOW", "") not in ("", "0")
MODEL = "rpr2prr_design"
BOX = {"b": (1.95, 2.05), "L2": (1.05, 1.15)}   # 4 tasks: executors, dead worker, time limit
# crosses the 0 / 16 transition (L2 ~ 1.09 at b = 2): 0 certified below, 16 above L2 ~ 1.25
ORACLE_BOX = {"b": (2.0, 2.1), "L2": (1.0, 1.3)}
SLICE = {"rho1": 1}


def _G(phi, b, L2, rho1, lib=np):
    k = b * b - 1
    c, s = lib.cos(phi), lib.sin(phi)
    u, w = -k * c ** 3, k * s ** 3
    return (u - c) ** 2 + (w / b - b * s) ** 2 - rho1 ** 2, u, w


def oracle_cusps(b, L2, rho1, n=4096, tol=1e-9):
    """The cusps (phi, alpha2, alpha3) of one design, or None when inconclusive."""
    ph = np.linspace(-np.pi, np.pi, n + 1)
    G, u, w = _G(ph, b, L2, rho1)
    dG = np.gradient(G, ph)
    # near-double roots: |G| small where G' changes sign -> inconclusive
    crit = np.nonzero(np.sign(dG[:-1]) != np.sign(dG[1:]))[0]
    mpmath.mp.dps = 30
    f = lambda t: _G(t, mpmath.mpf(b), mpmath.mpf(L2), mpmath.mpf(rho1), mpmath)[0]
    for i in crit:
        try:
            t = mpmath.findroot(lambda t: mpmath.diff(f, t), ph[i])
        except (ValueError, ZeroDivisionError):
            continue
        if abs(f(t)) < tol:
            return None
    out = []
    for i in np.nonzero(np.sign(G[:-1]) != np.sign(G[1:]))[0]:
        t = mpmath.findroot(f, (ph[i], ph[i + 1]), solver="anderson")
        _, uu, ww = _G(t, mpmath.mpf(b), mpmath.mpf(L2), mpmath.mpf(rho1), mpmath)
        cu, sw = uu / L2, ww / (b * L2)
        if min(abs(abs(cu) - 1), abs(abs(sw) - 1)) < tol:
            return None
        if abs(cu) < 1 and abs(sw) < 1:
            a3 = mpmath.acos(cu)
            a2 = mpmath.asin(sw)
            for aa2 in (a2, mpmath.pi - a2):
                for aa3 in (a3, -a3):
                    out.append((t, aa2, aa3))
    return out


def _check_on_model(b, L2, rho1, cusps):
    """Each oracle cusp solves F = 0 and source 000's cusp_bis minors (30 digits)."""
    mpmath.mp.dps = 30
    for phi, a2, a3 in cusps:
        x = L2 * mpmath.cos(a3) - mpmath.cos(phi)
        y = L2 * mpmath.sin(a2) - b * mpmath.sin(phi)
        S2 = x - L2 * mpmath.cos(a2) + b * mpmath.cos(phi)
        S3 = y - L2 * mpmath.sin(a3) + mpmath.sin(phi)
        c, s = mpmath.cos(phi), mpmath.sin(phi)
        F = [x ** 2 + y ** 2 - rho1 ** 2, x - S2 - L2 * mpmath.cos(a2) + b * c,
             y - L2 * mpmath.sin(a2) + b * s, x - L2 * mpmath.cos(a3) + c,
             y - S3 - L2 * mpmath.sin(a3) + s]
        # det A (cusp_bis[5]) and the derivative of the reduced DKP equation twice
        detA = 2 * b * c * y - 2 * s * x
        g = lambda t: (L2 * mpmath.cos(a3) - mpmath.cos(t)) ** 2 + \
            (L2 * mpmath.sin(a2) - b * mpmath.sin(t)) ** 2 - rho1 ** 2
        for v in F + [detA, mpmath.diff(g, phi, 1), mpmath.diff(g, phi, 2)]:
            assert abs(v) < 1e-12


def _arrays(p):
    return p.lower, p.upper, p.status, p.count


def _same(p, q):
    for a, b in zip(_arrays(p), _arrays(q)):
        np.testing.assert_array_equal(a, b)


@pytest.fixture(scope="module")
def serial():
    return design_map(MODEL, BOX, slice=SLICE, eps=0.05, processes=1, grid=(2, 2))


def test_model_loads_and_oracle_on_model():
    m = iw.load_model(MODEL)
    assert m.joint_names == ("rho1", "alpha2", "alpha3") or list(m.joint_names) == \
        ["rho1", "alpha2", "alpha3"]
    assert set(m.parameters) == {"a", "b", "L2"}
    for b, L2 in ((2.0, 2.0), (0.5, 1.0), (1.5, 0.9)):
        cs = oracle_cusps(b, L2, 1.0)
        assert cs is not None and len(cs) in (0, 16)
        _check_on_model(b, L2, 1.0, cs)
    assert len(oracle_cusps(2.0, 2.0, 1.0)) == 16
    assert len(oracle_cusps(2.0, 0.5, 1.0)) == 0


@pytest.fixture(scope="module")
def oracle_map():
    return design_map(MODEL, ORACLE_BOX, slice=SLICE, eps=0.05, processes=1)


def test_counts_match_oracle_at_random_designs(oracle_map):
    p = oracle_map
    assert p.complete and len(p) == len(p.count)
    assert set(np.unique(p.count)) <= {-1, 0, 16}      # roots of G come in fours: 0 or 16
    cert = p.count >= 0
    area = np.prod(np.diff(np.array(list(ORACLE_BOX.values())), axis=1))
    assert p.box_volumes()[cert].sum() > 0.2 * area
    rng = np.random.default_rng(14)
    idx = np.nonzero(cert)[0]
    n = 2000 if SLOW else 300
    checked = skipped = 0
    for i in rng.choice(idx, n):
        x = rng.uniform(p.lower[i], p.upper[i])
        cs = oracle_cusps(x[0], x[1], 1.0)
        if cs is None:
            skipped += 1
            continue
        checked += 1
        assert len(cs) == p.count[i], (x, len(cs), p.count[i])
    assert skipped < 0.01 * n


def test_processes_give_identical_arrays(serial):
    q = design_map(MODEL, BOX, slice=SLICE, eps=0.05, processes=2, grid=(2, 2))
    assert q.meta["executor"].startswith("processes")
    _same(serial, q)


@pytest.mark.skipif(not SLOW, reason="INTERVALWS_SLOW=1 (the dask test kills a worker in CI)")
def test_dead_worker_resubmitted(serial, tmp_path):
    marker = tmp_path / "killed"
    q = design_map(MODEL, BOX, slice=SLICE, eps=0.05, processes=2, grid=(2, 2),
                   _fault_marker=str(marker))
    assert marker.exists()            # a worker really died
    _same(serial, q)


def test_time_limit_partial_and_resume(serial):
    t0 = time.perf_counter()
    one = design_map(MODEL, {"b": (1.95, 2.0), "L2": (1.05, 1.1)}, slice=SLICE, eps=0.05,
                     processes=1)
    t1 = time.perf_counter() - t0
    p = design_map(MODEL, BOX, slice=SLICE, eps=0.05, processes=1, grid=(2, 2),
                   time_limit=0.5 * t1)
    done = p.meta["tasks_done"]
    assert 1 <= done < 4 and not p.complete
    # the finished tasks' boxes are those of the serial map, the rest is pending
    kept = task_results(p)
    n_done = sum(len(kept[i]["count"]) for i in kept)
    np.testing.assert_array_equal(p.lower[:n_done], serial.lower[:n_done])
    np.testing.assert_array_equal(p.count[:n_done], serial.count[:n_done])
    assert np.all(p.status[n_done:] == iw.PENDING)
    # resume runs the unfinished tasks only: the result is the serial map
    q = design_map(MODEL, BOX, slice=SLICE, eps=0.05, processes=1, grid=(2, 2), resume=p)
    assert q.complete
    _same(serial, q)
    # a deadline already passed: nothing finished, every task one pending box
    z = design_map(MODEL, BOX, slice=SLICE, eps=0.05, processes=1, grid=(2, 2),
                   time_limit=1e-9)
    assert not z.complete and len(z) == 4 and np.all(z.status == iw.PENDING)


def test_dask_local_cluster_identical_and_dead_worker(serial, tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    with distributed.LocalCluster(n_workers=2, processes=True, threads_per_worker=1,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        q = design_map(MODEL, BOX, slice=SLICE, eps=0.05, client=client, grid=(2, 2))
        assert q.meta["executor"] == "dask"
        _same(serial, q)
        marker = tmp_path / "killed"
        r = design_map(MODEL, BOX, slice=SLICE, eps=0.05, client=client, grid=(2, 2),
                       _fault_marker=str(marker))
        assert marker.exists()
        _same(serial, r)


@pytest.mark.parametrize("kw, msg", [
    (dict(design={"c": (0, 1)}), "neither a parameter"),
    (dict(design={"b": (2, 1)}), "empty or inverted"),
    (dict(design={"b": (1, 1)}), "empty or inverted"),
    (dict(design={"b": (1, 2)}, slice={}), "exactly 2 free joints"),
    (dict(design={"b": (1, 2)}, quantity="volume"), "quantity must be one of"),
    (dict(design={"b": (1, 2)}, slice={"rho9": 1}), "not a joint"),
    (dict(design={"rho1": (0.2, 9)}), "joint limits"),
    (dict(design={"b": (1, 2)}, method="cad"), "method must be one of"),
])
def test_bad_input(kw, msg):
    kw.setdefault("slice", SLICE)
    with pytest.raises(ValueError, match=msg):
        design_map(MODEL, processes=1, **kw)


def test_not_implemented_quantities():
    # aspects is implemented for rpr2prr_design's shape (tests/test_design_aspects.py); a
    # model of another shape (three free joints here) is refused with the reason
    for q in ("aspects",):
        with pytest.raises(NotImplementedError, match="free joints"):
            design_map(MODEL, {"b": (1, 2)}, slice={}, quantity=q, processes=1)


def test_unreachable_client():
    pytest.importorskip("dask.distributed")
    with pytest.raises(ValueError, match="cannot reach a dask scheduler"):
        design_map(MODEL, {"b": (1.9, 2.0)}, slice=SLICE, client="tcp://127.0.0.1:9",
                   processes=1)


def test_cli_design(tmp_path):
    import json
    from intervalws.cli import main
    import io
    buf = io.StringIO()
    rc = main(["design", MODEL, "--param", "b=2.0:2.05", "--param", "L2=1.05:1.075",
               "--slice", "rho1=1", "--processes", "1", "--out", str(tmp_path)], out=buf)
    assert rc == 0 and "certified" in buf.getvalue()
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["quantity"] == "cusps" and s["boxes"] >= 1 and set(s["design"]) == {"b", "L2"}
    assert (tmp_path / "design_map.png").stat().st_size > 1000
    p = iw.Paving.load(str(tmp_path / "design_map.npz"))
    assert p.variables == ["b", "L2"]
    assert main(["design", MODEL, "--param", "b=2:1", "--slice", "rho1=1"],
                out=io.StringIO()) == 2


@pytest.mark.skipif(not SLOW, reason="INTERVALWS_SLOW=1: 5,000 designs, a 3-D design map")
def test_slow_5000_random_designs_and_rho1_design_coordinate():
    p = design_map(MODEL, {"b": (1.8, 2.3), "L2": (1.5, 2.0)}, slice=SLICE, eps=0.05)
    cert = np.nonzero(p.count >= 0)[0]
    assert cert.size
    rng = np.random.default_rng(5000)
    w = p.box_volumes()[cert] / p.box_volumes()[cert].sum()
    skipped = 0
    for i in rng.choice(cert, 5000, p=w):
        x = rng.uniform(p.lower[i], p.upper[i])
        cs = oracle_cusps(x[0], x[1], 1.0, n=1024)
        if cs is None:
            skipped += 1
            continue
        assert len(cs) == p.count[i], (x, len(cs), p.count[i])
    assert skipped < 50
    # rho1 as a third design coordinate (source 000's (b, L2, rho1) space)
    q = design_map(MODEL, {"b": (2.0, 2.05), "L2": (1.8, 1.85), "rho1": (1.0, 1.05)},
                   eps=0.05, processes=1)
    assert q.variables == ["b", "L2", "rho1"] and q.complete
    for i in np.nonzero(q.count >= 0)[0]:
        for x in rng.uniform(q.lower[i], q.upper[i], (20, 3)):
            cs = oracle_cusps(*x)
            assert cs is None or len(cs) == q.count[i]


def test_resume_from_saved_file(tmp_path):
    box = {"b": (2.0, 2.1), "L2": (1.05, 1.075)}
    full = design_map(MODEL, box, slice=SLICE, eps=0.05, processes=1, grid=(2, 1))
    p = design_map(MODEL, box, slice=SLICE, eps=0.05, processes=1, grid=(2, 1),
                   time_limit=1e-3)
    assert not p.complete and p.meta["tasks_done"] <= 1
    p.save(str(tmp_path / "part.npz"))
    q = design_map(None, resume=iw.Paving.load(str(tmp_path / "part.npz")), processes=1)
    assert q.complete
    _same(full, q)
    # the model may be omitted on resume (the saved map names it); without both: one error
    r = design_map(resume=iw.Paving.load(str(tmp_path / "part.npz")), processes=1)
    _same(full, r)
    with pytest.raises(InputError, match="needs a model"):
        design_map(design=box)


def _agree_at_random_designs(p, n, seed, grid=1024):
    """``n`` random designs in the certified boxes of ``p`` (area weighted): the map's count
    equals the oracle's number of cusps. Returns (checked, skipped as inconclusive)."""
    cert = np.nonzero(p.count >= 0)[0]
    assert cert.size
    rng = np.random.default_rng(seed)
    vol = p.box_volumes()[cert]
    rho = {k: float(v) for k, v in (p.meta.get("slice") or {}).items()}
    checked = skipped = 0
    for i in rng.choice(cert, n, p=vol / vol.sum()):
        x = dict(zip(p.variables, rng.uniform(p.lower[i], p.upper[i])))
        x.update(rho)
        cs = oracle_cusps(x["b"], x["L2"], x["rho1"], n=grid)
        if cs is None:
            skipped += 1
            continue
        checked += 1
        assert len(cs) == p.count[i], (x, len(cs), p.count[i])
    return checked, skipped


def test_sheet_engine_kept_for_comparison():
    box = {"b": (2.0, 2.05), "L2": (1.95, 2.0)}
    sh = design_map(MODEL, box, slice=SLICE, eps=0.05, processes=1, method="sheets")
    rg = design_map(MODEL, box, slice=SLICE, eps=0.05, processes=1)
    assert sh.meta["method"] == "sheets" and rg.meta["method"] == "regions"
    for p in (sh, rg):
        assert p.complete and set(np.unique(p.count)) <= {-1, 0, 16}
        if np.any(p.count >= 0):
            _agree_at_random_designs(p, 20, 1)
    # far from the transition the regions engine certifies the whole box (16 cusps)
    cert = lambda p: p.box_volumes()[p.count >= 0].sum()
    assert cert(rg) >= cert(sh) - 1e-12
    assert np.all(rg.count == 16)


def test_regions_window_random_designs():
    """CI-sized: a window of the full map across the 0 / 16 transition, regions engine."""
    p = design_map(MODEL, {"b": (1.8, 2.0), "L2": (0.9, 1.3)}, slice=SLICE, eps=0.05,
                   processes=1)
    area = 0.2 * 0.4
    assert p.box_volumes()[p.count >= 0].sum() > 0.6 * area
    checked, skipped = _agree_at_random_designs(p, 200, 7)
    assert skipped < 5 and checked + skipped == 200


@pytest.mark.skipif(not SLOW, reason="INTERVALWS_SLOW=1: the full design map, 5,000 designs")
def test_slow_full_map_85_percent_and_5000_designs():
    """Issue 14's done-when: b in [0.2, 2.5] x L2 in [0.1, 3], rho1 = 1, eps 0.05, with the
    default task grid (edges on the multiples of 1: the degenerate design b = 1 is a task
    edge); the map is saved to $INTERVALWS_DESIGN_SAVE when set (README figure,
    docs/make_design_figure.py)."""
    p = design_map(MODEL, {"b": (0.2, 2.5), "L2": (0.1, 3.0)}, slice=SLICE, eps=0.05)
    if os.environ.get("INTERVALWS_DESIGN_SAVE"):
        p.save(os.environ["INTERVALWS_DESIGN_SAVE"])
    assert p.complete
    share = p.box_volumes()[p.count >= 0].sum() / (2.3 * 2.9)
    assert share >= 0.85, share
    checked, skipped = _agree_at_random_designs(p, 5000, 85)
    assert skipped < 50


# -- quantity "dkp_max" --------------------------------------------------------------------
# Independent oracle: for a design (b, L2) at rho1 and joints (a2, a3), the DKP solutions are
# the roots phi of g(phi) = (u - cos phi)^2 + (v - b sin phi)^2 - rho1^2, u = L2 cos a3,
# v = L2 sin a2; with t = tan(phi / 2), (1 + t^2)^2 g is the quartic
#   (A + 2u + 1) t^4 - 4vb t^3 + (2A - 2 + 4b^2) t^2 - 4vb t + (A - 2u + 1),
# A = u^2 + v^2 - rho1^2 (phi = pi is t = infinity: a vanishing leading coefficient), solved
# by numpy (companion eigenvalues) at many joint values at once.

def oracle_dkp_counts(b, L2, rho1, a2, a3):
    """Number of real DKP roots at each joint (a2[i], a3[i]); -1 where a root is ambiguous
    (imaginary part neither clearly 0 nor clearly not, or two real roots closer than 1e-6,
    or a root near phi = pi)."""
    u, v = L2 * np.cos(a3), L2 * np.sin(a2)
    A = u * u + v * v - rho1 * rho1
    c = np.stack([A + 2 * u + 1, -4 * v * b + 0 * u, 2 * A - 2 + 4 * b * b + 0 * u,
                  -4 * v * b + 0 * u, A - 2 * u + 1], axis=1)
    good = np.abs(c[:, 0]) > 1e-6 * np.abs(c).max(axis=1)
    comp = np.zeros((len(u), 4, 4))
    comp[:, 0, :] = -c[:, 1:] / np.where(good, c[:, 0], 1.0)[:, None]
    comp[:, 1, 0] = comp[:, 2, 1] = comp[:, 3, 2] = 1.0
    t = np.linalg.eigvals(comp)
    im = np.abs(t.imag) / (1 + np.abs(t))
    real = im < 1e-9
    good &= np.all(real | (im > 1e-5), axis=1)
    gaps = np.diff(np.sort(np.where(real, np.arctan(t.real), np.nan), axis=1), axis=1)
    good &= ~np.any(np.isfinite(gaps) & (gaps < 1e-6), axis=1)
    n = real.sum(axis=1)
    # the pose and passive joints of every root stay inside the model's bounds
    phi = 2 * np.arctan(np.where(real, t.real, 0.0))
    x, y = u[:, None] - np.cos(phi), v[:, None] - b * np.sin(phi)
    S2 = x - L2 * np.cos(a2)[:, None] + b * np.cos(phi)
    S3 = y - L2 * np.sin(a3)[:, None] + np.sin(phi)
    inb = (np.abs(x) < 3.5) & (np.abs(y) < 3.5) & (np.abs(S2) < 9) & (np.abs(S3) < 7.5)
    assert np.all(inb | ~real)
    return np.where(good, n, -1)


def _dkp_oracle_max(b, L2, rho1, rng, n=40_000):
    a2, a3 = rng.uniform(-np.pi, np.pi, (2, n))
    c = oracle_dkp_counts(b, L2, rho1, a2, a3)
    return int(c.max()), int(np.sum(c == c.max()))


def _check_dkp_map(p, n, seed):
    bound = p.meta["bezout_bound"]
    low = np.asarray(p.meta["dkp_max_lower"])
    assert bound == 4 and len(low) == len(p)
    assert set(np.unique(p.count)) <= {-1, 4}
    assert np.all(low <= bound) and np.all((p.count < 0) | (low == p.count))
    rng = np.random.default_rng(seed)
    vol = p.box_volumes()
    idx = np.nonzero(low >= 0)[0]
    for i in rng.choice(idx, n, p=vol[idx] / vol[idx].sum()):
        x = rng.uniform(p.lower[i], p.upper[i])
        top, hits = _dkp_oracle_max(x[0], x[1], 1.0, rng)
        assert top <= bound                           # none with more than the bound
        if p.count[i] >= 0:
            assert top == p.count[i] and hits > 0, (x, top, p.count[i])
        else:
            assert top >= low[i], (x, top, low[i])


def test_dkp_max_certified_against_oracle():
    p = design_map(MODEL, {"b": (2.0, 2.1), "L2": (1.5, 1.6)}, slice=SLICE,
                   quantity="dkp_max", eps=0.05, processes=1)
    assert p.complete and p.meta["quantity"] == "dkp_max"
    assert p.meta["method"] == "dkp_max" and p.meta["design"]["method"] == "regions"
    assert p.box_volumes()[p.count == 4].sum() > 0.5 * 0.01
    _check_dkp_map(p, 3, 4)
    # the oracle itself: 4 roots at a joint of the thin 4-solution region (a3 = pi / 2,
    # 0 < |v| < b - 1), 2 at a generic one, agreeing with a dense scan of g's sign changes
    for a2, a3, n in ((0.3, np.pi / 2, 4), (1.0, 0.4, 2)):
        assert oracle_dkp_counts(2.0, 1.5, 1.0, np.array([a2]), np.array([a3]))[0] == n
        ph = np.linspace(-np.pi, np.pi, 20001)
        g = (1.5 * np.cos(a3) - np.cos(ph)) ** 2 + (1.5 * np.sin(a2) - 2 * np.sin(ph)) ** 2 - 1
        assert np.sum(np.sign(g[1:]) != np.sign(g[:-1])) == n


def test_dkp_max_refused_without_bezout_form():
    import sympy
    x, y, q, r, L = sympy.symbols("x y q r L")
    base = dict(name="nobezout", pose=[x, y], joints=[q, r], parameters={"L": 1},
                bounds={"x": [-2, 2], "y": [-2, 2]}, joint_limits={"q": [-3, 3], "r": [-3, 3]})
    m = iw.Model.from_sympy(equations=[q - L * sympy.exp(x) - y, r - y], **base)
    with pytest.raises(InputError, match="needs an upper bound.*not polynomial"):
        design_map(m, {"L": (1, 2)}, quantity="dkp_max", processes=1)
    base["bounds"] = {"x": [-4, 4], "y": [-2, 2]}
    m = iw.Model.from_sympy(equations=[q - L * sympy.sin(x) - y, r - y], **base)
    with pytest.raises(InputError, match="not one-to-one"):
        design_map(m, {"L": (1, 2)}, quantity="dkp_max", processes=1)


def test_cli_design_dkp_max(tmp_path, design_cli):
    rc, text, s = design_cli(MODEL, "2.0:2.05", "1.5:1.55", "dkp_max")
    assert rc == 0 and "certified" in text
    assert s["quantity"] == "dkp_max" and s["bezout_bound"] == 4
    assert sum(s["area_by_lower_bound"].values()) <= s["area"] + 1e-12
    assert (tmp_path / "design_map.png").stat().st_size > 1000


@pytest.mark.skipif(not SLOW, reason="INTERVALWS_SLOW=1: a larger dkp_max window, 200 designs")
def test_slow_dkp_max_window():
    p = design_map(MODEL, {"b": (1.8, 2.3), "L2": (1.5, 2.0)}, slice=SLICE,
                   quantity="dkp_max", eps=0.05, processes=2)
    assert p.complete
    assert p.box_volumes()[p.count == 4].sum() > 0.8 * 0.25
    _check_dkp_map(p, 200, 40)
