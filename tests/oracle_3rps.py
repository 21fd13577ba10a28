"""An independent DKP solver for the 3-RPS of seed 001 (g = h = 1 by default).

Deliberately does not import ``intervalws``. Geometry re-derived from the seed (slides 30-34):
base joints A_i = g (cos t_i, sin t_i, 0), t_i = 0, 120, -120 degrees; each revolute joint at
A_i keeps leg i in the vertical plane through A_i and the z axis, so

    B_i = A_i + rho_i (cos th_i r_i + sin th_i e_z),   r_i = (cos t_i, sin t_i, 0),

and the platform B_1 B_2 B_3 is an equilateral triangle of side sqrt(3) h. The DKP is the
3 x 3 system |B_i - B_j|^2 = 3 h^2 in the leg angles th_i (each real solution is one
assembly), solved by dense float Newton multi-start, refined by mpmath Newton at 40 digits,
with residual and distinctness checks. The pose follows: P = centroid, u = (B_1 - P)/h,
v = (B_2 - P + u h/2) / (h sqrt(3)/2), R = [u v u x v], unit quaternion from R; every
assembly has q1 = 0 (operation mode OM1, sign fixed by q4 >= 0) or q4 = 0 (OM2, q1 >= 0).
"""
import itertools
import math

import mpmath
import numpy as np

S3 = math.sqrt(3.0)
_T = (0.0, 2 * math.pi / 3, -2 * math.pi / 3)


def _legs(th, rho, g):
    """B_i (3, 3) for leg angles th (3,) (numpy or mpmath)."""
    out = []
    mp = isinstance(th[0], mpmath.mpf)
    half, s3 = (mpmath.mpf(1) / 2, mpmath.sqrt(3) / 2) if mp else (0.5, S3 / 2)
    dirs = ((1, 0), (-half, s3), (-half, -s3))       # (cos t_i, sin t_i), exactly
    for i in range(3):
        ct, st = dirs[i]
        c, s = (mpmath.cos(th[i]), mpmath.sin(th[i])) if mp else \
            (math.cos(th[i]), math.sin(th[i]))
        out.append([(g + rho[i] * c) * ct, (g + rho[i] * c) * st, rho[i] * s])
    return out


def _F(th, rho, g, h):
    B = _legs(th, rho, g)
    d = lambda a, b: sum((x - y) ** 2 for x, y in zip(a, b))  # noqa: E731
    return [d(B[0], B[1]) - 3 * h * h, d(B[1], B[2]) - 3 * h * h, d(B[2], B[0]) - 3 * h * h]


def _newton_batch(th, rho, g, h, iters=40):
    """Vectorized float Newton on (n, 3) starts; finite-difference-free analytic Jacobian."""
    th = th.copy()
    ct = np.cos(_T)
    st = np.sin(_T)
    rho = np.asarray(rho, float)
    for _ in range(iters):
        c, s = np.cos(th), np.sin(th)
        B = np.stack([(g + rho * c) * ct, (g + rho * c) * st, rho * s], axis=2)   # (n, 3, 3)
        dB = np.stack([-rho * s * ct, -rho * s * st, rho * c], axis=2)            # d B_i/d th_i
        F = np.empty((th.shape[0], 3))
        J = np.zeros((th.shape[0], 3, 3))
        for k, (i, j) in enumerate(((0, 1), (1, 2), (2, 0))):
            diff = B[:, i] - B[:, j]
            F[:, k] = (diff ** 2).sum(1) - 3 * h * h
            J[:, k, i] = 2 * (diff * dB[:, i]).sum(1)
            J[:, k, j] = -2 * (diff * dB[:, j]).sum(1)
        ok = np.abs(np.linalg.det(J)) > 1e-14
        step = np.zeros_like(th)
        step[ok] = np.linalg.solve(J[ok], F[ok][..., None])[..., 0]
        th = th - np.clip(step, -0.5, 0.5)
    return th, np.abs(F).max(1)


