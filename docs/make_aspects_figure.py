"""Make the README figure of the RPR-2PRR aspects map (issue 14, quantity "aspects"):
docs/img/rpr2prr_design_aspects.png, b in [0.2, 2.5] x L2 in [0.1, 3] at rho1 = 1, eps 0.05,
coloured by the certified number of aspects, the undecided band, and the curves where M_d
(the configuration surface) is singular drawn over it: L2 = 1 + rho1 = 2, L2 = b + 1,
L2 = |1 - b|.

Run from the repository root::

    python docs/make_aspects_figure.py compute out/aspects2d.npz    # the map (minutes)
    python docs/make_aspects_figure.py draw out/aspects2d.npz

The counts are checked in tests/test_design_aspects.py against an independent voxel oracle.
"""
import sys
from pathlib import Path

import numpy as np

IMG = Path(__file__).resolve().parent / "img"
MODEL = "rpr2prr_design"
BOX = {"b": (0.2, 2.5), "L2": (0.1, 3.0)}


def compute(out):
    import intervalws as iw
    p = iw.design_map(MODEL, BOX, slice={"rho1": 1}, quantity="aspects", eps=0.05,
                      processes=2, progress=True)
    p.save(out)
    return p


def draw(path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import intervalws as iw
    from intervalws.plotting import plot_paving
    p = iw.Paving.load(path)
    fig, ax = plt.subplots(figsize=(8.0, 6.0))
    plot_paving(p, ax=ax, color_by="count", equal=False)
    leg = ax.get_legend()
    if leg is not None:
        for t in leg.get_texts():
            t.set_text(t.get_text().replace("solutions", "aspects").replace("solution",
                                                                          "aspects"))
        leg.set_title("certified number of aspects")
    b = np.linspace(0.2, 2.5, 400)
    for y, lab in ((np.full_like(b, 2.0), "L2 = 1 + rho1 = 2"), (b + 1, "L2 = b + 1"),
                   (np.abs(1 - b), "L2 = |1 - b|")):
        ax.plot(b, y, "k--", lw=0.8)
        k = 40 if lab != "L2 = |1 - b|" else 360
        ax.annotate(lab, (b[k], y[k]), fontsize="x-small", xytext=(3, 3),
                    textcoords="offset points")
    ax.set_xlim(0.2, 2.5)
    ax.set_ylim(0.1, 3.0)
    w = np.prod(p.upper - p.lower, axis=1)
    share = 100 * w[p.count >= 0].sum() / w.sum()
    ax.set_title(f"rpr2prr_design: aspects (det A != 0) at rho1 = 1, eps 0.05, "
                 f"{share:.1f} % certified", fontsize="medium")
    fig.tight_layout()
    out = IMG / "rpr2prr_design_aspects.png"
    fig.savefig(out, dpi=120)
    plt.close(fig)
    print(out)


if __name__ == "__main__":
    cmd = sys.argv[1] if len(sys.argv) > 1 else ""
    if cmd == "compute":
        compute(sys.argv[2])
    elif cmd == "draw":
        draw(sys.argv[2])
    else:
        raise SystemExit(__doc__)
