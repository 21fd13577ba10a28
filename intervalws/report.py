"""Self-contained HTML report and JSON summary of a certified map.

``report(paving, out_dir)`` writes

- ``out_dir/index.html``: header (model, equations, det A, det B, parameters, eps, run
  status, what "certified" and "undecided" mean), a table of volumes per class, and the
  figures with captions, embedded as base64 PNG (the page needs no other file);
- ``out_dir/summary.json``: the same numbers for machines (see :func:`summary`);
- ``out_dir/fig*.png``: the figures as separate files, for slides and papers.

Figures: for a 3-D workspace map, sections at three values of the last coordinate coloured
by certified IKP count, a section coloured by box status, the boxes where the sign of det A
is undecided over a section, a 3-D rendering of the inside boxes and a volume chart. For a
2-D map (e.g. a joint-space slice): the plane coloured by DKP (or IKP) count, by status, with
the det A overlay, and the volume chart.

Examples
--------
>>> import intervalws as iw
>>> ws = iw.map_workspace("orthoglide", eps=0.5)            # doctest: +SKIP
>>> iw.report(ws, "out/")                                   # doctest: +SKIP
'out/index.html'
"""

import base64
import datetime
import html
import io
import json
import os
import platform
import time

import numpy as np

from . import plotting
from .boxes import INSIDE, OUTSIDE, UNDECIDED, PENDING

__all__ = ["report", "summary", "versions", "model_info"]

# every figure file report() may write (stale ones from an earlier report are removed)
_FIGURE_STEMS = ("fig1_sections_count", "fig2_section_status", "fig3_section_detA",
                 "fig4_boxes_3d", "fig1_count", "fig2_status", "fig3_detA", "fig9_volumes")

_STATUS = (("inside", INSIDE), ("outside", OUTSIDE), ("undecided", UNDECIDED),
           ("pending", PENDING))


# --------------------------------------------------------------------------------------------
# numbers
# --------------------------------------------------------------------------------------------