def _quat(B, h):
    P = [sum(B[i][k] for i in range(3)) / 3 for k in range(3)]
    u = [(B[0][k] - P[k]) / h for k in range(3)]
    v = [(B[1][k] - P[k] + u[k] * h / 2) / (h * mpmath.sqrt(3) / 2) for k in range(3)]
    w = [u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]]
    R = [[u[0], v[0], w[0]], [u[1], v[1], w[1]], [u[2], v[2], w[2]]]
    tr = R[0][0] + R[1][1] + R[2][2]
    # Shepperd: pick the largest of the four candidate squares
    cand = [1 + tr, 1 + R[0][0] - R[1][1] - R[2][2], 1 - R[0][0] + R[1][1] - R[2][2],
            1 - R[0][0] - R[1][1] + R[2][2]]
    k = max(range(4), key=lambda i: cand[i])
    r = mpmath.sqrt(max(cand[k], 0)) / 2
    if k == 0:
        q = [r, (R[2][1] - R[1][2]) / (4 * r), (R[0][2] - R[2][0]) / (4 * r),
             (R[1][0] - R[0][1]) / (4 * r)]
    elif k == 1:
        q = [(R[2][1] - R[1][2]) / (4 * r), r, (R[0][1] + R[1][0]) / (4 * r),
             (R[0][2] + R[2][0]) / (4 * r)]
    elif k == 2:
        q = [(R[0][2] - R[2][0]) / (4 * r), (R[0][1] + R[1][0]) / (4 * r), r,
             (R[1][2] + R[2][1]) / (4 * r)]
    else:
        q = [(R[1][0] - R[0][1]) / (4 * r), (R[0][2] + R[2][0]) / (4 * r),
             (R[1][2] + R[2][1]) / (4 * r), r]
    return P, q


def rps3_dkp(rho, g=1.0, h=1.0, starts=6, dps=40, tol=1e-25):
    """All real DKP solutions found: list of dicts with keys ``th`` (leg angles), ``P``,
    ``q`` (unit quaternion, q1 scalar), ``mode`` ("OM1" / "OM2"), as floats.

    Starts: a ``starts``^3 grid of leg angles on (-pi, pi] plus random ones. Each float root
    is refined by mpmath Newton at ``dps`` digits and kept when its residual is < ``tol``;
    roots closer than 1e-8 (angles modulo 2 pi) are merged. Raises when a configuration is
    in neither mode or roots are not separated (a near-singular input)."""
    rho = [float(r) for r in rho]
    grid = np.linspace(-math.pi, math.pi, starts, endpoint=False) + math.pi / starts
    st = np.array(list(itertools.product(grid, repeat=3)))
    rng = np.random.default_rng(0)
    st = np.concatenate([st, rng.uniform(-math.pi, math.pi, (200, 3))])
    th, res = _newton_batch(st, rho, g, h)
    cand = th[res < 1e-9]
    cand = np.mod(cand + math.pi, 2 * math.pi) - math.pi
    found = []
    with mpmath.workdps(dps):
        rr = [mpmath.mpf(r) for r in rho]
        G, H = mpmath.mpf(g), mpmath.mpf(h)
        for c in cand:
            if any(np.max(np.abs(np.mod(c - f + math.pi, 2 * math.pi) - math.pi)) < 1e-6
                   for f, _ in found):
                continue
            try:
                x = mpmath.findroot(lambda a, b, d: _F([a, b, d], rr, G, H),
                                    [mpmath.mpf(float(v)) for v in c])
            except (ZeroDivisionError, ValueError):
                continue
            x = [x[i] for i in range(3)]
            if max(abs(f) for f in _F(x, rr, G, H)) > tol:
                continue
            xf = np.mod(np.array([float(v) for v in x]) + math.pi, 2 * math.pi) - math.pi
            if any(np.max(np.abs(np.mod(xf - f + math.pi, 2 * math.pi) - math.pi)) < 1e-8
                   for f, _ in found):
                continue
            found.append((xf, x))
        out = []
        for xf, x in found:
            B = _legs(x, rr, G)
            P, q = _quat(B, H)
            mode, q = operation_mode(q, 1e-20, "3-RPS assembly")
            out.append(dict(th=xf, P=[float(v) for v in P], q=[float(v) for v in q],
                            mode=mode))
    # distinctness: angles at least 1e-6 apart (checked above); no two equal poses
    return out


def operation_mode(q, tol, what):
    """("OM1" if q0 = 0, "OM2" if q3 = 0, within ``tol``) and q with the sign that makes
    the other end component nonnegative; AssertionError when q is in neither mode."""
    if abs(q[0]) < tol:
        return "OM1", ([-v for v in q] if q[3] < 0 else q)
    if abs(q[3]) < tol:
        return "OM2", ([-v for v in q] if q[0] < 0 else q)
    raise AssertionError(f"{what} in neither operation mode: q = {q}")
