"""The searches of :func:`intervalws.find_assembly_mode_path`: they only guide it, the
proof of a path is separate (:mod:`intervalws.assembly`).

:func:`shortest_chain` walks a sheet graph (Dijkstra), :func:`branch_search` grows the
start's branch over a grid of joint cells without a map; :func:`face_polyline` and
:func:`shortcut` turn a chain of boxes into a joint polyline inside them;
:func:`loop_search` tries random closed joint triangles, followed in floating point.
"""

import heapq
import math

import numpy as np

from .solve import UNIQUE

__all__ = ["shortest_chain", "face_polyline", "shortcut", "Cells", "CellSheets",
           "branch_search", "loop_search", "search_box"]


def search_box(box, free, eps, search):
    """The box (name -> (lo, hi) floats) and the cell width or step of a search without a
    map, checked (ValueError naming the argument)."""
    if not isinstance(box, dict) or sorted(box) != sorted(free):
        raise ValueError(f"search={search!r} needs box = {{name: (lo, hi)}} for every free "
                         f"joint {free}, got {box!r}")
    bx = {}
    for n in free:
        try:
            lo, hi = (float(v) for v in box[n])
        except (TypeError, ValueError):
            raise ValueError(f"box[{n!r}] must be (lo, hi), got {box[n]!r}") from None
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise ValueError(f"box[{n!r}] must be finite with lo < hi, got {box[n]!r}")
        bx[n] = (lo, hi)
    try:
        h = float(eps)
    except (TypeError, ValueError):
        raise ValueError(f"eps must be a number (the cell width or step), got {eps!r}") \
            from None
    if not (math.isfinite(h) and h > 0):
        raise ValueError(f"eps must be positive, got {eps!r}")
    return bx, h


def shortest_chain(n, ei, ej, w, src, goals):
    """Shortest chain from ``src`` to any of ``goals`` (arrays of edges, weights)."""
    ii = np.concatenate([ei, ej])
    jj = np.concatenate([ej, ei])
    ww = np.concatenate([w, w])
    order = np.argsort(ii, kind="stable")
    ii, jj, ww = ii[order], jj[order], ww[order]
    start = np.searchsorted(ii, np.arange(n), side="left")
    stop = np.searchsorted(ii, np.arange(n), side="right")
    dist = np.full(n, np.inf)
    prev = np.full(n, -1, np.int64)
    dist[src] = 0.0
    heap = [(0.0, int(src))]
    goals = set(int(g) for g in goals)
    reached = np.zeros(n, bool)
    while heap:
        d, u = heapq.heappop(heap)
        if reached[u]:
            continue
        reached[u] = True
        if u in goals:
            path = [u]
            while prev[path[-1]] >= 0:
                path.append(int(prev[path[-1]]))
            return path[::-1], reached
        for k in range(start[u], stop[u]):
            v = int(jj[k])
            nd = d + ww[k]
            if nd < dist[v]:
                dist[v] = nd
                prev[v] = u
                heapq.heappush(heap, (nd, v))
    return None, reached


def face_polyline(paving, boxes, p):
    """Joint point, centres of the shared faces of consecutive boxes, joint point."""
    pts = [np.asarray(p, float)]
    for a, b in zip(boxes[:-1], boxes[1:]):
        lo = np.maximum(paving.lower[a], paving.lower[b])
        hi = np.minimum(paving.upper[a], paving.upper[b])
        pts.append(0.5 * lo + 0.5 * hi)
    pts.append(np.asarray(p, float))
    return np.array(pts)


def shortcut(paving, boxes, pts):
    """Greedy straight shortcuts. Segment k of ``pts`` lies in the chain's box k; a straight
    segment from vertex i to vertex j is taken when, sampled finely, it walks through the
    chain's boxes i, i+1, ..., j-1 in order (each sample in the current box or the next
    one): it then follows the chain, never a short cut across it (the chain is a loop)."""
    lo, hi = paving.lower[boxes], paving.upper[boxes]
    wmin = float(np.min(hi - lo))

    def inbox(q, k):
        t = 1e-12 * (1.0 + np.abs(q))
        return bool(np.all(q >= lo[k] - t) and np.all(q <= hi[k] + t))

    def follows(i, j):
        L = float(np.linalg.norm(pts[j] - pts[i]))
        m = max(2, int(math.ceil(8 * L / max(wmin, 1e-300))))
        c = i
        for s in np.linspace(0.0, 1.0, m + 1)[1:]:
            q = pts[i] + s * (pts[j] - pts[i])
            while not inbox(q, c):
                if c + 1 <= j - 1 and inbox(q, c + 1):
                    c += 1
                else:
                    return False
        while c < j - 1 and inbox(pts[j], c + 1):
            c += 1
        return c == j - 1

    out = [0]
    i = 0
    n = len(pts) - 1
    while i < n:
        best = i + 1
        for j in range(n, i + 1, -1):
            if follows(i, j):
                best = j
                break
        out.append(best)
        i = best
    return pts[out]


