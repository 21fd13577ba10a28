"""Export pavings to other tools: Wavefront OBJ (3-D viewers) and CSV (spreadsheets, pandas).

Examples
--------
>>> import intervalws as iw, tempfile, os
>>> p = iw.Paving.from_boxes([[0, 0, 0]], [[1, 2, 3]], variables=["x", "y", "z"])
>>> d = tempfile.mkdtemp()
>>> to_obj(p, os.path.join(d, "ws.obj"))
1
>>> to_csv(p, os.path.join(d, "ws.csv"))
1
"""

import csv
import json
import numbers

import numpy as np

from .paving import INSIDE, OUTSIDE, UNDECIDED, PENDING

__all__ = ["to_obj", "to_csv", "aspects_to_csv"]

STATUS_TEXT = {INSIDE: "inside", OUTSIDE: "outside", UNDECIDED: "undecided",
               PENDING: "pending"}

# cube vertex k has coordinate j at the upper bound iff bit j of k is set
_CUBE_FACES = [(0, 4, 6, 2), (1, 3, 7, 5),      # x = lo, x = hi   (counterclockwise seen
               (0, 1, 5, 4), (2, 6, 7, 3),      # y = lo, y = hi    from outside: outward
               (0, 2, 3, 1), (4, 5, 7, 6)]      # z = lo, z = hi    normals)


def _selection(paving, select):
    if select is None:
        return np.nonzero(paving.status == INSIDE)[0]
    if isinstance(select, str):
        names = {v: k for k, v in STATUS_TEXT.items()}
        if select == "all":
            return np.arange(len(paving))
        if select not in names:
            raise ValueError(f"select must be a mask, 'all' or one of {sorted(names)}, got "
                             f"{select!r}")
        return np.nonzero(paving.status == names[select])[0]
    mask = np.asarray(select)
    if mask.dtype == bool:
        if mask.shape != (len(paving),):
            raise ValueError(f"select mask must have shape ({len(paving)},), got {mask.shape}")
        return np.nonzero(mask)[0]
    return mask.astype(np.int64).ravel()


def _group_name(status, count):
    if count >= 0:
        return f"count_{count}"
    return STATUS_TEXT.get(int(status), "unknown")


def to_obj(paving, path, select=None):
    """Write boxes as a Wavefront OBJ mesh: cubes for 3-D pavings, flat quads (z = 0) for
    2-D ones. One group (``g count_2``, ``g undecided``, ...) per class, so viewers such as
    Blender or MeshLab can show or hide classes.

    Parameters
    ----------
    paving : Paving with 2 or 3 coordinates
    path : output file
    select : boolean mask, array of box indices, a status name, or ``"all"``; default:
        the inside boxes

    Returns
    -------
    int, the number of boxes written.
    """
    d = len(paving.variables)
    if d not in (2, 3):
        raise ValueError(f"to_obj needs a 2-D or 3-D paving, got {d} coordinates "
                         f"{paving.variables}")
    idx = _selection(paving, select)
    lo, hi = paving.lower[idx], paving.upper[idx]
    keys = [_group_name(s, c) for s, c in zip(paving.status[idx], paving.count[idx])]
    order = sorted(range(idx.size), key=lambda i: keys[i])
    nv = 8 if d == 3 else 4
    with open(path, "w", encoding="utf-8") as f:
        f.write(f"# intervalws paving of {paving.meta.get('model', '?')} "
                f"({paving.meta.get('kind', '')}), {idx.size} boxes\n")
        f.write(f"# axes: {', '.join(paving.variables)}{', 0' if d == 2 else ''}\n")
        current = None
        for n, i in enumerate(order):
            if keys[i] != current:
                current = keys[i]
                f.write(f"g {current}\n")
            if d == 3:
                verts = [(hi[i, 0] if k & 1 else lo[i, 0], hi[i, 1] if k & 2 else lo[i, 1],
                          hi[i, 2] if k & 4 else lo[i, 2]) for k in range(8)]
                faces = _CUBE_FACES
            else:
                verts = [(lo[i, 0], lo[i, 1], 0.0), (hi[i, 0], lo[i, 1], 0.0),
                         (hi[i, 0], hi[i, 1], 0.0), (lo[i, 0], hi[i, 1], 0.0)]
                faces = [(0, 1, 2, 3)]
            f.write("".join(f"v {x:.17g} {y:.17g} {z:.17g}\n" for x, y, z in verts))
            base = n * nv + 1
            f.write("".join("f " + " ".join(str(base + k) for k in face) + "\n"
                            for face in faces))
    return int(idx.size)


def to_csv(paving, path):
    """Write one row per box: ``<var>_lo, <var>_hi`` for each coordinate, ``status`` (name),
    ``count`` (certified number of solutions, -1 where not certified). Bounds are written
    with 17 significant digits, so they read back bit-identical.

    Returns
    -------
    int, the number of rows written.
    """
    header = []
    for v in paving.variables:
        header += [f"{v}_lo", f"{v}_hi"]
    header += ["status", "count"]
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(header)
        for i in range(len(paving)):
            row = []
            for j in range(len(paving.variables)):
                row += [repr(float(paving.lower[i, j])), repr(float(paving.upper[i, j]))]
            row += [STATUS_TEXT.get(int(paving.status[i]), str(int(paving.status[i]))),
                    int(paving.count[i])]
            w.writerow(row)
    return len(paving)


def _cell(v):
    if v is None:
        return ""
    if isinstance(v, (bool, np.bool_)):
        return str(bool(v))
    if isinstance(v, numbers.Integral):
        return str(int(v))
    if isinstance(v, numbers.Real):
        return repr(float(v))
    if isinstance(v, str):
        return v
    if isinstance(v, np.ndarray):
        v = v.tolist()
    if isinstance(v, (list, tuple, dict)):
        return json.dumps(v, default=str)
    return str(v)


def aspects_to_csv(rows, path):
    """Write a list of dicts (e.g. one per aspect: label, det A sign, volume, boxes) as CSV.

    Columns are the union of the keys, in order of first appearance; missing values are
    empty; lists, tuples, dicts and arrays are written as JSON.

    Returns
    -------
    int, the number of rows written.

    Examples
    --------
    >>> import tempfile, os
    >>> p = os.path.join(tempfile.mkdtemp(), "aspects.csv")
    >>> aspects_to_csv([{"aspect": 0, "detA": 1, "volume": 2.5}, {"aspect": 1, "detA": -1}], p)
    2
    """
    rows = list(rows)
    cols = []
    for r in rows:
        if not isinstance(r, dict):
            raise ValueError(f"aspects_to_csv expects a list of dicts, got an element of type "
                             f"{type(r).__name__}")
        for k in r:
            if k not in cols:
                cols.append(k)
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow([str(c) for c in cols])
        for r in rows:
            w.writerow([_cell(r.get(c)) for c in cols])
    return len(rows)
