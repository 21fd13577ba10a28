"""``intervalws design``: certified map of a quantity (cusp count) over design parameters.

Registered by :mod:`intervalws.cli` with a few lines::

    from .cli_design import add_design_command, run_design
    add_design_command(sub, common)             # in build_parser(); _COMMANDS["design"] = ...

Example::

    intervalws design rpr2prr_design --param b=0.2:2.5 --param L2=0.1:3 --slice rho1=1 \\
        --eps 0.05 --out out/design

writes ``out/design/design_map.png`` (boxes coloured by certified cusp count, undecided band,
legend, labelled axes), ``design_map.npz`` and ``summary.json``.
"""

import json
import os
import re

from .cli_args import add_command, assignment, named, span
from .errors import InputError

__all__ = ["add_design_command", "run_design"]


def add_design_command(sub, common=None):
    """Add the ``design`` subcommand to an argparse subparsers object; returns its parser."""
    d = add_command(sub, common, "design",
                    help="certified map of the cusp count over design parameters",
                    description="Certified design-space map (issue 14): the number of "
                                "cusp points of each design box on a joint slice, or -1 "
                                "(undecided). Tasks run on local processes, or on a dask "
                                "scheduler with --scheduler.")
    d.add_argument("--param", type=span, action="append", required=True,
                   metavar="NAME=LO:HI", help="a design coordinate and its range (repeat)")
    d.add_argument("--slice", type=assignment, action="append", default=[],
                   metavar="NAME=VALUE", help="a fixed joint (repeat)")
    d.add_argument("--quantity", default="cusps", choices=("cusps", "dkp_max", "aspects"),
                   help="cusps (default: cusp points in the free-joint plane) or dkp_max "
                        "(the maximum number of DKP solutions over generic free joints: "
                        "certified where a proven lower bound reaches the Bezout bound) or "
                        "aspects (the number of aspects, det A != 0, where certified)")
    d.add_argument("--eps", type=float, default=0.05, help="minimum design box width")
    d.add_argument("--method", default="regions", choices=("regions", "sheets"),
                   help="regions (default: counts per component free of the "
                        "characteristic set) or sheets (per-box Krawczyk sheets)")
    d.add_argument("--processes", type=int, default=None, help="local worker processes")
    d.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="dask scheduler address, e.g. tcp://host:8786")
    d.add_argument("--grid", default=None, metavar="N[,N...]", help="tasks per coordinate")
    d.add_argument("--time-limit", dest="design_time_limit", type=float, default=None,
                   metavar="S")
    d.add_argument("--out", dest="design_out", default=None, metavar="DIR",
                   help="write design_map.png, design_map.npz and summary.json here")
    d.add_argument("--json", dest="design_json", action="store_true",
                   help="print the summary as JSON")
    return d


def summary(p):
    import numpy as np
    area = float(np.prod(p.box_hi - p.box_lo))
    vol = p.box_volumes()
    counts = {}
    for k in np.unique(p.count[p.count >= 0]):
        counts[str(int(k))] = float(vol[p.count == k].sum())
    return dict(model=p.meta.get("model"), quantity=p.meta.get("quantity"),
                design={v: [float(a), float(b)] for v, a, b in zip(p.variables, p.box_lo,
                                                                    p.box_hi)},
                slice=p.meta.get("slice"), eps=p.meta.get("eps_requested"),
                boxes=int(len(p)), tasks=p.meta.get("tasks"), grid=p.meta.get("grid"),
                executor=p.meta.get("executor"), method=p.meta.get("method"),
                complete=bool(p.complete),
                area=area, certified_share=float(vol[p.count >= 0].sum() / area),
                area_by_count=counts, undecided_area=float(vol[p.count < 0].sum()),
                elapsed_s=p.meta.get("elapsed_s"),
                **_dkp_summary(p, vol),
                task_seconds_total=float(sum(p.meta.get("task_seconds", []))))


def _dkp_summary(p, vol):
    """dkp_max maps: the Bezout bound and the area per proven lower bound of the maximum."""
    import numpy as np
    if "dkp_max_lower" not in p.meta:
        return {}
    low = np.asarray(p.meta["dkp_max_lower"])
    return dict(bezout_bound=p.meta.get("bezout_bound"),
                area_by_lower_bound={str(int(k)): float(vol[low == k].sum())
                                     for k in np.unique(low[low >= 0])})


LABELS = dict(cusps=("cusps", "certified number of cusps"),
              dkp_max=("DKP solutions (max)", "certified max. number of DKP solutions\n"
                       "over generic free joints"),
              aspects=("aspects", "certified number of aspects (det A != 0)"))


def draw(p, path, title=None):
    """The design map coloured by certified count (plotting.plot_paving), to ``path``."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from .plotting import plot_paving
    fig, ax = plt.subplots(figsize=(7.5, 5.5))
    arts = plot_paving(p, ax=ax, color_by="count", equal=False)
    leg = arts[-1] if arts and hasattr(arts[-1], "get_texts") else None
    q = p.meta.get("quantity", "cusps")
    word, heading = LABELS.get(q, (q, f"certified number of {q}"))
    if leg is not None:
        for t in leg.get_texts():
            t.set_text(re.sub(r" solutions?\b", f" {word}", t.get_text()))
        leg.set_title(heading)
    sl = ", ".join(f"{k} = {v}" for k, v in (p.meta.get("slice") or {}).items())
    low = p.meta.get("dkp_max_lower")
    note = ""
    if low is not None and len(low) == len(p) and any(c < 0 for c in p.count):
        und = [v for v, c in zip(low, p.count) if c < 0 and v >= 0]
        note = (f"\nundecided boxes: proven at least {min(und)}" +
                (f" to {max(und)}" if max(und) > min(und) else "") +
                f" (Bezout bound {p.meta.get('bezout_bound')})") if und else ""
    ax.set_title(title or f"{p.meta.get('model')}: {word} per design box"
                 + (f" ({sl})" if sl else "") + note, fontsize="medium")
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def run_design(args, out):
    """Run ``intervalws design``; returns the exit code."""
    from .design import design_map
    design = named(args.param, "--param")
    sl = named(args.slice, "--slice")
    grid = None
    if args.grid:
        try:
            grid = [int(g) for g in args.grid.split(",")]
        except ValueError:
            raise InputError(f"--grid expects integers such as 4 or 3,4, got {args.grid!r}") \
                from None
        grid = grid[0] if len(grid) == 1 else grid
    p = design_map(args.model, design, slice=sl, quantity=args.quantity, eps=args.eps,
                   client=args.scheduler, processes=args.processes,
                   time_limit=args.design_time_limit, grid=grid, method=args.method,
                   progress=bool(args.design_out) and not args.design_json)
    s = summary(p)
    if args.design_out:
        os.makedirs(args.design_out, exist_ok=True)
        draw(p, os.path.join(args.design_out, "design_map.png"))
        p.save(os.path.join(args.design_out, "design_map.npz"))
        with open(os.path.join(args.design_out, "summary.json"), "w") as f:
            json.dump(s, f, indent=2)
    if args.design_json:
        print(json.dumps(s, indent=2), file=out)
    else:
        cnt = ", ".join(f"{k}: {v:.4g}" for k, v in s["area_by_count"].items()) or "none"
        print(f"{s['model']}: {s['boxes']} design boxes in {s['tasks']} tasks "
              f"({s['executor']}), certified {100 * s['certified_share']:.1f} % of the "
              f"design area; area by {s['quantity']} count: {cnt}"
              + ("" if s["complete"] else " (incomplete: time limit)"), file=out)
    return 0
