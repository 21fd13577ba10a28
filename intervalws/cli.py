"""The ``intervalws`` command line.

::

    intervalws --version
    intervalws models [--json]                          built-in models, one per line
    intervalws show MODEL                               equations, det A, det B, bounds, limits
    intervalws map MODEL [--eps E] [--space pose|joint] [--slice NAME=VALUE ...]
                         [--box NAME=LO:HI ...] [--signs] [--max-boxes N]
                         [--time-limit S] [--out DIR] [--save FILE.npz]
                         [--export FILE.vtu|.obj|.ply|.csv ...]
                         [--json] [--progress | --no-progress]
    intervalws path MODEL (--pose x=EXPR ... | --joints rho1=EXPR ...) --t T0 T1
                         [--mode +++] [--start K | --start NAME=VALUE,...] [--json]
    intervalws solve MODEL (--joints rho1=V ... | --pose x=V ...) [--json]

MODEL is a built-in name (``intervalws models``) or a path to a ``.toml`` file; ``NAME[MODE]``
picks an operation mode, e.g. ``3rps[OM1]``. Exit codes:
0 success, 2 bad input (unknown model, invalid model file, bad argument: a
:class:`~intervalws.errors.ModelError` or :class:`~intervalws.errors.InputError`, one line on
stderr), 1 any other exception, an internal error (one line; ``--debug`` prints the
traceback), 3 ``--time-limit`` spent while compiling kernels, before any box was processed
(the compiled kernels stay cached: run again).

Examples
--------
>>> main(["models"])                                     # doctest: +SKIP
orthoglide   3 pose / 3 joints  Orthoglide: 3-PRR Delta-like translational robot, ...
0
"""

import argparse
import json
import os
import sys
import traceback

from .cli_args import (add_command, add_path_arguments, assignment, named, number_range,
                       positive_float, positive_int, signs)
from .errors import InputError, ModelError

__all__ = ["main", "build_parser"]

PROG = "intervalws"


def _version():
    from . import __version__
    return __version__


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        raise InputError(f"{message} (see '{self.prog} --help')")

    def exit(self, status=0, message=None):
        if message:
            (sys.stderr if status else sys.stdout).write(message)
        raise SystemExit(status)


# --------------------------------------------------------------------------------------------
# parsing
# --------------------------------------------------------------------------------------------

