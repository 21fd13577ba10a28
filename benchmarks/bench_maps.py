"""Certified solution-count maps against the float sampling a user would write instead
(issue 12), in one run.

For each map: the regions engine (``method="regions"``: Sigma by images where the system
separates, as the 3-RPR's, else the nested-box search), the regions engine with its
nested-box search forced (``method="regions-search"``, the engine before the images), the
per-box engine
(``method="sheets"``), on the Delta-like maps also the legs engine (``method="legs"``, their
default: the count is the product of per-leg closed-form root counts, proved per box,
intervalws/legs.py), and a float sampling baseline on the same grid (numpy only,
vectorized; proves nothing):

``3rpr-slice``  ``map_joint_space("3rpr", eps=31.5/320, slice={"rho1": 14.98})`` over
                [0.5, 32]^2. Baseline: at the 320 x 320 cell centres, the degree-6 DKP
                polynomial in t = tan(alpha/2) (coefficients: fixed quadratic forms in rho^2,
                one matrix product for all cells), its real roots from the eigenvalues of
                the 6 x 6 companion matrices in one batched ``np.linalg.eigvals`` call
                (``np.roots`` cell by cell is timed too on the slice and printed: it is
                slower, so the batched one is the baseline), then (x, y) by Cramer's rule,
                the pose box test and the sign of det A (tests/oracles_maps.py).
``3rpr-3d``     the whole joint box [0.5, 32]^3 at eps 31.5/64; baseline on the 64^3 grid
                (``--cells-3d N``: eps 31.5/N on the N^3 grid, e.g. 16 or 32 for a quicker
                comparison).
``orthoglide``, ``hybridglide``, ``triaglide``, ``uranesx``: ``map_workspace`` at
                eps = widest pose range / 128; baseline: closed-form IKP counts (each leg's
                rho_i from its quadratic, inside [0, 2L]) at the centres of the grid with
                ceil(range_i / eps) cells per coordinate (128 along the widest range).
                Their times are printed next to the CAD times of source 001. For the legs
                engine the script also prints the *straddling* share: the volume of the
                uncounted boxes in which the float closed-form counts differ between the
                points of a 6^d grid over the closed box (faces and corners included) and 64
                random poses (those boxes meet a surface where the count changes, so no
                certified map with these boxes can count them: a floor for the uncounted
                share; 64 random poses alone miss a surface that clips a corner).
``3rps-OM1``, ``3rps-OM2``: ``map_joint_space`` of each operation mode, slice rho1 = 3 of
                the joint box [0, 5]^2 at eps 5/64; baseline on the 64 x 64 cell centres:
                vectorized float Newton from 128 random starts per cell in the leg-angle formulation
                of tests/oracle_3rps.py (the 3 x 3 system |B_i - B_j|^2 = 3 h^2), roots merged
                and sorted into the two modes (q1 = 0 or q4 = 0 of the platform quaternion).

Printed per map and engine: wall and CPU time (process time, all threads; the machine is
shared, CPU time is the steadier figure), number of boxes, the uncounted share of the area or
volume (boxes with no certified count), the share with a certified (n+, n-) where the engine
gives pairs (``Paving.sign_counts``), and the ratio map / baseline (CPU). Each map's
certified counts are also compared with the baseline's counts at the grid centres that fall
in certified boxes (the baseline's own errors: near-double roots, tolerance choices).
Then the cost growth as eps halves, log2(t(eps/2) / t(eps)), per map for its default engine
(legs on the Delta-like maps, regions elsewhere; also regions on the Orthoglide): about d - 1
when the work follows the boundary, d when it follows the volume. The eps/2 runs of the
expensive maps (3rps-*) are skipped unless ``--growth-expensive``.

Numba compilation is excluded (one warm-up map per model and engine). Until the regions
engine is committed, ``method="regions"`` (or an ``iw`` without ``method=``) runs the per-box
engine; the script says so.

Run: ``nice python benchmarks/bench_maps.py [--quick] [--only NAME ...] [--skip-sheets]``
(``--skip-sheets`` skips the per-box engine and the forced nested-box search on the
expensive maps, 3rpr-3d and 3rps-*, and prints "skipped"; ``--engines legs regions`` runs only those engines; ``--no-growth`` skips
the eps/2 runs, ``--growth-expensive`` adds them for the expensive maps; ``--time-limit S``
stops each map after S seconds (an incomplete map is printed as such: its pending boxes
count as uncounted); ``--save DIR`` saves each map as DIR/NAME_ENGINE.npz;
``--baselines-only`` times the float baselines alone).
"""