def versions():
    """Versions of intervalws and the libraries a result depends on."""
    from importlib import metadata
    out = {"python": platform.python_version()}
    for pkg in ("intervalws", "numpy", "numba", "sympy", "mpmath", "matplotlib"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = None
    return out


def _model_of(paving, model):
    if model is not None:
        from .model import load_model
        return load_model(model)
    name = paving.meta.get("model")
    if not name:
        return None
    from .errors import ModelError
    from .model import load_model
    try:
        m = load_model(name)
    except ModelError:
        return None
    params = paving.meta.get("parameters")
    if params and {k: str(v) for k, v in m.parameters.items()} != params:
        return None                       # built with other parameters: do not guess
    return m


def _expr_text(expr, max_chars=1500):
    """A readable string of a sympy expression: factored when that is cheap."""
    import sympy
    e = expr
    try:
        if e.is_polynomial() and sympy.count_ops(e) < 400:
            e = sympy.factor(e)
    except Exception:                     # factoring is cosmetic only
        e = expr
    s = str(e)
    if len(s) > max_chars:
        s = s[:max_chars] + f" ... ({len(s)} characters)"
    return s


def model_info(m):
    if m is None:
        return None
    return dict(name=m.name, description=m.description, source=m.source,
                pose=[str(s) for s in m.pose], joints=[str(s) for s in m.joints],
                passive=[str(s) for s in m.passive],
                parameters={k: str(v) for k, v in m.parameters.items()},
                equations=[f"{e} = 0" for e in m.equations],
                constraints=[f"{e} = 0" for e in m.constraints],
                det_A=_expr_text(m.det_A), det_B=_expr_text(m.det_B),
                bounds={k: [str(a), str(b)] for k, (a, b) in m.bounds.items()},
                joint_limits={k: [str(a), str(b)] for k, (a, b) in m.joint_limits.items()},
                units=dict(getattr(m, "units", {}) or {}),
                geometry=_geometry_info(getattr(m, "geometry", {}) or {}))


def _geometry_info(g):
    """``model.geometry`` as JSON-ready strings ({} when the model has none)."""
    if not g:
        return {}

    def vec(v):
        return [str(c) for c in v]
    return dict(frame=list(g["frame"]),
                base={k: vec(v) for k, v in g["base"].items()},
                platform={k: vec(v) for k, v in g["platform"].items()},
                guides={k: dict(point=vec(d["point"]), direction=vec(d["direction"]),
                                joint=d["joint"]) for k, d in g["guides"].items()})


def summary(paving, model=None):
    """JSON-ready summary of a paving: model, settings, run status, volumes, timings, versions.

    ``volumes`` holds the volume of each status; ``counts`` the certified volume of each
    number of solutions (keys are strings, JSON style); ``classes`` one row per drawn class
    (label, count, volume, boxes) whose volumes add up to ``volumes["total"]``.
    """
    m = _model_of(paving, model)
    meta = paving.meta
    vol = {name: paving.volume(name) for name, _ in _STATUS}
    vol["total"] = float(paving.box_volumes().sum())
    vol["paved_box"] = float(np.prod(paving.box_hi - paving.box_lo))
    boxes = {name: int((paving.status == code).sum()) for name, code in _STATUS}
    classes = [{k: r[k] for k in ("label", "count", "volume", "boxes")}
               for r in plotting.volume_rows(paving)]
    return dict(
        format="intervalws-summary-1",
        model=meta.get("model", m.name if m is not None else None),
        kind=meta.get("kind"),
        variables=list(paving.variables),
        unknowns=list(paving.unknowns),
        slice=meta.get("slice", {}),
        parameters=meta.get("parameters", model_info(m)["parameters"] if m else {}),
        search_domain=meta.get("search_domain"),
        eps=meta.get("eps", meta.get("eps_requested")),
        eps_requested=meta.get("eps_requested"),
        decide=meta.get("decide"),
        box=dict(lower=paving.box_lo.tolist(), upper=paving.box_hi.tolist()),
        run_status=paving.run_status,
        complete=bool(paving.complete),
        boxes=len(paving),
        boxes_by_status=boxes,
        volumes=vol,
        counts={str(k): v for k, v in paving.counts().items()},
        uncounted_volume=paving.uncounted_volume(),
        classes=classes,
        sheets=int(len(paving.sheets.get("box", ()))),
        timings=dict(elapsed_s=meta.get("elapsed_s"), levels=meta.get("levels"),
                     processed=meta.get("processed")),
        versions=versions(),
        model_info=model_info(m),
    )


# --------------------------------------------------------------------------------------------
# figures
# --------------------------------------------------------------------------------------------

def _figure(figsize):
    from matplotlib.figure import Figure
    return Figure(figsize=figsize, layout="constrained")


def _png(fig, dpi=110):
    buf = io.BytesIO()
    # bbox_inches="tight": legends outside the axes are never clipped
    fig.savefig(buf, format="png", dpi=dpi, bbox_inches="tight", pad_inches=0.12,
                facecolor="white")
    return buf.getvalue()


def _section_values(paving, j):
    lo, hi = float(paving.box_lo[j]), float(paving.box_hi[j])
    w = hi - lo
    vals = [lo + 0.25 * w, lo + 0.5 * w, lo + 0.75 * w]
    # round to 3 significant digits of the range so captions read well, keep inside the box
    step = 10.0 ** (np.floor(np.log10(w)) - 2) if w > 0 else 1.0
    return [min(max(round(v / step) * step, lo), hi) for v in vals]


def _word(paving):
    return {"workspace": "IKP", "joint space": "DKP"}.get(paving.meta.get("kind"), "")


def _has_sign_info(paving, which="detA", section=None):
    """True when some box (cut by ``section``) has a certified sign class of ``which``
    (a sheet sign, or the regions engine's (n+, n-))."""
    cls, _ = plotting.det_sign_classes(paving, which)
    mask = np.isin(cls, (plotting.SIGN_POS, plotting.SIGN_NEG, plotting.SIGN_BOTH,
                         plotting.SIGN_UNDECIDED))
    if section:
        mask &= plotting.section_mask(paving, section)
    return bool(mask.any())


def _geometry_arg(paving, model):
    """What the figures get as ``geometry=``: the model's, with its pose names, on
    workspace maps (None: the paving's own ``meta["geometry"]``; False: none)."""
    if paving.meta.get("kind") != "workspace":
        return False
    if model is None or not getattr(model, "geometry", None):
        return None
    return dict(model.geometry, pose=[str(v) for v in model.pose])


def _plane_title(paving, what):
    name = paving.meta.get("model") or "paving"
    kind = paving.meta.get("kind") or ""
    sl = _slice_text(paving).rstrip(": ")
    sl = sl.replace("Slice ", "slice ")
    return ", ".join(x for x in (f"{name} {kind}".strip(), sl, what) if x)


def _figures(paving, model=None, cusps=None):
    """[(file stem, caption, Figure)] for this paving (``model``: units and geometry;
    ``cusps``: a CuspResult drawn on the figures whose axes are coordinates of its cusps)."""
    word = _word(paving)
    ctx = dict(word=word, sol=f"{word} solutions" if word else "solutions",
               units=dict(getattr(model, "units", None) or paving.meta.get("units") or {}),
               geometry=_geometry_arg(paving, model), cusps=cusps)
    ctx["geo_note"] = _geometry_note(ctx["geometry"] if ctx["geometry"] is not None
                                     else paving.meta.get("geometry"))
    d = len(paving.variables)
    figs = _figures_3d(paving, ctx) if d >= 3 else _figures_2d(paving, ctx) if d == 2 else []
    fig = _figure((7.2, 0.9 + 0.45 * max(2, len(plotting.volume_rows(paving)))))
    ax = fig.add_subplot()
    plotting.plot_volumes(paving, ax=ax)
    figs.append(("fig9_volumes", "Volume of each class; the percentages are of the paved "
                                 "box.", fig))
    return figs


def _draw_cusps(ax, ctx, coords):
    """Mark the report's certified cusps on ``ax`` when ``coords`` (the axes' coordinates)
    are among the cusps' variables; returns the caption sentence ("" when not drawn)."""
    c = ctx.get("cusps")
    if c is None or len(c) == 0 or not all(v in c.variables for v in coords):
        return ""
    plotting.plot_cusps(c, ax=ax, coords=list(coords))
    return (f" White stars: the {len(c)} certified cusps (Krawczyk enclosures of width "
            f"<= {float(c.width.max()):.0e}, drawn at their midpoints).")


def _geometry_note(geometry):
    """The caption sentence for the robot geometry drawn on a figure ("" for none)."""
    g = geometry or {}
    parts = [text for key, text in (
        ("base", "base points (triangles)"),
        ("platform", "platform points at the pose named in the legend (white circles: the "
                     "centre of a certified inside box of the drawing; drawn when the pose's "
                     "rotation is a planar angle or a quaternion)"),
        ("guides", "prismatic guides (dashed; circles where a guide is perpendicular to the "
                   "drawing)")) if g.get(key)]
    if not parts:
        return ""
    return (" Black: the robot's " + (", ".join(parts[:-1]) + " and " if len(parts) > 1
                                      else "") + parts[-1] + ", projected on it.")


_DET_CAPTION = ("sign of det A on the certified {word} solution branches of each box: det A "
                "> 0 only, det A < 0 only, both signs{pairs}, or undecided (black: an "
                "enclosure of det A holds 0 on some branch; these boxes enclose the parallel "
                "singularities{signs}).")


def _figures_3d(paving, ctx):
    """Three sections (count), the middle one (status, det A sign), the 3-D view."""
    word, sol, units, geo = ctx["word"], ctx["sol"], ctx["units"], ctx["geometry"]
    free, cut = paving.variables[:2], paving.variables[2]
    others = {v: float(0.5 * (paving.box_lo[j] + paving.box_hi[j]))
              for j, v in enumerate(paving.variables) if j > 2}
    vals = _section_values(paving, 2)
    figs = []
    fig = _figure((13.0, 4.0))
    axs = fig.subplots(1, 3)
    for ax, v in zip(axs, vals):
        plotting.plot_paving(paving, ax=ax, section={cut: v, **others}, coords=free,
                             legend=False, units=units, geometry=geo)
    _merged_legend(axs[-1], [c for ax in axs for c in ax.collections], sol)
    fig.suptitle(_plane_title(paving, f"number of {sol} on three sections"),
                 fontsize="medium")
    figs.append(("fig1_sections_count",
                 f"Sections {cut} = " + ", ".join(f"{v:.4g}" for v in vals)
                 + f": certified number of {sol} per box. Orange boxes are undecided at "
                   f"this resolution (they hold the boundary of the workspace and the "
                   f"places where the count changes)." + ctx["geo_note"], fig))
    mid = {cut: vals[1], **others}
    fig = _figure((6.8, 4.8))
    plotting.plot_paving(paving, ax=fig.add_subplot(), section=mid, coords=free,
                         color_by="status", units=units, geometry=geo)
    figs.append(("fig2_section_status",
                 f"Section {cut} = {vals[1]:.4g}: box status (inside: at least one "
                 f"{word} solution proven for every point; outside: none; undecided; "
                 f"pending)." + ctx["geo_note"], fig))
    if _has_sign_info(paving, section=mid):
        fig = _figure((6.8, 4.8))
        ax = fig.add_subplot()
        plotting.plot_det_sign(paving, ax=ax, section=mid, coords=free, units=units,
                               geometry=geo)
        ax.set_title(_plane_title(paving, f"det A sign, {ax.get_title()}"),
                     fontsize="medium")
        figs.append(("fig3_section_detA", f"Section {cut} = {vals[1]:.4g}: "
                     + _DET_CAPTION.format(word=word, pairs=" (with the (n+, n-) pairs that "
                                           "occur)", signs="; map with --signs for tight "
                                           "enclosures") + ctx["geo_note"], fig))
    if len(paving.variables) == 3:
        fig = _figure((7.2, 6.0))
        ax = fig.add_subplot(projection="3d")
        plotting.plot_boxes_3d(paving, ax=ax, select="inside",
                               shell=True, units=units,
                               title=_plane_title(paving, "inside boxes by certified "
                                                  "count, undecided shell translucent"))
        note = _draw_cusps(ax, ctx, paving.variables[:3])
        figs.append(("fig4_boxes_3d",
                     f"3-D view of the inside boxes (at least one {word} solution "
                     f"proven), coloured by certified count, inside the translucent "
                     f"orange shell of undecided boxes (the boundary layer not decided "
                     f"at this eps); outer faces only, at most 20,000 boxes of each "
                     f"kind drawn." + note, fig))
    return figs


def _figures_2d(paving, ctx):
    """Count, status and det A sign of a 2-D paving."""
    word, sol, units, geo = ctx["word"], ctx["sol"], ctx["units"], ctx["geometry"]
    where = _slice_text(paving)
    figs = []
    for stem, what, color_by in (("fig1_count", f"number of {sol}", "count"),
                                 ("fig2_status", "box status", "status")):
        fig = _figure((7.2, 5.2))
        ax = fig.add_subplot()
        plotting.plot_paving(paving, ax=ax, color_by=color_by, units=units, geometry=geo)
        ax.set_title(_plane_title(paving, what), fontsize="medium")
        caption = (f"{where}certified number of {sol} per box. Orange boxes are undecided "
                   f"at this resolution." if color_by == "count" else f"{where}box status.")
        if color_by == "count":
            caption += _draw_cusps(ax, ctx, paving.variables)
        figs.append((stem, caption + ctx["geo_note"], fig))
    if _has_sign_info(paving):
        fig = _figure((7.2, 5.2))
        ax = fig.add_subplot()
        plotting.plot_det_sign(paving, ax=ax, units=units, geometry=geo)
        ax.set_title(_plane_title(paving, "det A sign"), fontsize="medium")
        note = _draw_cusps(ax, ctx, paving.variables)
        figs.append(("fig3_detA", where + _DET_CAPTION.format(
            word=word, pairs=" (legend: the (n+, n-) pairs that occur, as iw.basic_regions "
            "reports them)", signs="") + note + ctx["geo_note"], fig))
    return figs


def _merged_legend(ax, artists, title):
    seen, uniq = set(), []
    for a in artists:
        lab = a.get_label()
        if lab and not lab.startswith("_") and lab not in seen:
            seen.add(lab)
            uniq.append(a)
    order = {r: i for i, r in enumerate(_legend_order(uniq))}
    uniq.sort(key=lambda a: order[a.get_label()])
    return plotting.add_legend(ax, uniq, title)


def _legend_order(artists):
    tail = {"at least 1 (count undecided)": 1, "undecided": 2, "pending": 3}

    def key(label):
        head = label.split(" ")[0]
        return (0, int(head)) if head.isdigit() else (tail.get(label, 4), label)
    return sorted((a.get_label() for a in artists), key=key)


def _slice_text(paving):
    sl = paving.meta.get("slice") or {}
    if not sl:
        return ""
    parts = []
    for k, v in sl.items():
        try:
            parts.append(f"{k} = {float(_sympify(v)):.6g}")
        except Exception:
            parts.append(f"{k} = {v}")
    return "Slice " + ", ".join(parts) + ": "


def slice_text(sl):
    """``{"rho1": "749/50"}`` -> ``"rho1 = 14.98"`` (exact value kept when not a float)."""
    parts = []
    for k, v in (sl or {}).items():
        try:
            parts.append(f"{k} = {float(_sympify(v)):.10g}")
        except Exception:
            parts.append(f"{k} = {v}")
    return ", ".join(parts)


def _sympify(v):
    import sympy
    return sympy.sympify(v)


# --------------------------------------------------------------------------------------------
# HTML
# --------------------------------------------------------------------------------------------

_CSS = """
body { font-family: system-ui, -apple-system, "Segoe UI", sans-serif; max-width: 70em;
       margin: 1.5em auto; padding: 0 1em; color: #222; line-height: 1.45; }
h1 { font-size: 1.5em; margin-bottom: 0.2em; }
h2 { font-size: 1.15em; margin-top: 1.6em; border-bottom: 1px solid #ddd; }
pre { background: #f6f6f6; padding: 0.5em 0.8em; overflow-x: auto; white-space: pre-wrap;
      word-break: break-word; font-size: 0.9em; }
table { border-collapse: collapse; margin: 0.5em 0; }
td, th { border: 1px solid #ccc; padding: 0.25em 0.7em; text-align: left; }
td.num { text-align: right; font-variant-numeric: tabular-nums; }
.swatch { display: inline-block; width: 0.9em; height: 0.9em; border: 1px solid #888;
          vertical-align: middle; margin-right: 0.4em; }
figure { margin: 1.2em 0; }
figure img { max-width: 100%; border: 1px solid #eee; }
figcaption { font-size: 0.92em; color: #444; max-width: 60em; }
.note { background: #fff8e6; border-left: 4px solid #E69F00; padding: 0.5em 0.9em; }
.warn { background: #fdecea; border-left: 4px solid #D55E00; padding: 0.5em 0.9em; }
.small { font-size: 0.85em; color: #555; }
"""


def _param_text(params):
    parts = []
    for k, v in params.items():
        try:
            f = float(_sympify(v))
            exact = str(v)
            parts.append(f"{k} = {v}" if exact == f"{f:g}" or exact == str(int(f)) and f == int(f)
                         else f"{k} = {v} ({f:.6g})")
        except Exception:
            parts.append(f"{k} = {v}")
    return ", ".join(parts) if parts else "none"


def _e(x):
    return html.escape(str(x))


def _kv_table(pairs):
    rows = "".join(f"<tr><th>{_e(k)}</th><td>{_e(v)}</td></tr>" for k, v in pairs)
    return f"<table>{rows}</table>"


def _html_model(info, s):
    """The report's "Model" section (equations, determinants, parameters, boxes, units,
    geometry), or the parameters alone without model information."""
    out = []
    if info:
        out.append("<h2>Model</h2>")
        out.append("<p>Equations F(X, q, p) = 0, with X = (" + _e(", ".join(info["pose"]))
                   + "), q = (" + _e(", ".join(info["joints"])) + ")"
                   + (", p = (" + _e(", ".join(info["passive"])) + ")" if info["passive"]
                      else "") + ":</p><pre>" + _e("\n".join(info["equations"])) + "</pre>")
        if info["constraints"]:
            out.append("<p>Pose constraints:</p><pre>" + _e("\n".join(info["constraints"]))
                       + "</pre>")
        out.append(f"<p>det A (A = dF/d(X, p); det A = 0: parallel singularity):</p>"
                   f"<pre>{_e(info['det_A'])}</pre>")
        out.append(f"<p>det B (B = dF/d(q, p); det B = 0: serial singularity):</p>"
                   f"<pre>{_e(info['det_B'])}</pre>")
        out.append("<p><b>Parameters:</b> " + _e(_param_text(info["parameters"])) + "</p>")
        out.append("<p><b>Pose box:</b> " + _e(", ".join(
            f"{k} in [{a}, {b}]" for k, (a, b) in info["bounds"].items()))
            + "<br><b>Joint limits:</b> " + _e(", ".join(
                f"{k} in [{a}, {b}]" for k, (a, b) in info["joint_limits"].items())) + "</p>")
        if info.get("units"):
            out.append("<p><b>Units:</b> " + _e(", ".join(
                f"{k}: {u}" for k, u in info["units"].items())) + "</p>")
        if info.get("geometry"):
            g = info["geometry"]
            pts = [f"{k} = ({', '.join(v)})" for k, v in {**g["base"]}.items()]
            pl = [f"{k} = ({', '.join(v)})" for k, v in g["platform"].items()]
            gd = [f"{k}: ({', '.join(d['point'])}) + {d['joint'] or 't'} ({', '.join(d['direction'])})"
                  for k, d in g["guides"].items()]
            out.append("<p><b>Geometry</b> (frame " + _e(", ".join(g["frame"])) + "): "
                       + _e("; ".join(x for x in (
                           "base " + ", ".join(pts) if pts else "",
                           "platform (moving frame) " + ", ".join(pl) if pl else "",
                           "guides " + ", ".join(gd) if gd else "") if x)) + "</p>")
    elif s["parameters"]:
        out.append("<p><b>Parameters:</b> " + _e(_param_text(s["parameters"])) + "</p>")
    return out


def _html_volumes(paving, s):
    """The report's "Volumes per class" table."""
    out = []
    out.append("<h2>Volumes per class</h2>")
    total = s["volumes"]["paved_box"] or 1.0
    rows = ["<tr><th>class</th><th>volume</th><th>share of the paved box</th>"
            "<th>boxes</th></tr>"]
    colors = {r["label"]: r["color"] for r in plotting.volume_rows(paving)}
    for r in s["classes"]:
        sw = f"<span class='swatch' style='background:{colors.get(r['label'], '#fff')}'></span>"
        rows.append(f"<tr><td>{sw}{_e(r['label'])}</td><td class='num'>{r['volume']:.6g}</td>"
                    f"<td class='num'>{100 * r['volume'] / total:.2f} %</td>"
                    f"<td class='num'>{r['boxes']}</td></tr>")
    rows.append("<tr><th colspan='4'>by status</th></tr>")
    for name in ("inside", "outside", "undecided", "pending"):
        v = s["volumes"][name]
        rows.append(f"<tr><td>{name}</td><td class='num'>{v:.6g}</td>"
                    f"<td class='num'>{100 * v / total:.2f} %</td>"
                    f"<td class='num'>{s['boxes_by_status'][name]}</td></tr>")
    rows.append(f"<tr><th>total</th><td class='num'>{s['volumes']['total']:.6g}</td>"
                f"<td class='num'>{100 * s['volumes']['total'] / total:.2f} %</td>"
                f"<td class='num'>{s['boxes']}</td></tr>")
    out.append("<table>" + "".join(rows) + "</table>")
    out.append("<p class='small'>Volume is the product of the box widths in the paved "
               "coordinates (" + _e(", ".join(s["variables"])) + ").</p>")
    return out


def _html(paving, s, figs):
    word = _word(paving)
    kind = s["kind"] or "map"
    info = s["model_info"]
    title = f"intervalws report: {s['model'] or 'paving'}, {kind}"
    out = [f"<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>"
           f"<title>{_e(title)}</title><style>{_CSS}</style></head><body>",
           f"<h1>{_e(title)}</h1>"]
    if info:
        out.append(f"<p>{_e(info['description'])}<br><span class='small'>Source: "
                   f"{_e(info['source'])}</span></p>")
    eps = s["eps"]
    if isinstance(eps, list) and len(set(eps)) == 1:
        eps = eps[0]
    pairs = [("map", f"{kind} over ({', '.join(s['variables'])})"),
             ("slice", slice_text(s["slice"]) or "none"),
             ("eps (minimum box width)", eps),
             ("search domain of the solutions", s["search_domain"]),
             ("run status", s["run_status"]),
             ("boxes", f"{s['boxes']} ({', '.join(f'{k} {v}' for k, v in s['boxes_by_status'].items())})"),
             ("time", f"{s['timings']['elapsed_s']:.3g} s" if s["timings"]["elapsed_s"]
              is not None else "unknown")]
    out.append(_kv_table(pairs))
    if not s["complete"]:
        out.append(f"<p class='warn'>The run stopped early ({_e(s['run_status'])}): the "
                   f"pending boxes were not processed, and the volumes below are not final. "
                   f"Resume the run to finish it.</p>")
    out.append(
        "<p class='note'><b>What certified means.</b> Every coloured statement about a box is "
        "a proof built with interval arithmetic (outward rounding, Krawczyk certificates): "
        f"a box marked <i>k solutions</i> has exactly k {_e(word)} solutions in the search "
        "domain, for <i>every</i> point of the box, each enclosed by a box proven to hold "
        "exactly one; a box marked <i>0 solutions</i> (outside) provably has none. "
        "<b>Undecided</b> boxes reached the minimum width eps without a proof either way: "
        "they contain the boundary of the region and the places where the number of "
        "solutions changes (singularities, joint limits), and nothing is claimed about "
        "them. <b>Pending</b> boxes were not processed because a limit stopped the run. "
        "A smaller eps shrinks the undecided volume.</p>")

    out += _html_model(info, s)
    out += _html_volumes(paving, s)
    out.append("<h2>Figures</h2>")
    for i, (stem, caption, png) in enumerate(figs, 1):
        b64 = base64.b64encode(png).decode("ascii")
        out.append(f"<figure id='{_e(stem)}'><img alt='{_e(caption)}' "
                   f"src='data:image/png;base64,{b64}'><figcaption><b>Figure {i}.</b> "
                   f"{_e(caption)}</figcaption></figure>")

    ver = ", ".join(f"{k} {v}" for k, v in s["versions"].items())
    out.append(f"<p class='small'>Made by intervalws on {_e(s['created'])}; {_e(ver)}.</p>")
    out.append("</body></html>")
    return "\n".join(out)


def _characteristic_section(char):
    """The characteristic section with its figures (joint space, workspace) inlined."""
    from .characteristic import report_section
    section, data = report_section(char)
    if char.split_sign is not None and len(char.split_sign):
        for space in ("joint", "workspace"):
            fig = _figure((8.5, 5.0))
            plotting.plot_characteristic(char, ax=fig.add_subplot(), space=space)
            b64 = base64.b64encode(_png(fig)).decode("ascii")
            section += (f"<figure><img alt='characteristic surfaces, {space}' "
                        f"src='data:image/png;base64,{b64}'><figcaption>Characteristic "
                        f"surfaces per det A sign, {space} (outer enclosure; projected to "
                        f"two coordinates).</figcaption></figure>")
    return section, data


def report(result, out_dir, model=None, accuracy=None, cusps=None, characteristic=None):
    """Write ``out_dir/index.html`` (self-contained), ``summary.json`` and the figure PNGs.

    Parameters
    ----------
    result : Paving (from :func:`map_workspace` / :func:`map_joint_space` or
        :meth:`Paving.load`)
    out_dir : directory to write into (created if needed)
    model : Model or model name, optional; by default the built-in model named in
        ``result.meta`` (if its parameters match) supplies equations and determinants
    accuracy : AccuracyMap and/or ConditionMap (one or a list), optional: adds an
        "Accuracy" section (:func:`intervalws.accuracy_report.report_section`)
    cusps : CuspResult of :func:`intervalws.cusps`, optional: adds a "Cusp points" table
        (:func:`intervalws.cusps.report_section`) and draws the cusps (white stars) on the
        count and det A figures of a 2-D paving and on the 3-D view of a 3-D one, when the
        figure's coordinates are among the cusps' variables
    characteristic : CharacteristicSets of :func:`intervalws.characteristic_surfaces`,
        optional: adds a "Characteristic surfaces" section with its figures

    Returns
    -------
    str, the path of ``index.html``.

    Examples
    --------
    >>> import intervalws as iw
    >>> p = iw.Paving.from_boxes([[0, 0]], [[1, 1]], variables=["x", "y"])
    >>> import tempfile, os
    >>> path = report(p, tempfile.mkdtemp())
    >>> os.path.basename(path)
    'index.html'
    """
    from .paving import Paving
    if not isinstance(result, Paving):
        raise TypeError(f"report expects a Paving, got {type(result).__name__}")
    t0 = time.perf_counter()
    os.makedirs(out_dir, exist_ok=True)
    s = summary(result, model)
    s["created"] = datetime.datetime.now().astimezone().isoformat(timespec="seconds")
    figs = []
    if cusps is not None:
        from .cusps import CuspResult
        if not isinstance(cusps, CuspResult):
            raise TypeError(f"cusps=: expected the CuspResult of iw.cusps, got "
                            f"{type(cusps).__name__}")
    for stem, caption, fig in _figures(result, _model_of(result, model), cusps=cusps):
        png = _png(fig)
        with open(os.path.join(out_dir, stem + ".png"), "wb") as f:
            f.write(png)
        figs.append((stem, caption, png))
    written = {stem for stem, _, _ in figs}
    for stem in _FIGURE_STEMS:
        old = os.path.join(out_dir, stem + ".png")
        if stem not in written and os.path.isfile(old):
            os.remove(old)
    s["figures"] = [dict(file=stem + ".png", caption=cap) for stem, cap, _ in figs]
    s["timings"]["report_s"] = time.perf_counter() - t0
    page = _html(result, s, figs)
    if accuracy is not None:
        from .accuracy_report import report_section
        section, s["accuracy"] = report_section(accuracy)
        page = page.replace("<h2>Figures</h2>", section + "\n<h2>Figures</h2>", 1)
    if cusps is not None:
        from .cusps import report_section as cusp_section
        section, s["cusps"] = cusp_section(cusps)
        page = page.replace("<h2>Figures</h2>", section + "\n<h2>Figures</h2>", 1)
    if characteristic is not None:
        section, s["characteristic"] = _characteristic_section(characteristic)
        page = page.replace("<h2>Figures</h2>", section + "\n<h2>Figures</h2>", 1)
    path = os.path.join(out_dir, "index.html")
    with open(path, "w", encoding="utf-8") as f:
        f.write(page)
    with open(os.path.join(out_dir, "summary.json"), "w", encoding="utf-8") as f:
        json.dump(s, f, indent=2, default=str)
        f.write("\n")
    return path