def build_parser():
    """The argparse parser of the ``intervalws`` command (for docs and tests)."""
    common = _Parser(add_help=False)
    common.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                        help="print the traceback of internal errors")

    p = _Parser(prog=PROG, description="Certified workspace and joint-space maps of parallel "
                                       "robots (interval analysis).",
                epilog="MODEL is a built-in name (see 'intervalws models') or a path to a "
                       ".toml model file.")
    p.add_argument("--debug", action="store_true", default=False,
                   help="print the traceback of internal errors")
    p.add_argument("--version", action="version", version=f"{PROG} {_version()}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    ms = sub.add_parser("models", parents=[common], help="list the built-in models",
                        description="List the built-in models: name, dimension, description.")
    ms.add_argument("--json", action="store_true", help="print JSON")

    s = add_command(sub, common, "show", help="show a model",
                    description="Show a model: equations, det A, det B, bounds, limits.")
    s.add_argument("--json", action="store_true", help="print JSON")

    m = add_command(sub, common, "map", help="map the workspace or the joint space",
                    description="Certified map of the pose box (--space pose: number of "
                                "IKP solutions per box) or of the joint box (--space "
                                "joint: number of DKP solutions per box).")
    m.add_argument("--eps", type=positive_float, default=None,
                   help="minimum box width (default: 0.1 for pose maps; for joint maps "
                        "1/320 of the widest joint range on 2-D sections, where the "
                        "regions of each number of solutions are thin, 1/50 otherwise)")
    m.add_argument("--space", choices=("pose", "joint"), default="pose",
                   help="pave the pose box (workspace) or the joint box (default: pose)")
    m.add_argument("--slice", type=assignment, nargs="+", action="extend", default=[],
                   metavar="NAME=VALUE", help="fix coordinates (a section), e.g. rho1=14.98")
    m.add_argument("--box", type=number_range, nargs="+", action="extend", default=[],
                   metavar="NAME=LO:HI",
                   help="pave only this part of the box, e.g. rho2=12:20 (the resolution "
                        "is still relative to the model's full ranges)")
    m.add_argument("--signs", action="store_true",
                   help="also split until the signs of det A and det B are decided")
    m.add_argument("--cusps", action="store_true",
                   help="with --space joint on a slice leaving 2 free joints: also compute "
                        "the certified cusp points (iw.cusps) in the same box; the report "
                        "lists them and draws them on its figures")
    m.add_argument("--max-boxes", type=positive_int, default=None, metavar="N",
                   help="stop after processing N boxes (the rest is reported pending)")
    m.add_argument("--time-limit", type=positive_float, default=None, metavar="S",
                   help="stop after S seconds (the rest is reported pending)")
    m.add_argument("--out", metavar="DIR", help="write the HTML report and summary.json here")
    m.add_argument("--save", metavar="FILE.npz", help="save the paving (Paving.load reads it)")
    m.add_argument("--resume", metavar="FILE.npz",
                   help="continue the incomplete map saved in FILE (by --save after "
                        "--max-boxes or --time-limit), with its saved settings; the result "
                        "is saved back to FILE unless --save names another file")
    m.add_argument("--export", metavar="FILE", action="append", default=[],
                   help="export the boxes: .vtu (ParaView, pyvista; status and count as cell "
                        "data), .obj / .ply (surface of the inside region), .csv (one row per "
                        "box); may be repeated")
    m.add_argument("--json", action="store_true", help="print the summary as JSON")
    m.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                   help="show a progress bar (default: when stderr is a terminal)")

    t = add_command(sub, common, "path", help="check a trajectory for singularities",
                    description="Certified check of a pose or joint trajectory: "
                                "singularity-free, singular, or undecided.")
    add_path_arguments(t)
    t.add_argument("--mode", metavar="SIGNS", default=None,
                   help="working mode: one sign per leg, e.g. +++ or +1,-1,+1")
    t.add_argument("--start", type=_start_arg, default=None, metavar="K|NAME=VALUE,...",
                   help="start configuration: the index K of a solution at the start of the "
                        "path (as numbered by 'intervalws solve'), or values such as "
                        "x=1.2,y=0.5,alpha=0.3")
    t.add_argument("--json", action="store_true", help="print the verdict as JSON")

    v = add_command(sub, common, "solve", help="certified DKP or IKP solutions at a point",
                    description="Every direct (--joints) or inverse (--pose) kinematic "
                                "solution at one point, each a certified enclosure with "
                                "its det A / det B signs and working mode.")
    g = v.add_mutually_exclusive_group(required=True)
    g.add_argument("--joints", type=assignment, nargs="+", metavar="NAME=VALUE",
                   help="joint values: the direct kinematics, e.g. rho1=14.98 rho2=16 rho3=17")
    g.add_argument("--pose", type=assignment, nargs="+", metavar="NAME=VALUE",
                   help="pose values: the inverse kinematics, e.g. x=0 y=0 z=0")
    v.add_argument("--json", action="store_true", help="print JSON")
    from .cli_accuracy import add_accuracy_command
    add_accuracy_command(sub, common)
    from .cli_design import add_design_command
    add_design_command(sub, common)
    return p


def _start_arg(text):
    """``--start 2`` -> 2; ``--start x=1,y=2`` -> {"x": "1", "y": "2"}."""
    t = text.strip()
    if t.isdigit():
        return int(t)
    out = {}
    for part in t.split(","):
        name, value = assignment(part)
        out[name] = value
    return out


# --------------------------------------------------------------------------------------------
# commands
# --------------------------------------------------------------------------------------------

def _load(name):
    """A built-in name or a model file; ``NAME[MODE]`` picks an operation mode
    (``3rps[OM1]`` is ``load_model("3rps").operation_mode("OM1")``)."""
    from .model import load_model
    base, sep, mode = name.partition("[")
    if sep and mode.endswith("]") and mode[:-1]:
        return load_model(base).operation_mode(mode[:-1])
    return load_model(name)


def cmd_models(args, out):
    from .model import list_models
    names = list_models()
    width = max((len(n) for n in names), default=0)
    rows = []
    for n in names:
        try:
            m = _load(n)
        except ModelError as err:           # a broken built-in should not hide the others
            rows.append(dict(name=n, error=str(err)))
            if not args.json:
                print(f"{n:<{width}}  (cannot load: {err})", file=out)
            continue
        rows.append(dict(name=n, pose=list(m.pose), joints=list(m.joints),
                         passive=list(m.passive), description=m.description,
                         source=m.source, operation_modes=list(m.operation_modes)))
        if not args.json:
            dim = f"{len(m.pose)} pose / {len(m.joints)} joints"
            print(f"{n:<{width}}  {dim:<18}  {m.description}", file=out)
    if args.json:
        print(json.dumps(rows, indent=2, default=str), file=out)
    return 0


