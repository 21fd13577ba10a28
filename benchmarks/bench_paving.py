"""The paver against Codac's sivia, against float grid sampling, and the full IKP maps.

(a) Orthoglide, working mode (+,+,+): the set of poses X in [-2, 2]^3 with
    ``rho_i(X) = x_i + sqrt(L^2 - x_j^2 - x_k^2)`` (L = 2, the + branch of each leg) inside the
    joint limits [0, 2L] and ``det A(X, rho(X)) >= 0``. One vector function
    ``f = (det A(rho(X)), rho_1, rho_2, rho_3)`` and ``Y = [0, oo] x [0, 4]^3`` define the set for
    both tools:
      * Codac 2.x: ``codac.sivia(X0, AnalyticFunction([x], vec(...)), Y, eps)``; its undecided
        volume is the sum of the volumes of ``paving.boxes(PavingInOut.bound)``;
      * intervalws: ``intervalws.pave_set`` on the same sympy expressions (generated kernel:
        natural form intersected with a mean-value form whose gradient comes from one
        reverse pass, outward rounding, sqrt domain flag; a whole frontier per kernel call,
        a compiled classification/bisection pass, boxes of max width <= eps not split:
        Codac's rule, and its bisection point 0.49). Both tools keep the leaf boxes.
(b) 3-RPR (default cuspidal design), platform angle alpha = 0: the (x, y) in [-32, 32]^2 with
    every leg length rho_i in [1/2, 32], i.e. ``rho_i^2 = q_i(x, y)`` in [1/4, 1024] (an
    intersection of three annuli), same two tools.
(c) The tool a user would otherwise write: a uniform grid of float samples, one per cell of
    size eps, evaluating the same predicate (``codegen.FloatFunction``; proves nothing), in
    numpy (meshgrid, compiled evaluation, comparisons). The compiled evaluation alone, on
    prebuilt points, is printed too: it is the floor of any sampling code. Set (a) is also
    run at eps / 2 (without Codac), where the grid has 8x the points and the paver about 4x
    the boxes (the undecided boxes cover a surface); Codac runs there too unless
    ``--no-codac-half``.
(d) ``intervalws.map_workspace("orthoglide", eps)``: the full certified IKP solution-count map
    (all 8 working modes, Krawczyk) at eps 0.2 and 0.1, against the published CAD time of
    source 001 for the Orthoglide (37.8 s, parallel singularity plot).

Times are wall clock and process CPU time (all threads; the machine is shared, so CPU
time is the steadier figure), best of ``--repeat`` runs, numba compilation excluded (one warm-up
run), all tools in one process. Codac runs last: its import switches the process's rounding
mode to upward and starts a thread, which slowed the intervalws runs after it by about 30 %.
Codac is optional: without ``import codac`` its part is skipped with a message.

Run: ``python benchmarks/bench_paving.py [--quick] [--eps 0.05] [--repeat 3]``.
"""

import argparse
import os
import sys
import time

import numpy as np
import sympy

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

import intervalws as iw  # noqa: E402
from intervalws.codegen import FloatFunction  # noqa: E402

CAD_ORTHOGLIDE_S = 37.8   # source 001: Orthoglide parallel singularity plot with CAD


# ---------------------------------------------------------------------------------------------
# the sets
# ---------------------------------------------------------------------------------------------

def orthoglide_set():
    """(variables, exprs, ylo, yhi, box_lo, box_hi) of the Orthoglide (+,+,+) det A >= 0 set."""
    m = iw.load_model("orthoglide")
    L = sympy.sympify(m.parameters["L"])
    x, y, z = m.pose
    r1, r2, r3 = m.joints
    rho = {r1: x + sympy.sqrt(L**2 - y**2 - z**2),
           r2: y + sympy.sqrt(L**2 - x**2 - z**2),
           r3: z + sympy.sqrt(L**2 - x**2 - y**2)}
    det = m.det_A.xreplace(rho)
    lim = [float(v) for v in m.joint_limits[str(r1)]]
    exprs = [det, rho[r1], rho[r2], rho[r3]]
    ylo = np.array([0.0, lim[0], lim[0], lim[0]])
    yhi = np.array([np.inf, lim[1], lim[1], lim[1]])
    b = [[float(v) for v in m.bounds[str(s)]] for s in m.pose]
    return list(m.pose), exprs, ylo, yhi, np.array([t[0] for t in b]), \
        np.array([t[1] for t in b])


