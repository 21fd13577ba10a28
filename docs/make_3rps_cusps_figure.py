"""Make docs/img/3rps_slice_cusps.png: the 3-RPS (seed 001, g = h = 1) slice rho1 = 3 with
the certified cusps of ``iw.cusps`` on its leg-angle form (``3rps_legs``), over the number
of real DKP solutions (both operation modes) sampled on a grid by the float Newton
multi-start of tests/oracle_3rps.py (an illustration: the background is sampled, not
certified; the cusps are Krawczyk enclosures of width <= 1e-9).

Run from the repository root: ``python docs/make_3rps_cusps_figure.py [N]`` (N x N grid,
default 60; about a minute, plus the kernels' compilation the first time).
"""
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
BOX = {"rho2": (0.25, 5), "rho3": (0.25, 5)}


def counts(n):
    sys.path.insert(0, str(HERE.parent / "tests"))
    from oracle_3rps import _newton_batch
    g = np.linspace(-np.pi, np.pi, 6, endpoint=False) + np.pi / 6
    st = np.array(np.meshgrid(g, g, g)).reshape(3, -1).T
    r2 = np.linspace(*BOX["rho2"], n)
    r3 = np.linspace(*BOX["rho3"], n)
    out = np.zeros((n, n), dtype=int)
    for i, a in enumerate(r2):
        for j, b in enumerate(r3):
            th, res = _newton_batch(st, (3.0, a, b), 1.0, 1.0)
            th = np.mod(th[res < 1e-10] + np.pi, 2 * np.pi) - np.pi
            out[j, i] = len(np.unique(np.round(th, 6), axis=0))
    return r2, r3, out


def main(n):
    import intervalws as iw
    from matplotlib.figure import Figure
    from intervalws.plotting_views import plot_cusps
    sys.path.insert(0, str(HERE.parent / "benchmarks"))
    from bench_cusps import rps3_modes
    res = iw.cusps(iw.load_model("3rps_legs"), slice={"rho1": 3}, box=BOX, starts=5,
                   max_boxes=20_000)
    r2, r3, c = counts(n)
    fig = Figure(figsize=(7.2, 6.4), layout="constrained")
    ax = fig.subplots()
    im = ax.pcolormesh(r2, r3, c, cmap="Greys", shading="nearest", vmin=0, vmax=16)
    fig.colorbar(im, ax=ax, label="real DKP solutions, both modes (float sampling)")
    plot_cusps(res, ax=ax, annotate=True)
    modes = rps3_modes(res)
    ax.set_xlabel("rho2")
    ax.set_ylabel("rho3")
    ax.set_aspect("equal")
    ax.legend(loc="upper right", fontsize="small")
    ax.set_title(f"3-RPS slice rho1 = 3: {len(res)} certified cusps "
                 f"(OM1: {modes.count('OM1')}, OM2: {modes.count('OM2')})", fontsize="medium")
    out = HERE / "img" / "3rps_slice_cusps.png"
    fig.savefig(out, dpi=100)
    print(res, modes, "; wrote", out)


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 60)