def cmd_show(args, out):
    from .report import model_info
    m = _load(args.model)
    info = model_info(m)
    if args.json:
        info["periodic"] = sorted(m.periodic)
        info["operation_modes"] = list(m.operation_modes)
        print(json.dumps(info, indent=2), file=out)
        return 0
    print(f"{m.name}: {m.description}", file=out)
    if m.source:
        print(f"source: {m.source}", file=out)
    print(f"pose X: {', '.join(info['pose'])}    joints q: {', '.join(info['joints'])}"
          + (f"    passive p: {', '.join(info['passive'])}" if info["passive"] else ""),
          file=out)
    if m.periodic:
        print(f"periodic (2 pi): {', '.join(sorted(m.periodic))}", file=out)
    if info["parameters"]:
        print("parameters: " + ", ".join(f"{k} = {v}" for k, v in info["parameters"].items()),
              file=out)
    print("equations F(X, q, p) = 0:", file=out)
    for e in info["equations"]:
        print(f"  {e}", file=out)
    if info["constraints"]:
        print("pose constraints:", file=out)
        for e in info["constraints"]:
            print(f"  {e}", file=out)
    print(f"det A (parallel singularities) = {info['det_A']}", file=out)
    print(f"det B (serial singularities)   = {info['det_B']}", file=out)
    units = info.get("units") or {}
    print("bounds (pose box):", file=out)
    for k, (a, b) in info["bounds"].items():
        print(f"  {k} in [{a}, {b}]" + (f" {units[k]}" if k in units else ""), file=out)
    print("joint limits:", file=out)
    for k, (a, b) in info["joint_limits"].items():
        print(f"  {k} in [{a}, {b}]" + (f" {units[k]}" if k in units else ""), file=out)
    geo = info.get("geometry") or {}
    if geo:
        print(f"geometry (frame {', '.join(geo['frame'])}):", file=out)
        for kind in ("base", "platform"):
            for k, v in geo[kind].items():
                print(f"  {kind} {k} = ({', '.join(v)})", file=out)
        for k, d in geo["guides"].items():
            print(f"  guide {k}: ({', '.join(d['point'])}) + {d['joint'] or 't'} * "
                  f"({', '.join(d['direction'])})", file=out)
    if m.operation_modes:
        print(f"operation modes: {', '.join(m.operation_modes)}", file=out)
    return 0


def _default_eps(model, space, slice_names=()):
    """0.1 for pose maps. Joint maps: 1/320 of the widest joint range on a 2-D section
    (the 3-RPR slice rho1 = 14.98 then shows its 0, 2, 4 and 6 regions: the 6 region is
    about 3 wide and the bands where counts cannot be certified at width w are about 20 w
    wide), 1/50 in 3-D and more."""
    if space == "pose":
        return 0.1
    widths = [float(b - a) for a, b in model.joint_limits.values()]
    free = len(model.joint_limits) - len(set(slice_names) & set(model.joint_limits))
    return max(widths) / (320.0 if free <= 2 else 50.0)


def _summary_table(paving, s):
    """Human summary: one line of settings, then volume per class and per status."""
    eps = s["eps"]
    if isinstance(eps, list) and len(set(eps)) == 1:
        eps = eps[0]
    from .report import slice_text
    sl = slice_text(s["slice"])
    t = s["timings"]["elapsed_s"]
    lines = [f"{s['model']}: {s['kind']} over ({', '.join(s['variables'])})"
             + (f", slice {sl}" if sl else "") + f", eps {eps}: {s['run_status']}, "
             f"{s['boxes']} boxes" + (f", {t:.3g} s" if t is not None else "")]
    total = s["volumes"]["paved_box"] or 1.0
    width = max([len(r["label"]) for r in s["classes"]] + [10])
    lines.append(f"  {'class':<{width}}  {'volume':>12}  {'share':>7}  {'boxes':>8}")
    for r in s["classes"]:
        lines.append(f"  {r['label']:<{width}}  {r['volume']:>12.6g}  "
                     f"{100 * r['volume'] / total:>6.2f}%  {r['boxes']:>8}")
    lines.append(f"  {'-' * (width + 33)}")
    for name in ("inside", "outside", "undecided", "pending"):
        v = s["volumes"][name]
        lines.append(f"  {name:<{width}}  {v:>12.6g}  {100 * v / total:>6.2f}%  "
                     f"{s['boxes_by_status'][name]:>8}")
    if not s["complete"]:
        lines.append(f"  run stopped early ({s['run_status']}): pending boxes were not "
                     f"processed")
    return "\n".join(lines)


