"""The whole 3-D joint box of the 3-RPR (default design) counted by regions, against the
float sampling a user would write instead (issue 12, "3-RPR in 3-D"), in one run.

Map: ``map_joint_space("3rpr", eps=31.5/k, progress=True)`` over [0.5, 32]^3 (the regions
engine, the default), for k = 32 and 64 (and 128 with ``--k 32 64 128``). Baseline: at the
64^3 cell centres, the degree-6 DKP polynomial's real roots by one batched companion-matrix
``np.linalg.eigvals`` call, then (x, y) by Cramer's rule, the pose box test
(tests/oracles_maps.py ``rpr3_float_counts``, the code of bench_maps.py's baseline; proves
nothing). Kernel compilation is excluded (a warm-up map of a small cube first).

Printed per map: wall and CPU time (process time, all threads; the machine is shared:
compare CPU), boxes, the uncounted share of the volume, the certified counts and their
shares, the certified (n+, n-) share, the map / baseline ratio (CPU) at k = 64, the
baseline's disagreements at the certified grid centres, and between consecutive k the cost
exponent log2(t(eps/2) / t(eps)) and the uncounted share's ratio. ``--save FILE`` writes the
k = 64 map (``Paving.save``), which ``INTERVALWS_SLOW=1 pytest tests/test_rpr3_3d_regions.py``
reuses through ``INTERVALWS_3D_MAP=FILE``.

Run: ``nice python benchmarks/bench_rpr3_3d.py [--k 32 64] [--save map64.npz]``.
"""

import argparse
import json
import math
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, ".."))
sys.path.insert(0, os.path.join(HERE, "..", "tests"))

import intervalws as iw  # noqa: E402
from oracles_maps import cell_centres, rpr3_float_counts  # noqa: E402

LO, HI = 0.5, 32.0


def timed(f, *a, **kw):
    t0, c0 = time.perf_counter(), time.process_time()
    out = f(*a, **kw)
    return out, time.perf_counter() - t0, time.process_time() - c0


def baseline(k=64):
    centres = cell_centres([LO] * 3, [HI] * 3, [k] * 3)
    rpr3_float_counts(centres[:4])          # one-time set-up (the coefficient basis)
    counts, w, c = timed(lambda P: rpr3_float_counts(P)[0], centres)
    return centres, counts, w, c


def describe(p):
    vol = float(np.prod(p.box_hi - p.box_lo))
    counts = {int(k): v / vol for k, v in sorted(p.counts().items())}
    unc = p.uncounted_volume() / vol
    sc = np.asarray(p.sign_counts)
    pairs = float(p.box_volumes()[sc[:, 0] >= 0].sum()) / vol
    return unc, counts, pairs


def agreement(p, centres, counts):
    loc = p.locate(centres)
    c = np.where(loc >= 0, p.count[np.maximum(loc, 0)], -1)
    ok = c >= 0
    return int(ok.sum()), int((c[ok] != counts[ok]).sum())


def run_map(model, eps, time_limit, checkpoint):
    """The map (resumed after each ``time_limit`` stop, saved to ``checkpoint`` then, and
    resumed from it when it exists): (paving, wall s, cpu s) over all calls."""
    w0 = c0 = 0.0
    t0, p0 = time.perf_counter(), time.process_time()
    if checkpoint and os.path.exists(checkpoint + ".npz"):
        p = iw.Paving.load(checkpoint + ".npz")
        with open(checkpoint + ".json") as f:
            w0, c0 = json.load(f)
        print(f"resuming {checkpoint}.npz ({w0:.0f} s wall, {c0:.0f} s cpu so far)")
        p = iw.resume(p, time_limit=time_limit, progress=True)
    else:
        p = iw.map_joint_space(model, eps=eps, progress=True, time_limit=time_limit)
    while not p.complete:
        if checkpoint:
            p.save(checkpoint + ".npz")
            with open(checkpoint + ".json", "w") as f:
                json.dump([w0 + time.perf_counter() - t0, c0 + time.process_time() - p0], f)
        p = iw.resume(p, time_limit=time_limit, progress=True)
    return p, w0 + time.perf_counter() - t0, c0 + time.process_time() - p0


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--k", nargs="+", type=int, default=[32, 64],
                    help="cells per side: eps = 31.5 / k (default 32 64)")
    ap.add_argument("--save", help="save the k = 64 map to this file")
    ap.add_argument("--time-limit", type=float, default=None,
                    help="stop each map after this many seconds (then resume it)")
    ap.add_argument("--checkpoint", help="with --time-limit: save the incomplete map to this "
                    "file at each stop (FILE.json keeps the CPU seconds so far); a later run "
                    "with the same FILE resumes from it")
    a = ap.parse_args(argv)
    print(f"bench_rpr3_3d: {os.cpu_count()} cpus, load average "
          f"{', '.join(f'{x:.1f}' for x in os.getloadavg())}", flush=True)
    model = iw.load_model("3rpr")
    iw.map_joint_space(model, eps=0.5, box={r: (14.0, 16.0) for r in ("rho1", "rho2",
                                                                       "rho3")})
    centres, counts, bw, bc = baseline(64)
    share = ", ".join(f"{v}: {n / counts.size:.1%}" for v, n in
                      zip(*np.unique(counts, return_counts=True)))
    print(f"float baseline, 64^3 = {counts.size:,} centres: wall {bw:.2f} s, cpu {bc:.2f} s "
          f"(counts {share})", flush=True)
    prev = None
    for k in a.k:
        eps = (HI - LO) / k
        p, w, c = run_map(model, eps, a.time_limit, a.checkpoint and f"{a.checkpoint}.{k}")
        unc, cnt, pairs = describe(p)
        reg = p.meta["regions"]
        line = (f"k = {k:3d} (eps {eps:.4g}): wall {w:8.1f} s, cpu {c:8.1f} s, {len(p):,} "
                f"boxes ({p.meta['processed']:,} processed, {reg['point_counts']} point "
                f"counts), uncounted {unc:.2%}, counts " +
                ", ".join(f"{n}: {v:.1%}" for n, v in cnt.items()) +
                f", (n+, n-) certified on {pairs:.1%}")
        if k == 64:
            n_ok, n_diff = agreement(p, centres, counts)
            line += (f"; map/baseline {c / bc:.1f}x cpu ({w / bw:.1f}x wall); baseline "
                     f"differs at {n_diff} of {n_ok:,} certified centres")
            if a.save:
                p.save(a.save)
        print(line, flush=True)
        if prev is not None and prev[0] * 2 == k:
            print(f"  eps/2: cost exponent {math.log2(c / prev[1]):.2f} cpu "
                  f"({math.log2(w / prev[2]):.2f} wall), uncounted share x "
                  f"{unc / prev[3]:.2f}", flush=True)
        prev = (k, c, w, unc)
    print(f"load average at the end: {', '.join(f'{x:.1f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
