"""Matplotlib figures of pavings (an optional layer: nothing else in the package imports it).

Every function takes ``ax=None`` (a new :class:`matplotlib.figure.Figure` is made when none is
given, never through ``pyplot``) and returns the artists it drew, so callers can restyle them.

The palette (:data:`PALETTE`, one colour per meaning, no two alike) and the shared helpers
live in :mod:`intervalws.plotting_base`; the 3-D view, accuracy / condition maps and cusp
marks in :mod:`intervalws.plotting_views`. This module re-exports them, so every
``plot_*`` name is importable from here.

Axis labels carry units when the model states them (``units={"x": "m"}``, by default
``paving.meta["units"]``; see the ``[units]`` field of a model file). Robot geometry (the
``[geometry]`` field: base points, prismatic guides) is drawn by :func:`plot_geometry`.
Legends go outside the axes, on the right, so that they never cover the drawing.

Examples
--------
>>> import numpy as np, intervalws as iw
>>> from intervalws.plotting import plot_paving
>>> p = iw.Paving.from_boxes([[0, 0], [1, 0]], [[1, 1], [2, 1]], status=[1, 2],
...                          variables=["rho2", "rho3"])
>>> p.count[:] = [2, -1]
>>> artists = plot_paving(p)
>>> artists[0].axes.get_xlabel()
'rho2'
"""

import numpy as np

from .boxes import INSIDE, OUTSIDE, UNDECIDED, PENDING
from .plotting_base import (PALETTE, PALETTE_LABELS, STATUS_COLORS, STATUS_LABELS,  # noqa: F401
                            OUTSIDE_COLOR, UNDECIDED_COLOR, PENDING_COLOR, UNCOUNTED_COLOR,
                            SINGULAR_COLOR, count_color, new_axes, add_legend, axis_label,
                            section_mask, box_classes, draw_class, label_axes, legend_right,
                            plane_coords, problem_word, rectangles, section_title,
                            solutions_label, units_of)
from .plotting_views import (plot_boxes_3d, plot_accuracy_map, plot_cusps,  # noqa: F401
                             plot_cusp_curves, plot_characteristic)

__all__ = ["plot_paving", "plot_boxes_3d", "plot_singular_curve", "plot_volumes",
           "plot_det_sign", "plot_geometry", "det_sign_classes", "PALETTE", "PALETTE_LABELS",
           "count_color", "STATUS_COLORS", "section_mask", "new_axes", "add_legend",
           "volume_rows", "axis_label", "plot_accuracy_map", "plot_cusps", "platform_points",
           "reference_pose", "plot_cusp_curves", "plot_characteristic"]


# --------------------------------------------------------------------------------------------
# 2-D drawings
# --------------------------------------------------------------------------------------------

