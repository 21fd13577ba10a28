"""Figures beyond the 2-D box drawings of :mod:`intervalws.plotting`: the 3-D view of a
3-D paving, accuracy and condition-number maps (:mod:`intervalws.accuracy`), certified cusp
points (:func:`intervalws.cusps`), characteristic surfaces per det A sign
(:func:`intervalws.characteristic_surfaces`). An optional layer; ``intervalws.plotting`` re-exports
every public name, so ``from intervalws.plotting import plot_boxes_3d`` keeps working.
"""

import numpy as np

from .boxes import UNDECIDED
from .plotting_base import (PALETTE, STATUS_LABELS, STATUS_ORDER, UNDECIDED_COLOR,
                            SINGULAR_COLOR, axis_label, box_classes, legend_right,
                            new_axes, problem_word, rectangles, units_of)

__all__ = ["plot_boxes_3d", "plot_accuracy_map", "plot_cusps", "plot_cusp_curves",
           "plot_characteristic"]


# --------------------------------------------------------------------------------------------
# 3-D rendering
# --------------------------------------------------------------------------------------------

# faces of the unit cube: (dimension, side), vertex order, brightness (light from above)
_FACES = [(0, 0, 0.70), (0, 1, 0.88), (1, 0, 0.62), (1, 1, 0.78), (2, 0, 0.55), (2, 1, 1.0)]


def _visible_faces(lo, hi):
    """(box, face number) pairs of the faces not shared with another drawn box.

    Faces of neighbouring boxes of a paving are bit-identical when the boxes have the same
    extent along the face, so an exact match of (dimension, position, extent) finds them.
    A face only partly covered by smaller neighbours is kept (drawn, hidden behind them).
    """
    n = lo.shape[0]
    keys = []
    for f, (k, side, _) in enumerate(_FACES):
        o = [j for j in range(3) if j != k]
        pos = hi[:, k] if side else lo[:, k]
        keys.append(np.column_stack([np.full(n, k, float), pos, lo[:, o], hi[:, o]]))
    keys = np.concatenate(keys)
    _, inv, cnt = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
    visible = cnt[inv.ravel()] == 1
    face = np.repeat(np.arange(6), n)
    box = np.tile(np.arange(n), 6)
    return box[visible], face[visible]


def _face_polygons(lo, hi, box, face):
    polys = np.empty((box.size, 4, 3))
    for f, (k, side, _) in enumerate(_FACES):
        m = face == f
        if not m.any():
            continue
        b = box[m]
        a, c = [j for j in range(3) if j != k]
        pts = np.empty((b.size, 4, 3))
        pts[:, :, k] = (hi if side else lo)[b, k][:, None]
        pts[:, :, a] = np.stack([lo[b, a], hi[b, a], hi[b, a], lo[b, a]], 1)
        pts[:, :, c] = np.stack([lo[b, c], lo[b, c], hi[b, c], hi[b, c]], 1)
        polys[m] = pts
    return polys


