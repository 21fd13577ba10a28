"""Certified maps of a robot's DESIGN space (issue 14): ``design_map``.

For a quantity of a design (its number of cusp points on a joint slice), the design
parameters become the interval PARAMETERS of a square system ``G(d, U) = 0`` whose solutions
are counted for every design ``d`` of a box at once. Two engines (``method=``):

* ``"regions"`` (default, :func:`intervalws.regions.pave_regions`): a design box is proved
  free of the system's characteristic set, and the count is read once per connected
  component of such boxes (the argument below);
* ``"sheets"`` (:func:`intervalws.paver.pave`, kept for comparison): a design box gets a
  count when Krawczyk proves, for every design in the box, exactly one solution in each of
  its sheets and the rest of the search domain is excluded.

Boxes neither engine decides are split, down to ``eps``, and left undecided (-1).

Quantity ``"cusps"``
--------------------
The cusp system of :mod:`intervalws.cusps` (F = 0, det J = 0, grad det J . adj(J)[:, k] = 0,
with ``J = dF/d(X, p)`` after the unknowns held linearly with a constant coefficient are
eliminated), generated with sympy from the model's SYMBOLIC equations, the design parameters
left as symbols, the slice joints substituted (a joint named in ``design``, e.g. ``rho1``, is
a design coordinate instead: a parameter of the system). Unknowns: the free joints and the
pose + passive unknowns; the eliminated unknowns enter through the original equations, so the
engines eliminate them again and check their bounds (guards): only configurations inside the
model's pose box and joint limits are counted. When the reduced DKP has one unknown (the
RPR-2PRR: everything but phi is eliminated) ``adj J = [1]`` and the roots of the square system
are exactly the cusps, so the certified count is the number of cusps: the roots (free joints,
pose) of the system, each cusp point of the joint plane counted with its pose. A reduced DKP
with more unknowns would also count the spurious roots where the adjugate column vanishes; it
is refused (``NotImplementedError``) rather than mis-counted.

Why a regions count holds for every design of its component
------------------------------------------------------------
(:mod:`intervalws.regions` has the general argument.) For ``rpr2prr_design`` at a slice
``rho1 = r`` (or with ``rho1`` a design coordinate) the system's unknowns reduce to
``U = (alpha2, alpha3, phi)``; ``x = L2 cos alpha3 - cos phi``, ``y = L2 sin alpha2 -
b sin phi``, ``S2``, ``S3`` are explicit (eliminated) and checked against their bounds
(guards). ``N(d)`` = the number of roots of ``G(d, .)`` in ``D`` = the number of cusps of
design ``d`` whose configuration lies in the model's bounds. The hypotheses:

* H1 (compact ``D``): ``alpha2``, ``alpha3``, ``phi`` are periodic over the whole circle (the
  torus, no faces); the eliminated ``x, y, S2, S3`` have finite bounds ([-3.5, 3.5]^2,
  [-9, 9], [-7.5, 7.5]), and their faces are the guard bounds: a sub-box is only proved
  regular when every guard is strictly inside its bounds. (The model file derives bounds that
  no configuration of a design with b <= 2.5, L2 <= 3, rho1 <= 3 reaches, so for the studied
  box the guard faces hold no root; the engine checks it anyway, the derivation only matters
  for how much is certified.)
* H2 (``G`` C^1): polynomial in sines and cosines, smooth everywhere.

The characteristic set ``Sigma`` of the design space is the set of designs with a SINGULAR
root of the cusp system (``det dG/dU = 0`` on a root: a degenerate cusp, e.g. where two
cusps merge, or a non-isolated family of them, as at b = 1, rho1 = 1 where every phi is a
cusp with alpha3 = +-pi/2, alpha2 in {0, pi}) or a root on a guard face. A design box proved
regular (every sub-box of ``D`` excluded or with a regular interval Jacobian, off the
faces) does not meet ``Sigma``; on a connected set of such boxes ``N`` is constant (implicit
function theorem + compactness of ``D``), and it is read at one design of the set by the
sheet engine (Krawczyk sheets, the rest of ``D`` excluded). The components are formed per
task (each task is one regions run in its own frame): a component is connected inside its
task, which is all the argument needs, and the arrays do not depend on who runs the tasks.
Designs near ``Sigma`` (the 0 / 16 transition curve, the line b = 1) stay undecided: no
count is constant across them.

Quantity ``"dkp_max"``
----------------------
Definition: for a design ``d``, ``dkp_max(d)`` is the maximum, over the values ``q`` of the
free joints (the joints neither in ``slice`` nor in ``design``, within their limits) that are
GENERIC -- off the characteristic set ``Sigma_d`` (every DKP solution in the model's search
domain ``D`` (pose box + passive bounds) is regular, none on a face of ``D``) -- of the
number ``N(d, q)`` of DKP solutions in ``D``. The count of a design box is ``dkp_max``
when it is proved the same for every design of the box, else -1; the proven lower bound
is kept per box in ``paving.meta["dkp_max_lower"]`` (saved with the paving; -1: none) and
the upper bound in ``paving.meta["bezout_bound"]``.

* Upper bound ``B`` (every design, every generic q): the DKP equations (pose + passive
  unknowns, the design and joints as symbolic coefficients) are rewritten with sin/cos of
  each angle ``u`` as two unknowns ``s_u, c_u`` plus ``s_u^2 + c_u^2 - 1 = 0``
  (:func:`bezout_bound`, exactly with sympy; allowed when ``u`` is periodic or bounded within
  one turn, so that ``u -> (c_u, s_u)`` is one-to-one, and ``u`` appears nowhere else); the
  result must be polynomial in the unknowns, else ``dkp_max`` is refused (``InputError``
  with the reason). ``B`` is the product of the total degrees. By the refined Bezout theorem
  (Fulton, Intersection Theory, 12.3.1) a square polynomial system has at most ``B``
  ISOLATED solutions in C^n, for every value of its coefficients. At a generic ``q`` every
  solution in ``D`` is regular; a regular solution of the trigonometric system is a regular,
  hence isolated, solution of the polynomial one (if its Jacobian killed (w, a, b), the
  circle row forces (a, b) = lambda (-s_u, c_u), and (w, lambda) would be a kernel vector of
  the trigonometric Jacobian), and distinct solutions stay distinct. So ``N(d, q) <= B``.
* Lower bound ``N`` (every design of a box): for a joint point ``q``, the sheet engine
  certifies ``N`` Krawczyk sheets over the parameter box (design box) x {q} and excludes the
  rest of ``D``; each sheet's enclosure must lie inside the open domain in every bounded
  coordinate (eliminated unknowns included). Krawczyk's uniqueness test proves every
  solution regular (for a reduced system, whose eliminated unknowns are explicit ``u_j =
  -r_j / c_j`` from equations linear in them, the full Jacobian's determinant is the reduced
  one's times the nonzero pivots, so regularity is the same), so ``q`` is generic for every
  design of the box and ``dkp_max(d) >= N``. The joint points tried: those that reached
  ``B`` on earlier boxes of the task (a pool), then the deepest points of the largest
  certified point counts on a joint grid at the box's centre (``DKP_GRID_POINTS``; the
  choice only steers, the proof is the certification over the box). A box at eps that has
  not reached ``B`` is cut into ``DKP_REFINE``^d sub-boxes, each certified with its own joint
  point: every design lies in one, so the smallest sub-box bound holds for the box.
* ``count = B`` where ``N == B`` (then ``dkp_max = B`` is proved), else -1 with ``N`` kept.
  A certified count above ``B`` would contradict the theorem: it raises.

For ``rpr2prr_design`` at ``rho1 = r``: x, y, S2, S3 are linear, ``phi`` gives s, c: degrees
2, 1, 1, 1, 1 and the circle 2, so ``B = 4``; geometrically the point (x, y) = (u - cos
phi, v - b sin phi) (u = L2 cos alpha3, v = L2 sin alpha2) runs on an ellipse of
semi-axes 1 and b that meets the circle of radius r in at most 4 points. At r = 1 the
4-solution regions of the joint torus are thin (near alpha3 = +-pi/2: 0 < |v| < |b - 1|),
and at b = 1 the ellipse is a circle: at most 2 solutions, so the boxes at b = 1 and a band
around it keep -1 with the lower bound 2.

Quantity ``"aspects"``
----------------------
The number of aspects (connected components of the regular configurations, det A != 0) of
every design of a set of design cells, where it can be certified; the definition, the
argument (isotopy over regular design cells, critical points of det A on the configuration
surface, certified separation and connection) and its hypotheses are in
:mod:`intervalws.design_aspects`. Implemented for a reduced DKP of one periodic unknown with
two free periodic joints (``rpr2prr_design``); other shapes raise ``NotImplementedError``
with the reason. The cells are the dyadic cells of each task (no wider than eps); ``count``
is -1 on the non-regular band and on components whose count could not be certified.

Distribution
------------
The design box is cut into a fixed grid of sub-boxes (tasks), each paved on its own (its own
dyadic frame). By default the task edges are the multiples of a 1-2-5 step about 16 eps wide
(1 at eps 0.05) inside the design range, with partial first and last tasks
(:func:`aligned_edges`): round designs such as b = 1 (degenerate for ``rpr2prr_design``)
lie on task edges, not inside a task's boxes; the edges are the doubles nearest the round
decimals, the same on every machine. ``grid=`` (an int or one per coordinate) cuts equal
tasks instead; the leaves are concatenated in task order, so the arrays are the same whoever
runs the tasks: serially (``processes=1``), on local processes (``ProcessPoolExecutor``, the
default; a pool broken by a dead worker is rebuilt and its lost tasks resubmitted), or on a
``dask.distributed`` Client (``client=``, a Client or a scheduler address; tasks submitted
with ``retries``; the scheduler reschedules the tasks of a dead worker). Dask is optional:
``pip install intervalws[distributed]``.

Starting a cluster::

    dask scheduler                      # prints the address, e.g. tcp://10.0.0.1:8786
    dask worker tcp://10.0.0.1:8786 --nworkers 4 --nthreads 1     # on each machine
    >>> from dask.distributed import Client                           # doctest: +SKIP
    >>> iw.design_map("rpr2prr_design", {...}, client=Client("tcp://10.0.0.1:8786"))  # doctest: +SKIP

(``client="tcp://10.0.0.1:8786"`` also works). Each worker needs intervalws installed; the
first task of a worker compiles (or loads from its disk cache) the kernels.

``time_limit`` stops collecting: finished tasks keep all their boxes, the others are one
PENDING box each; ``resume=`` (the returned incomplete Paving) runs only the unfinished tasks.
"""

