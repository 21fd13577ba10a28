"""3-RPS (seed 001, g = h = 1): basic regions and uniqueness domains of each operation mode on
the joint-space slice rho1 = 3 (the slice drawn in seed 001, slide 37 "Direct kinematics: up
to 16 real solutions, slice of jointspace for rho1 = 3").

Regions (the maps of ``python docs/make_3rps_figure.py --window``; the README figure is now the
whole slice by the regions engine, checked by the slow test of tests/test_regions_oracle.py
and, for (n+, n-), on two windows at the end of this file): around rho = (3, 3, 3), where each mode reaches its 8 solutions (16 in all). OM1:
rho2, rho3 in [2.6, 3.4], eps 0.05 (~20 s); OM2: rho2, rho3 in [3.0, 3.2], eps 0.015 (~7 s;
OM2's solutions are worse conditioned there: at eps 0.05 only ~15% of [3.0, 3.4]^2 gets a
certified count). On a 0.5 grid of the oracle below the per-mode counts of the slice are 0,
4 and 8 (e.g. 4 in both modes at (3.5, 2.5)); the count-4 regions lie outside these boxes,
and a map of the whole slice [0, 5]^2 would take far longer than this file's < 90 s budget,
so each mode shows one basic region here: 8 solutions, 4 with det A > 0 and 4 with
det A < 0. Checked against an independent DKP solver (tests/oracle_3rps.py: leg-angle
formulation, float Newton multi-start, mpmath refinement, residual and distinctness checks).
"""
import numpy as np
import pytest
import sympy

import intervalws as iw

import importlib.util
from pathlib import Path

_spec = importlib.util.spec_from_file_location(
    "make_3rps_figure", Path(__file__).resolve().parents[1] / "docs" / "make_3rps_figure.py")
fig_script = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(fig_script)
SLICE, SETTINGS = fig_script.SLICE, fig_script.SETTINGS
MODES = ("OM1", "OM2")


@pytest.fixture(scope="module")
def maps():
    full = iw.load_model("3rps")
    out = {}
    for om in MODES:
        sub = full.operation_mode(om)
        box, eps = SETTINGS[om]
        js = iw.map_joint_space(sub, eps=eps, slice=SLICE, box=box, signs=True)
        out[om] = (sub, js, iw.basic_regions(js), iw.uniqueness_domains(sub, joint_paving=js))
    return out


def test_maps_complete_with_counts_and_signs(maps):
    for om, (sub, js, regions, ud) in maps.items():
        assert js.complete and js.variables == ["rho2", "rho3"], om
        assert js.meta["slice"] == {"rho1": "3"}
        c = js.counts()
        assert max(c) == 8, (om, c)
        # the certified part covers most of the region
        V = float(np.prod([b - a for a, b in SETTINGS[om][0].values()]))
        assert sum(c.values()) > 0.7 * V, (om, c)


def test_basic_regions_have_constant_certified_counts(maps):
    for om, (sub, js, regions, ud) in maps.items():
        assert len(regions) >= 1
        sh_box, dA = js.sheets["box"], js.sheets["detA"]
        npos = np.bincount(sh_box[dA > 0], minlength=len(js))
        nneg = np.bincount(sh_box[dA < 0], minlength=len(js))
        seen = np.zeros(len(js), bool)
        for r in regions:
            b = r.boxes
            assert not seen[b].any()            # regions are disjoint
            seen[b] = True
            # every box of the region: certified count, every sheet's det A sign decided,
            # and the same numbers of solutions of each sign as the region says
            assert np.all(js.count[b] == r.total), (om, r)
            assert np.all(npos[b] == r.counts[1]) and np.all(nneg[b] == r.counts[-1]), (om, r)
            assert np.all(npos[b] + nneg[b] == js.count[b])
            assert r.volume == pytest.approx(js.box_volumes()[b].sum())
        # boxes in no region are exactly those without a certified (n+, n-)
        lab = regions.labels
        assert np.array_equal(lab >= 0, seen)
        zero_sign = np.bincount(sh_box[dA == 0], minlength=len(js)) > 0
        assert np.all((js.count < 0) | zero_sign | seen)