def rpr_set():
    """The 3-RPR (x, y) set at alpha = 0 with every rho_i in the joint limits."""
    m = iw.load_model("3rpr")
    x, y, alpha = m.pose
    subs = {alpha: 0}
    subs.update({q: 0 for q in m.joints})
    qs = [sympy.expand(eq.xreplace(subs)) for eq in m.equations]   # rho_i^2 as q_i(x, y)
    lims = [[float(v) for v in m.joint_limits[str(q)]] for q in m.joints]
    ylo = np.array([lo * lo for lo, _ in lims])
    yhi = np.array([hi * hi for _, hi in lims])
    b = [[float(v) for v in m.bounds[str(s)]] for s in (x, y)]
    return [x, y], qs, ylo, yhi, np.array([t[0] for t in b]), np.array([t[1] for t in b])


# ---------------------------------------------------------------------------------------------
# intervalws: batched bisection with the generated interval kernel
# ---------------------------------------------------------------------------------------------

# Codac's sivia bisects the widest side at 0.49 of its width (checked: with 0.49 both tools
# produce the same 3,729 boundary boxes on set (b)); ``intervalws.pave_set`` uses the same rule
# by default, so the undecided volumes compare the enclosures, not the grids.
SPLIT_RATIO = 0.49


def pave_predicate(variables, exprs, box_lo, box_hi, eps, ylo, yhi, ratio=None):
    """``intervalws.pave_set`` on the set; returns its volumes and box counts.

    The leaves are kept (a map, like Codac's paving), volumes are summed from them."""
    ratio = SPLIT_RATIO if ratio is None else ratio
    p = iw.pave_set(exprs, variables, list(zip(box_lo, box_hi)), list(zip(ylo, yhi)), eps,
                    ratio=ratio)
    return dict(inside=p.volume("inside"), undecided=p.volume("undecided"),
                n_inside=int((p.status == 1).sum()), n_undecided=int((p.status == 2).sum()),
                n_outside=int((p.status == 0).sum()), n_evaluated=p.n_evaluated)


# ---------------------------------------------------------------------------------------------
# Codac
# ---------------------------------------------------------------------------------------------

def to_codac(expr, env, codac):
    """Translate a sympy expression (Add, Mul, Pow with integer or 1/2 exponent, sin, cos,
    numbers) into a Codac ScalarExpr; ``env`` maps symbols to Codac variables."""
    if expr.is_Symbol:
        return env[expr]
    if expr.is_number:
        return codac.Interval(float(expr))
    args = [to_codac(a, env, codac) for a in expr.args] if not expr.is_Pow else None
    if expr.is_Add:
        acc = args[0]
        for a in args[1:]:
            acc = acc + a
        return acc
    if expr.is_Mul:
        acc = args[0]
        for a in args[1:]:
            acc = acc * a
        return acc
    if expr.is_Pow:
        b, e = expr.base, expr.exp
        cb = to_codac(b, env, codac)
        if e == 2:
            return codac.sqr(cb)
        if e == sympy.Rational(1, 2):
            # Codac labels a box "inner" when f is undefined on all of it (empty image is a
            # subset of Y): clip the argument and constrain it separately (codac_sivia)
            return codac.sqrt(codac.max(cb, codac.Interval(0.0)))
        if e.is_Integer and e > 0:
            acc = cb
            for _ in range(int(e) - 1):
                acc = acc * cb
            return acc
        if e == -1:
            return codac.Interval(1.0) / cb
        raise ValueError(f"no Codac translation for {expr}")
    if isinstance(expr, sympy.sin):
        return codac.sin(args[0])
    if isinstance(expr, sympy.cos):
        return codac.cos(args[0])
    raise ValueError(f"no Codac translation for {expr}")


