"""design_map(..., quantity="aspects") (issue 14): the certified number of aspects of
rpr2prr_design designs against an independent voxel oracle (tests/oracle_aspects.py)."""

import os

import numpy as np
import pytest

from intervalws.design import design_map
from intervalws.design_aspects import aspect_system, aspects_at
from intervalws.model import as_model
from oracle_aspects import aspect_count, branch_count

MODEL = "rpr2prr_design"
SLICE = {"rho1": 1}
SLOW = os.environ.get("INTERVALWS_SLOW") == "1"
# a window across the 2 / 4 aspects transition (see the README's aspects map)
WINDOW = {"b": (0.3, 0.7), "L2": (0.3, 0.7)}


@pytest.fixture(scope="module")
def window():
    return design_map(MODEL, WINDOW, slice=SLICE, quantity="aspects", eps=0.05, processes=1)


def _random_inside(p, n, rng):
    """n random designs inside certified boxes of p (box chosen by area)."""
    sel = np.nonzero(p.count >= 0)[0]
    w = np.prod(p.upper[sel] - p.lower[sel], axis=1)
    k = rng.choice(sel, size=n, p=w / w.sum())
    t = rng.random((n, p.lower.shape[1]))
    return p.lower[k] + t * (p.upper[k] - p.lower[k]), p.count[k]


def test_window_counts_equal_the_oracle(window):
    p = window
    assert p.complete and p.meta["quantity"] == "aspects" and p.meta["method"] == "aspects"
    assert set(np.unique(p.count)) >= {-1, 2, 4}
    # the source's "RPR-2PRR: 2 aspects" holds for part of the window (and 4 elsewhere)
    d, c = _random_inside(p, 6, np.random.default_rng(14))
    for (b, L2), k in zip(d, c):
        assert aspect_count(b, L2, 1.0, N=64)[0] == k, (b, L2, k)


def test_band_holds_the_transition(window):
    # stage A soundness: along a line of designs crossing the window, the oracle's count
    # changes only inside non-regular (undecided) cells, never inside a certified one
    p = window
    (b0, b1), (l0, l1) = WINDOW["b"], WINDOW["L2"]
    pts = np.stack([np.linspace(b0, b1, 41)[1:-1], np.full(39, 0.5 * (l0 + l1))], 1)
    box = p.locate(pts)
    counts = [aspect_count(b, L2, 1.0, N=64)[0] for b, L2 in pts]
    certified = p.count[box] >= 0
    assert len(set(counts)) > 1, "the line must cross the transition"
    for i in range(len(pts) - 1):
        if counts[i] != counts[i + 1]:
            # the change lies between two samples: one of them is off the certified cells,
            # or they lie in certified cells of different counts (a band between them)
            assert not (certified[i] and certified[i + 1] and box[i] == box[i + 1])
    assert np.all(p.count[box][certified] == np.array(counts)[certified])
    # two certified cells of different counts on the line are separated by undecided ones
    ci = np.nonzero(certified)[0]
    jumps = [(i, j) for i, j in zip(ci[:-1], ci[1:]) if p.count[box[i]] != p.count[box[j]]]
    assert jumps and all(j > i + 1 for i, j in jumps)


def test_aspects_at_two_and_four():
    a, info = aspect_system(as_model(MODEL), ["b", "L2"], SLICE)
    assert info["det_factor"] == "-1" and info["guards"] == ["x", "y", "S2", "S3"]
    assert aspects_at(a, np.array([0.7, 0.4])) == 2 == aspect_count(0.7, 0.4)[0]
    assert aspects_at(a, np.array([0.5, 0.3])) == 4 == aspect_count(0.5, 0.3)[0]


def test_guards_are_the_exact_bounds():
    # stage A (iii) proves every configuration strictly inside the model's bounds: the
    # exact ones (outward-rounded bounds would admit a configuration an ulp beyond them)
    m = as_model(MODEL)
    a, _ = aspect_system(m, ["b", "L2"], SLICE)
    assert [(lo, hi) for _, _, lo, hi in a.guards] == [m.bounds[n] for n in a.info["guards"]]


def test_wrong_shape_is_refused():
    with pytest.raises(NotImplementedError, match="reduced DKP has 3 unknowns"):
        design_map("3rpr", {"A2x": (15, 16)}, slice={"rho1": 15}, quantity="aspects",
                   processes=1)
    with pytest.raises(NotImplementedError, match="3 free joints"):
        design_map(MODEL, {"b": (1, 2)}, slice={}, quantity="aspects", processes=1)