import math
import os
import time
import weakref

import numpy as np
import sympy

from .exact import float_bounds
from .errors import InputError
from .design_aspects import aspect_leaves, aspect_system
from .design_dkp import dkp_leaves, dkp_system
from .model import as_model, full_circles

__all__ = ["design_map", "design_system", "task_results", "QUANTITIES"]

QUANTITIES = ("cusps", "dkp_max", "aspects")
_SYSTEMS = {}           # per process: (model key, design, slice) -> (System, info)
METHODS = ("regions", "sheets")
# rel_scale of the paver = this x eps (per design coordinate): the joint/pose boxes of a design
# box of width w are bisected down to about (w / (INNER_REL_SCALE eps)) x their domain (half
# that at eps), independent of the task grid. 200: measured on rpr2prr_design (40 was not
# enough to certify 0.05-wide boxes, finer costs time)
INNER_REL_SCALE = 200.0
# the same for the regions engine (its sub-boxes of the search domain). 50: measured on
# rpr2prr_design, rho1 = 1, eps 0.05: b in [1.8, 2.3] x L2 in [0.9, 1.3] 2.0 s against 8.3 s
# at 200, same certified share (86.5 / 87.2 %); b in [1.8, 2.3] x L2 in [1.5, 2] 100 %
REGIONS_REL_SCALE = 50.0
REL_SCALE = dict(regions=REGIONS_REL_SCALE, sheets=INNER_REL_SCALE)
# default tasks: a 1-2-5 step about this many eps wide (aligned_edges)
TASK_EPS = 16