def codac_sivia(variables, exprs, ylo, yhi, box_lo, box_hi, eps, codac):
    d = len(variables)
    # the sqrt arguments as extra components in [0, oo]: same set as intervalws's domain flag
    args = sorted({a.base for e in exprs for a in e.atoms(sympy.Pow)
                   if a.exp == sympy.Rational(1, 2)}, key=sympy.default_sort_key)
    exprs = list(exprs) + args
    ylo = np.concatenate([ylo, np.zeros(len(args))])
    yhi = np.concatenate([yhi, np.full(len(args), np.inf)])
    xv = codac.VectorVar(d)
    env = {v: xv[j] for j, v in enumerate(variables)}
    f = codac.AnalyticFunction([xv], codac.vec(*[to_codac(e, env, codac) for e in exprs]))
    X0 = codac.IntervalVector([[float(a), float(b)] for a, b in zip(box_lo, box_hi)])
    Y = codac.IntervalVector([[float(a), float(b) if np.isfinite(b) else codac.oo]
                              for a, b in zip(ylo, yhi)])
    t0, c0 = time.perf_counter(), time.process_time()
    p = codac.sivia(X0, f, Y, eps)
    t = (time.perf_counter() - t0, time.process_time() - c0)
    inner = p.boxes(codac.PavingInOut.inner)
    bound = p.boxes(codac.PavingInOut.bound)
    return t, dict(inside=float(sum(b.volume() for b in inner)),
                   undecided=float(sum(b.volume() for b in bound)),
                   n_inside=len(inner), n_undecided=len(bound))


# ---------------------------------------------------------------------------------------------
# float grid sampling
# ---------------------------------------------------------------------------------------------

def grid_sampling(ff, box_lo, box_hi, eps, ylo, yhi):
    """One float sample at the centre of each cell of size <= eps; returns the estimated
    volume of the set (number of accepted samples x cell volume) and the number of points."""
    n = np.ceil((box_hi - box_lo) / eps).astype(int)
    h = (box_hi - box_lo) / n
    axes = [box_lo[j] + (np.arange(n[j]) + 0.5) * h[j] for j in range(box_lo.size)]
    pts = np.stack([g.ravel() for g in np.meshgrid(*axes, indexing="ij")])
    out = ff(pts)
    with np.errstate(invalid="ignore"):
        ok = np.all((out >= ylo[:, None]) & (out <= yhi[:, None]), axis=0)
    return float(ok.sum() * np.prod(h)), pts.shape[1]


def best_of(fn, repeat, min_total=1.0):
    """(best wall time, best CPU time of the process, result); CPU time sums the threads.
    Fast functions run more often than ``repeat`` (until ``min_total`` seconds, at most 50
    runs): the best of few runs of a 15 ms call is mostly noise on a shared machine."""
    best, bcpu, res = np.inf, np.inf, None
    k, start = 0, time.perf_counter()
    while k < repeat or (time.perf_counter() - start < min_total and k < 50):
        t0, c0 = time.perf_counter(), time.process_time()
        res = fn()
        best = min(best, time.perf_counter() - t0)
        bcpu = min(bcpu, time.process_time() - c0)
        k += 1
    return (best, bcpu), res


# ---------------------------------------------------------------------------------------------

def _fmt(t):
    return f"{t[0]:8.3f} s wall, {t[1]:8.3f} s CPU"


