"""The path of source 000 on the 3-PPPS ("Define the trajectory": at (Y1, X3, Z2) =
(0, 9/20, 1/40), a path joining the 4 assembly modes of one aspect), certified by
``iw.certify_assembly_mode_path`` on the built-in ``3ppps_reduced``.

The three closed joint triangles P -> A -> B -> P of ``test_3ppps_reduced.LOOPS_NEG`` were
found by the oracle (``tests/oracle_3ppps.py``: quaternions, numpy Newton at joint steps
0.004). Here each is proved: certified continuation of every segment from the start mode,
det A < 0 proved along one branch, the end proved to be one DKP solution at P distinct from
the start. The end mode is compared with the oracle's numpy follow (independent: quaternion
equations, no library code). With ``INTERVALWS_SLOW=1`` all three are certified, and their
union joins the 4 det A < 0 modes.

``find_assembly_mode_path(search="loops")`` finds such triangles itself (random triangles
through P, followed in floating point) and proves them: mode 0 -> 1 in CI, 0 -> 1, 2, 3 with
``INTERVALWS_SLOW=1`` (again joining the 4 modes).

Negative tests: a segment from P that reaches the fold where mode 0 dies (det A = 0; the
oracle locates it) is refused at that segment, the stop at the oracle's fold time; a loop
that comes back to its start mode is singularity-free but no mode change; opposite det A
signs give ``found=False``.
"""

import math
import os
import re

import numpy as np
import pytest

import intervalws as iw
from intervalws.solve_kernels import inside_mod
from oracle_3ppps import SOURCE_POINT, dkp, follow, quaternion_matrix, tt_angles, _newton_one
from test_3ppps_reduced import LOOPS_NEG

SLOW = os.environ.get("INTERVALWS_SLOW") == "1"
P = {"X3": "9/20", "Y1": 0, "Z2": "1/40"}
PF = np.array([SOURCE_POINT[k] for k in ("X3", "Y1", "Z2")])
# mode 0 (det A < 0) dies at a fold about 0.195 from P in this direction (oracle)
FOLD_TO = {"X3": "0.7186", "Y1": "-0.0817", "Z2": "0.1308"}
PERIOD = np.array([2 * math.pi, 0.0, 2 * math.pi])       # phi, theta, sigma


@pytest.fixture(scope="module")
def model():
    return iw.load_model("3ppps_reduced")


@pytest.fixture(scope="module")
def modes(model):
    """Certified DKP solutions at P: (det A < 0 sorted by phi, det A > 0), and the oracle's
    det A < 0 quaternions in the same order."""
    sols = iw.solve_dkp(model, P)
    assert sols.complete and len(sols) == 8
    neg = sorted([s for s in sols if s.detA < 0], key=lambda s: s.values["phi"])
    pos = [s for s in sols if s.detA > 0]
    ref, complete = dkp(*PF)
    qneg = [s["q"] for s in ref if s["detA"] < 0]
    assert complete and len(neg) == len(qneg) == 4
    for s, o in zip(neg, [s for s in ref if s["detA"] < 0]):
        assert abs(math.remainder(s.values["phi"] - o["phi"], 2 * math.pi)) < 1e-8
    return neg, pos, qneg


def _mode_of(res, neg):
    """Indices of the certified solutions at P that are the path's end: each solve_dkp
    enclosure holds exactly one solution, so one inside the goal's region (which holds
    exactly one) is the same solution."""
    return [k for k, s in enumerate(neg)
            if inside_mod(s.lower, s.upper, res.goal.region[0], res.goal.region[1], PERIOD)]


def _angles(q):
    return np.array(tt_angles(quaternion_matrix(q)))