class Cells:
    """Leaf boxes of the branch search (``lower``, ``upper``: (n, d)), shaped like a paving
    for :func:`face_polyline` and :func:`shortcut`."""

    def __init__(self, lower, upper):
        self.lower, self.upper = lower, upper


class CellSheets:
    """The grid of joint cells of :func:`branch_search` and the sheets over them.

    The cells have width ``h`` in every free joint (``free``), the joint point ``p`` at the
    centre of cell 0, and cover ``box`` (clipped to it); the other joints keep the
    enclosures of their exact values (``point.dlo``, ``point.dhi``). ``sign``: the det A
    sign the sheets must have."""

    def __init__(self, point, free, p, box, h, sign):
        self.kin = point.kin
        jn = list(point.kin.D_names)
        self.fi = np.array([jn.index(n) for n in free])
        self.p, self.h, self.sign = p, h, sign
        self.lo_box = np.array([box[n][0] for n in free], float)
        self.hi_box = np.array([box[n][1] for n in free], float)
        self.imin = np.ceil((self.lo_box - p) / h - 0.5).astype(np.int64)
        self.imax = np.floor((self.hi_box - p) / h + 0.5).astype(np.int64)
        self.base_lo, self.base_hi = point.dlo[:, 0].copy(), point.dhi[:, 0].copy()
        self.base_mid = point.d[:, 0].copy()
        pb = self.kin.problem
        self.scale = 1.0 + np.abs(pb.domain_hi - pb.domain_lo)

    def cell(self, ix):
        """(lo, hi) of the free joints over the cell of integer index ``ix``."""
        clo = np.maximum(self.p + (ix - 0.5) * self.h, self.lo_box)
        chi = np.minimum(self.p + (ix + 0.5) * self.h, self.hi_box)
        return clo, chi

    def in_grid(self, ix):
        return not (np.any(ix < self.imin) or np.any(ix > self.imax))

    def sheets(self, ixs, x0, kprev):
        """Sheets over cells ``ixs`` (n, d) from float roots near x0 (m, n), each C holding
        ``kprev`` (lo, hi) (m, n) or None; a sheet counts when its K lies in the pose box
        and det A has the sign ``sign`` on it. Returns (ok, C lo, C hi, K lo, K hi)."""
        kin, fi = self.kin, self.fi
        pb = kin.problem
        n = len(ixs)
        Dlo = np.repeat(self.base_lo[:, None], n, 1)
        Dhi = np.repeat(self.base_hi[:, None], n, 1)
        Dm = np.repeat(self.base_mid[:, None], n, 1)
        for k in range(n):
            clo, chi = self.cell(ixs[k])
            Dlo[fi, k], Dhi[fi, k] = clo, chi
            Dm[fi, k] = 0.5 * clo + 0.5 * chi
        # enclosures of the exact slice values stay as they are (fixed joints)
        x, ok, S = pb.newton(Dm, x0)
        rad = np.einsum("kij,jk->ik", S, 0.5 * (Dhi - Dlo))
        good = np.zeros(n, bool)
        Clo, Chi, Klo, Khi = (np.zeros_like(x) for _ in range(4))
        todo = np.nonzero(ok & np.all(np.isfinite(x), axis=0))[0]
        for f in (1.5, 3.0, 6.0):
            if todo.size == 0:
                break
            r = f * rad[:, todo] + 1e-9 * self.scale[:, None]
            clo = x[:, todo] - r
            chi = x[:, todo] + r
            if kprev is not None:
                clo = np.minimum(clo, kprev[0][:, todo] - 0.01 * r)
                chi = np.maximum(chi, kprev[1][:, todo] + 0.01 * r)
            st, klo, khi = pb.test(Dlo[:, todo], Dhi[:, todo], clo, chi)
            g = st == UNIQUE
            gi = todo[g]
            Clo[:, gi], Chi[:, gi], Klo[:, gi], Khi[:, gi] = clo[:, g], chi[:, g], klo[:, g], \
                khi[:, g]
            good[gi] = True
            todo = todo[~g]
        idx = np.nonzero(good)[0]
        if idx.size:
            lim_lo, lim_hi = kin.limits
            inside = np.all((Klo[:, idx] >= lim_lo[:, None]) & (Khi[:, idx] <= lim_hi[:, None]),
                            axis=0)
            a_lo, a_hi, fl = kin.ext_mv(np.vstack([Dlo[:, idx], Klo[:, idx]]),
                                        np.vstack([Dhi[:, idx], Khi[:, idx]]))
            sg = np.where(fl != 0, 0, np.where(a_lo[0] > 0, 1, np.where(a_hi[0] < 0, -1, 0)))
            good[idx] = inside & (sg == self.sign)
        return good, Clo, Chi, Klo, Khi


