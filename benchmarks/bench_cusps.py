"""Time to compute the certified cusps of each joint slice of issue 13, with the number of
search boxes evaluated (python benchmarks/bench_cusps.py [--repeat N] [--only NAME]).

Each slice is computed once to load (or compile) its kernels, then timed ``--repeat`` times
(best wall time printed). The time includes building the cusp system with sympy (a few
tenths of a second to a few seconds per model), which is part of what a user waits for.

The 3-RPS runs on its leg-angle form (``3rps_legs``: both operation modes in one 3-unknown
system, search box rho2, rho3 in [1/4, 5]: at rho_i = 0 a leg angle is undetermined; cusps
from a Newton grid of 5 points per coordinate, each certified by Krawczyk, the exclusion of
the rest stopped at 20,000 boxes; ``complete`` is False at any ``max_boxes``: the leg-angle
cusp system has a continuum of roots on the transition curve q1 = q4 = 0, where the two
modes cross, see tests/test_3rps_cusps.py); the
row ``3rps[OM2]`` times ``iw.certify_cusps`` on that mode's quaternion equations (Whitney
system, Krawczyk in mpmath.iv, nothing compiled) from 1,500 random starts (seed 0): its
"boxes" column is the number of starts that reached the configuration set, its cusps the
enclosures (the 4 OM2 cusps on the transition curve, some as q and -q), not complete; the
mode of each cusp (OM1: q1 = 0, OM2: q4 = 0) is read from the rotation (4 q1^2 = 1 + tr R,
4 q4^2 = 1 - R11 - R22 + R33), as in tests/test_3rps_cusps.py. Curve rows (no slice, 3 free
joints) time the enclosure of the 3-D cusp curves and print its boxes and pieces; the
3-PPPS curves (``--only 3ppps_reduced_q``) compile large kernels the first time.
"""
import argparse
import math
import time

import numpy as np

import intervalws as iw

LEGS_BOX = {"rho2": (0.25, 5), "rho3": (0.25, 5)}
SLICES = [
    ("3rpr", None, {"rho1": 14.98}, None),
    ("rpr2prr", None, {"rho1": 2}, None),
    ("rpr2prr", None, {"rho1": 3}, None),
    ("3rps_legs", None, {"rho1": 3}, LEGS_BOX),     # Newton grid, exclusion to 20,000 boxes
    ("3rps", "OM2", {"rho1": 3}, LEGS_BOX),         # iw.certify_cusps, 1,500 random starts
    ("3rpr", "curves", None, None),
    ("3ppps_reduced_q", "curves", None, None),     # only with --only (helper H3PPPS's model)
]
OPTIONAL = {"3ppps_reduced_q"}


def rps3_modes(res):
    """Operation mode of each 3-RPS leg-angle cusp, from the rotation at its midpoint."""
    out = []
    ts = (0.0, 2 * math.pi / 3, -2 * math.pi / 3)
    for row in res.mid:
        d = dict(zip(res.variables, row))
        B = []
        for i, t in enumerate(ts):
            rho, th = d[f"rho{i + 1}"], d[f"th{i + 1}"]
            a = 1 + rho * math.cos(th)
            B.append(np.array([a * math.cos(t), a * math.sin(t), rho * math.sin(th)]))
        P = sum(B) / 3
        u = B[0] - P
        v = (B[1] - P + u / 2) / (math.sqrt(3) / 2)
        R = np.column_stack([u, v, np.cross(u, v)])
        q1sq, q4sq = (1 + np.trace(R)) / 4, (1 - R[0, 0] - R[1, 1] + R[2, 2]) / 4
        out.append("OM1" if q1sq < q4sq else "OM2")
    return out


def run(name, mode, sl, box):
    model = iw.load_model(name)
    if mode == "curves":
        return iw.cusps(model, eps=1 / 32)
    if name == "3rps_legs":
        return iw.cusps(model, slice=sl, box=box, starts=5, max_boxes=20_000)
    if mode is not None:
        return iw.certify_cusps(model, mode=mode, slice=sl, box=box, starts=1500, seed=0)
    return iw.cusps(model, slice=sl, box=box)


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--only", default=None, help="model name to run alone")
    args = ap.parse_args()
    print(f"{'model':16s} {'slice':16s} {'cusps':>12s} {'complete':>8s} {'boxes':>8s} "
          f"{'max width':>10s} {'seconds':>8s}")
    for name, mode, sl, box in SLICES:
        if (args.only and name != args.only) or (name in OPTIONAL and args.only != name):
            continue
        if name not in iw.list_models():
            print(f"{name:16s} (model not found: skipped)")
            continue
        t0 = time.perf_counter()
        run(name, mode, sl, box)                     # load / compile the kernels
        first = time.perf_counter() - t0
        best = None
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            res = run(name, mode, sl, box)
            dt = time.perf_counter() - t0
            best = dt if best is None else min(best, dt)
        if mode == "curves":
            what, width = f"{len(res)} b/{res.pieces} p", 0.0
        else:
            what = str(len(res))
            if name == "3rps_legs":
                modes = rps3_modes(res)
                what = f"{len(res)} ({modes.count('OM1')}+{modes.count('OM2')})"
            width = float(res.width.max()) if len(res) else 0.0
        label = name if mode in (None, "curves") else f"{name}[{mode}]"
        print(f"{label:16s} {str(sl or 'curves eps 1/32'):16s} {what:>12s} "
              f"{str(res.complete):>8s} {res.boxes:8d} {width:10.2e} {best:8.2f}"
              f"   (first run {first:.1f} s)", flush=True)


if __name__ == "__main__":
    main()