def _npz_path(path):
    """The file ``Paving.save`` really writes (numpy appends ``.npz`` when it is missing)."""
    return path if str(path).endswith(".npz") else f"{path}.npz"


def _check_writable_dir(path, option):
    """Fail before the run, not after it: ``path`` must be a directory we can create/write."""
    from pathlib import Path
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise InputError(f"{option} {path}: exists and is not a directory")
    q = p
    while not q.exists():                   # the nearest existing ancestor must be writable
        q = q.parent
    if not q.is_dir() or not os.access(q, os.W_OK | os.X_OK):
        raise InputError(f"{option} {path}: cannot write there ({q} is not a writable "
                         "directory)")


def _check_writable_file(path, option):
    from pathlib import Path
    p = Path(path)
    if p.is_dir():
        raise InputError(f"{option} {path}: is a directory, expected a file name")
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise InputError(f"{option} {path}: directory {parent} does not exist")
    if not os.access(parent, os.W_OK | os.X_OK) or (p.exists() and not os.access(p, os.W_OK)):
        raise InputError(f"{option} {path}: cannot write there")


def _resumable(args, model):
    """The incomplete paving of ``--resume FILE`` (checked before the run)."""
    import zipfile
    from .paving import Paving
    path = args.resume
    given = [o for o, v in (("--eps", args.eps), ("--slice", args.slice), ("--box", args.box),
                            ("--signs", args.signs)) if v]
    if given:
        raise InputError(f"--resume {path}: the map keeps the settings of the saved run; "
                         f"drop {', '.join(given)}")
    try:
        p = Paving.load(path)
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as e:
        raise InputError(f"--resume {path}: not a saved paving ({e})") from None
    if p.complete:
        raise InputError(f"--resume {path}: the paving in it is complete: nothing to resume")
    if p.run_state is None:
        raise InputError(f"--resume {path}: the paving in it holds no run state (saved by an "
                         f"older version): run the map again")
    if p.meta.get("model") != model.name:
        raise InputError(f"--resume {path}: a map of {p.meta.get('model')!r}, not of "
                         f"{model.name!r}")
    if not args.save:
        _check_writable_file(path, "--resume")
    return p


def _cusps_of(model, paving, args):
    """The certified cusps in the paved box of a joint-space slice (``--cusps``)."""
    from .cusps import CuspResult, cusps
    sl = {k: v for k, v in paving.meta.get("slice", {}).items()} or named(args.slice, "--slice")
    box = {v: (float(a), float(b)) for v, a, b in zip(paving.variables, paving.box_lo,
                                                      paving.box_hi)}
    res = cusps(model, slice=sl, box=box) if len(paving.variables) == 2 else None
    if not isinstance(res, CuspResult):
        raise InputError(f"--cusps needs a slice leaving 2 free joints; this map has "
                         f"{len(paving.variables)} ({', '.join(paving.variables)})")
    return res


