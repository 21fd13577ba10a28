"""3-RPS cusps on the slice rho1 = 3 (issue 13), per operation mode, against independent
solvers.

``iw.cusps`` runs on the leg-angle form of the 3-RPS (``models/3rps_legs.toml``: 3 unknowns,
both operation modes; its header says why its cusps are those of ``3rps.toml``). Checked here
without the library's cusp code:

* multi-start float Newton on the leg-angle cusp system built here with sympy (E = 0,
  det dE/dth = 0, grad det . adj[:, k] = 0 for k = 1, 2, 3), refined by mpmath at 40 digits:
  no oracle root lies in two certified enclosures, every oracle root off the transition
  curve T (q1 = q4 = 0, where the two modes cross) is certified, and every root on T (a
  continuum of roots of every column system, with singular Jacobians, no cusp of either
  mode) lies in an undecided box, never in a certified one (so ``complete`` is False);
* per mode: the 4 certified cusps are OM1, with their mirror and leg 2 <-> 3 images; the 4
  OM2 cusps lie on T (Whitney system of 3rps[OM2]; exact check of T's joint image below)
  and are left undecided there, not counted; ``iw.certify_cusps`` certifies them with the
  OM2 equations alone (in CI: no compiled kernel), checked below against this file's
  own Whitney Newton;
* each certified cusp, mapped to a pose by tests/oracle_3rps.py (P = centroid, unit quaternion
  from the platform frame), is in the operation mode it is reported in, and is a cusp of that
  mode's quaternion model (3rps[OM1] or 3rps[OM2]: the 6 equations in px, py, pz and three
  quaternion components): mpmath Newton at 40 digits on the determinant-free Whitney system
  F = 0, A v = 0, w^T A = 0, w^T D^2F[v, v] = 0 (v, w normalised by one component) converges
  next to it (another formulation and other coordinates than the certified one).

The kernels of the leg-angle cusp system compile once (several minutes on the loaded shared
machine, 4,829 lines in 5 kernels) and the oracle takes minutes: the test runs with
INTERVALWS_SLOW=1.
"""
import functools
import itertools
import os

import mpmath
import numpy as np
import pytest
import sympy

import intervalws as iw
from oracle_3rps import _legs, _quat, operation_mode

SLOW = os.environ.get("INTERVALWS_SLOW") == "1"
BOX = {"rho2": (0.25, 5), "rho3": (0.25, 5)}
CUSP = (1.6036, 3.0)


def _leg_equations():
    """|B_i - B_j|^2 - 3 in the leg angles t1..t3 and r2, r3 (rho1 = 3, g = h = 1)."""
    t = sympy.symbols("t1:4")
    r2, r3 = sympy.symbols("r2 r3")
    rho = (sympy.Integer(3), r2, r3)
    dirs = ((1, 0), (-sympy.Rational(1, 2), sympy.sqrt(3) / 2),
            (-sympy.Rational(1, 2), -sympy.sqrt(3) / 2))
    B = [((1 + rho[i] * sympy.cos(t[i])) * dirs[i][0],
          (1 + rho[i] * sympy.cos(t[i])) * dirs[i][1], rho[i] * sympy.sin(t[i]))
         for i in range(3)]
    d2 = lambda a, b: sum((x - y) ** 2 for x, y in zip(a, b))  # noqa: E731
    return [d2(B[0], B[1]) - 3, d2(B[1], B[2]) - 3, d2(B[2], B[0]) - 3]


@functools.lru_cache(maxsize=1)
def _leg_system():
    """The leg-angle cusp systems (k = 0, 1, 2) and Jacobians in (th1, th2, th3, rho2, rho3),
    as numpy and mpmath functions (rho1 = 3, g = h = 1)."""
    t = sympy.symbols("t1:4")
    r2, r3 = sympy.symbols("r2 r3")
    E = _leg_equations()
    J = sympy.Matrix(E).jacobian(t)
    det = J.det()
    adj = J.adjugate()
    grad = [sympy.diff(det, v) for v in t]
    X = list(t) + [r2, r3]
    out = []
    for k in range(3):
        G = E + [det, sum(grad[i] * adj[i, k] for i in range(3))]
        JG = sympy.Matrix(G).jacobian(X)
        out.append((sympy.lambdify(X, G, "numpy"), sympy.lambdify(X, JG.tolist(), "numpy"),
                    sympy.lambdify(X, G, "mpmath"), sympy.lambdify(X, JG, "mpmath")))
    return out, sympy.lambdify(X, list(adj), "mpmath")