def _holds(inner, outer):
    """The box ``inner`` (lo, hi) inside ``outer``."""
    return bool(np.all(inner[0] >= outer[0]) and np.all(inner[1] <= outer[1]))


def branch_search(point, free, p, box, h, s0, s1, max_nodes):
    """Flood fill of the start's branch over a grid of joint cells (no map).

    The cells have width ``h`` in every free joint, the joint point at the centre of one of
    them, and cover ``box`` (:class:`CellSheets`). A node is a cell with a box ``C`` of the
    pose for which Krawczyk proves one root for every joint value of the cell (``K`` holds
    it), with the aspect's det A sign proved on (cell, ``K``) and ``K`` inside the model's
    pose box. A node spreads to a face neighbour ``b`` when the new ``C`` over ``b``
    contains its ``K``: on the shared face the two roots are then the same (one branch).
    The start node holds the start's ``K`` at the joint point, the search stops at a node
    of the same cell whose ``C`` holds the goal's ``K``. Like the map, this only guides the
    search: the proof is separate.

    Returns (cell chain (n, d) lower, upper or None, number of nodes, reason)."""
    grid = CellSheets(point, free, p, box, h, s0.sign)
    d = len(free)
    zero = np.zeros((1, d), np.int64)
    K0 = s0.enclosure
    ok, Clo, Chi, Klo, Khi = grid.sheets(zero, (0.5 * K0[0] + 0.5 * K0[1])[:, None],
                                         (K0[0][:, None], K0[1][:, None]))
    if not ok[0] or not _holds(K0, (Clo[:, 0], Chi[:, 0])):
        return None, 0, "no sheet of the start's branch over the joint point's cell " \
            f"(width {h}): use a smaller eps"
    cells = [zero[0]]
    nodes_C = [(Clo[:, 0], Chi[:, 0])]
    nodes_K = [(Klo[:, 0], Khi[:, 0])]
    parent = [-1]
    by_cell = {tuple(zero[0]): [0]}
    frontier = [0]
    steps = [np.eye(d, dtype=np.int64)[i] * s for i in range(d) for s in (1, -1)]
    while frontier:
        pairs = [(k, cells[k] + st_) for k in frontier for st_ in steps
                 if grid.in_grid(cells[k] + st_)]
        if not pairs:
            break
        src = np.array([k for k, _ in pairs])
        tgt = np.array([ix for _, ix in pairs])
        kl = np.array([nodes_K[k][0] for k in src]).T
        kh = np.array([nodes_K[k][1] for k in src]).T
        ok, Clo, Chi, Klo, Khi = grid.sheets(tgt, 0.5 * kl + 0.5 * kh, (kl, kh))
        new = []
        for j in np.nonzero(ok)[0]:
            key = tuple(tgt[j])
            C, K = (Clo[:, j], Chi[:, j]), (Klo[:, j], Khi[:, j])
            if any(_holds(K, nodes_C[o]) or _holds(nodes_K[o], C) for o in by_cell.get(key, [])):
                continue                      # a node of this cell already holds the root
            cells.append(tgt[j])
            nodes_C.append(C)
            nodes_K.append(K)
            parent.append(int(src[j]))
            k = len(cells) - 1
            by_cell.setdefault(key, []).append(k)
            if key == tuple(zero[0]) and _holds(s1.enclosure, C):
                chain = [k]
                while parent[chain[-1]] >= 0:
                    chain.append(parent[chain[-1]])
                chain = chain[::-1]
                lo = np.array([grid.cell(cells[c])[0] for c in chain])
                hi = np.array([grid.cell(cells[c])[1] for c in chain])
                return (lo, hi), len(cells), ""
            new.append(k)
            if len(cells) >= max_nodes:
                return None, len(cells), f"the branch search reached max_nodes = {max_nodes}"
        frontier = new
    return None, len(cells), (f"the start's branch (det A {s0.sign:+d}, {len(cells)} cells "
                              f"of width {h}) does not reach the goal inside the box")


