"""Benchmark of iw.design_map (issue 14): serial vs 2 local workers, tasks, boxes, the regions
engine against the sheet engine, and an estimate of the 4-parameter RPR-2PRR study (b, L2,
L3, rho1) on N workers.

    python benchmarks/bench_design.py            # b in [1.8, 2.3] x L2 in [0.9, 1.4], rho1 = 1
    python benchmarks/bench_design.py --box 0.2:2.5,0.1:3 --grid 3,4 --no-sheets
    python benchmarks/bench_design.py --map3d out/design3d/design_map.npz   # + a 3-D map's cost
    python benchmarks/bench_design.py --quantity aspects     # the aspects map (no sheet engine)

The estimate: the measured CPU time per eps^2 design cell of the serial map (sum of task times
/ (area / eps^2)) times the number of eps^4 cells of the 4-D box; divided by N workers (tasks
are independent, so the speed-up is at most linear; the measured 2-worker speed-up is printed
next to it). With ``--map3d`` (a saved 3-D design map, rho1 a design coordinate) the same is
done from its CPU time per eps^3 cell. The regions engine spends its time near the
characteristic set (a hypersurface), so the per-cell extrapolation over-estimates as eps
shrinks or the dimension grows; it is an extrapolation, not a measurement.
"""

import argparse
import math
import os
import sys
import time

import numpy as np

WIDTHS4 = dict(b=2.3, L2=2.9, L3=2.9, rho1=2.8)     # b in [0.2, 2.5], L2, L3 in [0.1, 3], ...


def _row(name, sec, p, area):
    cert = p.box_volumes()[p.count >= 0].sum() / area
    print(f"  {name:<34} wall {sec:8.2f} s   boxes {len(p):6d}   tasks {p.meta['tasks']}"
          f"   certified {100 * cert:5.1f} %   task CPU sum "
          f"{sum(p.meta.get('task_cpu_seconds') or p.meta['task_seconds']):.2f} s")


def _estimate(cpu, cells, eps, what):
    cells4 = math.prod(w / eps for w in WIDTHS4.values())
    per = cpu / cells
    print(f"  from {what}: {per * 1e3:.3g} ms CPU per cell -> 4-parameter study over "
          f"{WIDTHS4} at eps {eps}: {cells4:.3g} cells, ~{per * cells4 / 3600:.3g} CPU hours")
    for n in (1, 2, 16, 64, 256):
        print(f"    on {n:4d} workers: ~{per * cells4 / n / 3600:10.3g} h")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--box", default="1.8:2.3,0.9:1.4", help="b range, L2 range")
    ap.add_argument("--rho1", type=float, default=1.0)
    ap.add_argument("--eps", type=float, default=0.05)
    ap.add_argument("--grid", default="2,2")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--no-sheets", action="store_true", help="skip the sheet engine run")
    ap.add_argument("--dask", action="store_true", help="also time a dask LocalCluster")
    ap.add_argument("--map3d", default=None, help="a saved 3-D design map (npz)")
    ap.add_argument("--quantity", default="cusps", choices=("cusps", "aspects"),
                    help="the quantity mapped (aspects: no sheet-engine run)")
    args = ap.parse_args(argv)
    import intervalws as iw
    (b0, b1), (l0, l1) = [tuple(float(x) for x in r.split(":")) for r in args.box.split(",")]
    design = {"b": (b0, b1), "L2": (l0, l1)}
    grid = [int(g) for g in args.grid.split(",")]
    kw = dict(slice={"rho1": args.rho1}, eps=args.eps, grid=grid, quantity=args.quantity)
    args.no_sheets |= args.quantity == "aspects"
    # warm-up: compile / load the kernels once (not timed)
    for m in ("regions",) + (() if args.no_sheets else ("sheets",)):
        iw.design_map("rpr2prr_design", {"b": (b0, b0 + args.eps / 2),
                                         "L2": (l0, l0 + args.eps / 2)},
                      processes=1, slice=kw["slice"], eps=args.eps, method=m,
                      quantity=args.quantity)
    area = (b1 - b0) * (l1 - l0)
    rows = []
    t = time.perf_counter()
    ser = iw.design_map("rpr2prr_design", design, processes=1, **kw)
    t_ser = time.perf_counter() - t
    eng = "regions" if args.quantity == "cusps" else args.quantity
    rows.append((f"{eng}, serial", t_ser, ser))
    t = time.perf_counter()
    par = iw.design_map("rpr2prr_design", design, processes=args.workers, **kw)
    t_par = time.perf_counter() - t
    rows.append((f"{eng}, {args.workers} local processes", t_par, par))
    same = all(np.array_equal(a, b) for a, b in ((ser.lower, par.lower), (ser.count, par.count)))
    if args.dask:
        from dask.distributed import Client, LocalCluster
        with LocalCluster(n_workers=args.workers, threads_per_worker=1, processes=True,
                          dashboard_address=None) as c, Client(c) as cl:
            t = time.perf_counter()
            dk = iw.design_map("rpr2prr_design", design, client=cl, **kw)
            rows.append((f"{eng}, dask LocalCluster({args.workers})",
                         time.perf_counter() - t, dk))
            same &= np.array_equal(ser.count, dk.count)
    if not args.no_sheets:
        t = time.perf_counter()
        sh = iw.design_map("rpr2prr_design", design, processes=1, method="sheets", **kw)
        rows.append(("sheets (old engine), serial", time.perf_counter() - t, sh))
    print(f"design map rpr2prr_design ({args.quantity}), b in [{b0}, {b1}] x L2 in [{l0}, {l1}], rho1 = "
          f"{args.rho1}, eps {args.eps}, grid {grid} ({math.prod(grid)} tasks), "
          f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs")
    for name, sec, p in rows:
        _row(name, sec, p, area)
    print(f"  speed-up with {args.workers} workers: {t_ser / t_par:.2f}x   identical arrays: "
          f"{same}")
    cpu = sum(ser.meta.get("task_cpu_seconds") or ser.meta["task_seconds"])
    print(f"  measured: {cpu / len(ser.meta['task_seconds']):.2f} s CPU per task (process "
          f"time), {sum(ser.meta['task_seconds']):.2f} s wall in the tasks, "
          f"{len(ser)} boxes")
    _estimate(cpu, area / args.eps ** 2, args.eps, "this 2-D map")
    if args.map3d:
        q = iw.Paving.load(args.map3d)
        e3 = np.asarray(q.meta["eps_requested"], float)
        cells3 = float(np.prod((q.box_hi - q.box_lo) / e3))
        cpu3 = float(sum(q.meta.get("task_cpu_seconds") or q.meta["task_seconds"]))
        print(f"  3-D map {args.map3d}: {q.meta['tasks']} tasks, {len(q)} boxes, "
              f"{cpu3:.1f} s CPU, eps {e3.tolist()}")
        _estimate(cpu3, cells3, float(e3[0]), "the 3-D map (per cell, at its eps)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