def test_uniqueness_domain_bound_is_max_per_sign_count(maps):
    for om, (sub, js, regions, ud) in maps.items():
        for s in (1, -1):
            m = max(r.counts[s] for r in regions)
            assert ud.max_count[s] == m and ud.lower_bound[s] == m, (om, s)
        assert ud.total_lower_bound == sum(ud.lower_bound.values())
        # 8 certified solutions over one box: at least 8 uniqueness domains in this mode
        assert ud.total_lower_bound >= 8
        assert ud.cuspidal is True


_A_FUNCS = {}


def _det_A_sign(sub, pose, rho):
    """det A of the reduced model at a point, with mpmath at 40 digits."""
    import mpmath
    if sub.name not in _A_FUNCS:
        _A_FUNCS[sub.name] = sympy.lambdify(list(sub.pose) + list(sub.joints), sub.A, "mpmath")
    f = _A_FUNCS[sub.name]
    with mpmath.workdps(40):
        d = mpmath.det(mpmath.matrix(f(*[mpmath.mpf(float(v)) for v in list(pose) + list(rho)])))
    return d


def test_counts_and_sheets_match_independent_dkp(maps):
    """Random joint points inside certified boxes: the certified count of each mode equals the
    number of that mode's DKP solutions of the independent solver; every such solution lies
    in exactly one certified sheet's enclosure K, and the sheet's det A sign is the sign of
    det A at the solution."""
    from oracle_3rps import rps3_dkp
    rng = np.random.default_rng(5)
    pts = {}
    for om, (_, js, _, _) in maps.items():
        ok = np.nonzero(js.count >= 0)[0]
        pts[om] = [(b, rng.uniform(js.lower[b], js.upper[b]))
                   for b in rng.choice(ok, size=15, replace=False)]
    checked = 0
    for om, (sub, js, _, _) in maps.items():
        names = [str(u) for u in sub.pose]
        for b, (r2, r3) in pts[om]:
            rho = (3.0, r2, r3)
            sols = [s for s in rps3_dkp(rho) if s["mode"] == om]
            assert len(sols) == js.count[b], (om, rho, len(sols), int(js.count[b]))
            sh = np.nonzero(js.sheets["box"] == b)[0]
            hit_sheets = []
            for s in sols:
                vals = {"px": s["P"][0], "py": s["P"][1], "pz": s["P"][2],
                        "q1": s["q"][0], "q2": s["q"][1], "q3": s["q"][2], "q4": s["q"][3]}
                x = np.array([vals[n] for n in names])
                hit = [k for k in sh if np.all(js.sheets["klo"][k] - 1e-9 <= x)
                       and np.all(x <= js.sheets["khi"][k] + 1e-9)]
                assert len(hit) == 1, (om, rho, s)
                d = _det_A_sign(sub, x, rho)
                assert abs(d) > 1e-12, (om, rho, d)
                assert js.sheets["detA"][hit[0]] == (1 if d > 0 else -1), (om, rho, d)
                hit_sheets.append(hit[0])
            assert sorted(hit_sheets) == sorted(sh.tolist())
            checked += 1
    assert checked >= 30


def test_drawing(maps):
    fig = fig_script.draw({om: v[1] for om, v in maps.items()},
               {om: v[2] for om, v in maps.items()})
    assert len(fig.axes) >= 2


