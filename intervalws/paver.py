"""The dyadic paver with per-box sheets (``method="sheets"``), and ``resume``.

The loop behind :func:`pave`: a frontier of dyadic cells (:mod:`intervalws.paving` says how
cells and boxes are laid over the *frame*) is processed level by level, in chunks; each box
inherits its parent's pending search boxes and certified sheets (:func:`intervalws.solve.advance`);
a box is a leaf once its count (and the asked signs) is decided or it reached ``eps``, and the
others are bisected in their shallowest dimension still wider than ``eps``. The regions
engine (:mod:`intervalws.regions`) is a subclass of the same run.

A run stopped by ``max_boxes`` / ``time_limit`` returns its leaves so far plus the frontier
as ``PENDING`` boxes, with a :class:`intervalws.paving.RunState` (frontier cells, solver
state of the frontier boxes, raw leaf records, settings and counters). :func:`resume`
rebuilds the run from it, so a run interrupted any number of times, in memory or through
``Paving.save`` / ``Paving.load``, ends with the arrays of the uninterrupted run.
"""

import hashlib
import importlib
import time

import numpy as np

from .paving import (FRAME_MARGIN_HI, FRAME_MARGIN_LO, INSIDE, OUTSIDE, PENDING, UNDECIDED,
                     Paving, RunState, empty_sheets)
from .problem import take
from .solve import SolveState, advance, product_sheets, refresh_sheets

__all__ = ["pave", "resume", "SheetsRun", "run_levels", "init_frame", "DyadicFrame"]

_STATE_FIELDS = ("pend_owner", "pend_lo", "pend_hi", "sh_owner", "sh_lo", "sh_hi", "sh_klo",
                 "sh_khi")


def _sign(lo, hi):
    return np.where(lo > 0, 1, np.where(hi < 0, -1, 0)).astype(np.int8)


def fingerprint(problem):
    """A hash of what a run's arrays depend on in its system: equations, parameters,
    unknowns, search domain, periods, blocks and signed expressions."""
    key = repr(([str(e) for e in problem.equations], [str(p) for p in problem.params],
                [str(u) for u in problem.unknowns], problem.domain_lo.tobytes().hex(),
                problem.domain_hi.tobytes().hex(), problem.period.tobytes().hex(),
                [[str(u) for u in bp.unknowns] for bp, _ in problem.blocks],
                [n for n, *_ in problem.extra_names]))
    return hashlib.sha256(key.encode()).hexdigest()


def solve_boxes(problem, plo, phi, states, split_rel, rounds, refresh=False):
    """Advance the solver state of every block on the parameter boxes ``plo, phi`` (dp, B)
    and combine the blocks (a count is the product of the block counts). Returns ``(ns,
    npd, sheets, signs)``: certified sheets and pending search boxes per box (both 0 for a
    box where some block provably has no solution), the product sheets ``(owner, lo, hi,
    klo, khi)`` and the signs of the system's extra expressions on them."""
    B = plo.shape[1]
    ns = np.ones(B, np.int64)
    npd = np.zeros(B, np.int64)
    nonzero = np.ones(B, bool)
    for (bp, _), st in zip(problem.blocks, states):
        if refresh:
            refresh_sheets(bp, plo, phi, st)
        advance(bp, plo, phi, st, split_rel, rounds=rounds)
        a, b = st.counts(B)
        ns *= a
        npd += b
        nonzero &= (a > 0) | (b > 0)
    # a block with no sheet and no pending box: no solution at all
    ns = np.where(nonzero, ns, 0)
    npd = np.where(nonzero, npd, 0)
    owner, lo, hi, klo, khi = product_sheets(states, B, [ix for _, ix in problem.blocks],
                                             problem.m)
    # unknowns eliminated from reduced blocks are filled in on the sheets
    lo, hi, klo, khi = problem.complete_sheets(take(plo, owner), take(phi, owner), lo, hi,
                                               klo, khi)
    signs = {}
    if owner.size:
        ext = problem.evaluate_extras(take(plo, owner), take(phi, owner), klo, khi)
        signs = {name: _sign(elo, ehi) for name, (elo, ehi) in ext.items()}
    return ns, npd, (owner, lo, hi, klo, khi), signs


def leaf_sheets(signs, box, lo, hi, klo, khi, rows):
    """The sheet record of the leaves: sheets ``rows`` (columns of lo..khi) with their box
    (leaf position) and signs."""
    return dict(box=box, lo=lo[:, rows].T, hi=hi[:, rows].T, klo=klo[:, rows].T,
                khi=khi[:, rows].T, detA=_pick_sign(signs, "detA", rows),
                detB=_pick_sign(signs, "detB", rows), mode=_pick_mode(signs, rows))


