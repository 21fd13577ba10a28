"""Make the README figures of the RPR-2PRR design-space maps (issue 14, source 000):

* docs/img/rpr2prr_design_map.png: b in [0.2, 2.5] x L2 in [0.1, 3] at rho1 = 1, eps 0.05,
  coloured by certified cusp count, the undecided band in grey, source 000's breakpoint
  curves drawn over it (b = 1/sqrt(2), 1, sqrt(2); L2 = 1 - b^2, (1 - b^2)/b, ...);
* docs/img/rpr2prr_design_3d_slices.png: the map with rho1 a third design coordinate
  (rho1 in [0.2, 3]), its slices rho1 = const.

Run from the repository root::

    python docs/make_design_figure.py compute2d out/design2d.npz     # the 2-D map (minutes)
    python docs/make_design_figure.py compute3d out/design3d.npz [EPS_B,EPS_L2,EPS_RHO1]  # hours here
    python docs/make_design_figure.py draw out/design2d.npz out/design3d.npz

(``compute*`` run ``iw.design_map`` on local processes and save the Paving; ``draw`` reads
them.) The counts are checked in tests/test_design.py against an independent oracle.
"""
import sys
from pathlib import Path

import numpy as np

IMG = Path(__file__).resolve().parent / "img"
MODEL = "rpr2prr_design"
BOX2 = {"b": (0.2, 2.5), "L2": (0.1, 3.0)}
BOX3 = dict(BOX2, rho1=(0.2, 3.0))
EPS3 = (0.2, 0.2, 0.2)
GRID3 = (6, 6, 6)            # 216 tasks (the default grid would be one task at eps 0.2)
COLORS = {0: "#9ecae1", 16: "#d94801"}           # other counts: a colormap
SLICES = (0.3, 0.6, 0.9, 1.0, 1.2, 1.5, 2.0, 2.8)


def compute2d(out):
    import intervalws as iw
    p = iw.design_map(MODEL, BOX2, slice={"rho1": 1}, eps=0.05, progress=True)  # default grid
    p.save(out)
    return p


def compute3d(out, eps=EPS3):
    import intervalws as iw
    p = iw.design_map(MODEL, BOX3, eps=list(eps), grid=GRID3, progress=True)
    p.save(out)
    return p


def _p2(b, s, r):
    """Source 000's polynomial of rho1_2(b, L2) (s = L2^2, r = rho1)."""
    q = r * r
    return (q ** 3 + (-3 * b ** 4 + 3 * s * b ** 2 - 3 * s) * q ** 2
            + (21 * s * b ** 6 + 3 * s ** 2 * b ** 4 - 6 * s ** 2 * b ** 2 + 3 * b ** 8
               - 21 * s * b ** 4 + 3 * s ** 2) * q + (s * b ** 2 - b ** 4 - s) ** 3)


def _l2_1(b):
    """Source 000's L2_1(b): the 2nd real root of its sextic in L2."""
    c6, c4 = (b ** 2 + 1) ** 3, -3 * (b ** 2 + 3 * b + 1) * (b ** 2 - 3 * b + 1) * (b * b - 1) ** 2
    c2, c0 = 3 * (b ** 2 + 1) * (b * b - 1) ** 4, -(b * b - 1) ** 6
    r = np.roots([c6, 0, c4, 0, c2, 0, c0])
    r = np.sort(r[np.abs(r.imag) < 1e-9].real)
    return r[1] if len(r) > 1 else np.nan


def rho_curve(ax, rho1=1.0):
    """The curve rho1_2(b, L2) = rho1 of source 000 (a cubic in L2^2 for each b), solid."""
    pts = []
    for b in np.linspace(0.2, 2.5, 1151):
        ss = np.arange(4.0)
        for t in np.roots(np.polyfit(ss, _p2(b, ss, rho1), 3)):
            if abs(t.imag) < 1e-9 and 0.01 < t.real < 9:
                pts.append((b, np.sqrt(t.real)))
    pts = np.array(pts)
    ax.plot(pts[:, 0], pts[:, 1], ".", ms=0.8, color="k", label=f"ρ1_2(b, L2) = {rho1}")