# ----------------------------------------------------------------------------------------
# (n+, n-) from the default regions engine (no per-sheet signs): Paving.sign_counts, on a
# window of each mode; the whole slice is checked by the slow test of
# tests/test_regions_oracle.py (INTERVALWS_SLOW=1).
# OM1: the window around the cusp (1.6036, 3) whose wedge (8 solutions, 4 + 4) source 001's
# assembly-mode path crosses (tests/test_3rps_path.py: P = (3, 1.9, 3)); left of the tip
# 4 solutions (2 + 2). OM2: around rho = (3, 3, 3), 4 + 4 and 2 + 2.
# ----------------------------------------------------------------------------------------

PAIR_WINDOWS = {"OM1": ({"rho2": (1.45, 2.05), "rho3": (2.7, 3.3)}, 0.05),
                "OM2": ({"rho2": (2.6, 3.4), "rho3": (2.6, 3.4)}, 0.05)}
PAIR_POINTS = 20


@pytest.fixture(scope="module")
def region_maps():
    full = iw.load_model("3rps")
    out = {}
    for om, (box, eps) in PAIR_WINDOWS.items():
        sub = full.operation_mode(om)
        out[om] = (sub, iw.map_joint_space(sub, eps=eps, slice=SLICE, box=box))
    return out


def _oracle_pairs(sub, om, rho):
    pos = neg = 0
    for s in rps3_dkp_mode(rho, om):
        x = np.array([dict(px=s["P"][0], py=s["P"][1], pz=s["P"][2], q1=s["q"][0],
                           q2=s["q"][1], q3=s["q"][2], q4=s["q"][3])[str(n)]
                      for n in sub.pose])
        d = _det_A_sign(sub, x, rho)
        assert abs(d) > 1e-12, (om, rho, d)
        pos += d > 0
        neg += d < 0
    return pos, neg


def rps3_dkp_mode(rho, om):
    from oracle_3rps import rps3_dkp
    return [s for s in rps3_dkp(rho) if s["mode"] == om]


def test_regions_engine_certifies_sign_pairs(region_maps):
    for om, (sub, js) in region_maps.items():
        assert js.complete and js.meta["method"] == "regions", om
        assert js.meta["sign_counts_of"] == "detA"
        sc = np.asarray(js.sign_counts)
        ok = np.all(sc >= 0, axis=1)
        vol = js.box_volumes()
        # (n+, n-) wherever the count is certified, on most of the window
        assert np.array_equal(ok, js.count >= 0), om
        assert vol[ok].sum() > 0.85 * vol.sum(), (om, vol[ok].sum() / vol.sum())
        assert np.all(sc[ok].sum(axis=1) == js.count[ok])
        assert {(4, 4), (2, 2)} <= set(map(tuple, sc[ok].tolist())), om
        # the basic regions read the same pairs
        br = iw.basic_regions(js)
        assert np.array_equal(np.asarray(br.pairs)[ok], sc[ok])
    # source 001's path point P = (3, 1.9, 3) lies in a certified 4 + 4 box of OM1
    js = region_maps["OM1"][1]
    b = js.locate(np.array([[1.9, 3.0]]))[0]
    assert b >= 0 and tuple(js.sign_counts[b]) == (4, 4)


def test_sign_pairs_match_independent_dkp(region_maps):
    """Random joint points in boxes with a certified (n+, n-): the numbers of the mode's
    solutions of the independent leg-angle solver with det A > 0 and < 0 (mpmath, 40
    digits, from the mode's own A) are the certified pair."""
    rng = np.random.default_rng(12)
    checked = 0
    for om, (sub, js) in region_maps.items():
        sc = np.asarray(js.sign_counts)
        ok = np.nonzero(np.all(sc >= 0, axis=1) & (js.count > 0))[0]
        for b in rng.choice(ok, size=PAIR_POINTS, replace=False):
            r2, r3 = rng.uniform(js.lower[b], js.upper[b])
            ref = _oracle_pairs(sub, om, (3.0, r2, r3))
            assert ref == tuple(sc[b]), (om, (r2, r3), ref, sc[b])
            checked += 1
    assert checked == 2 * PAIR_POINTS