def _certify_loop(model, modes, loop):
    A, B, i, j = loop
    neg, _, qneg = modes
    res = iw.certify_assembly_mode_path(model, [P, A, B, P], start=neg[i])
    assert res.found and res.certified, res.reason
    assert res.sign == -1 and len(res.segments) == 3
    assert all(s.singularity_free is True for s in res.segments)
    assert all(p["ok"] for p in res.proofs)
    assert _mode_of(res, neg) == [j]
    # the oracle's follow of the same polyline (independent) ends at the same rotation
    end = follow(qneg[i], [PF, np.array(A), np.array(B), PF])
    assert end is not None
    d = np.array(list(res.goal.pose.values())) - _angles(end)
    d[[0, 2]] = np.remainder(d[[0, 2]] + math.pi, 2 * math.pi) - math.pi
    assert np.abs(d).max() < 1e-8, d
    # the end enclosure holds the oracle's end (to its float accuracy), not the start
    lo, hi = res.end
    x = _angles(end)
    x[[0, 2]] = lo[[0, 2]] + np.remainder(x[[0, 2]] - lo[[0, 2]] + 1e-9, 2 * math.pi) - 1e-9
    assert np.all(x >= lo - 1e-9) and np.all(x <= hi + 1e-9)
    return i, j


@pytest.mark.skipif(not SLOW, reason="INTERVALWS_SLOW=1: the three triangles, ~30 CPU s")
def test_three_triangles_join_the_four_modes_of_one_aspect(model, modes):
    """P -> (1.179, -0.303, -0.905) -> (1.018, 1.066, -1.22) -> P takes mode 0 to mode 1,
    the others 0 -> 2 and 3 -> 0: their union joins the 4 modes."""
    parent = list(range(4))

    def root(a):
        while parent[a] != a:
            a = parent[a]
        return a

    for loop in LOOPS_NEG:
        i, j = _certify_loop(model, modes, loop)
        parent[root(i)] = root(j)
    assert len({root(k) for k in range(4)}) == 1


BOX = {k: (-1.3, 1.3) for k in ("X3", "Y1", "Z2")}


def _search(model, modes, i, j, n_loops):
    """find_assembly_mode_path(search="loops") from mode i to mode j, checked: certified,
    the end identified as mode j, and the oracle's follow of the same polyline ends there."""
    neg, _, qneg = modes
    res = iw.find_assembly_mode_path(model, P, start=neg[i].values, goal=neg[j].values,
                                     search="loops", box=BOX, eps=0.01, max_nodes=n_loops)
    assert res.found and res.certified, res.reason
    assert res.sign == -1 and len(res.polyline) == 4 and len(res.segments) == 3
    assert np.array_equal(res.polyline[0], PF) and np.array_equal(res.polyline[-1], PF)
    assert all(s.singularity_free is True for s in res.segments)
    assert _mode_of(res, neg) == [j]
    end = follow(qneg[i], res.polyline)
    if end is None:                    # a jump at steps of 0.004 (the 0 -> 2 loop): finer
        end = follow(qneg[i], res.polyline, step=0.001)
    assert end is not None
    assert min(np.linalg.norm(end - qneg[j]), np.linalg.norm(end + qneg[j])) < 1e-8
    return res


def test_the_library_finds_and_certifies_a_mode_change(model, modes):
    """No map: 300 random closed triangles through P (seeded), mode 0 followed in floating
    point; the shortest that ends at mode 1 is then proved."""
    res = _search(model, modes, 0, 1, 300)
    assert re.search(r"\b[1-3] of 300 random triangles reach the goal", res.reason)


@pytest.mark.skipif(not SLOW, reason="INTERVALWS_SLOW=1: three searches and proofs")
def test_the_library_joins_the_four_modes_by_its_own_search(model, modes):
    for j in (1, 2, 3):
        _search(model, modes, 0, j, 2000)


def _oracle_fold_time(q, a, b, h=2e-3, levels=3):
    """The time t in [0, 1] of segment a -> b where the oracle's branch from q ends (the
    sign of its Jacobian changes, or Newton jumps), to h / 10^levels, or None."""
    s0 = np.sign(_newton_one(q, a)[1])
    t = 0.0
    for _ in range(levels + 1):
        while t + h <= 1.0:
            new, d = _newton_one(q, a + (t + h) * (b - a))
            if np.sign(d) != s0 or np.linalg.norm(new - q) > 0.02:
                break
            q, t = new, t + h
        else:
            return None
        h /= 10
    return t