def plot_boxes_3d(paving, ax=None, select=None, color=None, max_boxes=20000, alpha=1.0,
                  legend=True, seed=0, shell=False, shell_alpha=0.12, title=None, units=None):
    """3-D rendering of the outer faces of some boxes of a 3-D paving (mplot3d).

    Parameters
    ----------
    paving : Paving with three coordinates
    ax : a 3-D Axes (``projection="3d"``), optional
    select : boolean mask over the boxes, or a status name (``"inside"``, ``"undecided"``,
        ...); default: the inside boxes
    color : one matplotlib colour for all boxes, or None to colour by certified count
    max_boxes : at most this many boxes are drawn: faces shared by two drawn boxes are dropped
        first, then the boxes with a visible face are subsampled (fixed ``seed``) if needed
    alpha : face opacity
    shell : also draw the outer faces of the undecided boxes, translucent (opacity
        ``shell_alpha``, the undecided colour, no shading): the boundary layer that the map
        could not decide at its eps, around the selected boxes
    title : str, or None for an automatic title ("inside boxes by certified IKP count,
        undecided shell translucent"), or False for none
    units : mapping variable -> unit for the axis labels (default ``paving.meta["units"]``)

    Returns
    -------
    list of artists: one Poly3DCollection per colour class, then the translucent shell (if
    drawn), then the legend if drawn.
    """
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection
    from matplotlib.colors import to_rgba
    from matplotlib.patches import Patch

    if len(paving.variables) != 3:
        raise ValueError(f"plot_boxes_3d needs a 3-D paving, got {paving.variables}; use "
                         f"plot_paving for 2-D ones")
    if ax is None:
        ax = new_axes(projection="3d")
    if select is None:
        select = "inside"
    what = select if isinstance(select, str) else "selected"
    mask = _select_mask(paving, select)
    idx = np.nonzero(mask)[0]
    lo, hi = paving.lower[idx], paving.upper[idx]
    box, face = _subsample(*_visible_faces(lo, hi), idx.size, max_boxes, seed)
    if color is None:
        classes = box_classes(paving, idx, "count")
        pos = np.full(len(paving), -1)
        pos[idx] = np.arange(idx.size)
        groups = [(label, c, pos[sel]) for label, c, sel in classes]
    else:
        groups = [(None, color, np.arange(idx.size))]
    shade = np.array([s for _, _, s in _FACES])
    artists, handles = [], []
    for label, c, members in groups:
        m = np.isin(box, members)
        if not m.any():
            continue
        polys = _face_polygons(lo, hi, box[m], face[m])
        rgba = np.array(to_rgba(c, alpha))
        fc = np.repeat(rgba[None, :], polys.shape[0], 0)
        fc[:, :3] *= shade[face[m]][:, None]
        pc = Poly3DCollection(polys, facecolors=fc, edgecolors="none", linewidths=0.0,
                              label=label, zorder=2)
        ax.add_collection3d(pc)
        artists.append(pc)
        if label is not None:
            handles.append(Patch(facecolor=c, edgecolor="#888888", linewidth=0.5,
                                 label=label))
    if shell:
        drawn = _draw_shell(ax, paving, mask, max_boxes, seed, shell_alpha)
        if drawn is not None:
            artists.append(drawn[0])
            handles.append(drawn[1])
    _style_axes_3d(ax, paving, units)
    if title is None:
        word = problem_word(paving)
        title = (f"{what} boxes" + (f" by certified {word} count" if color is None
                                    else "")
                 + (", undecided shell translucent" if shell else ""))
    if title:
        ax.set_title(title, fontsize="medium")
    if legend and handles:
        word = problem_word(paving)
        # inside the axes, upper left: a free corner of the default 3-D view (a legend
        # outside a 3-D axes is clipped by the layout engine)
        artists.append(ax.legend(handles=handles, title=f"{word} solutions" if word
                                 else "solutions", loc="upper left", fontsize="small",
                                 title_fontsize="small", framealpha=0.9))
    return artists


def _select_mask(paving, select):
    """The boxes of ``select`` (a status name or a boolean mask) as a mask."""
    if isinstance(select, str):
        names = {STATUS_LABELS[s].split(" ")[0]: s for s in STATUS_ORDER}
        if select not in names:
            raise ValueError(f"select must be a mask or one of {sorted(names)}, got "
                             f"{select!r}")
        return paving.status == names[select]
    mask = np.asarray(select, bool)
    if mask.shape != (len(paving),):
        raise ValueError(f"select mask must have shape ({len(paving)},), got {mask.shape}")
    return mask


def _subsample(box, face, n, max_boxes, seed):
    """The visible faces (box, face) of at most ``max_boxes`` of the ``n`` boxes: the boxes
    with a visible face are subsampled (fixed ``seed``) when there are more."""
    keep = np.unique(box)
    if keep.size <= max_boxes:
        return box, face
    chosen = np.zeros(n, bool)
    chosen[np.random.default_rng(seed).choice(keep, size=max_boxes, replace=False)] = True
    m = chosen[box]
    return box[m], face[m]