def plot_paving(paving, ax=None, color_by="count", section=None, coords=None, legend=True,
                equal=None, edges=None, units=None, geometry=None, pose=None):
    """Draw a 2-D paving, or a 2-D section of a higher-dimensional one.

    Parameters
    ----------
    paving : Paving
    ax : matplotlib Axes, optional (a new Figure is made when omitted)
    color_by : ``"count"`` (certified number of solutions; legend "0 solutions",
        "2 solutions", ..., "undecided", "pending") or ``"status"``
    section : dict, e.g. ``{"z": 1.0}``: fixes all coordinates but two; the boxes cut by the
        section are drawn (see :func:`section_mask`)
    coords : the two coordinates to draw, in (horizontal, vertical) order; default: the
        coordinates not fixed by ``section``, in paving order
    legend : bool, draw a legend outside the axes, on the right
    equal : bool or None, equal axis scales (default: when both coordinates are lengths of
        comparable range)
    edges : bool or None, thin box edges (default: when fewer than 3000 boxes are drawn)
    units : mapping variable -> unit for the axis labels (default ``paving.meta["units"]``,
        e.g. ``model.units``)
    geometry : the robot geometry drawn over a pose-space drawing (see
        :func:`plot_geometry`): None for ``paving.meta["geometry"]`` (workspace maps of a
        model with a ``[geometry]`` field carry it), ``False`` for none, or a mapping such as
        ``model.geometry``. Never drawn on joint-space maps.
    pose : mapping, the pose at which the platform points are drawn (default
        :func:`reference_pose`: the centre of a certified inside box of the drawing)

    Returns
    -------
    list of artists: one PolyCollection per class (each labelled), the geometry's artists
    (if drawn), then the legend if drawn.

    Examples
    --------
    >>> import intervalws as iw
    >>> p = iw.Paving.from_boxes([[0, 0, 0]], [[1, 1, 1]], variables=["x", "y", "z"])
    >>> [a.get_label() for a in plot_paving(p, section={"z": 0.5}, color_by="status")][:1]
    ['inside (certified)']
    """
    jx, jy = plane_coords(paving, section, coords)
    if ax is None:
        ax = new_axes()
    idx = np.nonzero(section_mask(paving, section))[0]
    if edges is None:
        edges = idx.size < 3000
    artists, handles = _draw_classes(ax, paving, box_classes(paving, idx, color_by), jx, jy,
                                     edges)
    _finish_plane(paving, ax, (jx, jy), section, idx, equal, units, geometry, pose,
                  artists, handles)
    if legend and handles:
        word = problem_word(paving)
        title = (f"{word} solutions" if word else "solutions") if color_by == "count" \
            else "box status"
        artists.append(legend_right(ax, handles, title))
    return artists




def _draw_classes(ax, paving, classes, jx, jy, edges):
    """Each (label, colour, box indices) class as one collection: (artists, legend
    handles)."""
    artists, handles = [], []
    for z, (label, colour, sel) in enumerate(classes):
        pc, patch = draw_class(ax, paving.lower[sel][:, [jx, jy]],
                               paving.upper[sel][:, [jx, jy]], colour, label, edges, z)
        artists.append(pc)
        handles.append(patch)
    return artists, handles


def _finish_plane(paving, ax, plane, section, idx, equal, units, geometry, pose, artists,
                  handles):
    """Axis labels and limits, the section title, and the robot geometry (appended to
    ``artists``, its labelled lines to the legend ``handles``)."""
    jx, jy = plane
    label_axes(ax, paving, jx, jy, equal, units)
    if section:
        ax.set_title(section_title(section, units_of(paving, units)), fontsize="medium")
    geo = _overlay_geometry(paving, ax, jx, jy, section, idx, geometry, pose)
    artists += geo
    handles += [a for a in geo if _legend_entry(a)]


def _legend_entry(artist):
    label = artist.get_label() if hasattr(artist, "get_label") else None
    return hasattr(artist, "get_xydata") and bool(label) and not label.startswith("_")


def _overlay_geometry(paving, ax, jx, jy, section, idx, geometry, pose):
    """plot_geometry on a pose-space drawing (see plot_paving's ``geometry``)."""
    if geometry is False or paving.meta.get("kind") == "joint space":
        return []
    geometry = paving.meta.get("geometry") if geometry is None else geometry
    if not geometry:
        return []
    if pose is None:
        pose = reference_pose(paving, section, idx)
    coords = [paving.variables[jx], paving.variables[jy]]
    return plot_geometry(geometry, ax, coords, pose=pose)


def reference_pose(paving, section=None, idx=None):
    """The pose at which the figures draw the platform: the map's slice values, then the
    centre of the certified inside box (among the boxes ``idx`` of the drawing) nearest to
    the centroid of those inside boxes (a pose proven reachable when there is one; else the
    centre of the paved box), then the ``section`` values.

    Returns
    -------
    dict name -> float over the slice and paving variables.
    """
    pose = {}
    for k, v in (paving.meta.get("slice") or {}).items():
        try:
            pose[k] = float(v)
        except (TypeError, ValueError):
            import sympy
            pose[k] = float(sympy.sympify(v))
    idx = np.arange(len(paving)) if idx is None else np.asarray(idx)
    ins = idx[paving.status[idx] == INSIDE] if len(paving) else idx[:0]
    if ins.size:
        mid = 0.5 * (paving.lower[ins] + paving.upper[ins])
        span = np.maximum(paving.box_hi - paving.box_lo, 1e-300)
        w = np.prod(paving.upper[ins] - paving.lower[ins], axis=1)
        g = (mid * w[:, None]).sum(axis=0) / max(w.sum(), 1e-300)
        centre = mid[np.argmin((((mid - g) / span) ** 2).sum(axis=1))]
    else:
        centre = 0.5 * (np.asarray(paving.box_lo) + np.asarray(paving.box_hi))
    pose.update({v: float(c) for v, c in zip(paving.variables, centre)})
    pose.update({k: float(v) for k, v in dict(section or {}).items()})
    return pose


