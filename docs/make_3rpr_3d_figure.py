"""Draw docs/img/3rpr_3d_basic_regions.png: the 3-D basic regions of the whole 3-RPR joint
box [0.5, 32]^3 (default design, eps 31.5/64, regions engine), as three sections rho1 =
const of the 3-D map, each box coloured by the certified (n+, n-) of its 3-D basic region
(face-connected in 3-D, ``iw.basic_regions``).

Run: ``python docs/make_3rpr_3d_figure.py [MAP.npz]`` (a map saved by
``benchmarks/bench_rpr3_3d.py --save MAP.npz``; without it the map is made, a few
CPU-minutes).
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
OUT = os.path.join(HERE, "img", "3rpr_3d_basic_regions.png")
SECTIONS = (8.0, 14.98, 24.0)
COLOURS = {(0, 0): "#e8e8e8", (1, 1): "#9ecae1", (2, 2): "#4292c6", (3, 3): "#08306b"}
OPEN = "#fdae6b"


def main(argv):
    p = iw.Paving.load(argv[0]) if argv else iw.map_joint_space("3rpr", eps=31.5 / 64,
                                                                progress=True)
    regions = iw.basic_regions(p)
    pairs = regions.pairs
    kinds = {}
    for r in regions:
        k = (r.counts[1], r.counts[-1])
        kinds[k] = kinds.get(k, 0) + 1
    vol = float(np.prod(p.box_hi - p.box_lo))
    fig, axes = plt.subplots(1, len(SECTIONS), figsize=(15, 5.2), constrained_layout=True)
    for ax, r1 in zip(axes, SECTIONS):
        cut = np.nonzero((p.lower[:, 0] <= r1) & (r1 <= p.upper[:, 0]))[0]
        for key, colour in list(COLOURS.items()) + [(None, OPEN)]:
            if key is None:
                sel = cut[pairs[cut, 0] < 0]
            else:
                sel = cut[np.all(pairs[cut] == key, axis=1)]
            if sel.size == 0:
                continue
            lo, hi = p.lower[sel][:, 1:], p.upper[sel][:, 1:]
            quads = np.stack([lo, np.column_stack([hi[:, 0], lo[:, 1]]), hi,
                              np.column_stack([lo[:, 0], hi[:, 1]])], axis=1)
            ax.add_collection(PolyCollection(quads, facecolors=colour, edgecolors="none"))
        ax.set_xlim(p.box_lo[1], p.box_hi[1])
        ax.set_ylim(p.box_lo[2], p.box_hi[2])
        ax.set_aspect("equal")
        ax.set_xlabel("rho2")
        ax.set_ylabel("rho3")
        ax.set_title(f"section rho1 = {r1:g} of the 3-D map")
    handles = [Patch(color=c, label=f"(n+, n-) = {k}: {kinds.get(k, 0)} regions")
               for k, c in COLOURS.items()]
    handles.append(Patch(color=OPEN, label=f"not certified ({regions.undecided_volume / vol:.1%}"
                                           f" of the volume)"))
    fig.legend(handles=handles, loc="outside lower center", ncol=5,
               title=f"3-D basic regions of the 3-RPR joint box [0.5, 32]^3, eps "
                     f"{p.meta['eps'][0]:.3g}: {len(regions)} regions, {len(p):,} boxes")
    fig.savefig(OUT, dpi=110)
    print(f"wrote {OUT}: {len(regions)} regions, kinds {dict(sorted(kinds.items()))}")


if __name__ == "__main__":
    main(sys.argv[1:])
