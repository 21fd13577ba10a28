"""Aspects, generalized aspects, basic regions, uniqueness domains (intervalws.aspects).

Synthetic pavings check the sheet-matching rules exactly; robot tests map coarse pavings
and compare with the source counts (seed 000, slide "Aspects") and with an independent
numpy evaluation of det A. Each robot test states its pose box and eps, and how it checks
that the box boundary does not cut an aspect.
"""

import numpy as np
import pytest

import intervalws as iw
from intervalws.aspects import (aspects, aspect_labels, basic_regions, sheet_graph,
                                uniqueness_domains)
from intervalws.model import Model


# ---------------------------------------------------------------------------------------------
# synthetic pavings
# ---------------------------------------------------------------------------------------------

def _paving(lower, upper, sheets, status=None, count=None):
    p = iw.Paving.from_boxes(np.array(lower, float), np.array(upper, float), status=status)
    S = len(sheets)
    p.sheets = dict(
        box=np.array([s[0] for s in sheets], np.int64),
        lo=np.array([[s[1][0]] for s in sheets], float),
        hi=np.array([[s[1][1]] for s in sheets], float),
        klo=np.array([[s[2][0]] for s in sheets], float),
        khi=np.array([[s[2][1]] for s in sheets], float),
        detA=np.array([s[3] for s in sheets], np.int8),
        detB=np.zeros(S, np.int8), mode=np.zeros((S, 0), np.int8))
    p.unknowns = ["u"]
    if count is not None:
        p.count = np.array(count, np.int32)
    return p


# boxes [0,1], [1,2], [2,3] on a line; sheets (box, C, K, detA sign)
ROW = ([[0.0], [1.0], [2.0]], [[1.0], [2.0], [3.0]])


def test_match_and_no_match():
    sheets = [
        (0, (0.0, 2.0), (1.0, 1.6), +1),   # 0
        (1, (0.5, 3.0), (1.5, 2.0), +1),   # 1: K0 in C1 -> same branch as 0
        (1, (5.0, 6.0), (5.2, 5.5), -1),   # 2
        (2, (5.3, 7.0), (5.4, 6.5), -1),   # 3: K2 not in C3, K3 not in C2, K overlap: ambiguous
        (2, (9.0, 9.9), (9.2, 9.4), -1),   # 4: K disjoint from every sheet of box 1: distinct
    ]
    p = _paving(*ROW, sheets, count=[1, 2, 2])
    g = sheet_graph(p)
    assert sorted(zip(g.edge_i.tolist(), g.edge_j.tolist())) == [(0, 1)]
    assert sorted(zip(g.ambiguous_i.tolist(), g.ambiguous_j.tolist())) == [(2, 3)]
    assert g.ambiguous_boxes.tolist() == [[1, 2]]
    assert g.conflict_i.size == 0
    A = aspects(p)
    assert [(a.sign, a.nodes) for a in A] == [(1, 2), (-1, 1), (-1, 1), (-1, 1)]
    lab = A.labels
    assert lab[0] == lab[1] and len({lab[2], lab[3], lab[4]}) == 3
    assert A[0].boxes.tolist() == [0, 1] and A[0].volume == pytest.approx(2.0)
    assert A[0].bbox[0].tolist() == [0.0] and A[0].bbox[1].tolist() == [2.0]
    # the ambiguous pair may be one branch: flagged, never merged
    assert A[lab[2]].may_connect_through_undecided and A[lab[3]].may_connect_through_undecided
    assert A[lab[2]].group == A[lab[3]].group
    assert not A[lab[4]].may_connect_through_undecided
    assert not A[0].may_connect_through_undecided
    assert aspect_labels(p).tolist() == lab.tolist()


