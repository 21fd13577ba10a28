"""Draw docs/img/3ppps_reduced_regions.png: the 3-D basic regions of the 3-PPPS in the reduced
joint space (X3, Y1, Z2) of source 000 (``3ppps_reduced``, regions engine), as the three
sections through the source's trajectory point (Y1, X3, Z2) = (0, 9/20, 1/40), each box
coloured by the certified (n+, n-) of its 3-D basic region (face-connected in 3-D,
``iw.basic_regions``), with the cusp curves' boxes that the section cuts (black) when a
saved cusp enclosure is given.

Run: ``python docs/make_3ppps_figure.py MAP.npz [CUSPS.npz]`` (a map saved by
``Paving.save``; a cusp enclosure saved as ``numpy.savez(lower=, upper=, variables=)`` of
``iw.cusps``); without arguments the whole joint box is mapped at eps 0.1 (tens of
CPU-minutes on a loaded machine).
"""
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import PolyCollection  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402

import intervalws as iw  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
OUT = os.path.join(HERE, "img", os.environ.get("OUT_NAME", "3ppps_reduced_regions.png"))
POINT = {"X3": 0.45, "Y1": 0.0, "Z2": 0.025}
COLOURS = {(0, 0): "#f0f0f0", (1, 1): "#c6dbef", (2, 2): "#6baed6", (3, 3): "#2171b5",
           (4, 4): "#08306b"}
OPEN = "#fdae6b"


def _quads(lo, hi):
    return np.stack([lo, np.column_stack([hi[:, 0], lo[:, 1]]), hi,
                     np.column_stack([lo[:, 0], hi[:, 1]])], axis=1)


def _section(ax, p, pairs, cut_name, cusps):
    names = list(p.variables)
    k = names.index(cut_name)
    a, b = [i for i in range(3) if i != k]
    v = POINT[cut_name]
    cut = np.nonzero((p.lower[:, k] <= v) & (v <= p.upper[:, k]))[0]
    for key, colour in list(COLOURS.items()) + [(None, OPEN)]:
        sel = cut[pairs[cut, 0] < 0] if key is None else cut[np.all(pairs[cut] == key, axis=1)]
        if sel.size:
            ax.add_collection(PolyCollection(_quads(p.lower[sel][:, [a, b]],
                                                    p.upper[sel][:, [a, b]]),
                                             facecolors=colour, edgecolors="none"))
    if cusps is not None:
        lo, hi, cn = cusps
        idx = [cn.index(n) for n in names]
        on = (lo[:, idx[k]] <= v) & (v <= hi[:, idx[k]])
        if on.any():
            ax.add_collection(PolyCollection(_quads(lo[on][:, [idx[a], idx[b]]],
                                                    hi[on][:, [idx[a], idx[b]]]),
                                             facecolors="black", edgecolors="black"))
    ax.plot(POINT[names[a]], POINT[names[b]], "r*", ms=12)
    ax.set_xlim(p.box_lo[a], p.box_hi[a])
    ax.set_ylim(p.box_lo[b], p.box_hi[b])
    ax.set_aspect("equal")
    ax.set_xlabel(names[a])
    ax.set_ylabel(names[b])
    ax.set_title(f"section {cut_name} = {v:g}")


def _cusp_view(ax, cusps):
    """The cusp curves' boxes (centres, joint coordinates) in 3-D, with the source's point."""
    lo, hi, cn = cusps
    idx = [cn.index(n) for n in ("X3", "Y1", "Z2")]
    c = 0.5 * lo[:, idx] + 0.5 * hi[:, idx]
    ax.scatter(c[:, 0], c[:, 1], c[:, 2], s=1, c="black", alpha=0.3)
    ax.scatter([POINT["X3"]], [POINT["Y1"]], [POINT["Z2"]], c="red", marker="*", s=120)
    ax.set_xlabel("X3")
    ax.set_ylabel("Y1")
    ax.set_zlabel("Z2")
    ax.set_title(f"cusp curves: {len(c):,} boxes (curve mode)")


def main(argv):
    p = iw.Paving.load(argv[0]) if argv else iw.map_joint_space("3ppps_reduced", eps=0.1,
                                                                progress=True)
    cusps = None
    if len(argv) > 1:
        c = np.load(argv[1])
        cusps = (c["lower"], c["upper"], [str(n) for n in c["variables"]])
    regions = iw.basic_regions(p)
    pairs = regions.pairs
    kinds = {}
    for r in regions:
        key = (r.counts[1], r.counts[-1])
        kinds[key] = kinds.get(key, 0) + 1
    n = 3 if cusps is None else 4
    fig = plt.figure(figsize=(5 * n, 5.4), constrained_layout=True)
    axes = [fig.add_subplot(1, n, i + 1) for i in range(3)]
    for ax, name in zip(axes, ("Y1", "Z2", "X3")):
        _section(ax, p, pairs, name, cusps)
    if cusps is not None:
        _cusp_view(fig.add_subplot(1, n, 4, projection="3d"), cusps)
    handles = [Patch(color=c, label=f"(n+, n-) = {k}: {kinds.get(k, 0)} regions")
               for k, c in COLOURS.items() if k in kinds]
    handles.append(Patch(color=OPEN, label="uncounted (may meet Sigma)"))
    if cusps is not None:
        handles.append(Patch(color="black", label="cusp curve enclosure"))
    fig.legend(handles=handles, loc="lower center", ncol=len(handles), frameon=False,
               bbox_to_anchor=(0.5, -0.06))
    unc = 100 * regions.undecided_volume / float(np.prod(p.box_hi - p.box_lo))
    fig.suptitle(f"3-PPPS, reduced joint space: {len(p):,} boxes, eps {p.meta.get('eps')}, "
                 f"{len(regions)} basic regions, {unc:.1f} % uncounted; star: the source's "
                 "trajectory point")
    fig.savefig(OUT, dpi=110, bbox_inches="tight")
    print(OUT)


if __name__ == "__main__":
    main(sys.argv[1:])
