"""Connected components of pavings: intervalws.graph against Codac, and at scale.

(a) Codac (``pip install codac``, 2.x; 2.1.2 here) paves ``{(x, y) in [-6.3, 6.3]^2 : sin x sin y in
    [0.3, 2]}`` with ``codac.sivia``; its outer approximation (inner + boundary boxes, 8
    blobs) is split into connected subsets by ``PavingInOut.connected_subsets(
    PavingInOut.outer)``.  The very same boxes (``paving.boxes(PavingInOut.outer)``) go
    through ``float_boxes_to_int`` + ``components``.  Both component counts must agree.
    Codac's routine is quadratic: the full run (~34,000 boxes) takes minutes; ``--quick``
    uses ~2,600 boxes.
(b) A random octree-like paving of 1,000,000 boxes in 3-D (mixed refinement levels, boxes
    in random order): time of ``adjacency`` and of ``components`` on a second call
    (numba compilation excluded), plus a scaling series.

Run: ``python benchmarks/bench_connectivity.py [--quick]``.
"""

import argparse
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

from intervalws.graph import adjacency, components, float_boxes_to_int  # noqa: E402


def octree_paving(n_target, d=3, split_prob=0.55, seed=0):
    """Random octree-like paving of [0, 2^L)^d with about ``n_target`` leaves.

    Level by level, each frontier box is split into 2^d children with probability
    ``split_prob`` (the last level splits just enough boxes to reach the target); the
    unsplit boxes are leaves, so refinement levels are mixed. Returns integer (lo, hi) in
    random order.
    """
    rng = np.random.default_rng(seed)
    levels = 24
    size = 1 << levels
    front_lo = np.zeros((1, d), np.int64)
    front_w = np.array([size], np.int64)
    leaves_lo, leaves_w = [], []
    n_leaves = 0
    children = (np.arange(2 ** d)[:, None] >> np.arange(d)[None, :]) & 1  # (2^d, d)
    for _ in range(levels):
        n_front = len(front_w)
        if n_leaves + n_front >= n_target:
            break
        split = rng.random(n_front) < split_prob
        if n_front > 0 and not split.any():
            split[rng.integers(n_front)] = True
        # never overshoot: each split adds 2^d - 1 boxes
        room = (n_target - n_leaves - n_front) // (2 ** d - 1)
        idx = np.flatnonzero(split)
        if len(idx) > room:
            idx = rng.choice(idx, size=max(room, 0), replace=False)
            split[:] = False
            split[idx] = True
        leaves_lo.append(front_lo[~split])
        leaves_w.append(front_w[~split])
        n_leaves += int((~split).sum())
        half = front_w[split] // 2
        base = front_lo[split]
        front_lo = (base[:, None, :] + children[None, :, :] * half[:, None, None]).reshape(-1, d)
        front_w = np.repeat(half, 2 ** d)
    leaves_lo.append(front_lo)
    leaves_w.append(front_w)
    lo = np.concatenate(leaves_lo)
    w = np.concatenate(leaves_w)
    order = rng.permutation(len(w))
    lo = lo[order]
    hi = lo + w[order, None]
    return np.ascontiguousarray(lo), np.ascontiguousarray(hi)


def codac_boxes(eps):
    """Codac's sivia paving of the sin x sin y set and its outer boxes as float arrays."""
    import codac

    x = codac.VectorVar(2)
    f = codac.AnalyticFunction([x], codac.sin(x[0]) * codac.sin(x[1]))
    x0 = codac.IntervalVector([[-6.3, 6.3], [-6.3, 6.3]])
    paving = codac.sivia(x0, f, codac.Interval(0.3, 2.0), eps)
    boxes = paving.boxes(codac.PavingInOut.outer)
    lower = np.array([[b[k].lb() for k in range(2)] for b in boxes])
    upper = np.array([[b[k].ub() for k in range(2)] for b in boxes])
    return paving, lower, upper


