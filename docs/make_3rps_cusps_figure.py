"""Make docs/img/3rps_slice_cusps.png: the 3-RPS (seed 001, g = h = 1) slice rho1 = 3, one
panel per operation mode, with

* the certified cusps of ``iw.cusps`` on the leg-angle form (``3rps_legs``; each a Krawczyk
  enclosure of width <= 1e-9, drawn in the panel of its mode: all OM1 on this slice);
* the 4 cusps of OM2 at (rho2, rho3) = (3 sqrt 2, 3) and (3, 3 sqrt 2) (pz = +-3, two
  per marker), on the transition curve T, certified by ``iw.certify_cusps`` on the OM2
  quaternion model (Whitney system of that mode alone, Krawczyk in mpmath.iv) from 1,500
  random starts (seed 0): the leg-angle model cannot certify them (T is a continuum of
  roots of its cusp systems);
* the joint image of T (q1 = q4 = 0: configurations of both modes, a half-turn about a
  horizontal axis), in closed form: a fold of OM2, regular for OM1, and the continuum of
  roots of the leg-angle cusp system that keeps ``complete`` False;
* as background, the number of real DKP solutions of that mode sampled on a grid by the
  float Newton multi-start of tests/oracle_3rps.py (an illustration, not certified).

Run from the repository root: ``python docs/make_3rps_cusps_figure.py [N]`` (N x N grid,
default 60; about two minutes, plus the kernels' compilation the first time).
"""
import math
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
BOX = {"rho2": (0.25, 5), "rho3": (0.25, 5)}
_T = (0.0, 2 * math.pi / 3, -2 * math.pi / 3)


def _modes(th, rho):
    """'OM1' / 'OM2' of leg-angle configurations th (N, 3) at rho (3,), from the rotation
    (4 q1^2 = 1 + tr R, 4 q4^2 = 1 - R11 - R22 + R33)."""
    r = np.array([[math.cos(t), math.sin(t), 0.0] for t in _T])
    B = np.stack([(1 + rho[i] * np.cos(th[:, i]))[:, None] * r[i]
                  + (rho[i] * np.sin(th[:, i]))[:, None] * np.array([0, 0, 1.0])
                  for i in range(3)], axis=1)                              # (N, 3, 3)
    P = B.mean(axis=1)
    u = B[:, 0] - P
    v = (B[:, 1] - P + u / 2) / (math.sqrt(3) / 2)
    w = np.cross(u, v)
    q1sq = (1 + u[:, 0] + v[:, 1] + w[:, 2]) / 4
    q4sq = (1 - u[:, 0] - v[:, 1] + w[:, 2]) / 4
    return np.where(q1sq < q4sq, "OM1", "OM2")


def counts(n):
    """Sampled DKP counts per mode on an n x n grid: (r2, r3, {mode: (n, n) ints})."""
    sys.path.insert(0, str(HERE.parent / "tests"))
    from oracle_3rps import _newton_batch
    g = np.linspace(-np.pi, np.pi, 6, endpoint=False) + np.pi / 6
    st = np.array(np.meshgrid(g, g, g)).reshape(3, -1).T
    r2 = np.linspace(*BOX["rho2"], n)
    r3 = np.linspace(*BOX["rho3"], n)
    out = {m: np.zeros((n, n), dtype=int) for m in ("OM1", "OM2")}
    for i, a in enumerate(r2):
        for j, b in enumerate(r3):
            th, res = _newton_batch(st, (3.0, a, b), 1.0, 1.0)
            th = np.mod(th[res < 1e-10] + np.pi, 2 * np.pi) - np.pi
            th = np.unique(np.round(th, 6), axis=0)
            if len(th):
                modes = _modes(th, (3.0, a, b))
                for m in out:
                    out[m][j, i] = int((modes == m).sum())
    return r2, r3, out


