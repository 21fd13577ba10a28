"""The regions engine (intervalws/regions.py): regularity proofs against the independent
FLINT 3-RPR oracle, counts against the closed-form Orthoglide IKP, refusal / fallback cases,
resumption, bad input."""

import numpy as np
import pytest

import intervalws as iw
import intervalws.regions as R
from intervalws.maps import dkp_problem
from intervalws.solve import SolveState
from oracles import orthoglide_ikp_count, rpr3_dkp

RHO1 = 14.98
# a window of the slice where the 0-, 2-, 4- and 6-solution regions meet
WINDOW = {"rho2": (9.5, 13.5), "rho3": (14.0, 18.0)}


def _pair(r2, r3):
    sols = rpr3_dkp(RHO1, r2, r3)
    return (sum(1 for s in sols if s[3] > 0), sum(1 for s in sols if s[3] < 0))


@pytest.fixture(scope="module")
def window():
    return iw.map_joint_space("3rpr", eps=0.2, slice={"rho1": RHO1}, box=WINDOW)


def test_regularity_proofs_hold_against_the_oracle():
    """Joint boxes of width 0.25 along a line crossing the folds of the slice: on every box
    proved regular, the oracle's (n+, n-) is the same at a dense grid of points (corners and
    faces included), and some boxes are proved regular while others are not."""
    pb, _, _, fixed = dkp_problem(iw.load_model("3rpr"), {"rho1": RHO1})
    bp = pb.blocks[0][0]
    sign = R._Sign(pb, "detA")
    assert sign.active
    w = 0.25
    c2 = np.arange(10.0, 13.0, w)
    B = c2.size
    plo = np.vstack([np.full(B, fixed[0][0]), c2, np.full(B, 15.5)])
    phi = np.vstack([np.full(B, fixed[0][1]), c2 + w, np.full(B, 15.5 + w)])
    st = SolveState.initial(bp, B)
    rel = np.full(B, w / 31.5 * R.REG_SPLIT_FINAL)
    for _ in range(3):
        R.regularity(bp, plo, phi, st, rel, 16, sign=sign)
    regular = np.bincount(st.pend_owner, minlength=B) == 0
    assert 0 < regular.sum() < B, regular
    g = np.linspace(0.0, 1.0, 6)
    changes = 0
    for k in range(B):
        pairs = {_pair(plo[1, k] + a * w, plo[2, k] + b * w) for a in g for b in g}
        if regular[k]:
            assert len(pairs) == 1, (plo[1:, k], pairs)
        changes += len(pairs) > 1
    # the line does cross count changes (the test can fail)
    assert changes >= 1


def test_window_counts_match_the_oracle(window):
    p = window
    assert p.complete and p.meta["method"] == "regions"
    assert p.meta["sign_counts_of"] == "detA"
    counts = p.counts()
    assert {0, 2, 4, 6} <= set(counts), counts
    rng = np.random.default_rng(12)
    pts = rng.uniform(p.box_lo, p.box_hi, (150, 2))
    k = p.locate(pts)
    checked = 0
    for (r2, r3), b in zip(pts, k):
        if p.count[b] < 0:
            continue
        pos, neg = _pair(r2, r3)
        assert pos + neg == p.count[b], (r2, r3)
        if p.sign_counts[b, 0] >= 0:
            assert (pos, neg) == tuple(p.sign_counts[b]), (r2, r3)
        checked += 1
    assert checked >= 100
    # status follows the count
    assert np.all(p.status[p.count > 0] == iw.INSIDE)
    assert np.all(p.status[p.count == 0] == iw.OUTSIDE)
    # basic regions read the (n+, n-) of the regions engine
    kinds = {(r.counts[1], r.counts[-1]) for r in iw.basic_regions(p)}
    assert {(0, 0), (1, 1), (2, 2), (3, 3)} <= kinds, kinds


def test_orthoglide_workspace_counts_match_the_closed_form():
    ws = iw.map_workspace("orthoglide", eps=0.25, method="regions")
    assert ws.meta["method"] == "regions"
    pts = np.random.default_rng(3).uniform(ws.box_lo, ws.box_hi, (100_000, 3))
    exact = orthoglide_ikp_count(pts, L=2, lo=0, hi=4)
    c = ws.count[ws.locate(pts)]
    assert (c >= 0).mean() > 0.6
    assert not np.any((c >= 0) & (c != exact))
    assert {0, 1, 8} <= set(ws.counts())


def test_resume_gives_the_uninterrupted_paving(window):
    part = iw.map_joint_space("3rpr", eps=0.2, slice={"rho1": RHO1}, box=WINDOW,
                              max_boxes=40)
    assert not part.complete and part.volume("pending") > 0
    part = iw.resume(part, time_limit=0.0)
    assert not part.complete
    part = iw.resume(part)
    assert part.complete
    for name in ("lower", "upper", "count", "status", "sign_counts"):
        assert np.array_equal(getattr(part, name), getattr(window, name)), name