def _number(v, what):
    if isinstance(v, bool):
        raise InputError(f"{what}: expected a number, got {v!r}")
    try:
        e = sympy.sympify(v, rational=True) if not isinstance(v, float) else sympy.Rational(repr(v))
    except (sympy.SympifyError, TypeError, SyntaxError, ValueError):
        raise InputError(f"{what}: expected a number, got {v!r}") from None
    if e.free_symbols or not e.is_number or not e.is_real or not e.is_finite:
        raise InputError(f"{what}: expected a finite real number, got {v!r}")
    return e


def _check_design(model, design, slice_):
    """Validated (names, lo, hi, slice dict) or one clear ValueError."""
    if not isinstance(design, dict) or not design:
        raise InputError("design must be a non-empty dict {name: (lo, hi)}, e.g. "
                         "{'b': (0.2, 2.5), 'L2': (0.1, 3)}")
    params = [n for n in model.parameters]
    joints = list(model.joint_names)
    names, lo, hi = [], [], []
    for k, v in design.items():
        if k not in params and k not in joints:
            raise InputError(f"design: {k!r} is neither a parameter of {model.name} "
                             f"(parameters: {', '.join(params)}) nor one of its joints "
                             f"({', '.join(joints)})")
        try:
            a, b = v
        except (TypeError, ValueError):
            raise InputError(f"design[{k!r}] must be a pair (lo, hi), got {v!r}") from None
        a, b = float(_number(a, f"design[{k!r}] lo")), float(_number(b, f"design[{k!r}] hi"))
        if not a < b:
            raise InputError(f"design[{k!r}] = ({a}, {b}) is an empty or inverted range "
                             f"(need lo < hi)")
        if k in joints:
            jl = [float(x) for x in model.joint_limits[k]]
            if a < jl[0] or b > jl[1]:
                raise InputError(f"design[{k!r}] = ({a}, {b}) leaves the joint limits "
                                 f"[{jl[0]}, {jl[1]}] of {model.name}")
        names.append(k)
        lo.append(a)
        hi.append(b)
    sl = {}
    for k, v in dict(slice_ or {}).items():
        if k not in joints:
            raise InputError(f"slice: {k!r} is not a joint of {model.name} "
                             f"(joints: {', '.join(joints)})")
        if k in design:
            raise InputError(f"slice: {k!r} is also a design coordinate; give it in one only")
        val = _number(v, f"slice[{k!r}]")
        jl = model.joint_limits[k]
        if not (sympy.sympify(jl[0]) <= val <= sympy.sympify(jl[1])):
            raise InputError(f"slice {k} = {float(val)} lies outside its joint limits "
                             f"[{float(jl[0])}, {float(jl[1])}]")
        sl[k] = val
    return names, np.array(lo), np.array(hi), sl