def test_a_path_through_a_fold_is_refused(model, modes):
    """Segment 0 reaches the fold where mode 0 dies (det A -> 0, 8 solutions become 6):
    refused at that segment, the continuation stopping at the oracle's fold time."""
    neg, _, qneg = modes
    Q = np.array([float(FOLD_TO[k]) for k in ("X3", "Y1", "Z2")])
    t_fold = _oracle_fold_time(qneg[0], PF, Q)
    assert t_fold is not None and 0.5 < t_fold < 0.8
    assert follow(qneg[0], [PF, Q, PF]) is None
    assert len(dkp(*(PF + (t_fold - 0.02) * (Q - PF)))[0]) == 8
    assert len(dkp(*(PF + (t_fold + 0.02) * (Q - PF)))[0]) == 6
    res = iw.certify_assembly_mode_path(model, [P, FOLD_TO, P], start=neg[0])
    assert res.found and not res.certified and res.end is None
    assert res.reason.split("; ", 1)[1].startswith("segment 0 not certified")
    assert len(res.proofs) == 1 and not res.proofs[0]["ok"]
    seg = res.segments[0]
    assert seg.singularity_free is not True
    stop = min(u[0] for u in seg.undecided)
    assert abs(stop - t_fold) < 1e-3, (stop, t_fold)


def test_a_loop_back_to_the_start_mode_is_no_mode_change(model, modes):
    neg, _, _ = modes
    res = iw.certify_assembly_mode_path(
        model, np.array([[0.45, 0, 0.025], [0.5, 0.02, 0.04], [0.45, 0, 0.025]]),
        start=neg[2].values)
    assert all(s.singularity_free is True for s in res.segments)
    assert not res.certified and "returns to the start solution" in res.reason
    assert _mode_of(res, neg) == [2]


def test_opposite_signs_and_bad_polylines(model, modes):
    neg, pos, _ = modes
    res = iw.certify_assembly_mode_path(model, [P, FOLD_TO, P], start=neg[0], goal=pos[0])
    assert not res.found and not res.certified and "opposite det A signs" in res.reason
    bad = [([P, FOLD_TO], "at least 3 vertices"), ([P, FOLD_TO, FOLD_TO], "are equal"),
           ([P, FOLD_TO, (0.45, 0, 0.025 + 1e-12)], "must be closed"),
           ([P, P, FOLD_TO, P], "are equal"), ([P, {"X3": 1}, P], "gives no value"),
           ([P, [0.1, 0.2], P], "has 2 values")]
    for poly, msg in bad:
        with pytest.raises(ValueError, match=msg):
            iw.certify_assembly_mode_path(model, poly, start=neg[0])
    with pytest.raises(ValueError, match="not on the slice"):
        iw.certify_assembly_mode_path(model, [P, FOLD_TO, P], start=neg[0], slice={"Y1": 1})
    with pytest.raises(ValueError, match="same DKP solution"):
        iw.certify_assembly_mode_path(model, [P, FOLD_TO, P], start=neg[0], goal=neg[0])
    with pytest.raises(ValueError, match="not a DKP solution"):
        iw.certify_assembly_mode_path(model, [P, FOLD_TO, P],
                                      start={"phi": 0.0, "theta": 1.0, "sigma": 0.0})


def test_loop_search_without_success_and_bad_input(model, modes):
    neg, pos, _ = modes
    res = iw.find_assembly_mode_path(model, P, start=neg[0].values, goal=neg[1].values,
                                     search="loops", box=BOX, eps=0.01, max_nodes=20)
    assert not res.found and not res.certified
    assert res.reason.startswith("no path found: ") and " 20 triangles" in res.reason
    res = iw.find_assembly_mode_path(model, P, start=neg[0].values, goal=pos[0].values,
                                     search="loops", box=BOX, eps=0.01, max_nodes=20)
    assert not res.found and "opposite det A signs" in res.reason
    with pytest.raises(ValueError, match="search='loops' needs box"):
        iw.find_assembly_mode_path(model, P, start=neg[0].values, goal=neg[1].values,
                                   search="loops", eps=0.01)
    with pytest.raises(ValueError, match="eps must be positive"):
        iw.find_assembly_mode_path(model, P, start=neg[0].values, goal=neg[1].values,
                                   search="loops", box=BOX, eps=0)