def compare_set(label, spec, eps, repeat, rows):
    """intervalws and the float grid on one set; returns what the Codac phase needs."""
    variables, exprs, ylo, yhi, blo, bhi = spec
    ff = FloatFunction(exprs, variables)
    pave_predicate(variables, exprs, blo, bhi, max(eps, 0.5), ylo, yhi)   # warm-up
    grid_sampling(ff, blo, bhi, max(eps, 0.5), ylo, yhi)
    t_ours, ours = best_of(lambda: pave_predicate(variables, exprs, blo, bhi, eps, ylo, yhi),
                           repeat)
    t_grid, (vgrid, npts) = best_of(lambda: grid_sampling(ff, blo, bhi, eps, ylo, yhi), repeat)
    print(f"\n{label}, eps = {eps}")
    print(f"  intervalws: {_fmt(t_ours)}  inside {ours['inside']:.4f}  undecided "
          f"{ours['undecided']:.4f}  ({ours['n_inside']} inside, {ours['n_undecided']} "
          f"undecided boxes, {ours['n_evaluated']:,} evaluated)")
    rows.append((label, eps, "intervalws paver", t_ours, ours["inside"], ours["undecided"]))
    n = np.ceil((bhi - blo) / eps).astype(int)
    pts = np.stack([g.ravel() for g in np.meshgrid(
        *[blo[j] + (np.arange(n[j]) + 0.5) * (bhi[j] - blo[j]) / n[j] for j in range(blo.size)],
        indexing="ij")])
    t_kern, _ = best_of(lambda: ff(pts), repeat)
    del pts
    print(f"  float grid: {_fmt(t_grid)}  estimated volume {vgrid:.4f} "
          f"({npts:,} samples, no proof); time grid / intervalws = "
          f"{t_grid[0] / t_ours[0]:.3f}x wall, {t_grid[1] / t_ours[1]:.3f}x CPU")
    print(f"  (its compiled evaluation alone, points prebuilt: {_fmt(t_kern)}; "
          f"/ intervalws = {t_kern[0] / t_ours[0]:.3f}x wall)")
    rows.append((label, eps, "float grid (no proof)", t_grid, vgrid, float("nan")))
    return dict(label=label, spec=spec, eps=eps, t=t_ours, res=ours)