def bench_codac(eps, rows):
    try:
        import codac
    except ImportError:
        print("codac is not importable (pip install codac): skipping the Codac comparison")
        return
    paving, lower, upper = codac_boxes(eps)
    n = len(lower)
    print(f"\n(a) Codac comparison: sivia(sin x sin y in [0.3, 2], eps={eps}) -> {n} outer boxes")
    # ours, on the same boxes (the first call also loads / compiles the kernels)
    lo, hi = float_boxes_to_int(lower, upper)
    components(lo, hi)
    t0, c0 = time.perf_counter(), time.process_time()
    lo, hi = float_boxes_to_int(lower, upper)
    labels = components(lo, hi)
    t_ours, c_ours = time.perf_counter() - t0, time.process_time() - c0
    k_ours = int(labels.max()) + 1
    print(f"  intervalws float_boxes_to_int + components: {t_ours * 1e3:9.2f} ms, "
          f"{k_ours} components")
    print("  Codac PavingInOut.connected_subsets(PavingInOut.outer) ...", flush=True)
    t0, c0 = time.perf_counter(), time.process_time()
    subsets = paving.connected_subsets(codac.PavingInOut.outer)
    t_codac, c_codac = time.perf_counter() - t0, time.process_time() - c0
    k_codac = len(subsets)
    n_codac = sum(len(s.boxes()) for s in subsets)
    print(f"  Codac connected_subsets:                     {t_codac * 1e3:9.2f} ms, "
          f"{k_codac} components ({n_codac} boxes)")
    same = k_ours == k_codac and n_codac == n
    print(f"  ratio Codac / intervalws: {t_codac / t_ours:,.0f}x; "
          f"same number of components: {same}")
    if not same:
        print("  WARNING: the component counts differ (Codac links boxes that touch at a "
              "corner; intervalws needs a shared face)")
    rows.append((f"Codac sivia 2-D, {n} boxes", "intervalws", t_ours, c_ours, k_ours, n))
    rows.append((f"Codac sivia 2-D, {n} boxes", "Codac", t_codac, c_codac, k_codac, n))


def bench_scale(sizes, rows):
    print("\n(b) random octree-like 3-D pavings (second call, compilation excluded)")
    small_lo, small_hi = octree_paving(2000, seed=1)
    components(small_lo, small_hi)  # load / compile the kernels
    for n_target in sizes:
        t0 = time.perf_counter()
        lo, hi = octree_paving(n_target, seed=n_target)
        t_gen = time.perf_counter() - t0
        n = len(lo)
        adjacency(lo, hi)  # first call on this size (warm caches, page in memory)
        t0, c0 = time.perf_counter(), time.process_time()
        i, j = adjacency(lo, hi)
        t_adj, c_adj = time.perf_counter() - t0, time.process_time() - c0
        t0, c0 = time.perf_counter(), time.process_time()
        labels = components(lo, hi)
        t_comp, c_comp = time.perf_counter() - t0, time.process_time() - c0
        k = int(labels.max()) + 1
        levels = np.unique(hi[:, 0] - lo[:, 0]).size
        print(f"  {n:9d} boxes ({levels} levels, generated in {t_gen:.2f} s): "
              f"{len(i):9d} adjacent pairs, adjacency {t_adj:.3f} s, "
              f"components (adjacency + union-find) {t_comp:.3f} s = "
              f"{n / t_comp / 1e6:.2f} M boxes/s, {k} component(s)")
        rows.append((f"octree 3-D, {n} boxes", "adjacency", t_adj, c_adj, None, n))
        rows.append((f"octree 3-D, {n} boxes", "components", t_comp, c_comp, k, n))


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true",
                        help="~3,000 boxes for the Codac comparison, smaller scaling series")
    args = parser.parse_args(argv)
    rows = []
    # eps 0.06 gives 2,620 outer boxes, 0.0062 gives 33,652
    bench_codac(0.06 if args.quick else 0.0062, rows)
    sizes = [250_000, 1_000_000] if args.quick else [125_000, 250_000, 500_000, 1_000_000]
    bench_scale(sizes, rows)
    print("\nwall = elapsed time; cpu = CPU time of the process (all threads; the machine "
          "may be shared)")
    print(f"{'case':34s} {'method':>11s} {'wall [s]':>10s} {'cpu [s]':>9s} "
          f"{'boxes/s':>12s} {'components':>10s}")
    for case, method, t, cpu, k, n in rows:
        print(f"{case:34s} {method:>11s} {t:10.4f} {cpu:9.4f} {n / t:12,.0f} "
              f"{'' if k is None else k:>10}")


if __name__ == "__main__":
    main()