def design_system(model, names, slice_, quantity="cusps"):
    """The square System whose solution count is ``quantity`` (cached per process).

    Returns (System, info dict)."""
    from .cusps import eliminate_linear
    from .solve import System
    model = as_model(model)
    if quantity not in QUANTITIES:
        raise InputError(f"quantity must be one of {list(QUANTITIES)}, got {quantity!r}")
    key = (model.name, tuple(sorted(model.parameters.items())), tuple(names),
           tuple(sorted((k, str(v)) for k, v in slice_.items())), quantity)
    if key in _SYSTEMS:
        return _SYSTEMS[key]
    if quantity == "dkp_max":
        _SYSTEMS[key] = dkp_system(model, names, slice_)
        return _SYSTEMS[key]
    if quantity == "aspects":
        _SYSTEMS[key] = aspect_system(model, names, slice_)
        return _SYSTEMS[key]
    ps = model.parameter_symbols
    subs = {s: model.parameters[n] for n, s in ps.items() if n not in names}
    for k, v in slice_.items():
        subs[model.symbols[k]] = v
    # joints: fixed by the slice, design coordinates, or free
    free = [q for q in model.joints if q.name not in slice_ and q.name not in names]
    if len(free) != 2:
        raise InputError(f"quantity 'cusps' needs exactly 2 free joints (a joint plane); "
                         f"{model.name} has {len(free)} free "
                         f"({', '.join(q.name for q in free) or 'none'}) with slice "
                         f"{sorted(slice_)} and design {names}: fix the others with slice= "
                         f"or make them design coordinates")
    eqs = [sympy.sympify(e).xreplace(subs) for e in model.symbolic_equations]
    eqs += [sympy.sympify(e).xreplace(subs) for e in model.symbolic_constraints]
    F, dkp, _ = eliminate_linear(eqs, model.dkp_unknowns)
    if len(dkp) != 1:
        raise NotImplementedError(
            f"{model.name}: the reduced DKP has {len(dkp)} unknowns; design maps of cusps "
            f"are implemented when it has one (then adj J = [1] and the cusp system has no "
            f"spurious roots)")
    det = sympy.expand(sympy.diff(F[0], dkp[0]))
    tangency = sympy.expand(sympy.diff(det, dkp[0]))
    unknowns = free + list(model.dkp_unknowns)
    table = dict(model.joint_limits)
    table.update(model.bounds)
    dom = float_bounds([table[str(u)] for u in unknowns])
    periodic = full_circles(model, unknowns, table)
    params = [ps[n] if n in ps else model.symbols[n] for n in names]
    system = System(eqs + [det, tangency], params, unknowns, dom, periodic=periodic)
    info = dict(unknowns=[str(u) for u in unknowns], reduced_unknowns=[str(dkp[0])],
                det=str(det), tangency=str(tangency), periodic=list(periodic))
    _SYSTEMS[key] = (system, info)
    return _SYSTEMS[key]