def test_signs_must_agree_and_be_decided():
    sheets = [
        (0, (0.0, 2.0), (1.0, 1.6), +1),
        (1, (0.5, 3.0), (1.5, 2.0), 0),    # same branch, undecided sign: not an aspect node
        (2, (0.5, 3.0), (1.2, 1.8), +1),   # same branch again
    ]
    p = _paving(*ROW, sheets, count=[1, 1, 1])
    g = sheet_graph(p)
    assert g.same_i.size == 2 and g.edge_i.size == 0
    A = aspects(p)
    assert len(A) == 2 and A.labels[1] == -1
    # both + components touch the undecided sheet between them: may be one aspect
    assert all(a.may_connect_through_undecided and a.touches_undecided for a in A)
    # a proved-same pair with opposite decided signs is a soundness alarm, not an edge
    sheets[1] = (1, (0.5, 3.0), (1.5, 2.0), -1)
    g = sheet_graph(_paving(*ROW, sheets, count=[1, 1, 1]))
    assert g.edge_i.size == 0 and sorted(g.conflict_i.tolist() + g.conflict_j.tolist()) == [0, 1, 1, 2]


def test_undecided_box_links_only_same_signs():
    # boxes 0 | 1 (undecided, no sheet) | 2 and a box 3 above box 1; 2-D, one unknown
    lower = [[0, 0], [1, 0], [2, 0], [1, 1]]
    upper = [[1, 1], [2, 1], [3, 1], [2, 2]]
    sheets = [(0, (0, 1), (0.2, 0.4), +1), (2, (0, 1), (0.2, 0.4), +1),
              (3, (0, 1), (0.2, 0.4), -1)]
    st = [iw.INSIDE, iw.UNDECIDED, iw.INSIDE, iw.INSIDE]
    p = _paving(lower, upper, sheets, status=st, count=[1, -1, 1, 1])
    A = aspects(p)
    plus = [a for a in A if a.sign > 0]
    minus = [a for a in A if a.sign < 0]
    assert len(plus) == 2 and len(minus) == 1
    assert all(a.may_connect_through_undecided for a in plus)
    assert plus[0].group == plus[1].group
    assert minus[0].touches_undecided and not minus[0].may_connect_through_undecided


def test_periodic_unknown_shift():
    # the same branch recorded near +pi in one box and near -pi in the next
    sheets = [(0, (3.0, np.pi), (3.05, 3.10), +1),
              (1, (3.0 - 2 * np.pi, -2.9), (3.06 - 2 * np.pi, 3.09 - 2 * np.pi), +1)]
    p = _paving(ROW[0][:2], ROW[1][:2], sheets, count=[1, 1])
    assert len(aspects(p)) == 2
    assert len(aspects(p, periodic_unknowns=["u"])) == 1


def test_basic_regions_and_uniqueness_bound_synthetic():
    lower = [[0.0], [1.0], [2.0], [3.0], [4.0]]
    upper = [[1.0], [2.0], [3.0], [4.0], [5.0]]
    sheets = [(0, (0, 1), (0.1, 0.2), +1), (0, (2, 3), (2.1, 2.2), -1),
              (1, (0, 1), (0.1, 0.2), +1), (1, (2, 3), (2.1, 2.2), -1),
              (2, (0, 1), (0.1, 0.2), +1), (2, (2, 3), (2.1, 2.2), -1),
              (2, (4, 5), (4.1, 4.2), +1), (2, (6, 7), (6.1, 6.2), -1),
              (3, (0, 1), (0.1, 0.2), 0), (4, (0, 1), (0.1, 0.2), +1)]
    p = _paving(lower, upper, sheets, count=[2, 2, 4, 1, -1])
    R = basic_regions(p)
    assert [(r.counts[1], r.counts[-1], r.boxes.tolist()) for r in R] == [(1, 1, [0, 1]),
                                                                        (2, 2, [2])]
    assert R.labels.tolist() == [0, 0, 1, -1, -1]
    assert R.undecided_volume == pytest.approx(2.0)
    ud = uniqueness_domains(None, joint_paving=p)
    assert ud.lower_bound == {1: 2, -1: 2} and ud.cuspidal


# ---------------------------------------------------------------------------------------------
# robots
# ---------------------------------------------------------------------------------------------