def _pick_sign(signs, name, rows):
    if name not in signs:
        return np.zeros(rows.size, np.int8)
    s = signs[name]
    return s[0, rows] if s.ndim > 1 else s[rows]


def _pick_mode(signs, rows):
    if "mode" not in signs:
        return np.zeros((rows.size, 0), np.int8)
    return signs["mode"][:, rows].T.copy()


def init_frame(run, dp, fixed, box_lo, box_hi, eps):
    """The frame of a paver run (shared by the sheets, regions and legs runs): ``run.fixed``
    (index -> (lo, hi) enclosure of a parameter held fixed, for slices), ``free_idx``,
    ``fixed_idx/lo/hi``, ``box_lo/hi``, the enlarged dyadic frame ``frame_lo/hi`` and
    ``eps`` (per coordinate) out of ``dp`` parameters."""
    run.fixed = dict(fixed or {})
    run.free_idx = np.array([i for i in range(dp) if i not in run.fixed], dtype=np.int64)
    run.fixed_idx = np.array(sorted(run.fixed), dtype=np.int64)
    run.fixed_lo = np.array([run.fixed[i][0] for i in sorted(run.fixed)], dtype=float)
    run.fixed_hi = np.array([run.fixed[i][1] for i in sorted(run.fixed)], dtype=float)
    run.box_lo = np.asarray(box_lo, float)
    run.box_hi = np.asarray(box_hi, float)
    w = run.box_hi - run.box_lo
    run.frame_lo = run.box_lo - FRAME_MARGIN_LO * w
    run.frame_hi = run.box_hi + FRAME_MARGIN_HI * w
    run.eps = np.broadcast_to(np.asarray(eps, float), w.shape).copy()
    # a cell a few ulps wide cannot be halved (its midpoint rounds to a face: one child
    # empty, the other the cell itself, until the int64 index overflows and the cell is
    # lost): eps below the float resolution of the frame is raised to it
    run.eps = np.maximum(run.eps, 8 * np.spacing(np.abs(run.frame_lo) +
                                                 np.abs(run.frame_hi)))


def run_levels(run, step, max_boxes=None, time_limit=None):
    """The level loop of a paver run: ``step()`` processes the whole frontier of ``run``
    (``run.f_depth``, one row per box) and replaces it by the next level, until the frontier
    is empty or a limit stops the run. ``run.processed``, ``run.levels`` and ``run.elapsed``
    count the boxes, levels and seconds over all calls. ``max_boxes`` counts the boxes of
    this call; at least one level is processed per call, so that every resume makes
    progress. Returns the run status (``"complete"``, ``"max_boxes"``, ``"time_limit"``)."""
    t0 = time.perf_counter()
    start = run.processed
    status = "complete"
    while run.f_depth.shape[0]:
        n = run.f_depth.shape[0]
        if max_boxes is not None and run.processed > start and \
                run.processed - start + n > max_boxes:
            status = "max_boxes"
            break
        if time_limit is not None and time.perf_counter() - t0 > time_limit:
            status = "time_limit"
            break
        step()
        run.processed += n
        run.levels += 1
    run.elapsed += time.perf_counter() - t0
    return status


def join_leaves(recs):
    """The leaf records of a run as one record (arrays concatenated in order, sheet boxes
    renumbered) and the offsets of the records: ``(rec, offsets)``."""
    offsets = np.cumsum([0] + [r["lower"].shape[0] for r in recs])
    if not recs:
        return {}, offsets
    out = {k: np.concatenate([r[k] for r in recs]) for k in recs[0] if k != "sheets"}
    parts = []
    for off, r in zip(offsets, recs):
        if "sheets" in r:
            sh = dict(r["sheets"])
            sh["box"] = sh["box"] + off
            parts.append(sh)
    if parts:
        out["sheets"] = {k: np.concatenate([sh[k] for sh in parts]) for k in parts[0]}
    return out, offsets


class DyadicFrame:
    """The frame part of a paver run (sheets, regions, legs): cell bounds of the dyadic grid
    over ``frame_lo/hi`` (set by :func:`init_frame`), clipped to the box."""

    def bounds(self, depth, index):
        """Bounds (lo, hi) of the cells (depth, index), clipped to the paved box."""
        fw = self.frame_hi - self.frame_lo
        cw = fw * np.ldexp(1.0, -depth)
        lo = self.frame_lo + index * cw
        hi = self.frame_lo + (index + 1) * cw
        return np.maximum(lo, self.box_lo), np.minimum(hi, self.box_hi)