import argparse
import importlib.util
import inspect
import math
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, ".."))
sys.path.insert(0, os.path.join(HERE, "..", "tests"))

import intervalws as iw  # noqa: E402
from oracles_maps import (DELTA_POSE_BOX, cell_centres, delta_ikp_count_float,  # noqa: E402
                          rpr3_float_counts)

CAD_S = {"orthoglide": 37.8, "hybridglide": 5698.6, "triaglide": 10.6, "uranesx": 22.6}
DELTAS = ("orthoglide", "hybridglide", "triaglide", "uranesx")
METHODS = ("regions", "regions-search", "sheets")
DELTA_METHODS = ("legs", "regions", "sheets")
ENGINES = ("legs",) + METHODS
EXPENSIVE = ("3rpr-3d", "3rps-OM1", "3rps-OM2")
# maps whose eps/2 run is skipped unless --growth-expensive (the 3-D 3-RPR map by images
# takes seconds: its growth is measured by default)
GROWTH_EXPENSIVE = ("3rps-OM1", "3rps-OM2")
ALL = ("3rpr-slice", "3rpr-3d") + DELTAS + ("3rps-OM1", "3rps-OM2")
CELLS_3D = [64]     # cells per coordinate of the full 3rpr-3d map (--cells-3d)


def _has_method(fn):
    return "method" in inspect.signature(fn).parameters


def regions_available():
    return (_has_method(iw.map_joint_space)
            and importlib.util.find_spec("intervalws.regions") is not None)


def run_map(kind, model, method, **kw):
    fn = iw.map_workspace if kind == "ws" else iw.map_joint_space
    if _has_method(fn):
        kw["method"] = method
    return fn(model, **kw)


def timed(f, *a, **kw):
    t0, c0 = time.perf_counter(), time.process_time()
    out = f(*a, **kw)
    return out, time.perf_counter() - t0, time.process_time() - c0


# ---------------------------------------------------------------------------------------------
# the maps: (kind, model, map kwargs, grid lo, grid hi, cells, baseline, centre -> map point)
# ---------------------------------------------------------------------------------------------