def _sign_undecided_mask(paving, which):
    sh = paving.sheets
    if which not in sh or "box" not in sh or len(sh["box"]) == 0:
        return np.zeros(len(paving), bool)
    sg = np.asarray(sh[which])
    zero = np.any(sg.reshape(sg.shape[0], -1) == 0, axis=1)
    boxes = np.asarray(sh["box"])[zero]
    return np.bincount(boxes, minlength=len(paving)).astype(bool)


def plot_singular_curve(paving, ax=None, which="detA", section=None, coords=None,
                        color=None, label=None, legend=False):
    """Overlay the boxes where the sign of det A (or det B) is undecided on some sheet.

    These boxes enclose the singular set (det A = 0: parallel singularities; ``which="detB"``
    for serial ones) of the solution branches certified over them. Boxes without any sheet
    (outside, or undecided count) are not drawn: their singularities are unknown. Map with
    ``signs=True`` for a tight enclosure; without it the boxes are larger.

    Returns
    -------
    list of artists (one PolyCollection, possibly empty; the legend if asked for).
    """
    from matplotlib.collections import PolyCollection

    if which not in ("detA", "detB"):
        raise ValueError(f"which must be 'detA' or 'detB', got {which!r}")
    if color is None:
        color = PALETTE[which + "0"]
    jx, jy = plane_coords(paving, section, coords)
    if ax is None:
        ax = new_axes()
        label_axes(ax, paving, jx, jy, None)
    mask = section_mask(paving, section) & _sign_undecided_mask(paving, which)
    idx = np.nonzero(mask)[0]
    if label is None:
        label = f"det {which[-1]} = 0 possible"
    lo = paving.lower[idx][:, [jx, jy]]
    hi = paving.upper[idx][:, [jx, jy]]
    pc = PolyCollection(rectangles(lo, hi), facecolors=color, edgecolors="none",
                        linewidths=0.0, label=label, zorder=5)
    ax.add_collection(pc)
    artists = [pc]
    if legend:
        artists.append(add_legend(ax, artists))
    return artists


# --------------------------------------------------------------------------------------------
# det A (det B) sign classes
# --------------------------------------------------------------------------------------------

#: sign class codes of :func:`det_sign_classes`, in legend order, with their palette entry
SIGN_POS, SIGN_NEG, SIGN_BOTH, SIGN_UNDECIDED, SIGN_NONE, SIGN_OPEN, SIGN_UNKNOWN, \
    SIGN_PENDING = range(8)
_SIGN_KEYS = {SIGN_POS: "+", SIGN_NEG: "-", SIGN_BOTH: "+-", SIGN_UNDECIDED: "0",
              SIGN_NONE: "outside", SIGN_OPEN: "uncounted", SIGN_UNKNOWN: "undecided",
              SIGN_PENDING: "pending"}