def source_curves(ax):
    """Source 000's breakpoints in (b, L2) (dashed), labelled."""
    b = np.linspace(0.2, 2.5, 600)
    ax.plot(b, [_l2_1(x) for x in b], ls="-.", lw=0.8, color="k", alpha=0.6)
    ax.annotate("L2_1", (2.3, _l2_1(2.3)), fontsize=6, alpha=0.8)
    with np.errstate(all="ignore"):
        r1, r2 = np.sqrt(1 - b ** 2), np.sqrt(b ** 2 - 1)
        curves = {"1-b²": 1 - b ** 2, "(1-b²)/b": (1 - b ** 2) / b, "1/√(1-b²)": 1 / r1,
                  "b²/√(1-b²)": b ** 2 / r1, "1/√(b²-1)": 1 / r2, "b²/√(b²-1)": b ** 2 / r2,
                  "(b²-1)/b": (b ** 2 - 1) / b, "b²-1": b ** 2 - 1}
    for k, (name, y) in enumerate(curves.items()):
        ok = np.isfinite(y) & (y > 0.1) & (y < 3)
        if ok.sum() < 2:
            continue
        ax.plot(b[ok], y[ok], ls="--", lw=0.8, color="k", alpha=0.6)
        i = np.nonzero(ok)[0][len(np.nonzero(ok)[0]) // 2]
        ax.annotate(name, (b[i], y[i]), fontsize=6, alpha=0.8)
    for bv, name in ((2 ** -0.5, "1/√2"), (1.0, "1"), (2 ** 0.5, "√2")):
        ax.axvline(bv, ls=":", lw=0.8, color="k", alpha=0.6)
        ax.annotate(f"b={name}", (bv, 2.93), fontsize=6, rotation=90, va="top")


def _boxes(ax, lo, hi, count, pending=None):
    from matplotlib.collections import PolyCollection
    cols = []
    for k, c in enumerate(count):
        if pending is not None and pending[k]:
            cols.append("white")
            continue
        cols.append("0.55" if c < 0 else COLORS.get(int(c), "#31a354"))
    rects = [[(a[0], a[1]), (b[0], a[1]), (b[0], b[1]), (a[0], b[1])] for a, b in zip(lo, hi)]
    ax.add_collection(PolyCollection(rects, facecolors=cols, edgecolors="none"))


def _legend(ax, counts, pending=False):
    from matplotlib.patches import Patch
    h = [Patch(color=COLORS.get(int(c), "#31a354"), label=f"{int(c)} cusps")
         for c in sorted(counts) if c >= 0]
    h.append(Patch(color="0.55", label="undecided"))
    if pending:
        h.append(Patch(facecolor="white", edgecolor="k", label="not computed (time limit)"))
    ax.legend(handles=h, loc="upper right", fontsize="small", framealpha=0.9)


def draw2d(p):
    from matplotlib.figure import Figure
    fig = Figure(figsize=(7.2, 6.4), layout="constrained")
    ax = fig.subplots()
    _boxes(ax, p.lower, p.upper, p.count)
    source_curves(ax)
    rho_curve(ax)
    ax.set_xlim(0.2, 2.5)
    ax.set_ylim(0.1, 3.0)
    ax.set_xlabel("b")
    ax.set_ylabel("L2 (= L3)")
    share = p.box_volumes()[p.count >= 0].sum() / np.prod(p.box_hi - p.box_lo)
    ax.set_title(f"RPR-2PRR, rho1 = 1, eps 0.05: certified cusp count per design box "
                 f"({100 * share:.1f} % certified)\ndashed: source 000's breakpoint curves; "
                 f"dotted black: its rho1_2(b, L2) = 1", fontsize="medium")
    _legend(ax, np.unique(p.count))
    fig.savefig(IMG / "rpr2prr_design_map.png", dpi=130)


def draw3d(q):
    from matplotlib.figure import Figure
    from intervalws.paving import PENDING
    fig = Figure(figsize=(12, 6.4), layout="constrained")
    axs = fig.subplots(2, 4, sharex=True, sharey=True).ravel()
    for ax, r in zip(axs, SLICES):
        sel = (q.lower[:, 2] <= r) & (q.upper[:, 2] >= r)
        _boxes(ax, q.lower[sel][:, :2], q.upper[sel][:, :2], q.count[sel],
               q.status[sel] == PENDING)
        ax.set_xlim(0.2, 2.5)
        ax.set_ylim(0.1, 3.0)
        ax.set_title(f"rho1 = {r}", fontsize="small")
    for ax in axs[4:]:
        ax.set_xlabel("b")
    for ax in axs[::4]:
        ax.set_ylabel("L2 (= L3)")
    _legend(axs[-1], np.unique(q.count), pending=bool(np.any(q.status == PENDING)))
    e = q.meta.get("eps_requested")
    share = q.box_volumes()[q.count >= 0].sum() / np.prod(q.box_hi - q.box_lo)
    done = f"{q.meta.get('tasks_done')} of {q.meta.get('tasks')} tasks"
    fig.suptitle(f"RPR-2PRR design map over (b, L2, rho1), eps {e}: slices rho1 = const "
                 f"({done}, {100 * share:.1f} % of the volume certified)", fontsize="medium")
    fig.savefig(IMG / "rpr2prr_design_3d_slices.png", dpi=110)


if __name__ == "__main__":
    cmd = sys.argv[1]
    if cmd == "compute2d":
        compute2d(sys.argv[2])
    elif cmd == "compute3d":
        compute3d(sys.argv[2], [float(x) for x in sys.argv[3].split(",")] if len(sys.argv) > 3
                  else EPS3)
    else:
        import intervalws as iw
        draw2d(iw.Paving.load(sys.argv[2]))
        if len(sys.argv) > 3:
            draw3d(iw.Paving.load(sys.argv[3]))
