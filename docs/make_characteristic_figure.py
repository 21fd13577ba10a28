"""Make docs/img/3rpr_slice_characteristic.png: the characteristic surfaces of the two aspects
(det A > 0, det A < 0) of the 3-RPR on the joint slice rho1 = 14.98, as certified outer
enclosures (``iw.characteristic_surfaces(...).surface(sign, space)``):

* left, the joint space (rho2, rho3): the singularity projection boxes, coloured by the
  signs of the characteristic boxes above them, with the 6 certified cusps. All are black
  (both signs): the two aspects of the 3-RPR share their boundary, the singular set, so both
  characteristic surfaces map onto the whole singularity projection;
* middle, the workspace of the slice unrolled: the pose boxes drawn in (theta, alpha), theta
  = atan2(y, x) the polar angle of B1 (|B1| = rho1 on the slice; each box's theta range is
  the hull of its corners' angles, exact for a box that does not hold the origin);
* right, the same pose boxes in (x, y, alpha) (an even subsample of 15,000 boxes per class).

Black boxes are of undecided det A sign (in both sets). Run from the repository root:
``python docs/make_characteristic_figure.py [EPS]`` (default 1/512, with the pose box cut to
|x|, |y| <= 15 since |B1| = rho1 = 14.98; about 10 s of computation warm).
"""
import sys
from pathlib import Path

import numpy as np

SLICE = {"rho1": 14.98}


def compute(eps):
    import intervalws as iw
    model = iw.load_model("3rpr")
    return (iw.characteristic_surfaces(model, slice=SLICE, eps=eps,
                                       box={"x": (-15, 15), "y": (-15, 15)}),
            iw.cusps(model, slice=SLICE))


def _theta_rects(lo, hi):
    """(theta, alpha) rectangles of pose boxes (x, y, alpha); a box across theta = +-pi is
    drawn on both sides."""
    xs = np.stack([lo[:, 0], hi[:, 0], hi[:, 0], lo[:, 0]], 1)
    ys = np.stack([lo[:, 1], lo[:, 1], hi[:, 1], hi[:, 1]], 1)
    th = np.arctan2(ys, xs)
    wrap = th.max(1) - th.min(1) > np.pi
    th[wrap] = np.where(th[wrap] < 0, th[wrap] + 2 * np.pi, th[wrap])
    t0, t1 = th.min(1), th.max(1)
    rects = []
    for a, b, c, d, w in zip(t0, t1, lo[:, 2], hi[:, 2], wrap):
        for s in ((0.0, -2 * np.pi) if w else (0.0,)):
            rects.append([(a + s, c), (b + s, c), (b + s, d), (a + s, d)])
    return rects


def draw(char, cusps):
    from matplotlib.collections import PolyCollection
    from matplotlib.colors import to_rgba
    from matplotlib.figure import Figure
    from intervalws.plotting import PALETTE, plot_characteristic, plot_cusps

    fig = Figure(figsize=(17, 5.6), layout="constrained")
    ax1 = fig.add_subplot(1, 3, 1)
    ax2 = fig.add_subplot(1, 3, 2)
    ax3 = fig.add_subplot(1, 3, 3, projection="3d")
    plot_characteristic(char, ax=ax1, space="joint", legend=False)
    ax1.set_xlabel("rho2")
    ax1.set_ylabel("rho3")
    plot_cusps(cusps, ax=ax1)
    ax1.set_xlim(0.5, 32)
    ax1.set_ylim(0.5, 32)
    ax1.set_aspect("equal")
    ax1.set_title("joint space: singularity projection (both signs above)", fontsize="medium")
    for key, code in (("detA+", 1), ("detA-", -1), ("detA0", 0)):
        sel = char.split_sign == code
        rgba = to_rgba(PALETTE[key], 0.6 if code else 1.0)
        pc = PolyCollection(_theta_rects(char.split_pose_lower[sel], char.split_pose_upper[sel]),
                            facecolors=[rgba], edgecolors=[rgba], linewidths=0.3,
                            zorder=2 if code == 0 else 1)
        ax2.add_collection(pc)
    ax2.set_xlim(-np.pi, np.pi)
    ax2.set_ylim(-np.pi, np.pi)
    ax2.set_xlabel("theta = atan2(y, x) of B1 (rad)")
    ax2.set_ylabel("alpha (rad)")
    ax2.set_title("workspace of the slice, unrolled (|B1| = rho1)", fontsize="medium")
    plot_characteristic(char, ax=ax3, space="workspace", legend=False, max_boxes=15000)
    ax3.set_title("workspace (x, y, alpha), subsampled", fontsize="medium")
    from matplotlib.patches import Patch
    n = {c: int(np.sum(char.split_sign == c)) for c in (1, -1, 0)}
    fig.legend(handles=[
        Patch(facecolor=to_rgba(PALETTE["detA+"], 0.6),
              label=f"aspect det A > 0: characteristic surface (+ {n[1]} boxes)"),
        Patch(facecolor=to_rgba(PALETTE["detA-"], 0.6),
              label=f"aspect det A < 0: characteristic surface (+ {n[-1]} boxes)"),
        Patch(facecolor=to_rgba(PALETTE["detA0"], 0.6),
              label=f"det A sign undecided: in both ({n[0]} boxes)")],
        loc="outside lower center", ncol=3, fontsize="small")
    fig.suptitle(f"3-RPR slice rho1 = 14.98: outer enclosures of the characteristic surfaces "
                 f"of the two aspects ({len(cusps)} certified cusps)", fontsize="medium")
    return fig


if __name__ == "__main__":
    eps = float(sys.argv[1]) if len(sys.argv) > 1 else 1 / 512
    char, cusps = compute(eps)
    out = Path(__file__).resolve().parent / "img" / "3rpr_slice_characteristic.png"
    draw(char, cusps).savefig(out, dpi=100)
    print(char, f"{char.seconds:.1f} s; wrote", out)