def _draw_shell(ax, paving, mask, max_boxes, seed, alpha):
    """The outer faces of the undecided boxes not in ``mask``, translucent, under the drawn
    boxes: (collection, legend patch), or None when there is none."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection
    from matplotlib.colors import to_rgba
    from matplotlib.patches import Patch
    und = np.nonzero(paving.status == UNDECIDED)[0]
    und = und[~mask[und]]
    if not und.size:
        return None
    ulo, uhi = paving.lower[und], paving.upper[und]
    ub, uf = _subsample(*_visible_faces(ulo, uhi), und.size, max_boxes, seed + 1)
    # drawn first, under the selected boxes: mplot3d sorts whole collections, so a shell
    # sorted in front would tint every box behind it
    ax.computed_zorder = False
    pc = Poly3DCollection(_face_polygons(ulo, uhi, ub, uf),
                          facecolors=[to_rgba(UNDECIDED_COLOR, alpha)], edgecolors="none",
                          linewidths=0.0, label="undecided (translucent)", zorder=0.5)
    ax.add_collection3d(pc)
    return pc, Patch(facecolor=to_rgba(UNDECIDED_COLOR, 0.35), edgecolor="#888888",
                     linewidth=0.5, label="undecided (translucent)")


def _style_axes_3d(ax, paving, units):
    """Limits of the paved box, labels with units, few ticks, box aspect."""
    from matplotlib.ticker import MaxNLocator
    units = units_of(paving, units)
    for j, setlim in enumerate((ax.set_xlim, ax.set_ylim, ax.set_zlim)):
        setlim(paving.box_lo[j], paving.box_hi[j])
    ax.set_xlabel(axis_label(paving.variables[0], units))
    ax.set_ylabel(axis_label(paving.variables[1], units))
    ax.set_zlabel(axis_label(paving.variables[2], units))
    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):   # few ticks: no clash at the corners
        axis.set_major_locator(MaxNLocator(nbins=4))
    ax.tick_params(labelsize="small")
    try:
        ax.set_box_aspect(tuple(paving.box_hi - paving.box_lo), zoom=0.9)
    except TypeError:                       # matplotlib < 3.6 has no zoom
        ax.set_box_aspect(tuple(paving.box_hi - paving.box_lo))


# --------------------------------------------------------------------------------------------
# accuracy and condition-number maps (intervalws.accuracy)
# --------------------------------------------------------------------------------------------

def plot_accuracy_map(amap, ax=None, section=None, which=None, log=True, cmap="viridis",
                      vmax=None):
    """Draw an :class:`intervalws.AccuracyMap` (certified pose-error bound per piece) or an
    :class:`intervalws.ConditionMap` (certified upper bound of kappa_F per piece) on a 2-D
    section, with a colour bar naming the quantity and its unit.

    Pieces without a finite bound (near a singularity) are drawn black; the section picks the
    pieces cut by it (``lower <= value < upper``).

    Parameters
    ----------
    amap : AccuracyMap or ConditionMap
    section : dict fixing all pose coordinates but two, e.g. ``{"z": 0.0}``
    which : AccuracyMap: ``"bound"`` (default), ``"rss"`` or ``"linear"``; ConditionMap:
        ``"hi"`` (default), ``"lo"``, or ``"threshold"`` (pieces proved kappa_F <= threshold,
        proved above it, undecided: a legend instead of a colour bar)
    log : logarithmic colour scale
    vmax : clip the colour scale (default: the largest finite value drawn)

    Returns
    -------
    list of artists: the PolyCollection of finite values, the one of unbounded pieces (if any)
    and the colour bar.

    Examples
    --------
    >>> import numpy as np
    >>> from types import SimpleNamespace
    >>> m = SimpleNamespace(lower=np.array([[0., 0, 0]]), upper=np.array([[1., 1, 1]]),
    ...                     piece_bound=np.array([1e-5]), units="mm", axes=["x", "y", "z"],
    ...                     paving=SimpleNamespace(variables=["x", "y", "z"]))
    >>> arts = plot_accuracy_map(m, section={"z": 0.5})
    >>> arts[-1].ax.get_ylabel()
    'certified pose-error bound (mm)'
    """
    from matplotlib.collections import PolyCollection
    from matplotlib.colors import LogNorm, Normalize

    variables = list(amap.paving.variables)
    if hasattr(amap, "piece_bound"):
        which = which or "bound"
        values = {"bound": amap.piece_bound, "rss": getattr(amap, "piece_rss", None),
                  "linear": getattr(amap, "piece_linear", None)}.get(which)
        if values is None:
            raise ValueError(f"which must be 'bound', 'rss' or 'linear', got {which!r}")
        label = {"bound": "certified pose-error bound",
                 "rss": "seed 001 first-order error (rss, upper end)",
                 "linear": "linearized worst-case error"}[which] + f" ({amap.units})"
    else:
        which = which or "hi"
        if which not in ("hi", "lo", "threshold"):
            raise ValueError(f"which must be 'hi', 'lo' or 'threshold', got {which!r}")
        if which == "threshold":
            return _plot_threshold(amap, ax, section)
        values = amap.piece_hi if which == "hi" else amap.piece_lo
        label = ("upper" if which == "hi" else "lower") + \
            " bound of kappa_F(J) (dimensionless, 1 = isotropic)"
    fixed, (jx, jy), mask = _piece_section(amap, section)
    if ax is None:
        ax = new_axes()
    lo, hi, val = amap.lower[mask][:, [jx, jy]], amap.upper[mask][:, [jx, jy]], values[mask]
    fin = np.isfinite(val)
    artists = []
    top = vmax if vmax is not None else (float(val[fin].max()) if fin.any() else 1.0)
    bot = float(val[fin].min()) if fin.any() else top / 10
    if bot >= top:
        bot = top / 2 if top > 0 else top - 1
    norm = LogNorm(vmin=bot, vmax=top) if (log and bot > 0) else Normalize(vmin=bot, vmax=top)
    pc = PolyCollection(rectangles(lo[fin], hi[fin]), array=np.minimum(val[fin], top),
                        cmap=cmap, norm=norm, edgecolors="none", linewidths=0.0)
    ax.add_collection(pc)
    artists.append(pc)
    if (~fin).any():
        pk = PolyCollection(rectangles(lo[~fin], hi[~fin]), facecolors=SINGULAR_COLOR,
                            edgecolors="none", label="no finite bound (singularity)")
        ax.add_collection(pk)
        artists.append(pk)
    if fin.any() or (~fin).any():
        allx = np.concatenate([lo[:, 0], hi[:, 0]])
        ally = np.concatenate([lo[:, 1], hi[:, 1]])
        ax.set_xlim(allx.min(), allx.max())
        ax.set_ylim(ally.min(), ally.max())
    ax.set_xlabel(variables[jx])
    ax.set_ylabel(variables[jy])
    ax.set_aspect("equal", adjustable="box")
    if fixed:
        ax.set_title(", ".join(f"{k} = {float(v):.4g}" for k, v in fixed.items()),
                     fontsize="medium")
    cb = ax.figure.colorbar(pc, ax=ax)
    cb.set_label(label)
    artists.append(cb)
    return artists


def _piece_section(amap, section):
    """(fixed values, (jx, jy) the two drawn coordinates, mask of the pieces cut by the
    section ``lower <= value < upper``) of an accuracy or condition map."""
    variables = list(amap.paving.variables)
    fixed = dict(section or {})
    for name in fixed:
        if name not in variables:
            raise ValueError(f"section names {name!r}, not one of {variables}")
    free = [j for j, v in enumerate(variables) if v not in fixed]
    if len(free) != 2:
        raise ValueError(f"a 2-D drawing needs two free coordinates; fix all but two of "
                         f"{variables} with section={{name: value}}")
    mask = np.ones(len(amap.lower), bool)
    for name, v in fixed.items():
        j = variables.index(name)
        mask &= (amap.lower[:, j] <= float(v)) & (float(v) < amap.upper[:, j])
    return fixed, tuple(free), mask


def _plot_threshold(cmap_, ax, section):
    """ConditionMap pieces in three classes against its threshold (see plot_accuracy_map)."""
    from matplotlib.collections import PolyCollection
    from matplotlib.patches import Patch
    variables = list(cmap_.paving.variables)
    _, (jx, jy), mask = _piece_section(cmap_, section)
    if ax is None:
        ax = new_axes()
    thr = cmap_.threshold
    lo, hi = cmap_.lower[mask][:, [jx, jy]], cmap_.upper[mask][:, [jx, jy]]
    klo, khi = cmap_.piece_lo[mask], cmap_.piece_hi[mask]
    classes = [(f"kappa_F <= {thr:g} (proved)", "#009E73", khi <= thr),
               (f"kappa_F > {thr:g} (proved)", "#CC79A7", klo > thr),
               ("undecided", UNDECIDED_COLOR, ~(khi <= thr) & ~(klo > thr))]
    artists, handles = [], []
    for label, color, sel in classes:
        pc = PolyCollection(rectangles(lo[sel], hi[sel]), facecolors=color, label=label,
                            edgecolors="none")
        ax.add_collection(pc)
        artists.append(pc)
        handles.append(Patch(facecolor=color, label=label))
    if lo.size:
        ax.set_xlim(min(lo[:, 0].min(), hi[:, 0].min()), max(lo[:, 0].max(), hi[:, 0].max()))
        ax.set_ylim(min(lo[:, 1].min(), hi[:, 1].min()), max(lo[:, 1].max(), hi[:, 1].max()))
    ax.set_xlabel(variables[jx])
    ax.set_ylabel(variables[jy])
    ax.set_aspect("equal", adjustable="box")
    artists.append(legend_right(ax, handles, "condition number"))
    return artists


def plot_cusps(cusps, ax=None, coords=None, label=True, annotate=False, **kwargs):
    """Mark certified cusp points (an :func:`intervalws.cusps` result) on a joint slice.

    Each cusp is drawn at the midpoint of its enclosure (width <= 1e-9: far below a
    pixel) as a white star with a black edge (black: a singular configuration).

    Parameters
    ----------
    cusps : CuspResult
    ax : matplotlib Axes, optional
    coords : the two coordinates (horizontal, vertical); default the two free joints. On a
        3-D axes (``projection="3d"``, e.g. from :func:`plot_cusp_curves`): three
        coordinates, default the first three variables (the joints)
    label : bool, label the artist "cusp (certified)" for a legend
    annotate : bool, write the cusp number next to each marker
    kwargs : passed to ``ax.scatter``

    Returns
    -------
    list of artists: the PathCollection, then the annotations.

    Examples
    --------
    >>> import numpy as np
    >>> from types import SimpleNamespace
    >>> c = SimpleNamespace(variables=("rho1", "rho2", "rho3"), slice={"rho1": 1.0},
    ...                     mid=np.array([[1.0, 2.0, 3.0]]))
    >>> plot_cusps(c)[0].get_label()
    'cusp (certified)'
    """
    three = getattr(ax, "name", "") == "3d"       # a 3-D joint view: three coordinates
    if coords is None:
        coords = ([v for v in cusps.variables][:3] if three else
                  [v for v in cusps.variables if v not in cusps.slice][:2])
    jx, jy = (cusps.variables.index(c) for c in coords[:2])
    if ax is None:
        ax = new_axes()
    style = dict(marker="*", s=160, facecolors="white", edgecolors="black", linewidths=1.2,
                 zorder=5)
    style.update(kwargs)
    mid = cusps.mid
    if three:
        jz = cusps.variables.index(coords[2])
        art = ax.scatter(mid[:, jx], mid[:, jy], mid[:, jz], depthshade=False,
                         label="cusp (certified)" if label else None, **style)
        return [art]
    art = ax.scatter(mid[:, jx], mid[:, jy], label="cusp (certified)" if label else None,
                     **style)
    out = [art]
    if annotate:
        for i, (a, b) in enumerate(zip(mid[:, jx], mid[:, jy])):
            out.append(ax.annotate(str(i + 1), (a, b), textcoords="offset points",
                                   xytext=(6, 6), fontsize=8))
    return out


def plot_cusp_curves(curves, ax=None, joints=None, alpha=0.9, max_boxes=20000, legend=True):
    """3-D joint view of an enclosure of cusp curves (``iw.cusps`` in curve mode): the boxes
    projected to three joints, one colour per connected piece (``curves.piece``).

    The union of the drawn boxes contains the joint projection of every cusp; two colours
    are pieces proven disjoint (see :class:`intervalws.cusps.CuspCurves`). Add the cusps of
    slices with ``plot_cusps(result, ax=ax)`` on the same 3-D axes.

    Returns the list of artists (one Poly3DCollection per piece, then the legend).
    """
    from matplotlib import colormaps
    from matplotlib.patches import Patch
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection
    joints = list(joints or curves.variables[:3])
    if len(joints) != 3:
        raise ValueError(f"joints: expected three coordinates, got {joints!r}")
    if ax is None:
        from matplotlib.figure import Figure
        ax = Figure(figsize=(7, 6)).add_subplot(projection="3d")
    lo, hi = curves.joint_boxes(joints)
    cmap = colormaps["tab10"]
    artists, handles = [], []
    ax.computed_zorder = False
    for p in range(curves.pieces):
        idx = np.flatnonzero(curves.piece == p)[:max_boxes]
        box, face = _visible_faces(lo[idx], hi[idx])
        rgba = cmap(p % 10)
        pc = Poly3DCollection(_face_polygons(lo[idx], hi[idx], box, face),
                              facecolors=[rgba[:3] + (alpha,)], edgecolors="none")
        ax.add_collection3d(pc)
        artists.append(pc)
        handles.append(Patch(facecolor=rgba, label=f"piece {p + 1} ({idx.size} boxes)"))
    if len(curves):
        for j, setlim in enumerate((ax.set_xlim, ax.set_ylim, ax.set_zlim)):
            setlim(lo[:, j].min(), hi[:, j].max())
    for j, setlab in enumerate((ax.set_xlabel, ax.set_ylabel, ax.set_zlabel)):
        setlab(joints[j])
    if legend and handles:
        artists.append(ax.legend(handles=handles, loc="upper left", fontsize="small",
                                 title="cusp curves (enclosure)", title_fontsize="small"))
    return artists


# --------------------------------------------------------------------------------------------
# characteristic surfaces per det A sign (intervalws.characteristic)
# --------------------------------------------------------------------------------------------

_SIGN_STYLE = {1: ("detA+", "det A > 0"), -1: ("detA-", "det A < 0")}


def plot_characteristic(char, ax=None, space="joint", sign=None, coords=None, alpha=0.6,
                        legend=True, max_boxes=20000):
    """Draw the enclosures of the characteristic surfaces of each det A sign
    (:func:`intervalws.characteristic_surfaces`, per-sign split) in the joint space, the
    workspace or the configuration space.

    The union of the boxes of one colour plus the black boxes (det A sign undecided: they
    belong to both signs' sets) covers the characteristic surfaces of every aspect of that
    sign (:meth:`CharacteristicSets.surface`); boxes are projected to the drawn coordinates
    and may overlap. In the joint space the boxes are those of the singularity projection,
    coloured by the signs of the configurations above them
    (:meth:`CharacteristicSets.classes`).

    Parameters
    ----------
    char : CharacteristicSets (from a model)
    ax : matplotlib Axes, optional; a 3-D axes (``projection="3d"``) draws three coordinates
    space : "joint", "workspace" or "configuration"
    sign : +1, -1 or None (both)
    coords : the drawn coordinates of that space (default its first two, or three on 3-D)
    alpha : face opacity (overlapping boxes of the two signs stay visible)
    legend : a legend (outside the axes in 2-D) with the number of boxes of each class
    max_boxes : at most this many boxes per class are drawn, an even subsample (then the
        drawing no longer shows the whole enclosure; the legend still counts every box)

    Returns
    -------
    list of artists (the collections, then the legend).
    """
    names = {"joint": char.joints, "workspace": char.pose}.get(space, char.variables)
    three = getattr(ax, "name", "") == "3d"
    coords = list(coords or names[:3 if three else 2])
    idx = [names.index(c) for c in coords]
    if ax is None:
        ax = new_axes()
    lo, hi, code = char.classes(space)
    joint = space == "joint"
    classes = []
    for s in ((1, -1) if sign is None else (sign,)):
        key, text = _SIGN_STYLE[s]
        what = (f"above it configurations of {text} only" if joint else
                f"characteristic surface, aspects with {text}")
        classes.append((code == s, PALETTE[key], f"{what} ({np.sum(code == s)} boxes)"))
    what = "both signs" if joint else "det A sign undecided: both"
    classes.append((code == 0, PALETTE["detA0"], f"{what} ({np.sum(code == 0)} boxes)"))
    artists, handles = [], []
    for z, (sel, color, label) in enumerate(classes):
        pick = np.flatnonzero(sel)
        if pick.size > max_boxes:           # an even subsample (the legend counts them all)
            pick = pick[np.linspace(0, pick.size - 1, max_boxes).astype(np.int64)]
        blo, bhi = lo[pick][:, idx], hi[pick][:, idx]
        if three:
            art, patch = _draw_boxes_3d(ax, blo, bhi, color, alpha, label)
        else:
            art, patch = _draw_boxes_2d(ax, blo, bhi, _rgba(color, alpha), label, z)
        artists.append(art)
        handles.append(patch)
    labs = [ax.set_xlabel, ax.set_ylabel] + ([ax.set_zlabel] if three else [])
    lims = [ax.set_xlim, ax.set_ylim] + ([ax.set_zlim] if three else [])
    for j, (setlab, setlim) in enumerate(zip(labs, lims)):
        setlab(coords[j])
        if len(lo):
            setlim(lo[:, idx[j]].min(), hi[:, idx[j]].max())
    if legend:
        title = ("singularity projection (enclosure)" if joint else
                 "characteristic surfaces (outer enclosure)")
        artists.append(ax.legend(handles=handles, loc="upper left", fontsize="small",
                                 title=title, title_fontsize="small") if three else
                       legend_right(ax, handles, title))
    return artists


def _rgba(color, alpha):
    from matplotlib.colors import to_rgba
    return to_rgba(color, alpha)


def _draw_boxes_2d(ax, lo, hi, rgba, label, z):
    """Boxes as one PolyCollection edged in their own colour (0.4 pt: boxes thinner than a
    pixel stay visible; the drawing only grows)."""
    from matplotlib.collections import PolyCollection
    from matplotlib.patches import Patch
    pc = PolyCollection(rectangles(lo, hi), facecolors=[rgba], edgecolors=[rgba],
                        linewidths=0.4, label=label, zorder=1 + 0.01 * z)
    ax.add_collection(pc)
    return pc, Patch(facecolor=rgba, edgecolor="#888888", linewidth=0.5, label=label)


def _draw_boxes_3d(ax, lo, hi, color, alpha, label):
    from matplotlib.patches import Patch
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection
    box, face = _visible_faces(lo, hi)
    pc = Poly3DCollection(_face_polygons(lo, hi, box, face), facecolors=[_rgba(color, alpha)],
                          edgecolors="none", label=label)
    ax.add_collection3d(pc)
    return pc, Patch(facecolor=_rgba(color, alpha), edgecolor="#888888", linewidth=0.5,
                     label=label)
