"""Connected components of a Paving (face adjacency on exact integer cell coordinates)."""

import numpy as np

from .graph import components as _components
from .graph import float_boxes_to_int

__all__ = ["components", "paving_int_coords"]


def paving_int_coords(paving):
    """(lo, hi, periodic mask, period) integer coordinates of the boxes of a paving."""
    d = len(paving.variables)
    periodic = np.array([v in paving.periodic for v in paving.variables], dtype=bool)
    if getattr(paving, "_int_override", False):
        lo, hi = float_boxes_to_int(paving.lower, paving.upper)
        period = hi.max(axis=0) if len(paving) else np.zeros(d, np.int64)
        return lo, hi, np.zeros(d, bool), period
    lo, hi, period = paving.int_coords()
    # a periodic coordinate glues only when the paved box spans the full period
    w = paving.box_hi - paving.box_lo
    full = np.abs(w - 2 * np.pi) < 1e-9
    periodic &= full
    if periodic.any():
        # cells of the frame extend beyond the box: glue the box faces, not the frame faces
        D = paving.depth.max(axis=0) if len(paving) else np.zeros(d, int)
        for t in np.nonzero(periodic)[0]:
            fw = paving.frame_hi[t] - paving.frame_lo[t]
            # integer coordinates of the paved box faces at depth D[t]
            a = int(np.floor((paving.box_lo[t] - paving.frame_lo[t]) / fw * (1 << int(D[t]))))
            lo_t = np.maximum(lo[:, t], a) - a
            hi_t = hi[:, t] - a
            top = int(hi_t.max())
            lo[:, t] = lo_t
            hi[:, t] = hi_t
            period[t] = top
    return lo, hi, periodic, period


def components(paving, select=None):
    """Component label per box of ``paving`` (face adjacency), -1 where ``select`` is False.

    Periodic coordinates (angles paved over a full turn) glue -pi to pi.

    Examples
    --------
    >>> import numpy as np, intervalws as iw
    >>> p = iw.Paving.from_boxes([[0, 0], [1, 0], [3, 0]], [[1, 1], [2, 1], [4, 1]])
    >>> iw.components(p).tolist()
    [0, 0, 1]
    """
    lo, hi, periodic, period = paving_int_coords(paving)
    if select is not None:
        select = np.asarray(select, dtype=bool)
        if select.shape != (len(paving),):
            raise ValueError(f"select must be a boolean mask of shape ({len(paving)},), got "
                             f"{select.shape}")
    return _components(lo, hi, select=select, periodic=periodic if periodic.any() else None,
                       period=period)