def _sign_pairs_of(paving, which):
    """(N, 2) certified (n+, n-) per box, -1 where not certified: the numbers of certified
    solution branches with ``which`` > 0 and < 0. The same rule as
    :func:`intervalws.basic_regions` (``aspects._sign_pairs``): a box's sheets give the pair
    when they are all its solutions (count certified, one sheet per solution) and none has
    an undecided sign; the regions engine's ``sign_counts`` give it for boxes without
    sheets when they count this determinant."""
    N = len(paving)
    pairs = np.full((N, 2), -1, np.int64)
    sh = paving.sheets
    if which in sh and "box" in sh and len(sh["box"]):
        box = np.asarray(sh["box"], dtype=np.int64)
        sg = np.asarray(sh[which], dtype=np.int8).reshape(box.size, -1)[:, 0]
        npos = np.bincount(box[sg > 0], minlength=N)
        nneg = np.bincount(box[sg < 0], minlength=N)
        nzero = np.bincount(box[sg == 0], minlength=N)
        nall = np.bincount(box, minlength=N)
        ok = (paving.count >= 0) & (nzero == 0) & (nall == np.maximum(paving.count, 0))
        pairs[ok] = np.stack([npos, nneg], axis=1)[ok]
    else:
        ok = (paving.count == 0)
        pairs[ok] = 0
    sc = getattr(paving, "sign_counts", None)
    if sc is not None and paving.meta.get("sign_counts_of") == which:
        use = np.asarray(sc)[:, 0] >= 0
        pairs[use] = np.asarray(sc, dtype=np.int64)[use]
    pairs[(paving.count == 0) & (paving.status == OUTSIDE)] = 0
    return pairs


def det_sign_classes(paving, which="detA"):
    """Sign class of every box for the det A (or det B) figure, and the (n+, n-) pairs.

    Classes (codes ``SIGN_*`` of this module), from what the paving proves:

    - ``SIGN_POS`` "det A > 0 only": the count is certified and every solution has
      det A > 0 (pair (n+, 0), n+ >= 1); ``SIGN_NEG`` likewise "det A < 0 only";
    - ``SIGN_BOTH`` "both signs": certified solutions of each sign, none undecided; in a
      joint-space map these are the boxes where two aspects overlap in the joint space;
    - ``SIGN_UNDECIDED`` "det A sign undecided": some certified branch over the box has an
      enclosure of det A holding 0 (these boxes enclose the parallel singularities of the
      branches: the zero-straddling boxes; the same boxes as :func:`plot_singular_curve`);
    - ``SIGN_NONE`` "0 solutions" (outside);
    - ``SIGN_OPEN`` at least one solution but the count or the signs are not certified;
      ``SIGN_UNKNOWN`` undecided status; ``SIGN_PENDING`` pending.

    The pairs follow the rule of :func:`intervalws.basic_regions` (its ``pairs``), so a
    basic region's boxes all carry its (n+, n-) and one sign class.

    Returns
    -------
    (classes, pairs): ``(N,)`` int codes and ``(N, 2)`` certified (n+, n-), -1 where not
    certified.
    """
    if which not in ("detA", "detB"):
        raise ValueError(f"which must be 'detA' or 'detB', got {which!r}")
    pairs = _sign_pairs_of(paving, which)
    und = _sign_undecided_mask(paving, which)
    cls = np.full(len(paving), SIGN_OPEN, np.int8)
    cls[paving.status == UNDECIDED] = SIGN_UNKNOWN
    cls[paving.status == PENDING] = SIGN_PENDING
    good = pairs[:, 0] >= 0
    npos, nneg = pairs[:, 0], pairs[:, 1]
    cls[good & (npos == 0) & (nneg == 0)] = SIGN_NONE
    cls[good & (npos > 0) & (nneg == 0)] = SIGN_POS
    cls[good & (npos == 0) & (nneg > 0)] = SIGN_NEG
    cls[good & (npos > 0) & (nneg > 0)] = SIGN_BOTH
    cls[und] = SIGN_UNDECIDED
    return cls, pairs


def _sign_entry(which, code):
    key = _SIGN_KEYS[code]
    if key in ("+", "-", "+-", "0"):
        name = "det " + which[-1]
        colour = PALETTE[("detA" if key != "0" else which) + key]
        label = {"+": f"{name} > 0 only", "-": f"{name} < 0 only", "+-": "both signs",
                 "0": f"{name} sign undecided"}[key]
        return colour, label
    return PALETTE[key], PALETTE_LABELS[key]