def loop_search(point, free, p, box, h, s0, s1, n_loops, seed=0, keep=3):
    """Random closed joint triangles ``p -> a -> b -> p`` (``a``, ``b`` uniform in ``box``,
    a seeded generator), the start followed on all of them at once by float Newton at joint
    steps of at most ``h``; a triangle survives while every step converges, moves the pose
    by less than ``0.1 + 10 h`` and keeps the sign of det dE/dU of the start (no fold
    crossed, as far as floating point sees), and is kept when its end lies within 1e-6 of
    the goal (modulo 2 pi in the periodic coordinates). Only guides: the proof is separate.

    Returns (up to ``keep`` polylines of the free joints (4, d), shortest perimeter first,
    the number of triangles tried, reason when none)."""
    pb = point.kin.problem
    m = pb.m
    d = len(free)
    jn = list(point.kin.D_names)
    fi = np.array([jn.index(n) for n in free])
    rng = np.random.default_rng(seed)
    lo = np.array([box[n][0] for n in free], float)
    hi = np.array([box[n][1] for n in free], float)
    ab = rng.uniform(lo, hi, size=(n_loops, 2, d))
    pp = np.repeat(np.asarray(p, float)[None, None, :], n_loops, 0)
    verts = np.concatenate([pp, ab, pp], axis=1)               # (n, 4, d)
    x = np.repeat((0.5 * s0.enclosure[0] + 0.5 * s0.enclosure[1])[:, None], n_loops, 1)
    alive = np.ones(n_loops, bool)
    base = np.repeat(point.d, n_loops, 1)

    def det_sign(D, X):
        _, ju, _ = pb.point(D, X)
        return np.sign(np.linalg.det(ju.T.reshape(-1, m, m)))

    sign = det_sign(base[:, :1], x[:, :1])[0]
    for k in range(3):
        seg = verts[:, k + 1] - verts[:, k]
        steps = int(math.ceil(float(np.max(np.linalg.norm(seg, axis=1))) / h))
        for s in range(1, steps + 1):
            idx = np.nonzero(alive)[0]
            if idx.size == 0:
                return [], n_loops, (f"none of the {n_loops} triangles keeps the start's "
                                     f"branch without a fold")
            D = base[:, idx].copy()
            D[fi] = (verts[idx, k] + (s / steps) * seg[idx]).T
            xn, ok, _ = pb.newton(D, x[:, idx])
            ok &= np.all(np.abs(xn - x[:, idx]) < 0.1 + 10 * h, axis=0)
            if ok.any():
                ok[ok] &= det_sign(D[:, ok], xn[:, ok]) == sign
            x[:, idx] = xn
            alive[idx] = ok
    g = 0.5 * s1.enclosure[0] + 0.5 * s1.enclosure[1]
    dx = x - g[:, None]
    per = point.periodic
    dx[per] = np.remainder(dx[per] + np.pi, 2 * np.pi) - np.pi
    hit = np.nonzero(alive & np.all(np.abs(dx) < 1e-6, axis=0))[0]
    if hit.size == 0:
        return [], n_loops, (f"{int(alive.sum())} of {n_loops} triangles keep the start's "
                             f"branch, none ends at the goal")
    perim = np.linalg.norm(np.diff(verts[hit], axis=1), axis=2).sum(axis=1)
    return [verts[i] for i in hit[np.argsort(perim)][:keep]], n_loops, ""