# ----------------------------------------------------------------------------------------
# tasks
# ----------------------------------------------------------------------------------------

def nice_step(width):
    """The 1-2-5 step (m 10^e, m in 1, 2, 5) nearest ``width`` in ratio: (m, e)."""
    e = math.floor(math.log10(width))
    best = None
    for ee in (e - 1, e, e + 1):
        for m in (1, 2, 5):
            r = abs(math.log(m * 10.0 ** ee / width))
            if best is None or r < best[0] - 1e-12:
                best = (r, m, ee)
    return best[1], best[2]


def _round_value(k, m, e):
    """The double nearest the decimal k m 10^e (exact integers, one rounding)."""
    return float(k * m) * 10.0 ** e if e >= 0 else float(k * m) / 10.0 ** (-e)


def aligned_edges(lo, hi, eps):
    """Task edges of one design coordinate: ``lo``, the multiples of a 1-2-5 step about
    ``TASK_EPS`` eps wide strictly inside (lo, hi), and ``hi`` (partial first and last
    tasks), so that round values (b = 1, ...) fall on task edges. The edges are the doubles
    nearest the round decimals, the same on every machine."""
    m, e = nice_step(TASK_EPS * eps)
    step = m * 10.0 ** e
    k0, k1 = math.floor(lo / step) - 1, math.ceil(hi / step) + 1
    inner = [v for v in (_round_value(k, m, e) for k in range(k0, k1 + 1)) if lo < v < hi]
    return np.array([lo] + inner + [hi], float)


def _grid(names, lo, hi, eps, grid):
    """(tasks per coordinate, [(task lo, task hi)]): ``grid`` None (default) aligns the task
    edges on round values (:func:`aligned_edges`); an int or one int per coordinate cuts
    each coordinate into that many equal tasks."""
    if grid is None:
        edges = [aligned_edges(l, h, e) for l, h, e in zip(lo, hi, eps)]
        n = [len(e) - 1 for e in edges]
    else:
        n = [grid] * len(names) if isinstance(grid, int) else [int(g) for g in grid]
        if len(n) != len(names) or min(n) < 1:
            raise InputError(f"grid must be a positive int or one per design coordinate, "
                             f"got {grid!r}")
        edges = [np.linspace(l, h, k + 1) for l, h, k in zip(lo, hi, n)]
        for e, l, h in zip(edges, lo, hi):
            e[0], e[-1] = l, h
    tasks = []
    for idx in np.ndindex(*n):
        tasks.append(([float(edges[j][i]) for j, i in enumerate(idx)],
                      [float(edges[j][i + 1]) for j, i in enumerate(idx)]))
    return n, tasks


def _run_task(spec):
    """Pave one design sub-box; returns a dict of arrays (pickled back to the caller)."""
    marker = spec.get("fault_marker")
    if marker and spec["task"] == spec.get("fault_task", 0) and not os.path.exists(marker):
        with open(marker, "w") as f:
            f.write(str(os.getpid()))
        os._exit(17)                      # test hook: this worker dies in the middle of a run
    from .paving import INSIDE, OUTSIDE, UNDECIDED
    t0, c0 = time.perf_counter(), time.process_time()
    system, info = design_system(spec["model"], spec["names"], spec["slice"],
                                 spec["quantity"])
    lo, hi = np.array(spec["lo"]), np.array(spec["hi"])
    method = spec.get("method", "regions")
    if spec["quantity"] == "dkp_max":
        lower, upper, count, lowb = dkp_leaves(system, info, lo, hi, np.array(spec["eps"]))
        status = np.where(count == 0, OUTSIDE, np.where(lowb > 0, INSIDE, UNDECIDED))
        return dict(task=spec["task"], lower=lower, upper=upper, status=status.astype(np.int8),
                    count=count, lower_bound=lowb, complete=True,
                    seconds=time.perf_counter() - t0, cpu_seconds=time.process_time() - c0,
                    pid=os.getpid())
    if spec["quantity"] == "aspects":
        lower, upper, status, count = aspect_leaves(system, lo, hi, np.array(spec["eps"]))
        return dict(task=spec["task"], lower=lower, upper=upper, status=status, count=count,
                    complete=True, seconds=time.perf_counter() - t0,
                    cpu_seconds=time.process_time() - c0, pid=os.getpid())
    from .paver import pave
    from .regions import pave_regions
    engine = pave_regions if method == "regions" else pave
    p = engine(system, lo, hi, np.array(spec["eps"]), variables=spec["names"],
               rel_scale=REL_SCALE[method] * np.array(spec["eps"]))
    return dict(task=spec["task"], lower=p.lower, upper=p.upper, status=p.status,
                count=p.count, complete=p.complete, seconds=time.perf_counter() - t0,
                cpu_seconds=time.process_time() - c0, pid=os.getpid())


