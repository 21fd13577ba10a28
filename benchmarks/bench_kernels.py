"""Cost of certification: interval box evaluation vs plain float evaluation of det A.

For the det A of ``orthoglide`` (polynomial) and of ``3rpr`` (trigonometric), the same sympy
expression is compiled three ways by :mod:`intervalws.codegen`:

* ``FloatFunction``: plain float evaluation at points (the midpoints of the boxes);
* ``IntervalFunction(mean_value=False)``: natural interval extension, outward rounding on
  every operation;
* ``IntervalFunction(mean_value=True)``: natural form intersected with the mean-value form.

Inputs are N boxes (or points) in column layout ``(nvars, N)``, random inside the model's
pose box and joint limits, widths 1/1000 of each range. Every kernel is called once first
(compilation / cache load excluded), then timed best of ``--repeat`` calls, in the same
process and with the same number of numba threads, so the ratios are meaningful on a noisy
shared machine. The table is then repeated with ``NUMBA_NUM_THREADS=1`` in a subprocess.

Target (DESIGN §6): interval natural form at most 4x the float cost.

Run: ``python benchmarks/bench_kernels.py [--quick] [--n N] [--repeat R]``.
"""

import argparse
import os
import subprocess
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

import intervalws as iw  # noqa: E402
from intervalws.codegen import FloatFunction, IntervalFunction  # noqa: E402


def random_boxes(model, n, rel_width=1e-3, seed=0):
    variables = list(model.pose) + list(model.joints)
    table = dict(model.bounds)
    table.update(model.joint_limits)
    rng = np.random.default_rng(seed)
    lo = np.empty((len(variables), n))
    hi = np.empty((len(variables), n))
    for j, v in enumerate(variables):
        a, b = (float(t) for t in table[str(v)])
        w = (b - a) * rel_width
        lo[j] = rng.uniform(a, b - w, n)
        hi[j] = lo[j] + w
    return variables, lo, hi


def best_time(fn, repeat):
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def bench_model(name, n, repeat):
    model = iw.load_model(name)
    variables, lo, hi = random_boxes(model, n)
    mid = 0.5 * lo + 0.5 * hi
    expr = [model.det_A]
    ff = FloatFunction(expr, variables)
    fn_nat = IntervalFunction(expr, variables, mean_value=False)
    fn_mv = IntervalFunction(expr, variables, mean_value=True)
    # warm-up: compile or load from the cache, touch the memory
    out = ff(mid[:, :1000])
    fn_nat(lo[:, :1000], hi[:, :1000])
    fn_mv(lo[:, :1000], hi[:, :1000])
    # sanity: the float values at the midpoints lie in the interval enclosures
    out = ff(mid)
    olo, ohi, _ = fn_nat(lo, hi)
    mlo, mhi, _ = fn_mv(lo, hi)
    ok = bool(np.all((olo <= out) & (out <= ohi)) and np.all((mlo <= out) & (out <= mhi)))
    # preallocated outputs: time the kernels, not numpy allocation
    fo = np.empty((1, n))
    ilo, ihi, fl = np.empty((1, n)), np.empty((1, n)), np.zeros(n, np.int64)
    t_f = t_n = t_m = np.inf
    for _ in range(repeat):      # interleaved, so that load changes hit all three alike
        t_f = min(t_f, best_time(lambda: ff.fn(mid, fo), 1))
        t_n = min(t_n, best_time(lambda: fn_nat.fn(lo, hi, ilo, ihi, fl), 1))
        t_m = min(t_m, best_time(lambda: fn_mv.fn(lo, hi, ilo, ihi, fl), 1))
    w_nat = float(np.mean(ohi - olo))
    w_mv = float(np.mean(mhi - mlo))
    return dict(name=name, n=n, float=n / t_f / 1e6, nat=n / t_n / 1e6, mv=n / t_m / 1e6,
                r_nat=t_n / t_f, r_mv=t_m / t_f, ok=ok, w_nat=w_nat, w_mv=w_mv)


def print_table(rows, threads):
    print(f"\nthreads: {threads}   (M/s = million boxes or points per second, best of runs;"
          f" ratio = interval time / float time)")
    print(f"{'expression':<16}{'N':>10}{'float M/s':>11}{'natural M/s':>13}{'ratio':>7}"
          f"{'nat∩MV M/s':>12}{'ratio':>7}  enclosure ok   mean width nat / nat∩MV")
    for r in rows:
        print(f"{'det A ' + r['name']:<16}{r['n']:>10,}{r['float']:>11.1f}{r['nat']:>13.1f}"
              f"{r['r_nat']:>7.2f}{r['mv']:>12.1f}{r['r_mv']:>7.2f}  {str(r['ok']):<14}"
              f"{r['w_nat']:.3g} / {r['w_mv']:.3g}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="N = 10^6, 3 repeats")
    ap.add_argument("--n", type=float, default=None, help="number of boxes (default 4e6)")
    ap.add_argument("--repeat", type=int, default=None, help="timed calls per kernel (best of)")
    ap.add_argument("--no-single", action="store_true",
                    help="skip the NUMBA_NUM_THREADS=1 subprocess")
    args = ap.parse_args(argv)
    n = int(args.n) if args.n else (10 ** 6 if args.quick else 4 * 10 ** 6)
    repeat = args.repeat or (3 if args.quick else 5)
    import numba
    threads = numba.get_num_threads()
    rows = [bench_model(name, n, repeat) for name in ("orthoglide", "3rpr")]
    print_table(rows, threads)
    worst = max(r["r_nat"] for r in rows)
    print(f"target: natural form <= 4x float: {'met' if worst <= 4 else 'NOT met'} "
          f"(worst ratio {worst:.2f})")
    if not args.no_single and threads > 1:
        env = dict(os.environ, NUMBA_NUM_THREADS="1")
        cmd = [sys.executable, os.path.abspath(__file__), "--no-single", "--n", str(n),
               "--repeat", str(repeat)]
        print("\nsame with NUMBA_NUM_THREADS=1 (subprocess):", flush=True)
        subprocess.run(cmd, env=env, check=True)


if __name__ == "__main__":
    main()