class SheetsRun(DyadicFrame):
    """Mutable state of a paving run (frontier + accumulated leaves), resumable.

    ``SETTINGS`` names the JSON-able attributes a :class:`RunState` keeps besides the
    arrays; a subclass adds its own (``EXTRA``: keyword arguments of its constructor,
    ``COUNTERS``: counters restored after construction)."""

    ENGINE = "sheets"
    EXTRA = ()
    COUNTERS = ("processed", "levels", "elapsed")

    def __init__(self, problem, box_lo, box_hi, eps, decide, inner_rel, chunk, periodic,
                 variables, meta, fixed=None, rel_scale=None):
        self.problem = problem
        init_frame(self, len(problem.params), fixed, box_lo, box_hi, eps)
        # widths the inner resolution is measured against (the model's full ranges, so that
        # a restricted box gets the same inner resolution as the full map)
        self.rel_scale = (np.asarray(rel_scale, float) if rel_scale is not None
                          else self.frame_hi - self.frame_lo)
        self.decide = tuple(decide)
        self.inner_rel = inner_rel
        self.chunk = chunk
        self.periodic = list(periodic)
        self.variables = list(variables)
        self.meta = dict(meta)
        d = self.box_lo.size
        self.f_depth = np.zeros((1, d), np.int64)
        self.f_index = np.zeros((1, d), np.int64)
        self.f_state = self._initial(1)
        self.leaves = []          # list of dicts of arrays, one per processed chunk
        self.processed = 0
        self.elapsed = 0.0
        self.levels = 0

    def _initial(self, n):
        return [SolveState.initial(pb, n) for pb, _ in self.problem.blocks]

    @staticmethod
    def _select(states, boxes, new_index=None):
        return [st.select(boxes, new_index) for st in states]

    def _params(self, lo, hi):
        """(dp, B) parameter boxes of boxes (B, d) of the free coordinates (fixed ones set
        to the enclosures of their values)."""
        dp = len(self.problem.params)
        B = lo.shape[0]
        plo = np.empty((dp, B))
        phi = np.empty((dp, B))
        plo[self.free_idx] = lo.T
        phi[self.free_idx] = hi.T
        if self.fixed_idx.size:
            plo[self.fixed_idx] = self.fixed_lo[:, None]
            phi[self.fixed_idx] = self.fixed_hi[:, None]
        return plo, phi

    def step_chunk(self, depth, index, state):
        lo, hi = self.bounds(depth, index)
        B = lo.shape[0]
        plo, phi = self._params(lo, hi)
        rel = np.max((hi - lo) / self.rel_scale, axis=1)
        final = np.all(hi - lo <= self.eps, axis=1)
        split_rel = np.where(final, rel * self.inner_rel / 4.0, rel * self.inner_rel)
        # boxes at the final width get many more rounds: nothing is inherited after them
        ns, npd, (sh_owner, sh_lo, sh_hi, sh_klo, sh_khi), signs = solve_boxes(
            self.problem, plo, phi, state, split_rel, 64 if final.all() else 16,
            refresh=True)
        S = sh_owner.size
        undecided_sign = np.zeros(B, bool)
        for name in self.decide:
            if name == "count" or name not in signs:
                continue
            bad = np.any(signs[name] == 0, axis=0)
            undecided_sign |= np.bincount(sh_owner[bad], minlength=B) > 0
        need_count = "count" in self.decide
        open_ = (npd > 0) if need_count else ((npd > 0) & (ns == 0))
        leaf = final | (~open_ & ~undecided_sign)
        # record leaves
        li = np.nonzero(leaf)[0]
        status = np.where(npd[li] == 0, np.where(ns[li] == 0, OUTSIDE, INSIDE),
                          np.where(ns[li] > 0, INSIDE, UNDECIDED)).astype(np.int8)
        count = np.where(npd[li] == 0, ns[li], -1).astype(np.int32)
        rec = dict(depth=depth[li], index=index[li], lower=lo[li], upper=hi[li],
                   status=status, count=count)
        pos = np.full(B, -1, np.int64)
        pos[li] = np.arange(li.size)
        rows = np.nonzero(pos[sh_owner] >= 0)[0] if S else np.zeros(0, np.int64)
        if rows.size:
            rec["sheets"] = leaf_sheets(signs, pos[sh_owner[rows]], sh_lo, sh_hi, sh_klo,
                                        sh_khi, rows)
        self.leaves.append(rec)
        # children of the others
        si = np.nonzero(~leaf)[0]
        if si.size == 0:
            return (np.zeros((0, depth.shape[1]), np.int64),) * 2 + (None,)
        return self._children(depth, index, hi - lo, si, state)

    def _children(self, depth, index, w, si, state):
        """The two children of each box ``si`` (bisected in its shallowest dimension still
        wider than eps), empty children dropped, with the solver state they inherit."""
        splittable = w[si] > self.eps
        dkey = np.where(splittable, depth[si], np.iinfo(np.int64).max)
        dim = np.argmin(dkey, axis=1)
        r = np.arange(si.size)
        cdepth = np.repeat(depth[si], 2, axis=0)
        cindex = np.repeat(index[si], 2, axis=0)
        cdepth[2 * r, dim] += 1
        cdepth[2 * r + 1, dim] += 1
        cindex[2 * r, dim] = 2 * index[si, dim]
        cindex[2 * r + 1, dim] = 2 * index[si, dim] + 1
        parent = np.repeat(si, 2)
        clo, chi = self.bounds(cdepth, cindex)
        nonempty = np.all(chi > clo, axis=1)
        cdepth, cindex, parent = cdepth[nonempty], cindex[nonempty], parent[nonempty]
        cstate = self._select(state, parent, np.arange(parent.size))
        return cdepth, cindex, cstate

    def run(self, max_boxes=None, time_limit=None, progress=False):
        bar = None
        if progress:
            from tqdm.auto import tqdm
            bar = tqdm(desc=f"paving {self.meta.get('model', '')}", unit="box")
        try:
            status = run_levels(self, lambda: self._level(bar), max_boxes, time_limit)
        finally:
            if bar is not None:
                bar.close()
        p = self.paving(status)
        p.run_state = self.snapshot() if status != "complete" else None
        return p

    def _level(self, bar):
        """Process the whole frontier (one level), in chunks; the children are the next."""
        n, d = self.f_depth.shape
        nd, ni, ns = [], [], []
        for a in range(0, n, self.chunk):
            b = min(n, a + self.chunk)
            sub = self._select(self.f_state, np.arange(a, b))
            cd, ci, cs = self.step_chunk(self.f_depth[a:b], self.f_index[a:b], sub)
            if cs is not None:
                nd.append(cd)
                ni.append(ci)
                ns.append(cs)
            if bar is not None:
                bar.update(b - a)
        if nd:
            self.f_depth = np.concatenate(nd)
            self.f_index = np.concatenate(ni)
            sizes = [c.shape[0] for c in nd]
            self.f_state = [SolveState.concat([c[g] for c in ns], sizes)
                            for g in range(len(self.problem.blocks))]
        else:
            self.f_depth = np.zeros((0, d), np.int64)
            self.f_index = np.zeros((0, d), np.int64)
            self.f_state = self._initial(0)
        if bar is not None:
            bar.set_postfix(level=self.levels + 1, frontier=self.f_depth.shape[0])

    def paving(self, run_status):
        d = len(self.variables)
        recs = list(self.leaves)
        if self.f_depth.shape[0]:
            lo, hi = self.bounds(self.f_depth, self.f_index)
            n = lo.shape[0]
            recs.append(dict(depth=self.f_depth, index=self.f_index, lower=lo, upper=hi,
                             status=np.full(n, PENDING, np.int8),
                             count=np.full(n, -1, np.int32)))
        rec, _ = join_leaves(recs)
        get = lambda k, shape, dt=float: rec[k] if k in rec else np.zeros(shape, dt)
        sheets = rec.get("sheets") or empty_sheets(0, self.problem.m, 0)
        meta = dict(self.meta)
        meta.update(eps=self.eps.tolist(), decide=list(self.decide), levels=self.levels,
                    processed=self.processed, elapsed_s=self.elapsed)
        return Paving(self.variables, get("lower", (0, d)), get("upper", (0, d)),
                      get("status", (0,), np.int8), get("count", (0,), np.int32),
                      get("depth", (0, d), np.int64), get("index", (0, d), np.int64),
                      self.frame_lo, self.frame_hi, self.box_lo, self.box_hi, sheets=sheets,
                      unknowns=[str(u) for u in self.problem.unknowns], meta=meta,
                      run_status=run_status, periodic=self.periodic)

    # -- run state: what resume needs ------------------------------------------------------
    def snapshot(self):
        """The run's state as plain data (:class:`intervalws.paving.RunState`)."""
        arrays = dict(eps=self.eps, rel_scale=self.rel_scale, box_lo=self.box_lo,
                      box_hi=self.box_hi, fixed_idx=self.fixed_idx, fixed_lo=self.fixed_lo,
                      fixed_hi=self.fixed_hi, f_depth=self.f_depth, f_index=self.f_index)
        for g, st in enumerate(self.f_state):
            for f in _STATE_FIELDS:
                arrays[f"state{g}_{f}"] = getattr(st, f)
        rec, _ = join_leaves(self.leaves)
        for k, v in rec.items():
            if k == "sheets":
                arrays.update({"leafsheet_" + s: a for s, a in v.items()})
            else:
                arrays["leaf_" + k] = v
        settings = dict(decide=list(self.decide), inner_rel=self.inner_rel, chunk=self.chunk,
                        periodic=self.periodic, variables=self.variables, meta=self.meta,
                        fingerprint=fingerprint(self.problem),
                        run_class=f"{type(self).__module__}:{type(self).__qualname__}")
        settings.update({k: getattr(self, k) for k in self.EXTRA + self.COUNTERS})
        return RunState(self.ENGINE, settings, arrays, self.problem)

    @classmethod
    def restore(cls, rs, problem):
        """The run of a :class:`RunState` (``problem``: the system it paves)."""
        s, a = rs.settings, rs.arrays
        if problem is None:
            raise ValueError("this paving was loaded from a file: its run state is kept but "
                             "not the system it paves; pass problem= (or use "
                             "intervalws.resume, which rebuilds it from the model)")
        if fingerprint(problem) != s["fingerprint"]:
            raise ValueError("this paving was made from another system (its equations, "
                             "unknowns or search domain differ): resume it with the model "
                             "and settings it was mapped with")
        fixed = {int(i): (float(lo), float(hi)) for i, lo, hi in
                 zip(a["fixed_idx"], a["fixed_lo"], a["fixed_hi"])}
        run = cls(problem, a["box_lo"], a["box_hi"], a["eps"], s["decide"], s["inner_rel"],
                  s["chunk"], s["periodic"], s["variables"], s["meta"], fixed=fixed,
                  rel_scale=a["rel_scale"], **{k: s[k] for k in cls.EXTRA})
        for k in cls.COUNTERS:
            setattr(run, k, s[k])
        run.f_depth, run.f_index = a["f_depth"], a["f_index"]
        run.f_state = [SolveState(bp.m, *(a[f"state{g}_{f}"] for f in _STATE_FIELDS))
                       for g, (bp, _) in enumerate(problem.blocks)]
        rec = {k[5:]: v for k, v in a.items() if k.startswith("leaf_")}
        sheets = {k[10:]: v for k, v in a.items() if k.startswith("leafsheet_")}
        if sheets:
            rec["sheets"] = sheets
        run.leaves = [rec] if rec else []
        return run