def leg_cusps_oracle(lo=0.3, hi=4.95, n_th=4, n_rho=4):
    """Every leg-angle cusp found by multi-start Newton: list of (th1, th2, th3, rho2, rho3)."""
    systems, fadj = _leg_system()
    g = np.linspace(-np.pi, np.pi, n_th, endpoint=False) + np.pi / n_th
    r = np.linspace(lo, hi, n_rho)
    st = np.array([p for p in itertools.product(g, g, g, r, r)]).T       # (5, N)
    found, seen = [], []
    for k, (fG, fJ, mG, mJ) in enumerate(systems):
        x = st.copy()
        with np.errstate(all="ignore"):
            for _ in range(25):
                G = _batch(fG(*x), x.shape[1])                                # (5, N)
                Jm = np.moveaxis(_batch(fJ(*x), x.shape[1]), -1, 0)           # (N, 5, 5)
                ok = np.isfinite(Jm).all(axis=(1, 2)) & (np.abs(np.linalg.det(Jm)) > 1e-12)
                Jm[~ok] = np.eye(5)
                step = np.linalg.solve(Jm, np.nan_to_num(G.T)[:, :, None])[:, :, 0]
                step[~ok] = 0
                x = x - np.clip(step.T, -0.3, 0.3)
            G = _batch(fG(*x), x.shape[1])
        good = np.isfinite(x).all(axis=0) & (np.max(np.abs(G), axis=0) < 1e-10)
        good &= (x[3] > BOX["rho2"][0]) & (x[3] < BOX["rho2"][1])
        good &= (x[4] > BOX["rho3"][0]) & (x[4] < BOX["rho3"][1])
        for p in x[:, good].T:
            p = p.copy()
            p[:3] = np.mod(p[:3] + np.pi, 2 * np.pi) - np.pi
            if any(_same(p, q, 1e-6) for q in seen):
                continue
            seen.append(p)
            with mpmath.workdps(40):
                v = mpmath.matrix([mpmath.mpf(float(c)) for c in p])
                try:
                    for _ in range(8):
                        v = v - mpmath.lu_solve(mpmath.matrix(mJ(*v)), mpmath.matrix(mG(*v)))
                except ZeroDivisionError:
                    continue            # a singular root (not an isolated cusp)
                if not mpmath.norm(mpmath.matrix(mG(*v))) < mpmath.mpf(10) ** -30:
                    continue            # a float root that mpmath does not confirm
                a = np.array([float(c) for c in fadj(*v)]).reshape(3, 3)
                if np.linalg.norm(a[:, k]) < 1e-8 * (1 + np.abs(a).max()):
                    continue            # a spurious root of this column: w_k = 0
                q = np.array([float(c) for c in v])
            q[:3] = np.mod(q[:3] + np.pi, 2 * np.pi) - np.pi
            if not any(_same(q, f) for f in found):
                found.append(q)
    return found


def _batch(values, N):
    """A lambdified list or matrix of numpy values (some constant) as an array (..., N)."""
    rows = values.tolist() if hasattr(values, "tolist") else values
    if rows and isinstance(rows[0], list):
        return np.array([[np.broadcast_to(np.asarray(e, float), (N,)) for e in r]
                         for r in rows])
    return np.array([np.broadcast_to(np.asarray(e, float), (N,)) for e in rows])


def _same(p, q, tol=1e-7):
    d = np.abs(p - q)
    d[:3] = np.abs(np.mod(p[:3] - q[:3] + np.pi, 2 * np.pi) - np.pi)
    return bool(np.max(d) < tol)


def _pose_and_mode(th, rho2, rho3):
    """(P, q, mode) of leg angles by tests/oracle_3rps.py (mpmath, 40 digits)."""
    with mpmath.workdps(40):
        B = _legs([mpmath.mpf(float(v)) for v in th],
                  [mpmath.mpf(3), mpmath.mpf(float(rho2)), mpmath.mpf(float(rho3))],
                  mpmath.mpf(1))
        P, q = _quat(B, mpmath.mpf(1))
        mode, q = operation_mode(q, 1e-12, f"leg angles {th}")
        return [float(c) for c in P], [float(c) for c in q], mode