def _serial(specs, deadline, bar):
    out = {}
    for s in specs:
        if deadline is not None and time.monotonic() > deadline:
            break
        out[s["task"]] = _run_task(s)
        if bar is not None:
            bar.update(1)
    return out


def _processes(specs, n, deadline, bar, max_restarts=5):
    import concurrent.futures as cf
    from concurrent.futures.process import BrokenProcessPool
    import multiprocessing
    out = {}
    todo = list(specs)
    restarts = 0
    # spawn, not fork: numba's OpenMP threading layer makes a forked child abort
    ctx = multiprocessing.get_context("spawn")
    while todo:
        pool = cf.ProcessPoolExecutor(max_workers=n, mp_context=ctx)
        futs = {pool.submit(_run_task, s): s for s in todo}
        broken = False
        try:
            pending = set(futs)
            while pending:
                timeout = None if deadline is None else max(0.0, deadline - time.monotonic())
                done, pending = cf.wait(pending, timeout=timeout,
                                        return_when=cf.FIRST_COMPLETED)
                if not done:        # time limit
                    break
                for f in done:
                    try:
                        r = f.result()
                    except BrokenProcessPool:
                        broken = True
                        continue
                    out[r["task"]] = r
                    if bar is not None:
                        bar.update(1)
        finally:
            pool.shutdown(wait=not (deadline is not None and time.monotonic() > deadline),
                          cancel_futures=True)
        todo = [s for s in todo if s["task"] not in out]
        if deadline is not None and time.monotonic() > deadline:
            break
        if todo:
            if not broken:
                break
            restarts += 1
            if restarts > max_restarts:
                raise RuntimeError(f"design_map: the process pool broke {restarts} times; "
                                   f"{len(todo)} tasks not run")
    return out


def _client(client):
    if isinstance(client, str):
        try:
            from dask.distributed import Client
        except ImportError:
            raise ImportError("client= needs dask.distributed: pip install "
                              "'intervalws[distributed]'") from None
        try:
            return Client(client, timeout="5s"), True
        except (OSError, TimeoutError) as e:
            raise InputError(f"client: cannot reach a dask scheduler at {client!r} ({e})") \
                from None
    if not hasattr(client, "map") or not hasattr(client, "gather"):
        raise TypeError(f"client must be a dask.distributed.Client or a scheduler address, "
                        f"got {type(client).__name__}")
    return client, False


def _dask(client, specs, deadline, bar, retries=3):
    from dask.distributed import as_completed
    from dask.distributed import TimeoutError as DTimeout
    client, own = _client(client)
    out = {}
    try:
        if client.status not in ("running", "connecting"):
            raise InputError(f"client: the dask client is {client.status}, not running")
        futs = client.map(_run_task, specs, retries=retries, pure=False,
                          key=[f"intervalws-design-{time.time_ns()}-{s['task']}" for s in specs])
        ac = as_completed(futs, with_results=False)
        try:
            while True:
                timeout = None if deadline is None else max(0.01, deadline - time.monotonic())
                try:
                    f = _next(ac, timeout)
                except StopIteration:
                    break
                if f is None:
                    break
                r = f.result()
                out[r["task"]] = r
                if bar is not None:
                    bar.update(1)
        except DTimeout:
            pass
        finally:
            client.cancel([f for f in futs if not f.done()])
    finally:
        if own:
            client.close()
    return out


# the finished tasks of design maps made in this process, keyed by their paving (no hidden
# attribute on the result; a paving loaded from a file is read back from its boxes)
_TASK_RESULTS = weakref.WeakKeyDictionary()


def task_results(paving):
    """The finished tasks of a design map made in this process: {task index: dict of the
    task's arrays (lower, upper, status, count), ``complete``, ``seconds``}, or None for a
    paving that this process did not make (e.g. loaded from a file)."""
    return _TASK_RESULTS.get(paving)