def transition_curve(k=2000):
    """(rho2, rho3) of the transition curve T on rho1 = 3, both signs of pz: q = (0, cos f,
    sin f, 0), R = 2 a a^T - I (a = (cos f, sin f, 0)); the constraints give py = -sin 2f,
    sqrt(3) px = 2 cos(2f + pi/6) + sin 2f, leg 1 gives pz = +-sqrt(9 - ...)."""
    f = np.linspace(0, np.pi, k)
    c2, s2 = np.cos(2 * f), np.sin(2 * f)
    R = np.array([[c2, s2, 0 * f], [s2, -c2, 0 * f], [0 * f, 0 * f, -1 + 0 * f]])
    py = -s2
    px = (2 * np.cos(2 * f + np.pi / 6) + s2) / math.sqrt(3)
    curves = []
    for sign in (1, -1):
        rest = 9 - (px + c2 - 1) ** 2 - (py + s2) ** 2
        ok = rest >= 0
        pz = sign * np.sqrt(np.where(ok, rest, np.nan))
        P = np.array([px, py, pz])
        rho = []
        for t in _T[1:]:
            b = np.array([math.cos(t), math.sin(t), 0.0])
            B = P + np.einsum("ijk,j->ik", R, b)
            rho.append(np.linalg.norm(B - b[:, None], axis=0))
        curves.append((rho[0], rho[1]))
    return curves


def main(n):
    import intervalws as iw
    from matplotlib.figure import Figure
    from intervalws.plotting_views import plot_cusps
    sys.path.insert(0, str(HERE.parent / "benchmarks"))
    from bench_cusps import rps3_modes
    res = iw.cusps(iw.load_model("3rps_legs"), slice={"rho1": 3}, box=BOX, starts=5,
                   max_boxes=20_000)
    modes = np.array(rps3_modes(res))
    om2 = iw.certify_cusps(iw.load_model("3rps"), mode="OM2", slice={"rho1": 3}, box=BOX,
                           starts=1500, seed=0)
    r2, r3, c = counts(n)
    fig = Figure(figsize=(12.4, 6.0), layout="constrained")
    axes = fig.subplots(1, 2, sharey=True)
    for ax, mode in zip(axes, ("OM1", "OM2")):
        im = ax.pcolormesh(r2, r3, c[mode], cmap="Greys", shading="nearest", vmin=0, vmax=10)
        for k, (a, b) in enumerate(transition_curve()):
            ax.plot(a, b, color="tab:red", lw=1.2,
                    label="transition curve T (q1 = q4 = 0)" if k == 0 else None)
        sel = modes == mode
        if sel.any():
            sub = type("Sub", (), dict(variables=res.variables, slice=res.slice,
                                       mid=res.mid[sel]))()
            plot_cusps(sub, ax=ax, annotate=False)
        if mode == "OM2":
            x, y = om2.values("rho2"), om2.values("rho3")
            ax.scatter(x, y, marker="D", s=70, facecolors="white", edgecolors="tab:red",
                       linewidths=1.5, zorder=6,
                       label="cusp on T, pz = +-3: certified by iw.certify_cusps (OM2 "
                             "Whitney system)")
        ax.set_xlim(*BOX["rho2"])
        ax.set_ylim(*BOX["rho3"])
        ax.set_aspect("equal")
        ax.set_xlabel("rho2")
        ncert = int(sel.sum())
        ax.set_title(f"{mode}: {ncert} certified cusps (iw.cusps, leg angles)"
                     + (" + 4 on T (iw.certify_cusps)" if mode == "OM2" else ""),
                     fontsize="medium")
        ax.legend(loc="upper left", fontsize="small")
    axes[0].set_ylabel("rho3")
    fig.colorbar(im, ax=axes, label="real DKP solutions of the mode (float sampling)")
    fig.suptitle("3-RPS slice rho1 = 3: cusps per operation mode", fontsize="medium")
    out = HERE / "img" / "3rps_slice_cusps.png"
    fig.savefig(out, dpi=100, bbox_inches="tight", pad_inches=0.1)   # keeps the axis labels
    print(res, list(modes), om2, "; wrote", out)


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 60)