def pave(problem, box_lo, box_hi, eps, decide=("count",), variables=None, periodic=(),
         max_boxes=None, time_limit=None, progress=False, inner_rel=2.0, chunk=20000,
         meta=None, fixed=None, rel_scale=None):
    """Pave the box of the problem's parameters; see :func:`intervalws.map_workspace`."""
    box_lo = np.asarray(box_lo, float)
    box_hi = np.asarray(box_hi, float)
    fixed = dict(fixed or {})
    variables = variables or [str(p) for i, p in enumerate(problem.params) if i not in fixed]
    run = SheetsRun(problem, box_lo, box_hi, eps, decide, inner_rel, chunk, periodic, variables,
               meta or {}, fixed=fixed, rel_scale=rel_scale)
    return run.run(max_boxes=max_boxes, time_limit=time_limit, progress=progress)


def resume(paving, max_boxes=None, time_limit=None, progress=False, problem=None):
    """Continue a paving that a limit stopped (``max_boxes`` counts the boxes of this call;
    at least one level of boxes is processed, so each call makes progress). ``problem``:
    the system it paves, needed for a paving loaded from a file (its run state keeps
    everything else; :func:`intervalws.resume` rebuilds the system from the model). Raises
    when the paving is already complete."""
    if paving.complete:
        raise ValueError("this paving is complete: nothing to resume")
    rs = paving.run_state
    if rs is None:
        raise ValueError("this paving holds no resumable run state (it was saved without "
                         "one); run the map again with a larger limit")
    run_class = rs.settings.get("run_class", "")
    module, _, name = run_class.partition(":")
    if not module.startswith("intervalws.") or not name.isidentifier():
        raise ValueError(f"unknown paving engine {run_class!r} in the run state")
    engine = getattr(importlib.import_module(module), name)
    run = engine.restore(rs, problem if problem is not None else rs.problem)
    return run.run(max_boxes=max_boxes, time_limit=time_limit, progress=progress)