def test_a_failed_point_count_leaves_the_component_uncounted(monkeypatch):
    def fail(self, pts):
        n = pts.shape[0]
        return (np.full(n, -1), np.zeros(n, np.int64), np.full((n, 2), -1),
                None)
    monkeypatch.setattr(R.RegionsRun, "_count_points", fail)
    p = iw.map_joint_space("3rpr", eps=1.0, slice={"rho1": RHO1}, box=WINDOW)
    # no guess: only boxes proved empty keep a count (0)
    assert set(np.unique(p.count)) <= {-1, 0}
    assert np.all(p.status[p.count < 0] == iw.UNDECIDED)
    assert p.meta["regions"]["point_failures"] == p.meta["regions"]["point_counts"] > 0


def test_signs_run_the_sheet_engine():
    p = iw.map_joint_space("3rpr", eps=2.0, slice={"rho1": RHO1}, box=WINDOW, signs=["detA"])
    assert p.meta["method"] == "sheets"


def test_unbounded_search_domain_is_refused():
    with pytest.raises(ValueError, match=r"not bounded in y"):
        R.check_domain(["x", "y"], [0.0, -np.inf], [1.0, 2.0], [0.0, 0.0], "pose box")
    # a periodic coordinate over the whole circle has no faces: accepted
    R.check_domain(["a"], [-np.pi, ], [np.pi], [2 * np.pi], "pose box")


@pytest.mark.parametrize("kwargs, match", [
    (dict(eps=0), "eps must be a positive"),
    (dict(eps=-1), "eps must be a positive"),
    (dict(eps=0.5, slice={"rho1": 40}), "outside its bounds"),
    (dict(eps=0.5, box={"rho2": (1, float("inf"))}), "finite"),
    (dict(eps=0.5, method="grid"), "method must be one of"),
])
def test_bad_input_one_clear_error(kwargs, match):
    with pytest.raises(ValueError, match=match):
        iw.map_joint_space("3rpr", **kwargs)


def test_a_paving_does_not_depend_on_the_chunk_size():
    """Rounds and give-ups are decided per box (a box at eps gets REG_ROUNDS_FINAL rounds
    in any chunk), so the 3-D paving of a box across two folds is the same in one chunk
    and in chunks of 7 boxes."""
    pb, (lo, hi), _, _ = dkp_problem(iw.load_model("3rpr"), None)
    full = np.asarray(hi, float) - np.asarray(lo, float)
    blo, bhi = np.array([14.5, 13.5, 22.0]), np.array([15.5, 16.5, 23.0])
    maps = [R.pave_regions(pb, blo, bhi, 0.3, variables=["rho1", "rho2", "rho3"],
                           rel_scale=full, sign_name="detA", chunk=c) for c in (20000, 7)]
    a, b = maps
    assert a.complete and b.complete
    assert (a.count >= 0).any() and (a.count < 0).any()
    for name in ("lower", "upper", "count", "status", "sign_counts"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name


def test_take_is_a_contiguous_column_selection():
    from intervalws.problem import take
    a = np.arange(24.0).reshape(3, 8)
    idx = np.array([5, 0, 5, 7])
    mask = np.arange(8) % 3 == 0
    for k in (idx, mask, np.zeros(0, np.int64)):
        t = take(a, k)
        assert t.flags.c_contiguous and np.array_equal(t, a[:, k])
    with pytest.raises(IndexError):
        take(a, mask[:5])


def test_inverse_of_the_midpoint_3x3_matrices():
    """The adjugate inverse (the preconditioner of the regularity test) against numpy's;
    singular and non-finite columns are not ok."""
    rng = np.random.default_rng(3)
    A = rng.normal(size=(50, 3, 3))
    A[1] = [[1, 2, 3], [2, 4, 6], [0, 1, 0]]          # singular
    A[2, 0, 0] = np.inf
    cols = A.reshape(50, 9).T.copy()
    y, ok = R._inv_mid(cols, cols, 3)
    assert not ok[1] and not ok[2] and ok[3:].all()
    Y = y.T.reshape(50, 3, 3)
    assert np.allclose(Y[3:], np.linalg.inv(A[3:]), rtol=1e-9, atol=1e-9)
    assert np.all(y[:, ~ok] == 0.0)


def test_state_select_matches_a_loop():
    """SolveState.select (a counting sort) against the plain definition: for each selected
    box t, in order, the items of boxes[t] in their order, renumbered new_index[t]."""
    rng = np.random.default_rng(5)
    B, N = 30, 200
    own = rng.integers(0, B, N)
    lo = rng.normal(size=(2, N))
    st = SolveState(2, own, lo, lo + 1, own[::3].copy(), lo[:, ::3], lo[:, ::3] + 1,
                    lo[:, ::3], lo[:, ::3] + 1)
    si = np.sort(rng.choice(B, 12, replace=False))
    for boxes, new in ((np.repeat(si, 2), np.arange(24)), (rng.permutation(B)[:9], None)):
        s = st.select(boxes, new)
        nidx = np.arange(boxes.size) if new is None else new
        for owner, arr, got_o, got in ((st.pend_owner, st.pend_lo, s.pend_owner, s.pend_lo),
                                       (st.sh_owner, st.sh_lo, s.sh_owner, s.sh_lo)):
            exp = [(nidx[t], i) for t in np.argsort(boxes, kind="stable")
                   for i in np.nonzero(owner == boxes[t])[0]]
            exp.sort(key=lambda e: e[1])          # items keep their original order
            assert np.array_equal(got_o, [o for o, _ in exp])
            assert np.array_equal(got, arr[:, [i for _, i in exp]])