def spec(name, quick):
    if name == "3rpr-slice":
        if quick:   # a window where the four counts meet, 16 x 16 cells
            lo, hi, k, kw = [8.0, 8.0], [16.0, 16.0], 16, dict(box={"rho2": (8.0, 16.0),
                                                                   "rho3": (8.0, 16.0)})
        else:
            lo, hi, k, kw = [0.5, 0.5], [32.0, 32.0], 320, {}
        return dict(kind="js", model="3rpr",
                    kw=dict(eps=(hi[0] - lo[0]) / k, slice={"rho1": 14.98}, **kw),
                    lo=lo, hi=hi, cells=[k, k],
                    baseline=lambda P: rpr3_float_counts(
                        np.column_stack([np.full(len(P), 14.98), P]))[0])
    if name == "3rpr-3d":
        if quick:   # the cube [14, 16]^3, 4^3 cells
            lo, hi, k, kw = [14.0] * 3, [16.0] * 3, 4, dict(box={r: (14.0, 16.0) for r in
                                                               ("rho1", "rho2", "rho3")})
        else:
            lo, hi, k, kw = [0.5] * 3, [32.0] * 3, CELLS_3D[0], dict(progress=True)
        return dict(kind="js", model="3rpr", kw=dict(eps=(hi[0] - lo[0]) / k, **kw),
                    lo=lo, hi=hi, cells=[k] * 3,
                    baseline=lambda P: rpr3_float_counts(P)[0])
    if name in DELTAS:
        div = 16 if quick else 128
        lo, hi = np.array(DELTA_POSE_BOX[name]).T
        eps = float(np.max(hi - lo)) / div
        cells = [int(math.ceil((b - a) / eps - 1e-9)) for a, b in zip(lo, hi)]
        return dict(kind="ws", model=name, kw=dict(eps=eps), lo=lo, hi=hi, cells=cells,
                    baseline=lambda P, n=name: delta_ikp_count_float(n, P))
    if name.startswith("3rps-"):
        om = name[5:]
        if quick:   # the window [2.75, 3.25]^2 around rho = (3, 3, 3), 4 x 4 cells
            lo, hi, k, kw = [2.75] * 2, [3.25] * 2, 4, dict(box={"rho2": (2.75, 3.25),
                                                               "rho3": (2.75, 3.25)})
        else:
            lo, hi, k, kw = [0.0] * 2, [5.0] * 2, 64, {}
        return dict(kind="js", model=("3rps", om),
                    kw=dict(eps=(hi[0] - lo[0]) / k, slice={"rho1": 3}, **kw),
                    lo=lo, hi=hi, cells=[k, k],
                    baseline=lambda P, om=om: rps3_float_counts(
                        P, om, starts=256 if quick else 128))
    raise ValueError(f"unknown map {name!r}; expected one of {list(ALL)}")


def model_of(s):
    m = s["model"]
    if isinstance(m, tuple):
        return iw.load_model(m[0]).operation_mode(m[1])
    return iw.load_model(m)


# ---------------------------------------------------------------------------------------------
# 3-RPS float baseline: leg-angle Newton multi-start (the formulation of tests/oracle_3rps.py)
# ---------------------------------------------------------------------------------------------

_T = np.array([0.0, 2 * math.pi / 3, -2 * math.pi / 3])


def _rps3_newton(th, rho, g=1.0, h=1.0, iters=30):
    """Vectorized Newton on (n, 3) leg angles, rho (n, 3): returns angles and residuals."""
    ct, st = np.cos(_T), np.sin(_T)
    for _ in range(iters):
        c, s = np.cos(th), np.sin(th)
        B = np.stack([(g + rho * c) * ct, (g + rho * c) * st, rho * s], axis=2)
        dB = np.stack([-rho * s * ct, -rho * s * st, rho * c], axis=2)
        F = np.empty(th.shape)
        J = np.zeros(th.shape + (3,))
        for k, (i, j) in enumerate(((0, 1), (1, 2), (2, 0))):
            diff = B[:, i] - B[:, j]
            F[:, k] = (diff ** 2).sum(1) - 3 * h * h
            J[:, k, i] = 2 * (diff * dB[:, i]).sum(1)
            J[:, k, j] = -2 * (diff * dB[:, j]).sum(1)
        det = np.linalg.det(J)
        ok = np.abs(det) > 1e-12
        step = np.zeros_like(th)
        step[ok] = np.linalg.solve(J[ok], F[ok][..., None])[..., 0]
        th = th - np.clip(step, -0.5, 0.5)
    return th, np.abs(F).max(1)


def _rps3_mode_q1_zero(th, rho, g=1.0, h=1.0):
    """True where the assembly has q1 = 0 (OM1), False where q4 = 0 (OM2): the rotation
    R = [u v w] has trace -1 (a half turn) exactly when q1 = 0."""
    ct, st = np.cos(_T), np.sin(_T)
    c, s = np.cos(th), np.sin(th)
    B = np.stack([(g + rho * c) * ct, (g + rho * c) * st, rho * s], axis=2)   # (n, 3, 3)
    P = B.mean(1)
    u = (B[:, 0] - P) / h
    v = (B[:, 1] - P + u * h / 2) / (h * math.sqrt(3) / 2)
    w = np.cross(u, v)
    tr = u[:, 0] + v[:, 1] + w[:, 2]
    q1sq = (1 + tr) / 4
    q4sq = (1 - u[:, 0] - v[:, 1] + w[:, 2]) / 4
    return q1sq < q4sq