@functools.lru_cache(maxsize=2)
def _whitney(mode):
    """F, A v, w^T A, w^T D^2F[v, v] of 3rps[mode] as lambdified mpmath functions of
    (rho2, rho3, X, v, w) (X: the mode's 6 pose unknowns)."""
    m = iw.load_model("3rps").operation_mode(mode)
    X = list(m.dkp_unknowns)
    F = [e.xreplace({m.joints[0]: 3}) for e in m.F]
    A = sympy.Matrix(F).jacobian(X)
    v = sympy.symbols("v1:7")
    w = sympy.symbols("w1:7")
    s = sympy.Symbol("s")
    shift = {x: x + s * vi for x, vi in zip(X, v)}
    second = [sympy.diff(e.xreplace(shift), s, 2).subs(s, 0) for e in F]
    Av = list(A * sympy.Matrix(v))
    wA = list(sympy.Matrix(w).T * A)
    cusp = sum(wi * si for wi, si in zip(w, second))
    args = [m.joints[1], m.joints[2]] + X + list(v) + list(w)
    return (sympy.lambdify(args, [F, Av, wA, cusp], "mpmath"),
            sympy.lambdify(args[:8], list(A), "mpmath"), [x.name for x in X])


def whitney_newton(mode, rho2, rho3, pose):
    """mpmath Newton (40 digits) on the square Whitney system of 3rps[mode] from a pose;
    returns (rho2, rho3, X) at convergence, or None."""
    f, fA, names = _whitney(mode)
    with mpmath.workdps(40):
        x0 = [mpmath.mpf(float(pose[n])) for n in names]
        A = np.array([float(c) for c in fA(rho2, rho3, *x0)]).reshape(6, 6)
        U, S, Vt = np.linalg.svd(A)
        v0, w0 = Vt[-1], U[:, -1]
        k, l_ = int(np.argmax(np.abs(v0))), int(np.argmax(np.abs(w0)))
        v0, w0 = v0 / v0[k], w0 / w0[l_]
        vi = [i for i in range(6) if i != k]
        wi = [i for i in range(6) if i != l_]

        def unpack(z):
            v = [mpmath.mpf(1) if i == k else z[8 + vi.index(i)] for i in range(6)]
            w = [mpmath.mpf(1) if i == l_ else z[13 + wi.index(i)] for i in range(6)]
            return [z[0], z[1]] + list(z[2:8]) + v + w

        def G(*z):
            F, Av, wA, cusp = f(*unpack(list(z)))
            return list(F) + list(Av) + [wA[i] for i in range(6) if i != k] + [cusp]

        z0 = ([mpmath.mpf(float(rho2)), mpmath.mpf(float(rho3))] + x0
              + [mpmath.mpf(float(v0[i])) for i in vi] + [mpmath.mpf(float(w0[i])) for i in wi])
        try:
            z = mpmath.findroot(G, z0, tol=mpmath.mpf(10) ** -60, maxsteps=30)
        except (ValueError, ZeroDivisionError):
            return None
        if max(abs(c) for c in G(*z)) > mpmath.mpf(10) ** -30:
            return None
        return [float(z[0]), float(z[1])] + [float(z[i]) for i in range(2, 8)]


@pytest.fixture(scope="module")
def legs_cusps():
    return iw.cusps(iw.load_model("3rps_legs"), slice={"rho1": 3}, box=BOX, starts=5,
                    max_boxes=20_000)


@pytest.mark.skipif(not SLOW, reason="the 3-RPS leg-angle cusp kernels compile for minutes; "
                                     "set INTERVALWS_SLOW=1")