def cmd_map(args, out):
    from .maps import map_joint_space, map_workspace
    from .report import report, summary
    model = _load(args.model)
    slice_ = named(args.slice, "--slice")
    # outputs are checked before the (possibly long) run
    if args.out:
        _check_writable_dir(args.out, "--out")
        os.makedirs(args.out, exist_ok=True)     # so --export/--save may point inside it
    prev = _resumable(args, model) if args.resume else None
    save_path = _npz_path(args.save) if args.save else (args.resume if prev else None)
    if save_path:
        _check_writable_file(save_path, "--save")
    from .export import EXPORT_FORMATS
    for path in args.export:
        if os.path.splitext(path)[1].lower() not in EXPORT_FORMATS:
            raise InputError(f"--export {path}: unknown extension; expected one of "
                             f"{', '.join(EXPORT_FORMATS)}")
        _check_writable_file(path, "--export")
    if args.cusps and args.space != "joint":
        raise InputError("--cusps needs --space joint (cusps are points of the joint space)")
    if args.cusps and not args.resume:
        free = [j for j in model.joint_names if j not in slice_]
        if len(free) != 2:
            raise InputError(f"--cusps needs a slice leaving 2 free joints; {model.name} has "
                             f"{len(free)} free ({', '.join(free)}): fix the others with "
                             f"--slice")
    eps = args.eps if args.eps is not None else _default_eps(model, args.space, slice_)
    progress = args.progress if args.progress is not None else sys.stderr.isatty()
    fn = map_workspace if args.space == "pose" else map_joint_space
    if prev is not None:
        from .maps import resume
        paving = resume(prev, max_boxes=args.max_boxes, time_limit=args.time_limit,
                        progress=progress, model=model)
    else:
        paving = fn(model, eps, signs=args.signs, slice=slice_ or None,
                    box=named(args.box, "--box") or None,
                    max_boxes=args.max_boxes, time_limit=args.time_limit, progress=progress)
    if save_path:
        paving.save(save_path)
    from .export import export
    exported = [(path, export(paving, path)) for path in args.export]
    found = _cusps_of(model, paving, args) if args.cusps else None
    if args.out:
        index = report(paving, args.out, model=model, cusps=found)
        with open(index.replace("index.html", "summary.json"), encoding="utf-8") as f:
            s = json.load(f)
    else:
        s = summary(paving, model)
        if found is not None:
            from .cusps import report_section
            s["cusps"] = report_section(found)[1]
    if args.json:
        print(json.dumps(s, indent=2, default=str), file=out)
    else:
        print(_summary_table(paving, s), file=out)
        if found is not None:
            print(f"{len(found)} certified cusps in the paved box ("
                  f"{'complete' if found.complete else 'not complete: more may exist'})"
                  + "".join(f"\n  " + ", ".join(f"{v} = {x:.9g}" for v, x in
                                                 zip(found.variables, row))
                            for row in found.mid), file=out)
        if save_path:
            print(f"paving saved to {save_path}", file=out)
        for path, n in exported:
            print(f"exported {n} {'faces' if path.lower().endswith(('.obj', '.ply')) else 'boxes'}"
                  f" to {path}", file=out)
        if args.out:
            print(f"report written to {index}", file=out)
    return 0


def _jsonable(res):
    if isinstance(res, dict):
        d = dict(res)
    elif hasattr(res, "_asdict"):
        d = res._asdict()
    elif hasattr(res, "__dict__"):
        d = {k: v for k, v in vars(res).items() if not k.startswith("_")}
    else:
        d = {"result": res}
    for k in ("singularity_free", "singular_times"):
        if k not in d and hasattr(res, k):
            d[k] = getattr(res, k)
    return json.loads(json.dumps(d, default=_to_builtin))


def _to_builtin(v):
    import numpy as np
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, (set, frozenset, tuple)):
        return list(v)
    return str(v)


def cmd_path(args, out):
    from . import trajectory
    model = _load(args.model)
    t = tuple(v.strip() for v in args.t)
    kwargs = dict(t=t)
    if args.mode is not None:
        kwargs["working_mode"] = signs(args.mode)
    if args.pose:
        kwargs["pose"] = named(args.pose, "--pose")
    else:
        kwargs["joints"] = named(args.joints, "--joints")
    if isinstance(args.start, int):
        from .points import start_by_index
        path = {k: kwargs[k] for k in ("pose", "joints") if k in kwargs}
        kwargs["start"] = start_by_index(model, args.start, t0=t[0], **path)
    elif args.start is not None:
        kwargs["start"] = {k: float(_exact_number(v, f"--start {k}"))
                           for k, v in args.start.items()}
    res = trajectory.check_trajectory(model, **kwargs)
    if args.json:
        d = res.to_dict() if hasattr(res, "to_dict") else res
        print(json.dumps(_jsonable(d), indent=2), file=out)
        return 0
    free = getattr(res, "singularity_free", None)
    verdict = getattr(res, "verdict", None) or {
        True: "singularity-free (certified)", False: "singular (certified)",
        None: "undecided"}.get(free, str(free))
    print(f"{model.name}: path over t in [{t[0]}, {t[1]}]: {verdict}", file=out)
    for lo, hi in getattr(res, "singular_times", None) or []:
        print(f"  singular time in [{float(lo):.12g}, {float(hi):.12g}] (certified)", file=out)
    for lo, hi in getattr(res, "clusters", None) or []:
        print(f"  possible tangency / multiple root in [{float(lo):.12g}, {float(hi):.12g}]"
              f" (undecided)", file=out)
    return 0