def _pairs_text(pairs, limit=4):
    u = sorted({(int(a), int(b)) for a, b in pairs})
    text = ", ".join(f"({a}, {b})" for a, b in u[:limit])
    return text + (", ..." if len(u) > limit else "")


def plot_det_sign(paving, ax=None, which="detA", section=None, coords=None, legend=True,
                  equal=None, edges=None, units=None, pairs=None, annotate=None, geometry=None,
                  pose=None):
    """Draw the det A (or det B) sign of the certified solutions over a 2-D paving or section.

    Each box gets the colour of its class (see :func:`det_sign_classes`): det A > 0 only,
    det A < 0 only, both signs, det A sign undecided (an enclosure of det A holds 0 on some
    branch: the zero-straddling boxes, which enclose the singular curves), 0 solutions, count
    open, undecided, pending. The legend (title "det A sign") lists for the three certified
    classes the (n+, n-) pairs that occur, e.g. "both signs (n+, n-): (1, 1), (2, 2)", the
    numbers :func:`intervalws.basic_regions` reports for its regions (joint-space maps:
    DKP solutions per aspect; workspace maps: IKP branches).

    Parameters
    ----------
    paving : Paving with sheets (map with ``signs=True`` for tight sign enclosures)
    which : ``"detA"`` or ``"detB"``
    pairs : bool or None, list the (n+, n-) pairs in the legend (default: True)
    annotate : bool or None, write "(n+, n-)" on each face-connected region of constant
        certified pair (with at least 1 % of the drawn area; at most 40 labels). Default:
        for joint-space maps, where the sign classes alone say little (every region of a
        3-RPR slice has both signs) and the pairs are those of the basic regions
    section, coords, legend, equal, edges, units, geometry, pose : as :func:`plot_paving`

    Returns
    -------
    list of artists: one PolyCollection per class present (labelled), the region labels
    (Text) if any, then the legend.

    Examples
    --------
    >>> import intervalws as iw
    >>> p = iw.Paving.from_boxes([[0, 0], [1, 0]], [[1, 1], [2, 1]], variables=["a", "b"])
    >>> p.count[:] = [1, 2]
    >>> p.sheets = dict(box=np.array([0, 1, 1]), detA=np.array([1, 1, -1], np.int8))
    >>> [a.get_label() for a in plot_det_sign(p, pairs=False)[:-1]]
    ['det A > 0 only', 'both signs']
    """
    jx, jy = plane_coords(paving, section, coords)
    if ax is None:
        ax = new_axes()
    cls, prs = det_sign_classes(paving, which)
    idx = np.nonzero(section_mask(paving, section))[0]
    if edges is None:
        edges = idx.size < 3000
    classes = []
    for code in sorted(_SIGN_KEYS):
        sel = idx[cls[idx] == code]
        if not sel.size:
            continue
        colour, label = _sign_entry(which, code)
        if pairs is not False and code in (SIGN_POS, SIGN_NEG, SIGN_BOTH):
            label += " (n+, n-): " + _pairs_text(prs[sel])
        classes.append((label, colour, sel))
    artists, handles = _draw_classes(ax, paving, classes, jx, jy, edges)
    _finish_plane(paving, ax, (jx, jy), section, idx, equal, units, geometry, pose,
                  artists, handles)
    if annotate is None:
        annotate = paving.meta.get("kind") == "joint space"
    if annotate:
        artists += _annotate_pairs(paving, ax, idx, prs, jx, jy)
    if legend and handles:
        artists.append(legend_right(ax, handles, f"det {which[-1]} sign"))
    return artists