def test_3rps_cusps_per_mode_match_independent_solvers(legs_cusps):
    res = legs_cusps
    # complete is False: the exclusion of the rest of the 5-D search stops at max_boxes (the
    # cusps come from the Newton grid, each certified by Krawczyk)
    assert len(res) >= 2 and np.all(res.width <= 1e-9) and not res.complete
    assert res.variables == ("rho1", "rho2", "rho3", "th1", "th2", "th3")
    # completeness against the multi-start oracle
    oracle = leg_cusps_oracle()
    assert oracle
    cols = [res.variables.index(n) for n in ("th1", "th2", "th3", "rho2", "rho3")]
    matched = set()
    for p in oracle:
        hits = [i for i in range(len(res))
                if all(_in(res.lower[i, j], res.upper[i, j], p[c], c < 3)
                       for c, j in enumerate(cols))]
        assert len(hits) <= 1, p
        matched |= set(hits)
    # the oracle (4^5 starts) finds 6 roots, 2 of them certified; the other 4, (rho2, rho3) =
    # (0.428, 0.440), (1.012, 0.949), (1.934, 2.234), (3.004, 4.209), lie on the transition
    # curve T, a continuum of roots of the leg-angle system and no cusps of either mode
    # (_check_transition_roots): complete is rightly False. Both find the cusp of the
    # assembly-mode path.
    assert any(abs(p[3] - CUSP[0]) < 1e-3 and abs(p[4] - CUSP[1]) < 1e-3 for p in oracle)
    assert matched
    # each certified cusp: its mode, and a cusp of that mode's quaternion model
    modes = {"OM1": 0, "OM2": 0}
    near = False
    for row in res.mid:
        d = dict(zip(res.variables, row))
        P, q, mode = _pose_and_mode([d["th1"], d["th2"], d["th3"]], d["rho2"], d["rho3"])
        modes[mode] += 1
        pose = dict(px=P[0], py=P[1], pz=P[2], q1=q[0], q2=q[1], q3=q[2], q4=q[3])
        z = whitney_newton(mode, d["rho2"], d["rho3"], pose)
        assert z is not None, (mode, d)
        assert abs(z[0] - d["rho2"]) < 1e-8 and abs(z[1] - d["rho3"]) < 1e-8
        if mode == "OM1" and abs(d["rho2"] - CUSP[0]) < 1e-3 and abs(d["rho3"] - CUSP[1]) < 1e-3:
            near = True
    assert modes["OM1"] >= 1       # this slice: 4 OM1 cusps; no OM2 cusp found (see README)
    assert near      # the cusp where the assembly-mode path of test_3rps_path turns
    # per mode: the 4 certified cusps are OM1, and their images under the slice's symmetries
    # (mirror th -> -th; legs 2 <-> 3) are certified too
    assert modes == {"OM1": 4, "OM2": 0}
    for row in res.mid:
        d = dict(zip(res.variables, row))
        th, r = np.array([d["th1"], d["th2"], d["th3"]]), (d["rho2"], d["rho3"])
        for img in ((*-th, *r), (th[0], th[2], th[1], r[1], r[0])):
            assert len(_hits(res, np.array(img), cols)) == 1, (d, img)
    _check_transition_roots(res, oracle, cols)


def _hits(res, p, cols):
    """Indices of the certified boxes holding the leg-angle point p (th1..th3, rho2, rho3)."""
    return [i for i in range(len(res))
            if all(_in(res.lower[i, j], res.upper[i, j], p[c], c < 3)
                   for c, j in enumerate(cols))]


def _in_undecided(res, p):
    """p (th1..th3, rho2, rho3) lies in a box the search left undecided (or pending)."""
    x = dict(zip(("th1", "th2", "th3", "rho2", "rho3"), p))
    lo, hi = res.undecided_lower, res.undecided_upper
    ok = np.ones(len(lo), dtype=bool)
    for j, name in enumerate(res.search_variables):
        v = x[name]
        if name.startswith("th"):
            v = v + 2 * np.pi * np.round((0.5 * (lo[:, j] + hi[:, j]) - v) / (2 * np.pi))
        ok &= (lo[:, j] - 1e-12 <= v) & (v <= hi[:, j] + 1e-12)
    return bool(ok.any())


def _transition(p):
    """(q1, q4) of the leg-angle point p (40 digits): both 0 on the transition curve, where
    the configuration is in both operation modes."""
    with mpmath.workdps(40):
        B = _legs([mpmath.mpf(float(v)) for v in p[:3]],
                  [mpmath.mpf(3), mpmath.mpf(float(p[3])), mpmath.mpf(float(p[4]))],
                  mpmath.mpf(1))
        q = _quat(B, mpmath.mpf(1))[1]
        return float(q[0]), float(q[3])