def codac_phase(records, repeat, rows):
    """Codac's sivia on the same sets. Run last: ``import codac`` switches the process's
    floating-point rounding mode to upward and starts a thread, which would slow down
    whatever runs after it (intervalws kernels stay sound under any rounding mode,
    tests/test_interval.py)."""
    try:
        import codac
    except ImportError:
        print("\ncodac is not importable (pip install codac): skipping the Codac comparisons")
        return
    import ctypes
    try:
        libc = ctypes.CDLL(None)
        print(f"\nCodac {getattr(codac, '__version__', '')}: rounding mode after import "
              f"{libc.fegetround():#x} (0 = to nearest, 0x800 = upward)")
    except (OSError, AttributeError):
        pass
    for rec in records:
        variables, exprs, ylo, yhi, blo, bhi = rec["spec"]
        eps, ours, t_ours, label = rec["eps"], rec["res"], rec["t"], rec["label"]
        # Codac is single-threaded and has no JIT; sivia alone is timed (box extraction not)
        t_c = (np.inf, np.inf)
        for _ in range(repeat):
            tc, cres = codac_sivia(variables, exprs, ylo, yhi, blo, bhi, eps, codac)
            t_c = (min(t_c[0], tc[0]), min(t_c[1], tc[1]))
            if tc[1] > 5.0:          # slow runs: once is enough
                break
        print(f"\n{label}, eps = {eps}")
        print(f"  Codac sivia:{_fmt(t_c)}  inside {cres['inside']:.4f}  undecided "
              f"{cres['undecided']:.4f}  ({cres['n_inside']} inner, {cres['n_undecided']} "
              f"boundary boxes)")
        print(f"  time Codac / intervalws = {t_c[0] / t_ours[0]:.1f}x wall, "
              f"{t_c[1] / t_ours[1]:.1f}x CPU; undecided volume intervalws / Codac = "
              f"{ours['undecided'] / cres['undecided']:.3f}")
        rows.append((label, eps, "Codac sivia", t_c, cres["inside"], cres["undecided"]))
        lo_ok = ours["inside"] <= cres["inside"] + cres["undecided"] + 1e-9
        hi_ok = cres["inside"] <= ours["inside"] + ours["undecided"] + 1e-9
        print(f"  consistency (each inside <= other's inside + undecided): "
              f"{'ok' if lo_ok and hi_ok else 'FAILED'}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="eps 0.1 / 0.5, map at eps 0.2 only")
    ap.add_argument("--eps", type=float, default=None, help="Orthoglide eps (default 0.05)")
    ap.add_argument("--eps-3rpr", type=float, default=None, help="3-RPR eps (default 0.1)")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--no-map", action="store_true", help="skip (d)")
    ap.add_argument("--no-codac-half", action="store_true",
                    help="skip Codac on set (a) at eps / 2 (about 90 s)")
    ap.add_argument("--split-ratio", type=float, default=0.49,
                    help="where intervalws' predicate paver bisects the widest side "
                         "(default 0.49, Codac's: both pave the same boxes)")
    args = ap.parse_args(argv)
    globals()["SPLIT_RATIO"] = args.split_ratio
    print(f"intervalws predicate paver: bisection at {args.split_ratio} of the widest side")
    eps = args.eps or (0.1 if args.quick else 0.05)
    eps_r = args.eps_3rpr or (0.5 if args.quick else 0.1)
    import numba
    print(f"numba threads: {numba.get_num_threads()}")
    rows = []
    recs = [compare_set("(a) Orthoglide (+,+,+) det A >= 0", orthoglide_set(), eps,
                        args.repeat, rows)]
    if not args.quick:
        rec = compare_set("(a) Orthoglide (+,+,+) det A >= 0", orthoglide_set(), eps / 2,
                          args.repeat, rows)
        if not args.no_codac_half:
            recs.append(rec)
    recs.append(compare_set("(b) 3-RPR alpha = 0, rho_i in limits", rpr_set(), eps_r,
                            args.repeat, rows))
    if not args.no_map:
        print("\n(d) map_workspace('orthoglide', eps): certified IKP solution counts")
        iw.map_workspace("orthoglide", 0.5)        # warm-up: compile / load the kernels
        for e in ([0.2] if args.quick else [0.2, 0.1]):
            t0, c0 = time.perf_counter(), time.process_time()
            p = iw.map_workspace("orthoglide", e)
            t = (time.perf_counter() - t0, time.process_time() - c0)
            print(f"  eps {e}: {_fmt(t)}, {len(p)} boxes, inside "
                  f"{p.volume('inside'):.4f}, undecided {p.volume('undecided'):.4f}; "
                  f"CAD 37.8 s / intervalws = {CAD_ORTHOGLIDE_S / t[0]:.2f} (wall)",
                  flush=True)
            rows.append(("(d) map_workspace orthoglide", e, "intervalws", t,
                         p.volume("inside"), p.volume("undecided")))
        rows.append(("(d) map_workspace orthoglide", "-", "CAD (source 001, published)",
                     (CAD_ORTHOGLIDE_S, float("nan")), float("nan"), float("nan")))
    codac_phase(recs, args.repeat, rows)
    print("\nSummary")
    print(f"{'set':<40}{'eps':>6}  {'tool':<28}{'wall s':>9}{'CPU s':>9}{'inside vol':>12}"
          f"{'undecided':>11}")
    for label, e, tool, t, vin, vund in rows:
        print(f"{label:<40}{str(e):>6}  {tool:<28}{t[0]:>9.3f}{t[1]:>9.3f}{vin:>12.4f}"
              f"{vund:>11.4f}")


if __name__ == "__main__":
    main()