def _annotate_pairs(paving, ax, idx, prs, jx, jy, min_share=0.01, max_labels=40):
    """"(n+, n-)" on each face-connected region of constant certified pair."""
    from .connectivity import components
    if idx.size == 0:
        return []
    area = np.prod(paving.upper[:, [jx, jy]] - paving.lower[:, [jx, jy]], axis=1)
    total = float(area[idx].sum()) or 1.0
    drawn = np.zeros(len(paving), bool)
    drawn[idx] = True
    found = []
    for a, b in {(int(a), int(b)) for a, b in prs[idx] if a >= 0 and (a, b) != (0, 0)}:
        sel = drawn & (prs[:, 0] == a) & (prs[:, 1] == b)
        lab = components(paving, select=sel)
        for c in np.unique(lab[lab >= 0]):
            bx = np.nonzero(lab == c)[0]
            share = float(area[bx].sum()) / total
            if share >= min_share:
                # the region's box nearest to its area centroid (inside the region even
                # when the region is not convex)
                mid = 0.5 * (paving.lower[bx][:, [jx, jy]] + paving.upper[bx][:, [jx, jy]])
                g = (mid * area[bx, None]).sum(axis=0) / area[bx].sum()
                span = np.maximum(paving.box_hi[[jx, jy]] - paving.box_lo[[jx, jy]], 1e-300)
                k = bx[np.argmin((((mid - g) / span) ** 2).sum(axis=1))]
                found.append((share, a, b, k))
    found.sort(reverse=True)
    texts = []
    for share, a, b, k in found[:max_labels]:
        cx = 0.5 * (paving.lower[k, jx] + paving.upper[k, jx])
        cy = 0.5 * (paving.lower[k, jy] + paving.upper[k, jy])
        texts.append(ax.text(cx, cy, f"({a}+, {b}-)", ha="center", va="center",
                             fontsize="small", zorder=10,
                             bbox=dict(boxstyle="round,pad=0.2", fc="white", ec="none",
                                       alpha=0.85)))
    return texts


# --------------------------------------------------------------------------------------------
# robot geometry
# --------------------------------------------------------------------------------------------

_GEOMETRY_COLOR = "#111111"


def plot_geometry(geometry, ax, coords, section=None, label=True, pose=None):
    """Overlay a model's ``[geometry]`` on a 2-D pose-space drawing.

    Base points are drawn as labelled black triangles; prismatic guides as dashed lines
    (the segment ``point + q * direction`` over the joint's range when the guide names a
    joint, else a line across the axes); a guide perpendicular to the drawing plane is a
    marker. With ``pose``, the platform points are drawn where they are at that pose
    (labelled white circles joined by a thin line, see :func:`platform_points`). Points and
    guides are projected on the drawn coordinates: in a section of a 3-D workspace
    (``z = c``) a guide in the plane ``z = 0`` is shown where it projects. Nothing is drawn
    when ``coords`` are not both coordinates of the geometry's frame.

    Parameters
    ----------
    geometry : ``model.geometry`` (mapping with frame, base, platform, guides; optionally
        ``pose``, the model's pose names, which fixes the order of the rotation
        coordinates), or ``paving.meta["geometry"]``
    ax : the Axes of the drawing
    coords : the (horizontal, vertical) coordinate names of the drawing
    label : label the artists for a legend ("base points", "platform at ...", "prismatic
        guides")
    pose : mapping pose name -> value, the reference pose of the platform points (None:
        platform not drawn)

    Returns
    -------
    list of artists (empty when nothing applies).
    """
    geometry = dict(geometry or {})
    frame = list(geometry.get("frame") or ())
    if not frame or any(c not in frame for c in coords):
        return []
    jx, jy = (frame.index(c) for c in coords)
    artists = []
    base = geometry.get("base") or {}
    if base:
        pts = np.array([[float(v[jx]), float(v[jy])] for v in base.values()])
        artists += _points(ax, list(base), pts, "^", _GEOMETRY_COLOR,
                           "base points" if label else None)
    world = platform_points(geometry, pose) if pose is not None else None
    if world:
        pts = np.array([[v[jx], v[jy]] for v in world.values()])
        order = [v for v in geometry.get("pose") or () if v in pose]
        text = ", ".join(f"{k} = {float(pose[k]):.3g}"
                         for k in order + [k for k in pose if k not in order])
        (ln,) = ax.plot(np.r_[pts[:, 0], pts[:1, 0]], np.r_[pts[:, 1], pts[:1, 1]],
                        linewidth=1.0, color=_GEOMETRY_COLOR, zorder=7, label=None,
                        path_effects=_halo())
        artists.append(ln)
        artists += _points(ax, list(world), pts, "o", "white",
                           f"platform points at {text}" if label else None)
    artists += _guides(ax, geometry.get("guides") or {}, jx, jy, label)
    return artists