def _leg_angles(P, q):
    """Leg angles of a pose of 3rps (g = h = 1): th_i with B_i = P + R(q) b_i."""
    w, x, y, z = q
    R = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                  [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                  [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
    out = []
    for t in (0.0, 2 * np.pi / 3, -2 * np.pi / 3):
        r = np.array([np.cos(t), np.sin(t), 0.0])
        B = np.asarray(P) + R @ r
        out.append(np.arctan2(B[2], (B - r) @ r))
    return np.array(out)


def _check_transition_roots(res, oracle, cols):
    """The oracle roots the library does not certify are not cusps of the leg-angle system:
    they lie on the transition curve T (q1 = q4 = 0: configurations of both modes), where
    the two modes' configuration surfaces cross, rank dF/d(th, rho2, rho3) = 2 and every
    column system's Jacobian is singular: T is a continuum of roots of F, det J and every
    h_k (measured: |h_k| <= 1e-10 at points all along T), which no Krawczyk box can isolate
    and no exclusion can remove. Every other oracle root is certified. On T lie the 4 cusps
    of OM2 (rho2, rho3) = (3 sqrt 2, 3), (3, 3 sqrt 2), pz = +-3, found by the Whitney system
    of 3rps[OM2]; like every T root they sit in the library's undecided boxes, uncounted."""
    systems, _ = _leg_system()
    jac_F = sympy.lambdify(sympy.symbols("t1:4") + sympy.symbols("r2 r3"),
                           sympy.Matrix(_leg_equations()).jacobian(
                               sympy.symbols("t1:4") + sympy.symbols("r2 r3")), "numpy")
    on_t = 0
    for p in oracle:
        q1, q4 = _transition(p)
        if max(abs(q1), abs(q4)) > 1e-9:
            assert len(_hits(res, p, cols)) == 1, p        # every cusp off T: certified
            continue
        on_t += 1
        sv = np.linalg.svd(np.array(jac_F(*p), float), compute_uv=False)
        assert sv[-1] < 1e-9 * sv[0], (p, sv)               # the leg variety is singular
        for fG, _, _, _ in systems:                        # a root of every column system
            assert np.max(np.abs(fG(*p))) < 1e-6, p
        assert not _hits(res, p, cols) and _in_undecided(res, p), p
    assert on_t >= 1      # measured: 4 of the oracle's 6 roots (4^5 starts) lie on T
    s3, r = np.sqrt(3.0), 3 * np.sqrt(2.0)
    for sy, sz in itertools.product((-1, 1), (1, -1)):
        rho = (r, 3.0) if sy < 0 else (3.0, r)
        q = (0.0, s3 / 2, -sy / 2, 0.0)
        pose = dict(px=0.5, py=sy * s3 / 2, pz=3.0 * sz, q1=q[0], q2=q[1], q3=q[2], q4=q[3])
        z = whitney_newton("OM2", rho[0], rho[1], pose)
        assert z is not None and abs(z[0] - rho[0]) < 1e-9 and abs(z[1] - rho[1]) < 1e-9
        P, qz = z[2:5], (z[5], z[6], z[7], 0.0)                # OM2: q4 = 0
        assert abs(qz[0]) < 1e-12                           # q1 = 0 too: on T
        p = np.concatenate([_leg_angles(P, qz), rho])
        assert not _hits(res, p, cols) and _in_undecided(res, p), p


def _in(lo, hi, v, angle):
    if not angle:
        return lo - 1e-12 <= v <= hi + 1e-12
    k = np.round((0.5 * (lo + hi) - v) / (2 * np.pi))
    return lo - 1e-12 <= v + 2 * np.pi * k <= hi + 1e-12


def test_3rps_legs_model_is_the_3rps():
    """The leg-angle model's configurations are 3-RPS configurations: at DKP solutions of
    the independent oracle (rho = (3, 1.9, 3), both modes), the leg angles solve the
    leg-angle model's equations (40 digits)."""
    from oracle_3rps import rps3_dkp
    m = iw.load_model("3rps_legs")
    f = sympy.lambdify(list(m.pose) + list(m.joints), list(m.F), "mpmath")
    sols = rps3_dkp((3.0, 1.9, 3.0))
    assert {s["mode"] for s in sols} == {"OM1", "OM2"}
    with mpmath.workdps(40):
        for s in sols:
            th = [mpmath.mpf(float(v)) for v in s["th"]]
            assert max(abs(v) for v in f(*th, 3, mpmath.mpf("1.9"), 3)) < 1e-12
    assert m.periodic == {"th1", "th2", "th3"}


def test_om2_cusps_are_where_the_transition_image_turns():
    """Exact (sympy): the transition curve T of the slice rho1 = 3 (q = (0, cos f, sin f, 0),
    a half-turn about a horizontal axis, in both modes; the constraints give px = cos 2f,
    py = -sin 2f, leg 1 gives pz = +-sqrt(9 - (2 cos 2f - 1)^2)) has joint image
    (rho2(f), rho3(f)) with rho2 = 3 sqrt 2, rho3 = 3 and d rho2/df = d rho3/df = 0 at
    f = pi/6: the image of T turns there. T is a fold of OM2 (test above: the OM2 Whitney
    system converges to this point), so the OM2 cusps the slow test finds are the points
    where the kernel of OM2's joint map is tangent to T (README, 3-RPS cusps)."""
    f = sympy.Symbol("f", real=True)
    c2, s2 = sympy.cos(2 * f), sympy.sin(2 * f)
    u, v = sympy.Matrix([c2, s2, 0]), sympy.Matrix([s2, -c2, 0])
    s3 = sympy.sqrt(3)
    for sign in (1, -1):
        P = sympy.Matrix([c2, -s2, sign * sympy.sqrt(9 - (2 * c2 - 1) ** 2)])
        rho = []
        for ct, st in ((1, 0), (-sympy.Rational(1, 2), s3 / 2), (-sympy.Rational(1, 2), -s3 / 2)):
            A = sympy.Matrix([ct, st, 0])
            B = P + ct * u + st * v
            assert sympy.simplify((B.T * sympy.Matrix([-st, ct, 0]))[0]) == 0   # leg planes
            rho.append(sympy.sqrt(sympy.expand((B - A).dot(B - A))))
        at = {f: sympy.pi / 6}
        assert sympy.simplify(rho[0].subs(at) - 3) == 0
        assert sympy.simplify(rho[1].subs(at) - 3 * sympy.sqrt(2)) == 0
        assert sympy.simplify(rho[2].subs(at) - 3) == 0
        for r in rho[1:]:
            assert sympy.simplify(sympy.diff(r, f).subs(at)) == 0


# the 4 OM2 cusps read off to one decimal (px, py, pz, q1, q2, q3 and rho2, rho3): start
# points of iw.certify_cusps; the random-start search (slow test below) finds them itself
OM2_STARTS = [dict(rho2=4.2, rho3=3.0, px=0.5, py=-0.9, pz=3.0, q1=0.0, q2=0.9, q3=0.5),
              dict(rho2=4.2, rho3=3.0, px=0.5, py=-0.9, pz=-3.0, q1=0.0, q2=0.9, q3=0.5),
              dict(rho2=3.0, rho3=4.2, px=0.5, py=0.9, pz=3.0, q1=0.0, q2=0.9, q3=-0.5),
              dict(rho2=3.0, rho3=4.2, px=0.5, py=0.9, pz=-3.0, q1=0.0, q2=0.9, q3=-0.5)]


def _configuration(res, i):
    """(rho2, rho3, px, py, pz, rotation) of cusp i, the rotation as +-q identified."""
    d = dict(zip(res.variables, res.mid[i]))
    q = np.array([d["q1"], d["q2"], d["q3"], 0.0])
    q = -q if q[np.argmax(np.abs(q))] < 0 else q
    return np.round([d["rho2"], d["rho3"], d["px"], d["py"], d["pz"], *q], 6)


def _check_om2_cusps(res):
    """The certified OM2 cusps are the 4 of the slice (README): enclosures <= 1e-9 holding
    (rho2, rho3) = (3 sqrt 2, 3) or (3, 3 sqrt 2) and pz = +-3 exactly (checked with exact
    rationals), on T (q1 = 0 in the enclosure; q4 = 0 in OM2, the classifier's OM2 test),
    4 distinct configurations (q and -q identified), and each is where the oracle's OM2
    Whitney Newton (mpmath, 40 digits, tests/test_3rps_cusps.whitney_newton: other code, v
    and w from an SVD) converges from a start 1e-4 off in the joints."""
    assert res.variables == ("rho1", "rho2", "rho3", "px", "py", "pz", "q1", "q2", "q3")
    assert len(res) >= 4 and np.all(res.width <= 1e-9) and not res.complete
    r2 = 3 * sympy.sqrt(2)
    exact = lambda lo, hi, v: sympy.Rational(lo) <= v <= sympy.Rational(hi)  # noqa: E731
    j = {n: res.variables.index(n) for n in res.variables}
    kinds = set()
    for i in range(len(res)):
        lo, hi = res.lower[i], res.upper[i]
        big = "rho2" if res.mid[i, j["rho2"]] > 4 else "rho3"
        small = "rho3" if big == "rho2" else "rho2"
        assert exact(lo[j[big]], hi[j[big]], r2) and exact(lo[j[small]], hi[j[small]], 3)
        sz = 3 if res.mid[i, j["pz"]] > 0 else -3
        assert exact(lo[j["pz"]], hi[j["pz"]], sz)
        assert exact(lo[j["q1"]], hi[j["q1"]], 0)                   # on T: q1 = q4 = 0
        d = dict(zip(res.variables, res.mid[i]))
        q = [d["q1"], d["q2"], d["q3"], 0.0]
        assert abs(q[3]) < 1e-12 and abs(q[0]) < 1e-9
        pose = dict(px=d["px"], py=d["py"], pz=d["pz"], q1=q[0], q2=q[1], q3=q[2], q4=0.0)
        z = whitney_newton("OM2", d["rho2"] + 1e-4, d["rho3"] - 1e-4, pose)
        assert z is not None
        assert max(abs(z[0] - d["rho2"]), abs(z[1] - d["rho3"])) < 1e-9
        assert max(abs(a - b) for a, b in zip(z[2:], [d[n] for n in res.variables[3:]])) < 1e-9
        kinds.add((big, sz))
    configs = {tuple(_configuration(res, i)) for i in range(len(res))}
    assert len(configs) == 4 and kinds == {("rho2", 3), ("rho2", -3), ("rho3", 3),
                                           ("rho3", -3)}


def test_3rps_om2_cusps_certified_by_the_whitney_system():
    """iw.certify_cusps on 3rps[OM2], slice rho1 = 3, from the 4 cusps read to one decimal:
    4 certified enclosures (Krawczyk in mpmath.iv on the OM2 Whitney system; nothing
    compiled), one per cusp."""
    res = iw.certify_cusps(iw.load_model("3rps"), OM2_STARTS, mode="OM2",
                           slice={"rho1": 3}, box=BOX)
    assert len(res) == 4 and res.uncertified == 0
    _check_om2_cusps(res)


@pytest.mark.skipif(not SLOW, reason="1,500 random starts: about 20 s; set INTERVALWS_SLOW=1")
def test_3rps_om2_cusps_found_from_random_starts():
    """Without start points: 1,500 random points of the domain (seed 0), moved onto the
    configuration set and the fold set by Gauss-Newton, then Newton on the Whitney system:
    every root certified is one of the 4 OM2 cusps, and all 4 are found (some twice, as q
    and -q: OM2's bound q1 >= 0 does not choose a sign at q1 = 0)."""
    res = iw.certify_cusps(iw.load_model("3rps"), mode="OM2", slice={"rho1": 3}, box=BOX,
                           starts=1500, seed=0)
    _check_om2_cusps(res)


def test_certify_cusps_bad_input():
    """One InputError each: a slice leaving 3 free joints, a negative starts, no start
    point, a row of the wrong length, a box naming an unknown coordinate."""
    m = iw.load_model("3rps")
    cases = [dict(slice={}), dict(slice={"rho1": 3}, starts=-1), dict(slice={"rho1": 3}),
             dict(slice={"rho1": 3}, points=[[3.0, 3.0, 0.5]]),
             dict(slice={"rho1": 3}, points=OM2_STARTS, box={"q4": (0, 1)})]
    for kw in cases:
        with pytest.raises(iw.InputError):
            iw.certify_cusps(m, mode="OM2", **kw)