def _results_of(paving, tasks):
    """The finished tasks of a design map: kept in memory, or (a Paving loaded from a file)
    read back from its boxes: a task is finished when none of its boxes is PENDING."""
    from .paving import PENDING
    kept = task_results(paving)
    if kept is not None:
        return {int(k): v for k, v in kept.items()}
    c = 0.5 * (paving.lower + paving.upper)
    out = {}
    for i, (a, b) in enumerate(tasks):
        sel = np.all((c >= np.array(a)) & (c <= np.array(b)), axis=1)
        if sel.any() and not np.any(paving.status[sel] == PENDING):
            out[i] = dict(task=i, lower=paving.lower[sel], upper=paving.upper[sel],
                          status=paving.status[sel], count=paving.count[sel], complete=True,
                          seconds=0.0)
            if "dkp_max_lower" in paving.meta:
                out[i]["lower_bound"] = np.asarray(paving.meta["dkp_max_lower"])[sel]
    return out


def _next(ac, timeout):
    """Next finished future of a dask as_completed, or None after ``timeout`` seconds."""
    if timeout is None:
        return next(ac)
    t_end = time.monotonic() + timeout
    while True:
        if not ac.has_ready() and ac.is_empty():
            raise StopIteration
        if ac.has_ready():
            return next(ac)
        if time.monotonic() > t_end:
            return None
        time.sleep(0.02)


# ----------------------------------------------------------------------------------------
# public
# ----------------------------------------------------------------------------------------

