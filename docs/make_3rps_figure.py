"""Make docs/img/3rps_basic_regions.png: basic regions of the 3-RPS (seed 001) on the
joint-space slice rho1 = 3, one panel per operation mode.

Run from the repository root: ``python docs/make_3rps_figure.py`` (the whole slice
[0, 5]^2 of each mode by the default regions engine at eps 5/64, ``WHOLE_EPS``: about 1 and
6 minutes on the shared 2-core machine; ``--window``: the small sheet-engine maps around
rho = (3, 3, 3) of ``SETTINGS``, about 30 s). Each region of constant certified
(n+, n-) is labelled; the whole-slice maps are those of tests/test_regions_oracle.py's slow
3-RPS test, the window maps those of tests/test_3rps_regions.py.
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


WHOLE_EPS = 5.0 / 64


def compute_whole(eps=WHOLE_EPS):
    """Whole-slice maps of each mode (regions engine: counts and (n+, n-) per box; the
    maps of ``benchmarks/bench_maps.py``'s 3rps rows)."""
    import intervalws as iw
    full = iw.load_model("3rps")
    return {om: iw.map_joint_space(full.operation_mode(om), eps=eps, slice=SLICE)
            for om in full.operation_modes}


def draw_whole(pavings):
    """One panel per mode: det A sign classes, each region labelled with its (n+, n-)."""
    from matplotlib.figure import Figure
    from intervalws.plotting import plot_det_sign

    fig = Figure(figsize=(11, 5.6), layout="constrained")
    axes = fig.subplots(1, len(pavings))
    labels = {}
    for ax, (om, js) in zip(np.atleast_1d(axes), pavings.items()):
        for a in plot_det_sign(js, ax=ax, annotate=True, legend=False):
            if a.get_label() and not a.get_label().startswith("_") and \
                    type(a).__name__ == "PolyCollection":
                labels.setdefault(a.get_label(), a)
        unc = js.uncounted_volume() / float(np.prod(js.box_hi - js.box_lo))
        ax.set_title(f"3-RPS {om}, slice rho1 = 3, eps 5/64: {unc:.1%} uncounted",
                     fontsize="medium")
    fig.legend(list(labels.values()), list(labels), loc="outside lower center",
               ncol=len(labels), title="det A sign of the certified solutions")
    return fig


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
    import sys
    out = Path(__file__).resolve().parent / "img" / "3rps_basic_regions.png"
    if "--window" in sys.argv[1:]:
        pavings, regions = compute()
        draw(pavings, regions).savefig(out, dpi=110)
        for om, regs in regions.items():
            print(om, [(r.counts, round(r.volume, 4)) for r in regs])
    else:
        import intervalws as iw
        pavings = compute_whole()
        draw_whole(pavings).savefig(out, dpi=110)
        for om, js in pavings.items():
            regs = iw.basic_regions(js)
            print(om, len(js), "boxes", js.counts(), [(r.counts, round(r.volume, 3))
                                                      for r in regs[:8]])
    print("wrote", out)