def platform_points(geometry, pose):
    """World coordinates of the ``platform`` points of ``geometry`` at ``pose``, or None.

    The platform frame is placed at the pose's ``frame`` coordinates and turned by its
    remaining pose coordinates (in the order of ``geometry["pose"]`` when given, else of
    ``pose``): none, a translation (five-bar: the end effector); with a 2-D frame and one
    more coordinate, a planar rotation by that angle
    (3-RPR, RPR-2PRR: ``B = (x, y) + R(alpha) b``); with a 3-D frame and four more, a unit
    quaternion, scalar first (3-RPS: ``B = P + R(q) b``), normalised. Any other pose
    (Euler angles, Cayley parameters, ...) is not guessed: None. None also when a
    coordinate is missing from ``pose`` or the quaternion is zero.

    Examples
    --------
    >>> g = dict(frame=("x", "y"), platform={"B1": (0, 0), "B2": (1, 0)},
    ...          pose=("x", "y", "a"))
    >>> pts = platform_points(g, dict(x=1, y=2, a=np.pi / 2))
    >>> {k: np.round(v, 12).tolist() for k, v in pts.items()}
    {'B1': [1.0, 2.0], 'B2': [1.0, 3.0]}
    """
    frame = list(geometry.get("frame") or ())
    plat = geometry.get("platform") or {}
    order = list(geometry.get("pose") or pose)
    rot = [v for v in order if v not in frame]
    if not plat or any(v not in pose for v in frame + rot):
        return None
    t = np.array([float(pose[v]) for v in frame])
    r = np.array([float(pose[v]) for v in rot])
    if not rot:
        R = np.eye(len(frame))
    elif len(frame) == 2 and len(rot) == 1:
        c, s = np.cos(r[0]), np.sin(r[0])
        R = np.array([[c, -s], [s, c]])
    elif len(frame) == 3 and len(rot) == 4 and np.linalg.norm(r) > 0:
        w, x, y, z = r / np.linalg.norm(r)
        R = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                      [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                      [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
    else:
        return None
    return {n: t + R @ np.array([float(c) for c in b]) for n, b in plat.items()}


def _halo():
    import matplotlib.patheffects as pe
    return [pe.withStroke(linewidth=3, foreground="white")]   # readable on dark boxes


def _points(ax, names, pts, marker, face, label):
    """Labelled markers (one Line2D) and their names."""
    (ln,) = ax.plot(pts[:, 0], pts[:, 1], linestyle="none", marker=marker, markersize=7,
                    color=_GEOMETRY_COLOR, markerfacecolor=face,
                    markeredgecolor="white" if face == _GEOMETRY_COLOR else _GEOMETRY_COLOR,
                    zorder=8, label=label, clip_on=False, path_effects=_halo())
    out = [ln]
    for name, (x, y) in zip(names, pts):
        out.append(ax.annotate(name, (x, y), xytext=(4, 4), textcoords="offset points",
                               fontsize="small", color=_GEOMETRY_COLOR, zorder=9,
                               annotation_clip=False, path_effects=_halo()))
    return out


def _guides(ax, guides, jx, jy, label):
    """Prismatic guides: dashed segments over the joint range, markers when
    perpendicular to the drawing."""
    artists = []
    first = True
    for name, g in guides.items():
        p = np.array([float(v) for v in g["point"]])
        d = np.array([float(v) for v in g["direction"]])
        p2, d2 = p[[jx, jy]], d[[jx, jy]]
        lab = "prismatic guides" if (label and first) else None
        if np.allclose(d2, 0.0):
            (ln,) = ax.plot([p2[0]], [p2[1]], linestyle="none", marker="o", markersize=6,
                            markerfacecolor="none", markeredgecolor=_GEOMETRY_COLOR,
                            markeredgewidth=1.5, zorder=8, label=lab, path_effects=_halo())
        else:
            rng = g.get("range")
            if rng is not None:
                t = np.array([float(rng[0]), float(rng[1])])
            else:
                t = np.array([-1e6, 1e6])
            seg = p2[None, :] + t[:, None] * d2[None, :]
            (ln,) = ax.plot(seg[:, 0], seg[:, 1], linestyle=(0, (4, 2)), linewidth=1.4,
                            color=_GEOMETRY_COLOR, zorder=8, label=lab, path_effects=_halo())
        artists.append(ln)
        first = False
        at = p2 if np.allclose(d2, 0.0) else _visible_middle(ax, seg)
        if at is not None:
            artists.append(ax.annotate(name, tuple(at), xytext=(4, 4),
                                       textcoords="offset points", fontsize="small",
                                       color=_GEOMETRY_COLOR, zorder=9,
                                       path_effects=_halo()))
    return artists


def _visible_middle(ax, seg):
    """Middle of the part of the segment ``seg`` (2 x 2) inside the axes limits, or None."""
    (x0, x1), (y0, y1) = sorted(ax.get_xlim()), sorted(ax.get_ylim())
    a, b = seg
    d = b - a
    t0, t1 = 0.0, 1.0
    for k, (lo, hi) in enumerate(((x0, x1), (y0, y1))):
        if d[k] == 0.0:
            if not lo <= a[k] <= hi:
                return None
            continue
        u, v = sorted(((lo - a[k]) / d[k], (hi - a[k]) / d[k]))
        t0, t1 = max(t0, u), min(t1, v)
    if t0 > t1:
        return None
    return a + 0.5 * (t0 + t1) * d


def plot_volumes(paving, ax=None):
    """Horizontal bar chart of the volume of each class (counts, undecided, pending).

    Returns the list of bar containers' patches and text labels.
    """
    if ax is None:
        ax = new_axes(figsize=(6.4, 3.2))
    rows = volume_rows(paving)
    labels = [r["label"] for r in rows]
    vols = [r["volume"] for r in rows]
    total = max(float(np.prod(paving.box_hi - paving.box_lo)), 1e-300)
    ypos = np.arange(len(rows))[::-1]
    bars = ax.barh(ypos, vols, color=[r["color"] for r in rows], edgecolor="#666666",
                   linewidth=0.5)
    ax.set_yticks(ypos, labels)
    word = problem_word(paving)
    ax.set_xlabel("volume (product of the box widths in " + ", ".join(paving.variables) + ")")
    ax.set_title(f"volume per class{' (' + word + ' solutions)' if word else ''}",
                 fontsize="medium")
    vmax = max(vols) if vols and max(vols) > 0 else 1.0
    ax.set_xlim(0, vmax * 1.3)
    texts = [ax.text(v + 0.01 * vmax, y, f"{v:.4g} ({100 * v / total:.1f} %)",
                     va="center", fontsize="small") for v, y in zip(vols, ypos)]
    return list(bars) + texts


def volume_rows(paving):
    """[{label, volume, boxes, color}] per class: each certified count, the inside boxes with
    an undecided count, undecided, pending. The volumes add up to the paved box."""
    v = paving.box_volumes()
    rows = []
    cnt, st = paving.count, paving.status
    for k in np.unique(cnt[cnt >= 0]):
        m = cnt == k
        rows.append(dict(label=solutions_label(int(k)), count=int(k), volume=float(v[m].sum()),
                         boxes=int(m.sum()), color=count_color(k)))
    for label, color, m in (("at least 1 (count undecided)", UNCOUNTED_COLOR,
                             (cnt < 0) & (st == INSIDE)),
                            ("undecided", UNDECIDED_COLOR, (cnt < 0) & (st == UNDECIDED)),
                            ("pending", PENDING_COLOR, (cnt < 0) & (st == PENDING))):
        if m.any():
            rows.append(dict(label=label, count=None, volume=float(v[m].sum()),
                             boxes=int(m.sum()), color=color))
    return rows


# --------------------------------------------------------------------------------------------
