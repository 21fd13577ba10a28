"""Independent float oracle of the number of aspects of an ``rpr2prr_design`` design
(numpy only, not the library).

The configurations of design (b, L2) at rho1 are the surface f = 0 of the torus
(phi, a2, a3), f = (L2 cos a3 - cos phi)^2 + (L2 sin a2 - b sin phi)^2 - rho1^2, the
singularities g = df/dphi = 0. On an N^3 voxel grid of the torus (f and g at the corners), a
voxel holds a piece of an aspect of sign s when f changes sign among its 8 corners and s g > 0
at all 8; the aspects of sign s are the components of those voxels under 26-contact with
the seams wrapped (own union-find). Components of
fewer than ``min_voxels`` voxels are dropped (discretisation crumbs near the singular set).
"""

import itertools

import numpy as np


def _fg(b, L2, rho1, N):
    t = -np.pi + 2 * np.pi * np.arange(N) / N
    phi, a2, a3 = np.meshgrid(t, t, t, indexing="ij")
    x = L2 * np.cos(a3) - np.cos(phi)
    y = L2 * np.sin(a2) - b * np.sin(phi)
    f = x * x + y * y - rho1 * rho1
    g = 2 * x * np.sin(phi) - 2 * b * y * np.cos(phi)
    return f, g


def _corners(a):
    return [np.roll(a, (-i, -j, -k), axis=(0, 1, 2))
            for i, j, k in itertools.product((0, 1), repeat=3)]


def _roots(n, I, J):
    """Union-find of n nodes with edges (I, J): the smallest node of each one's component.
    Hooking of roots along the edges, then pointer jumping."""
    parent = np.arange(n)
    while True:
        pi, pj = parent[I], parent[J]
        lo, hi = np.minimum(pi, pj), np.maximum(pi, pj)
        ch = lo != hi
        if not ch.any():
            return parent
        np.minimum.at(parent, hi[ch], lo[ch])
        while True:
            nxt = parent[parent]
            if np.array_equal(nxt, parent):
                break
            parent = nxt


def _label(mask):
    """Components of a boolean (N, N, N) array under 26-contact, periodic: labels (-1 off).
    Own union-find: hooking of roots along the edges, then pointer jumping."""
    N = mask.shape
    on = np.argwhere(mask)
    index = np.full(mask.shape, -1, np.int64)
    index[tuple(on.T)] = np.arange(len(on))
    I, J = [], []
    for s in itertools.product((-1, 0, 1), repeat=3):
        if s <= (0, 0, 0):
            continue                        # each of the 13 directions once
        nb = index[tuple(((on + np.array(s)) % np.array(N)).T)]
        ok = nb >= 0
        I.append(np.arange(len(on))[ok])
        J.append(nb[ok])
    parent = _roots(len(on), np.concatenate(I), np.concatenate(J))
    out = np.full(mask.shape, -1, np.int64)
    out[tuple(on.T)] = parent
    return out


def aspect_count(b, L2, rho1=1.0, N=96, min_voxels=8):
    """(number of aspects, (positive, negative)) by the voxel oracle."""
    f, g = _fg(b, L2, rho1, N)
    fc, gc = _corners(f), _corners(g)
    fmin = np.min(fc, axis=0)
    fmax = np.max(fc, axis=0)
    crosses = (fmin < 0) & (fmax > 0)
    out = []
    for s in (1, -1):
        strict = np.all([s * c > 0 for c in gc], axis=0)
        lab = _label(crosses & strict)
        ids, cnt = np.unique(lab[lab >= 0], return_counts=True)
        out.append(int(np.sum(cnt >= min_voxels)))
    return out[0] + out[1], tuple(out)


def branch_count(b, L2, rho1=1.0, n=800, min_cells=16):
    """(number of aspects, (positive, negative)) by a second, 2-D oracle (HREV).

    With x = rho1 cos th, y = rho1 sin th: L2 cos a3 = cos phi + x = A3 and
    L2 sin a2 = b sin phi + y = A2, so M is four graphs a2 = asin(A2/L2) or pi - asin(A2/L2),
    a3 = +-acos(A3/L2) over R = {|A2| < L2, |A3| < L2} of the (phi, th) torus, glued along
    the folds |A2| = L2 (the two a2 branches) and |A3| = L2 (the two a3 branches); and
    g = f_phi = 2 rho1 (cos th sin phi - b sin th cos phi) depends on (phi, th) only. On an
    n x n grid (cell centres): nodes (point, branch) inside R with g != 0, edges between
    8-neighbours of one branch and one sign of g, and between the branches at a point next
    to (4-neighbour outside) a fold. Components of fewer than ``min_cells`` nodes are dropped
    (crumbs of a few nodes where a fold meets another fold or g = 0: their number of nodes
    does not grow with n, e.g. rho1 = 2, b = 0.44, L2 = 0.83: 12 components at n = 1000 and
    2000, 8 above 50 nodes at both)."""
    t = -np.pi + 2 * np.pi * (np.arange(n) + 0.5) / n
    phi, th = np.meshgrid(t, t, indexing="ij")
    A3 = np.cos(phi) + rho1 * np.cos(th)
    A2 = b * np.sin(phi) + rho1 * np.sin(th)
    sg = np.sign(np.cos(th) * np.sin(phi) - b * np.sin(th) * np.cos(phi)).astype(int)
    valid = (np.abs(A3) < L2) & (np.abs(A2) < L2) & (sg != 0)
    idx = np.arange(n * n).reshape(n, n)
    I, J = [], []
    for di, dj in ((1, 0), (0, 1), (1, 1), (1, -1)):
        nb = lambda a: np.roll(a, (-di, -dj), (0, 1))
        ok = valid & nb(valid) & (nb(sg) == sg)
        for br in range(4):
            I.append(idx[ok] + br * n * n)
            J.append(nb(idx)[ok] + br * n * n)
    for fold, pairs in ((np.abs(A2) >= L2, ((0, 2), (1, 3))), (np.abs(A3) >= L2, ((0, 1), (2, 3)))):
        near = valid & np.any([np.roll(fold, s, a) for s in (1, -1) for a in (0, 1)], axis=0)
        for p, q in pairs:
            I.append(idx[near] + p * n * n)
            J.append(idx[near] + q * n * n)
    root = _roots(4 * n * n, np.concatenate(I), np.concatenate(J))
    on = np.tile(valid.ravel(), 4)
    comps, size = np.unique(root[on], return_counts=True)
    comps = comps[size >= min_cells]
    sign = np.zeros(4 * n * n, int)
    sign[root[on]] = np.tile(sg.ravel(), 4)[on]
    pos, neg = int(np.sum(sign[comps] > 0)), int(np.sum(sign[comps] < 0))
    return pos + neg, (pos, neg)