def _exact_number(text, what):
    from .parser import parse_expression
    return parse_expression(text, {}, file="<command line>", field=what)


def cmd_solve(args, out):
    from .points import solve_dkp, solve_ikp
    model = _load(args.model)
    if args.joints:
        res = solve_dkp(model, named(args.joints, "--joints"))
    else:
        res = solve_ikp(model, named(args.pose, "--pose"))
    if args.json:
        d = res.to_dict()
        d["model"] = model.name
        print(json.dumps(d, indent=2, default=_to_builtin), file=out)
        return 0
    what = "direct" if args.joints else "inverse"
    point = ", ".join(f"{k} = {v}" for k, v in res.point.items())
    print(f"{model.name}: {what} kinematics at {point}: {len(res)} solution(s), "
          + ("complete (no other solution in the search domain)" if res.complete else
             "INCOMPLETE (part of the search domain is undecided: a singular point?)"),
          file=out)
    sign = {1: "+", -1: "-", 0: "?"}
    for k, sol in enumerate(res):
        vals = "  ".join(f"{n} = {v:.12g}" for n, v in sol.values.items())
        wm = "".join(sign[m] for m in sol.working_mode)
        print(f"  [{k}] {vals}   det A {sign[sol.detA]}  det B {sign[sol.detB]}"
              + (f"  mode {wm}" if wm else ""), file=out)
    return 0


def _protect_times(argv):
    """Let ``--t -pi pi`` through: argparse would take ``-pi`` for an option. A leading space
    marks the two values as values (stripped in :func:`cmd_path`)."""
    out = list(argv)
    for i, a in enumerate(out):
        if a == "--":
            break
        if a == "--t":
            for j in (i + 1, i + 2):
                if j < len(out) and out[j].startswith("-") and out[j] != "--":
                    out[j] = " " + out[j]
    return out


_COMMANDS = {"models": cmd_models, "show": cmd_show, "map": cmd_map, "path": cmd_path,
             "solve": cmd_solve}


def cmd_accuracy(args, out):
    from .cli_accuracy import run_accuracy
    return run_accuracy(args, out)


_COMMANDS["accuracy"] = cmd_accuracy


def cmd_design(args, out):
    from .cli_design import run_design
    return run_design(args, out)


_COMMANDS["design"] = cmd_design


def main(argv=None, out=None):
    """Run the command line; returns the exit code (0 ok, 1 internal error, 2 bad input:
    a :class:`~intervalws.errors.ModelError` or :class:`~intervalws.errors.InputError`)."""
    from .build import KernelTimeLimitError
    out = out if out is not None else sys.stdout
    argv = _protect_times(list(sys.argv[1:] if argv is None else argv))
    debug = "--debug" in argv
    try:
        args = build_parser().parse_args(argv)
        debug = debug or getattr(args, "debug", False)
        if not args.command:
            build_parser().print_help(out)
            return 2
        rc = _COMMANDS[args.command](args, out)
        out.flush()                          # a closed pipe shows here, not at exit
        return rc
    except SystemExit as ex:                 # --help, --version
        return ex.code if isinstance(ex.code, int) else (0 if ex.code is None else 2)
    except (InputError, ModelError) as err:
        if debug:
            traceback.print_exc()
        msg = " ".join(str(err).split()) or type(err).__name__
        print(f"{PROG}: error: {msg}", file=sys.stderr)
        return 2
    except KernelTimeLimitError as err:
        # the run's --time-limit was spent compiling kernels: nothing to return yet, but the
        # kernels compiled so far are cached, so running again continues from there
        print(f"{PROG}: {' '.join(str(err).split())}", file=sys.stderr)
        return 3
    except BrokenPipeError:
        # the reader went away (``intervalws models | head -1``): quiet, as Unix tools are.
        # Point stdout at devnull so the interpreter's final flush does not raise again.
        try:
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
        except (OSError, ValueError):
            pass
        return 141
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130
    except Exception as err:                 # an internal error: one line unless --debug
        if debug:
            traceback.print_exc()
        msg = " ".join(str(err).split())
        print(f"{PROG}: internal error: {type(err).__name__}: {msg}", file=sys.stderr)
        if not debug:
            print("run with --debug for the traceback", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