def design_map(model=None, design=None, *, slice=None, quantity="cusps", eps=0.05, client=None,
               processes=None, time_limit=None, resume=None, progress=False, grid=None,
               method="regions", _fault_marker=None):
    """Certified map of a quantity over a box of design parameters.

    Parameters
    ----------
    model : Model or str (may be omitted with ``resume=``: the map keeps its model)
    design : dict name -> (lo, hi): model parameters (or joints: a joint given a range is a
        design coordinate too, e.g. rho1) and their ranges
    slice : dict joint -> value, the joints fixed (the others, two for "cusps", are free)
    quantity : "cusps" (number of cusp points in the free-joint plane), "dkp_max" (the
        maximum number of DKP solutions over generic free joints; certified where a proven
        lower bound reaches the Bezout bound, the lower bounds in
        ``meta["dkp_max_lower"]``); "aspects" (the number of aspects, det A != 0, on
        certified components of regular design cells; :mod:`intervalws.design_aspects`)
    eps : float or one per design coordinate: minimum width of a design box
    client : a dask.distributed Client (or a scheduler address) to run the tasks on
    processes : number of local worker processes when no client is given (default: the
        number of CPUs, at most the number of tasks); 1 runs serially in this process
    time_limit : seconds; unfinished tasks are left PENDING (one box each), resumable
    resume : an incomplete Paving returned by design_map: run only its unfinished tasks
    progress : tqdm progress bar over tasks
    grid : tasks per design coordinate (int or list: equal tasks); default None: task edges
        on the multiples of a 1-2-5 step about 16 eps wide (e.g. 1 at eps 0.05), partial
        first and last tasks, so that round designs (b = 1) lie on task edges
    method : "regions" (default: the regions engine, counts constant on components of design
        boxes free of the characteristic set, see above) or "sheets" (the per-box Krawczyk
        sheet engine, kept for comparison)

    Returns
    -------
    Paving over the design coordinates; ``count`` is the certified number for every design
    in the box, -1 where not certified (undecided or pending).

    Examples
    --------
    >>> import intervalws as iw
    >>> p = iw.design_map("rpr2prr_design", {"b": (2.0, 2.1), "L2": (2.0, 2.1)},
    ...                   slice={"rho1": 1}, eps=0.05, processes=1)     # doctest: +SKIP
    >>> set(p.count)                                                   # doctest: +SKIP
    {16}
    """
    from .paving import Paving, PENDING
    t0 = time.perf_counter()
    if resume is not None:
        st = resume.meta.get("design")
        if not st:
            raise InputError("resume: this Paving was not made by design_map")
        if resume.complete:
            raise InputError("resume: this design map is complete: nothing to resume")
        model, design = st["model_file"], {k: tuple(v) for k, v in st["design"].items()}
        slice, quantity, eps, grid = st["slice"], st["quantity"], st["eps"], st["grid"]
        method = st.get("method", "sheets")
    if model is None:
        raise InputError("design_map needs a model (or resume=, an incomplete design map)")
    model = as_model(model)
    if method not in METHODS:
        raise InputError(f"method must be one of {list(METHODS)}, got {method!r}")
    if quantity not in QUANTITIES:
        raise InputError(f"quantity must be one of {list(QUANTITIES)}, got {quantity!r}")
    names, lo, hi, sl = _check_design(model, design, slice)
    eps_v = np.broadcast_to(np.asarray(eps, float), lo.shape).astype(float)
    if not np.all(np.isfinite(eps_v)) or np.any(eps_v <= 0):
        raise InputError(f"eps must be positive and finite, got {eps!r}")
    # builds (and checks) the system here, before any task is sent
    _, info = design_system(model, names, sl, quantity)
    n, tasks = _grid(names, lo, hi, eps_v, grid)
    specs = [dict(task=i, model=model, names=names, slice=sl, quantity=quantity,
                  eps=eps_v.tolist(), lo=a, hi=b, method=method, fault_marker=_fault_marker)
             for i, (a, b) in enumerate(tasks)]
    results = {}
    if resume is not None:
        results = _results_of(resume, tasks)
    todo = [s for s in specs if s["task"] not in results]
    deadline = None if time_limit is None else time.monotonic() + float(time_limit)
    bar = None
    if progress:
        from tqdm.auto import tqdm
        bar = tqdm(total=len(specs), initial=len(results), desc=f"design map {model.name}",
                   unit="task")
    try:
        if client is not None:
            executor = "dask"
            results.update(_dask(client, todo, deadline, bar))
        else:
            nproc = processes if processes is not None else (os.cpu_count() or 1)
            nproc = max(1, min(int(nproc), len(todo) or 1))
            if nproc == 1:
                executor = "serial"
                results.update(_serial(todo, deadline, bar))
            else:
                executor = f"processes({nproc})"
                results.update(_processes(todo, nproc, deadline, bar))
    finally:
        if bar is not None:
            bar.close()
    parts = []
    for i, (a, b) in enumerate(tasks):
        r = results.get(i)
        if r is None:
            parts.append((np.array([a]), np.array([b]), np.array([PENDING], np.int8),
                          np.array([-1], np.int32), np.array([-1], np.int32)))
        else:
            parts.append((r["lower"], r["upper"], r["status"], r["count"],
                          r.get("lower_bound", np.full(len(r["count"]), -1, np.int32))))
    lower = np.vstack([p[0] for p in parts])
    upper = np.vstack([p[1] for p in parts])
    pav = Paving.from_boxes(lower, upper, status=np.concatenate([p[2] for p in parts]),
                            variables=names)
    pav.count = np.concatenate([p[3] for p in parts]).astype(np.int32)
    pav.box_lo, pav.box_hi = lo.copy(), hi.copy()
    pav.frame_lo, pav.frame_hi = lo.copy(), hi.copy()
    done = len(results) == len(tasks) and all(r["complete"] for r in results.values())
    pav.run_status = "complete" if done else "time_limit"
    task_s = [float(results[i]["seconds"]) for i in sorted(results)]
    task_cpu = [float(results[i].get("cpu_seconds", 0.0)) for i in sorted(results)]
    pav.meta = dict(
        model=model.name, kind="design", quantity=quantity,
        parameters={k: str(v) for k, v in model.parameters.items()},
        slice={k: str(v) for k, v in sl.items()}, eps_requested=eps_v.tolist(),
        design=dict(model_file=model.file if os.path.exists(str(model.file)) else model.name,
                    design={k: [float(a), float(b)] for k, a, b in zip(names, lo, hi)},
                    slice={k: str(v) for k, v in sl.items()}, quantity=quantity,
                    eps=eps_v.tolist(), grid=list(n) if grid is not None else None,
                    method=method),
        # the engine that made the counts ("dkp_max", "aspects" do not use method=:
        # design_dkp, design_aspects)
        method=quantity if quantity in ("dkp_max", "aspects") else method,
        system=info, tasks=len(tasks), grid=list(n), tasks_done=len(results),
        task_seconds=task_s, task_cpu_seconds=task_cpu, executor=executor,
        elapsed_s=time.perf_counter() - t0)
    if quantity == "dkp_max":
        # per box: the proven lower bound of the maximum (count = it when it reaches the
        # Bezout bound, else -1); saved with the paving
        pav.meta["dkp_max_lower"] = np.concatenate([p[4] for p in parts]).astype(int).tolist()
        pav.meta["bezout_bound"] = info["bezout_bound"]
    _TASK_RESULTS[pav] = results
    return pav
