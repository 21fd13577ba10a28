"""Make docs/img/3rps_basic_regions.png: basic regions of the 3-RPS (seed 001) on the
joint-space slice rho1 = 3, one panel per operation mode.

Run from the repository root: ``python docs/make_3rps_figure.py`` (about 30 s).
The same maps are computed and checked in tests/test_3rps_regions.py.
"""
from pathlib import Path

import numpy as np

SLICE = {"rho1": 3}
# per operation mode: region of interest of the slice and eps (measured: OM2's solutions are
# worse conditioned near rho = (3, 3, 3); at eps 0.05 only ~15% of its boxes get a count)
SETTINGS = {"OM1": ({"rho2": (2.6, 3.4), "rho3": (2.6, 3.4)}, 0.05),
            "OM2": ({"rho2": (3.0, 3.2), "rho3": (3.0, 3.2)}, 0.015)}


def compute():
    import intervalws as iw
    full = iw.load_model("3rps")
    pavings, regions = {}, {}
    for om in full.operation_modes:
        box, eps = SETTINGS[om]
        js = iw.map_joint_space(full.operation_mode(om), eps=eps, slice=SLICE, box=box,
                                signs=True)
        pavings[om], regions[om] = js, iw.basic_regions(js)
    return pavings, regions


def draw(pavings, regions):
    """Figure with one panel per mode: boxes coloured by certified DKP count, det A = 0
    enclosures in black, each basic region labelled with its (n+, n-) counts."""
    from matplotlib.figure import Figure
    from intervalws.plotting import plot_paving, plot_singular_curve

    fig = Figure(figsize=(11, 4.8), layout="constrained")
    axes = fig.subplots(1, len(pavings))
    for ax, (om, js) in zip(np.atleast_1d(axes), pavings.items()):
        plot_paving(js, ax=ax)
        plot_singular_curve(js, ax=ax)
        vols = js.box_volumes()
        for r in regions[om]:
            if r.volume < 0.01 * vols.sum():
                continue
            b = r.boxes[np.argmax(vols[r.boxes])]
            c = 0.5 * (js.lower[b] + js.upper[b])
            ax.text(c[0], c[1], f"({r.counts[1]}+, {r.counts[-1]}-)", ha="center",
                    va="center", fontsize="small",
                    bbox=dict(boxstyle="round", fc="white", ec="none", alpha=0.8))
        n = len(regions[om])
        ax.set_title(f"3-RPS {om}, slice rho1 = 3: {n} basic region{'s' if n != 1 else ''}",
                     fontsize="medium")
    return fig


if __name__ == "__main__":
    pavings, regions = compute()
    out = Path(__file__).resolve().parent / "img" / "3rps_basic_regions.png"
    draw(pavings, regions).savefig(out, dpi=110)
    for om, regs in regions.items():
        print(om, [(r.counts, round(r.volume, 4)) for r in regs])
    print("wrote", out)
