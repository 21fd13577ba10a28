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
    I, J = np.concatenate(I), np.concatenate(J)
    parent = np.arange(len(on))
    while True:
        pi, pj = parent[I], parent[J]
        lo, hi = np.minimum(pi, pj), np.maximum(pi, pj)
        ch = lo != hi
        if not ch.any():
            break
        np.minimum.at(parent, hi[ch], lo[ch])
        while True:
            nxt = parent[parent]
            if np.array_equal(nxt, parent):
                break
            parent = nxt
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