def test_cli_aspects(tmp_path, design_cli):
    rc, text, s = design_cli(MODEL, "0.5:0.55", "0.7:0.75", "aspects")
    assert rc == 0 and "certified" in text
    assert s["quantity"] == "aspects" and s["method"] == "aspects"
    assert s["area_by_count"] == {"2": pytest.approx(0.05 * 0.05)}
    assert (tmp_path / "design_map.png").exists()


def test_time_limit_and_resume():
    box = {"b": (0.5, 0.55), "L2": (0.7, 0.75)}
    p = design_map(MODEL, box, slice=SLICE, quantity="aspects", eps=0.05, processes=1,
                   time_limit=1e-9)
    assert not p.complete and p.run_status == "time_limit" and np.all(p.count == -1)
    q = design_map(resume=p, processes=1)
    assert q.complete and q.meta["quantity"] == "aspects" and set(q.count) == {2}
    assert np.allclose(q.box_volumes().sum(), 0.05 * 0.05)


@pytest.mark.skipif(not SLOW, reason="INTERVALWS_SLOW=1: serial, processes and dask")
def test_executors_give_identical_arrays():
    pytest.importorskip("dask.distributed")
    from dask.distributed import Client, LocalCluster
    two = design_map(MODEL, WINDOW, slice=SLICE, quantity="aspects", eps=0.05, processes=2,
                     grid=2)
    serial = design_map(MODEL, WINDOW, slice=SLICE, quantity="aspects", eps=0.05,
                        processes=1, grid=2)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True) as cl, \
            Client(cl) as client:
        dk = design_map(MODEL, WINDOW, slice=SLICE, quantity="aspects", eps=0.05,
                        client=client, grid=2)
    for p in (two, dk):
        assert np.array_equal(p.lower, serial.lower) and np.array_equal(p.upper, serial.upper)
        assert np.array_equal(p.count, serial.count)
        assert np.array_equal(p.status, serial.status)


@pytest.mark.skipif(not SLOW, reason="INTERVALWS_SLOW=1: the full aspects map")
def test_full_map_against_the_oracle():
    p = design_map(MODEL, {"b": (0.2, 2.5), "L2": (0.1, 3.0)}, slice=SLICE,
                   quantity="aspects", eps=0.05, processes=2)
    assert sum(p.box_volumes()[p.count >= 0]) >= 0.85 * 2.3 * 2.9
    d, c = _random_inside(p, 200, np.random.default_rng(0))
    # the voxel oracle misses thin necks of an aspect next to a transition at N = 96 (e.g.
    # b = 2, L2 = 1.1: 4 at N = 96, 2 at N = 160 and 224); a disagreement is re-checked finer
    bad = [(b, L2, k) for (b, L2), k in zip(d, c) if aspect_count(b, L2, 1.0, N=96)[0] != k
           and aspect_count(b, L2, 1.0, N=224)[0] != k]
    assert not bad


def test_the_two_oracles_agree():
    # the voxel oracle (T^3) and the 2-D branch oracle ((phi, th) with four graphs) at
    # designs of 2, 4 and 8 aspects
    for b, L2, k in ((0.7, 0.4, 2), (0.5, 0.3, 4), (0.3, 2.5, 8)):
        assert branch_count(b, L2, 1.0, n=400)[0] == aspect_count(b, L2, 1.0, N=64)[0] == k


@pytest.mark.skipif(not SLOW, reason="INTERVALWS_SLOW=1: other slices, the 2-D oracle")
@pytest.mark.parametrize("rho1, box", [("3/10", {"b": (0.78, 0.88), "L2": (0.94, 1.04)}),
                                       ("2", {"b": (0.4, 0.5), "L2": (0.78, 0.88)}),
                                       ("14/5", {"b": (1.97, 2.07), "L2": (2.36, 2.46)})])
def test_other_slices_against_the_branch_oracle(rho1, box):
    import sympy
    p = design_map(MODEL, box, slice={"rho1": rho1}, quantity="aspects", eps=0.05,
                   processes=1)
    assert p.complete and np.any(p.count >= 0)
    d, c = _random_inside(p, 20, np.random.default_rng(3))
    r = float(sympy.Rational(rho1))
    bad = [(b, L2, k) for (b, L2), k in zip(d, c) if branch_count(b, L2, r)[0] != k and
           branch_count(b, L2, r, n=2000)[0] != k]
    assert not bad