def rps3_float_counts(P, om, starts=64, seed=0):
    """Float DKP count of one 3-RPS operation mode at the rows (rho2, rho3) of P, rho1 = 3:
    Newton from ``starts`` random leg angles per point, residual < 1e-9, roots merged at
    1e-6 (angles modulo 2 pi). Proves nothing (multi-start can miss roots)."""
    rng = np.random.default_rng(seed)
    n = P.shape[0]
    rho = np.column_stack([np.full(n, 3.0), P])
    out = np.zeros(n, np.int64)
    chunk = max(1, 200000 // starts)
    for a in range(0, n, chunk):
        b = min(n, a + chunk)
        m = b - a
        th0 = rng.uniform(-math.pi, math.pi, (m * starts, 3))
        r = np.repeat(rho[a:b], starts, axis=0)
        th, res = _rps3_newton(th0, r)
        good = res < 1e-9
        th = np.mod(th + math.pi, 2 * math.pi) - math.pi
        want = _rps3_mode_q1_zero(th, r) == (om == "OM1")
        keep = good & want
        owner = np.repeat(np.arange(m), starts)
        # distinct roots per point: round the angles to a 1e-6 grid, unique (owner, key)
        key = np.round(th[keep] * 1e6).astype(np.int64)
        rows = np.column_stack([owner[keep], key])
        uniq = np.unique(rows, axis=0)
        out[a:b] = np.bincount(uniq[:, 0], minlength=m)
    return out


# ---------------------------------------------------------------------------------------------
# the run
# ---------------------------------------------------------------------------------------------

def uncounted_share(p):
    return p.uncounted_volume() / float(np.prod(p.box_hi - p.box_lo))


def pairs_share(p):
    """Share of the paved box with a certified (n+, n-) (``Paving.sign_counts``), or None
    when the engine gives no pairs."""
    sc = getattr(p, "sign_counts", None)
    if sc is None or not p.meta.get("sign_counts_of"):
        return None
    ok = np.all(np.asarray(sc) >= 0, axis=1)
    return float(p.box_volumes()[ok].sum()) / float(np.prod(p.box_hi - p.box_lo))


def describe(p):
    """Boxes, completeness and the (n+, n-) share of a map, for the result line."""
    out = f"{len(p):,} boxes"
    if not p.complete:
        out += f" ({p.run_status}: INCOMPLETE)"
    ps = pairs_share(p)
    return out, "" if ps is None else f", (n+, n-) on {ps:.2%}"


def agreement(p, centres, counts):
    """(centres in certified boxes, how many of them the baseline counts differently)."""
    loc = p.locate(centres)
    c = np.where(loc >= 0, p.count[np.maximum(loc, 0)], -1)
    ok = c >= 0
    return int(ok.sum()), int((c[ok] != counts[ok]).sum())


def straddling_share(p, name, samples=64, seed=0, grid=6):
    """Share of the pose box in uncounted boxes where the float closed-form counts differ
    between the points of a ``grid``^d lattice over the closed box (faces and corners
    included) and ``samples`` random poses (such a box meets a count-change surface: no
    certified map made of it can count it). Float sampling: a measurement, not a proof."""
    idx = np.nonzero(p.count < 0)[0]
    rng = np.random.default_rng(seed)
    hit = 0.0
    vol = p.box_volumes()
    d = p.lower.shape[1]
    g = np.linspace(0.0, 1.0, grid)
    unit = np.stack(np.meshgrid(*[g] * d, indexing="ij"), -1).reshape(-1, d)
    for a in range(0, idx.size, 5000):
        b = idx[a:a + 5000]
        u = np.concatenate([np.broadcast_to(unit, (b.size,) + unit.shape),
                            rng.random((b.size, samples, d))], axis=1)
        pts = p.lower[b][:, None] + u * (p.upper[b] - p.lower[b])[:, None]
        c = delta_ikp_count_float(name, pts.reshape(-1, d)).reshape(b.size, -1)
        hit += vol[b][np.any(c != c[:, :1], axis=1)].sum()
    return hit / float(np.prod(p.box_hi - p.box_lo))


def warm_up(name, methods):
    """Compile (or load from the disk cache) the kernels: a few levels of the quick map."""
    s = spec(name, True)
    m = model_of(s)
    for meth in methods:
        run_map(s["kind"], m, meth, max_boxes=300, **s["kw"])


def line(label, wall, cpu, boxes="", unc="", ratio=""):
    print(f"  {label:<22} wall {wall:9.2f} s  cpu {cpu:9.2f} s  {boxes:>9}  {unc:>10}  {ratio}",
          flush=True)


def bench_one(name, quick, skip_sheets, baselines_only=False, engines=None, time_limit=None,
              save=None):
    s = spec(name, quick)
    m = model_of(s)
    eps = s["kw"]["eps"]
    ncell = int(np.prod(s["cells"]))
    print(f"\n{name}: eps {eps:.6g}, grid {' x '.join(map(str, s['cells']))} = {ncell:,} cells",
          flush=True)
    sheets_skipped = skip_sheets and name in EXPENSIVE
    skipped = ("sheets", "regions-search") if sheets_skipped else ()
    methods = [m for m in (DELTA_METHODS if name in DELTAS else METHODS)
               if engines is None or m in engines]
    if not baselines_only:
        warm_up(name, [m for m in methods if m not in skipped])
    centres = cell_centres(s["lo"], s["hi"], s["cells"])
    s["baseline"](centres[:4])          # one-time set-up (the 3-RPR coefficient basis)
    counts, bw, bc = timed(s["baseline"], centres)
    out = {"baseline": (bw, bc)}
    line("float baseline", bw, bc, "", "", "(counts " + ", ".join(
        f"{k}: {v / ncell:.1%}" for k, v in zip(*np.unique(counts, return_counts=True))) + ")")
    if name == "3rpr-slice":
        _, lw, lc = timed(lambda P: rpr3_float_counts(
            np.column_stack([np.full(len(P), 14.98), P]), roots="loop"), centres)
        line("  np.roots per cell", lw, lc, "", "", f"({lc / bc:.1f}x the batched eigvals)")
    for meth in () if baselines_only else methods:
        if meth in skipped:
            print(f"  {meth:<22} skipped (--skip-sheets)", flush=True)
            continue
        p, w, c = timed(run_map, s["kind"], m, meth, time_limit=time_limit, **s["kw"])
        out[meth] = (w, c, p)
        if save:
            os.makedirs(save, exist_ok=True)
            p.save(os.path.join(save, f"{name}_{meth}.npz"))
        n_ok, n_diff = agreement(p, centres, counts)
        boxes, pairs = describe(p)
        line(meth, w, c, boxes, f"{uncounted_share(p):.2%} unc",
             f"map/baseline {c / bc:8.1f}x cpu ({w / bw:.1f}x wall); baseline differs at "
             f"{n_diff} of {n_ok:,} certified centres{pairs}")
        if name in CAD_S:
            print(f"  {'':<22} CAD (source 001): {CAD_S[name]:.1f} s -> {meth} / CAD "
                  f"{w / CAD_S[name]:.3g} (wall)", flush=True)
        if meth == "legs":
            print(f"  {'':<22} straddling (uncountable with these boxes): "
                  f"{straddling_share(p, name):.2%} of the pose box", flush=True)
    return s, out


def default_engine(name):
    return "legs" if name in DELTAS else "regions"


def growth(name, quick, first, method="regions", time_limit=None):
    """log2(t(eps/2) / t(eps)) of one engine (CPU and wall)."""
    s = spec(name, quick)
    m = model_of(s)
    kw = dict(s["kw"], time_limit=time_limit)
    if first is None:
        _, w1, c1 = timed(run_map, s["kind"], m, method, **kw)
    else:
        w1, c1 = first
    kw["eps"] = kw["eps"] / 2
    p, w2, c2 = timed(run_map, s["kind"], m, method, **kw)
    if not p.complete:
        print(f"  {name + ' ' + method:<20} eps/2 stopped by the time limit ({len(p):,} "
              f"boxes): no exponent", flush=True)
        return
    print(f"  {name + ' ' + method:<20} eps {s['kw']['eps']:.5g}: cpu {c1:8.2f} s, eps/2: cpu {c2:8.2f} s "
          f"({len(p):,} boxes, {uncounted_share(p):.2%} unc) -> exponent "
          f"{math.log2(c2 / c1):.2f} cpu, {math.log2(w2 / w1):.2f} wall", flush=True)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="small settings (smoke test)")
    ap.add_argument("--only", nargs="+", metavar="NAME", choices=ALL,
                    help=f"run only these maps ({', '.join(ALL)})")
    ap.add_argument("--skip-sheets", action="store_true",
                    help="skip the per-box engine on the expensive maps (3rpr-3d, 3rps-*)")
    ap.add_argument("--engines", nargs="+", choices=ENGINES,
                    help="run only these engines (default: all)")
    ap.add_argument("--no-growth", action="store_true", help="skip the eps/2 runs")
    ap.add_argument("--growth-expensive", action="store_true",
                    help="also the eps/2 runs of the expensive maps (3rpr-3d, 3rps-*)")
    ap.add_argument("--time-limit", type=float, default=None, metavar="S",
                    help="stop each map after S seconds (printed as INCOMPLETE)")
    ap.add_argument("--save", metavar="DIR", help="save each map as DIR/NAME_ENGINE.npz")
    ap.add_argument("--baselines-only", action="store_true",
                    help="time the float baselines only (no maps, no growth)")
    ap.add_argument("--cells-3d", type=int, default=64, metavar="N",
                    help="3rpr-3d: eps 31.5/N on the N^3 grid (default 64)")
    a = ap.parse_args(argv)
    CELLS_3D[0] = a.cells_3d
    names = a.only or list(ALL)
    print(f"bench_maps: {'quick' if a.quick else 'full'} settings, {os.cpu_count()} cpus, "
          f"numba threads {os.environ.get('NUMBA_NUM_THREADS', 'default')}")
    if not regions_available():
        print("NOTE: the regions engine is not in this checkout (no intervalws.regions or no "
              "method=): 'regions' below runs the per-box engine.")
    print("columns: wall, cpu (process time), boxes, uncounted share, ratio map/baseline")
    results = {}
    for name in names:
        results[name] = bench_one(name, a.quick, a.skip_sheets, a.baselines_only, a.engines,
                                  a.time_limit, a.save)
    if a.baselines_only:
        return
    if not a.no_growth:
        print("\ncost growth as eps halves (exponent log2 t(eps/2) / t(eps)):", flush=True)
        for name in names:
            meths = [default_engine(name)] + (["regions"] if name == "orthoglide" else [])
            for meth in meths:
                done = results[name][1].get(meth)
                if done is None:
                    continue
                if name in GROWTH_EXPENSIVE and not a.growth_expensive:
                    print(f"  {name + ' ' + meth:<20} skipped (expensive: --growth-expensive)",
                          flush=True)
                elif not done[2].complete:
                    print(f"  {name + ' ' + meth:<20} skipped (the eps map is incomplete)",
                          flush=True)
                else:
                    growth(name, a.quick, done[:2], meth, a.time_limit)
    dl = [n for n in DELTAS if n in results]
    if dl:
        print("\nDelta-like family against the CAD times of source 001 (wall):")
        for n in dl:
            o = results[n][1]
            t = {k: f"{o[k][0]:9.3f} s" if k in o else "  skipped" for k in DELTA_METHODS}
            print(f"  {n:<12} CAD {CAD_S[n]:8.1f} s   legs {t['legs']}   regions "
                  f"{t['regions']}   sheets {t['sheets']}   float grid "
                  f"{o['baseline'][0]:7.3f} s")


if __name__ == "__main__":
    main()
