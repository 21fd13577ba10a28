"""Make docs/img/3rpr_cusp_curves.png: the certified enclosure of the cusp curves of the
3-RPR (default cuspidal design) in its 3-D joint space, refined until its pieces separate
(``iw.cusps(model, eps=1/16, separate=3)``: eps 1/16, 1/32, 1/64, 1/128), one colour per
piece, with the certified cusps of the slices rho1 = 10, 14.98, 20 (white stars).

Run from the repository root: ``python docs/make_cusp_curves_figure.py`` (about 2-3 minutes
on the shared machine). tests/test_cusps.py checks the pieces and the slice cusps.
"""
from pathlib import Path

SLICES = (10.0, 14.98, 20.0)


def compute():
    import intervalws as iw
    model = iw.load_model("3rpr")
    curves = iw.cusps(model, eps=1 / 16, separate=3)
    slices = [iw.cusps(model, slice={"rho1": c}) for c in SLICES]
    return curves, slices


def draw(curves, slices):
    from matplotlib.figure import Figure
    from intervalws.plotting_views import plot_cusp_curves, plot_cusps
    fig = Figure(figsize=(8.0, 7.0), layout="constrained")
    ax = fig.add_subplot(projection="3d")
    plot_cusp_curves(curves, ax=ax, joints=("rho1", "rho2", "rho3"), alpha=0.35)
    for k, res in enumerate(slices):
        plot_cusps(res, ax=ax, coords=("rho1", "rho2", "rho3"), label=k == 0, s=90)
    ax.set_box_aspect((1, 1, 1), zoom=0.85)
    lv = ", ".join(f"1/{round(1 / e)}: {p}" for e, _, p in curves.levels)
    ax.set_title(f"3-RPR cusp curves: {len(curves)} boxes, {curves.pieces} pieces "
                 f"(pieces by eps {lv})", fontsize="medium")
    return fig


if __name__ == "__main__":
    curves, slices = compute()
    out = Path(__file__).resolve().parent / "img" / "3rpr_cusp_curves.png"
    draw(curves, slices).savefig(out, dpi=100)
    print(curves, curves.levels, "; wrote", out)
