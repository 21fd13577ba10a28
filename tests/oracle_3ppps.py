"""Independent direct kinematics of the 3-PPPS in the reduced joint space (X3, Y1, Z2) of
source 000 (models/3ppps_reduced.toml). Does NOT import intervalws.

The orientation is a unit quaternion q = (w, x, y, z), R(q) the usual quadratic rotation
matrix. The reduced joints are linear in the entries of R (B' = (-1, 0, 1), C' = (0, -1, 1)
in the platform frame):

    X3 = (R C')_x = R13 - R12,   Y1 = (R B')_y = R23 - R21,   Z2 = (R B')_z - (R C')_z = R32 - R31.

With the entries of R(q) quadratic in q, the DKP is the system of four quadrics
``q^T M_i q = t_i (q.q)`` (i = 1..3) and ``q.q = 1``: at most 2^4 = 16 isolated complex
solutions q, i.e. at most 8 rotations (q and -q). Solutions are found by damped Newton
from many random starts (vectorised in numpy) and deduplicated up to the sign of q; when 8
rotations are found the Bezout bound proves the list complete.

Each rotation is converted to Tilt-and-Torsion angles R = Rz(phi) Ry(theta) Rz(sigma - phi)
with theta in [0, pi], and the sign of det d(X3, Y1, Z2)/d(phi, theta, sigma) (det A of the
model, whose equations are ``g_i(phi, theta, sigma) - joint_i``) is computed by complex-step
differentiation of the angle-to-joint map built here from Rz and Ry.
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["rotation_tt", "tt_angles", "joints_of_rotation", "quaternion_matrix",
           "dkp", "full_configuration", "SOURCE_POINT", "SOURCE_CUSP_POLYNOMIALS",
           "source_polynomial", "refine_cusp", "follow"]

# the trajectory point of source 000, "Define the trajectory (1/4)"
SOURCE_POINT = {"X3": 9 / 20, "Y1": 0.0, "Z2": 1 / 40}


def _rz(t):
    c, s = np.cos(t), np.sin(t)
    return np.array([[c, -s, 0 * c], [s, c, 0 * c], [0 * c, 0 * c, 1 + 0 * c]])


def _ry(t):
    c, s = np.cos(t), np.sin(t)
    return np.array([[c, 0 * c, s], [0 * c, 1 + 0 * c, 0 * c], [-s, 0 * c, c]])


def rotation_tt(phi, theta, sigma):
    """Tilt-and-Torsion rotation Rz(phi) Ry(theta) Rz(sigma - phi) (complex angles allowed)."""
    return _rz(phi) @ _ry(theta) @ _rz(sigma - phi)


def joints_of_rotation(R):
    """(X3, Y1, Z2) of a rotation matrix."""
    return np.array([R[0, 2] - R[0, 1], R[1, 2] - R[1, 0], R[2, 1] - R[2, 0]])


def tt_angles(R):
    """(phi, theta, sigma) with theta in [0, pi], phi and sigma in (-pi, pi]."""
    theta = math.acos(max(-1.0, min(1.0, R[2, 2])))
    phi = math.atan2(R[1, 2], R[0, 2])
    psi = math.atan2(R[2, 1], -R[2, 0])
    sigma = math.remainder(phi + psi, 2 * math.pi)
    return phi, theta, sigma


def _quadratic_rotation(q):
    """R(q) for q (..., 4), homogeneous of degree 2 (a rotation times |q|^2)."""
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.stack([
        np.stack([w * w + x * x - y * y - z * z, 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), w * w - x * x + y * y - z * z, 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), w * w - x * x - y * y + z * z], -1),
    ], -2)


def quaternion_matrix(q):
    """Rotation matrix of a unit quaternion (w, x, y, z)."""
    q = np.asarray(q, float)
    return _quadratic_rotation(q / np.linalg.norm(q))


def _forms():
    """Symmetric 4x4 matrices M_i with q^T M_i q = (X3, Y1, Z2)_i of R(q) (polarization)."""
    E = np.eye(4)
    M = np.zeros((3, 4, 4))
    for a in range(4):
        for b in range(4):
            qa = joints_of_rotation(_quadratic_rotation(E[a]))
            qb = joints_of_rotation(_quadratic_rotation(E[b]))
            qab = joints_of_rotation(_quadratic_rotation(E[a] + E[b]))
            M[:, a, b] = 0.5 * (qab - qa - qb) if a != b else qa
    return M


_M = _forms()


def _newton(target, starts, iters=80):
    """Damped Newton on (q^T M_i q - t_i q.q, q.q - 1) from every start (N, 4)."""
    t = np.asarray(target, float)
    A = _M - t[:, None, None] * np.eye(4)[None]          # q^T A_i q = 0
    q = starts.copy()
    for _ in range(iters):
        Aq = np.einsum("iab,nb->nia", A, q)               # (N, 3, 4)
        r = np.concatenate([np.einsum("na,nia->ni", q, Aq),
                            (np.einsum("na,na->n", q, q) - 1)[:, None]], axis=1)
        J = np.concatenate([2 * Aq, 2 * q[:, None, :]], axis=1)
        try:
            dq = np.linalg.solve(J, r[..., None])[..., 0]
        except np.linalg.LinAlgError:
            dq = np.stack([np.linalg.lstsq(j, b, rcond=None)[0] for j, b in zip(J, r)])
        step = np.minimum(1.0, 0.5 / np.maximum(np.linalg.norm(dq, axis=1), 1e-300))
        q = q - step[:, None] * dq
    Aq = np.einsum("iab,nb->nia", A, q)
    r = np.concatenate([np.einsum("na,nia->ni", q, Aq),
                        (np.einsum("na,na->n", q, q) - 1)[:, None]], axis=1)
    J = np.concatenate([2 * Aq, 2 * q[:, None, :]], axis=1)
    return q, np.abs(r).max(axis=1), J


def _det_sign(phi, theta, sigma, h=1e-30):
    """Sign of det d(X3, Y1, Z2)/d(phi, theta, sigma), complex-step derivatives."""
    x = np.array([phi, theta, sigma], dtype=complex)
    cols = []
    for k in range(3):
        e = x.copy()
        e[k] += 1j * h
        cols.append(joints_of_rotation(rotation_tt(*e)).imag / h)
    d = float(np.linalg.det(np.array(cols).T))
    return (1 if d > 0 else -1), d


def dkp(X3, Y1, Z2, starts=400, seed=0, tol=1e-11):
    """Every DKP solution found: list of dicts phi, theta, sigma (theta in [0, pi]), detA
    (the sign), det (the value), q (unit quaternion), sorted by phi. Also returns whether the
    Bezout bound (8 rotations) proves the list complete: ``(solutions, complete)``."""
    rng = np.random.default_rng(seed)
    q0 = rng.normal(size=(starts, 4))
    q0 /= np.linalg.norm(q0, axis=1)[:, None]
    q, res, J = _newton((X3, Y1, Z2), q0)
    ok = res < tol
    ok &= np.abs(np.linalg.det(J)) > 1e-10                # isolated (regular) roots only
    found = []
    for v in q[ok]:
        v = v / np.linalg.norm(v)
        v = v if v[np.argmax(np.abs(v))] > 0 else -v
        if all(min(np.linalg.norm(v - u), np.linalg.norm(v + u)) > 1e-7 for u in found):
            found.append(v)
    sols = []
    for v in found:
        R = quaternion_matrix(v)
        phi, theta, sigma = tt_angles(R)
        s, d = _det_sign(phi, theta, sigma)
        sols.append(dict(phi=phi, theta=theta, sigma=sigma, detA=s, det=d, q=v))
    sols.sort(key=lambda s: s["phi"])
    return sols, len(sols) == 8


def full_configuration(sol, X1=0.0, Y2=0.0, Z3=0.0, X3=0.0, Y1=0.0, Z2=0.0):
    """The 3-PPPS configuration (models/3ppps.toml names) of a reduced solution: joints by
    the variable change of source 000, pose and passive joints from R."""
    R = rotation_tt(sol["phi"], sol["theta"], sol["sigma"])
    Bp, Cp = R @ np.array([-1.0, 0, 1]), R @ np.array([0.0, -1, 1])
    x1, x3 = X1 - X3 / 2, X1 + X3 / 2
    y1, y2 = Y2 - Y1 / 2, Y2 + Y1 / 2
    z3, z2 = Z3 - Z2 / 2, Z3 + Z2 / 2
    c = np.array([x1, y1, z3 - Cp[2]])
    return dict(x1=x1, x3=x3, y1=y1, y2=y2, z2=z2, z3=z3, cx=c[0], cy=c[1], cz=c[2],
                phi=sol["phi"], theta=sol["theta"], sigma=sol["sigma"],
                X2=c[0] + Bp[0], Y3=c[1] + Cp[1], Z1=c[2])
# The four cusp polynomials of source 000 (slide "Cusp points?"), verbatim but for "^{10}"
# written "^10"; the source prints the variable Y1 as "YI".
SOURCE_CUSP_POLYNOMIALS = [
    ('24 Z2^4 YI^2 - 704 + 24 Z2^2 YI^4 + 24 Z2^4 X3^2 - 144 Z2^2 YI^2 X3^2 + 24 YI^4 X3^2 '
     '+ 24 Z2^2 X3^4 + 24 YI^2 X3^4 - 215 Z2^4 - 82 Z2^2 YI^2 - 215 YI^4 - 82 Z2^2 X3^2 - '
     '82 YI^2 X3^2 - 215 X3^4 + 584 Z2^2 + 584 YI^2 + 584 X3^2'),
    ('8 Z2^6 - 32 + 8 YI^6 - 24 Z2^2 YI^2 X3^2 + 8 X3^6 - 37 Z2^4 + 10 Z2^2 YI^2 - 37 YI^4 '
     '+ 10 Z2^2 X3^2 + 10 YI^2 X3^2 - 37 X3^4 + 40 Z2^2 + 40 YI^2 + 40 X3^2'),
    ('-151136 + 25512 Z2^2 X3^4 + 576 Z2^2 YI^6 - 4440 Z2^2 YI^2 X3^2 + 97496 YI^2 - 9792 '
     'Z2^2 YI^4 X3^2 + 22464 Z2^2 YI^2 X3^4 + 28296 X3^6 + 576 X3^8 - 12984 YI^6 + 576 '
     'YI^8 - 135706 Z2^2 X3^2 - 23578 Z2^2 YI^2 + 9768 Z2^2 YI^4 - 4608 Z2^4 X3^4 + 232664 '
     'X3^2 - 11699 YI^4 - 104794 YI^2 X3^2 - 42611 Z2^4 + 133592 Z2^2 - 123827 X3^4 - 3456 '
     'YI^4 X3^4 - 3456 YI^2 X3^6 + 38064 YI^4 X3^2 + 12528 YI^2 X3^4 + 1152 YI^6 X3^2 - '
     '4032 Z2^2 X3^6 + 41280 Z2^4 X3^2'),
    ('138768 - 119722 Z2^2 X3^4 - 3072 Z2^4 X3^6 - 2688 Z2^2 X3^8 - 26278 Z2^2 YI^2 X3^2 - '
     '87480 YI^2 - 5760 Z2^2 YI^4 X3^4 + 14592 Z2^2 YI^2 X3^6 + 18096 Z2^2 YI^4 X3^2 - '
     '24360 Z2^2 YI^2 X3^4 - 109115 X3^6 + 17712 X3^8 + 384 X3^10 + 15648 YI^6 - 1152 YI^8 '
     '+ 236984 Z2^2 X3^2 + 33264 Z2^2 YI^2 - 13152 Z2^2 YI^4 + 32232 Z2^4 X3^4 - 326456 '
     'X3^2 + 3096 YI^4 + 183992 YI^2 X3^2 + 36888 Z2^4 - 125880 Z2^2 + 272864 X3^4 + 29832 '
     'YI^4 X3^4 + 12744 YI^2 X3^6 - 51227 YI^4 X3^2 - 87178 YI^2 X3^4 + 576 YI^8 X3^2 + '
     '576 YI^6 X3^4 - 2496 YI^4 X3^6 - 2112 YI^2 X3^8 - 8976 YI^6 X3^2 + 21720 Z2^2 X3^6 - '
     '70619 Z2^4 X3^2'),
]


def source_polynomial(i):
    """Polynomial i of SOURCE_CUSP_POLYNOMIALS as a sympy expression in X3, Y1, Z2."""
    import re

    import sympy
    text = re.sub(r"(?<=\w)\s+(?=\w)", "*", SOURCE_CUSP_POLYNOMIALS[i])
    return sympy.sympify(text.replace("^", "**").replace("YI", "Y1"))


def _adjugate(J):
    return np.array([[(-1) ** (i + j) * np.linalg.det(np.delete(np.delete(J, j, 0), i, 1))
                      for j in range(3)] for i in range(3)])


def _expm_skew(w):
    """exp of the skew matrix of w (real or complex), by its power series (|w| small)."""
    W = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]], dtype=complex)
    out, term = np.eye(3, dtype=complex), np.eye(3, dtype=complex)
    for n in range(1, 30):
        term = term @ W / n
        out = out + term
    return out


def _local_jacobian(R0, w):
    """d g(R0 exp(w^)) / dw at real w (complex step): a chart of SO(3) without the
    representation singularities of the angles."""
    cols = []
    for k in range(3):
        e = np.asarray(w, dtype=complex).copy()
        e[k] += 1e-30j
        cols.append(joints_of_rotation(R0 @ _expm_skew(e)).imag / 1e-30)
    return np.array(cols).T


def _local_conditions(R0, w, k):
    """(D, h_k) in the chart w -> R0 exp(w^): D = det J, h_k = grad D . adj(J)[:, k]. The
    cusp set does not depend on the chart (D changes by a nonzero factor c, grad D by
    c grad D plus a multiple of D, which changes nothing where D = 0)."""
    J = _local_jacobian(R0, w)
    grad = np.empty(3)
    for i in range(3):
        e = np.zeros(3)
        e[i] = 1e-6
        grad[i] = (np.linalg.det(_local_jacobian(R0, w + e))
                   - np.linalg.det(_local_jacobian(R0, w - e))) / 2e-6
    return np.array([np.linalg.det(J), grad @ _adjugate(J)[:, k]])


def refine_cusp(angles, iters=60):
    """A cusp near the rotation of ``angles`` (phi, theta, sigma): minimum-norm Newton on
    (D, h_k) = 0, the cusp conditions of g : SO(3) -> (X3, Y1, Z2) in a chart re-centred at
    each step (so theta = 0 or pi is no obstacle), column k of adj J largest at the start,
    derivatives by finite differences. Returns (angles, joints, residual) or None when it
    does not converge, or ends where adj J = 0 (corank 2) or its column k vanishes (a root
    of h_k that is no cusp)."""
    R0 = rotation_tt(*angles).real
    zero = np.zeros(3)
    k = int(np.argmax(np.linalg.norm(_adjugate(_local_jacobian(R0, zero)), axis=0)))
    for _ in range(iters):
        G = _local_conditions(R0, zero, k)
        dG = np.empty((2, 3))
        for i in range(3):
            e = np.zeros(3)
            e[i] = 1e-5
            dG[:, i] = (_local_conditions(R0, e, k) - _local_conditions(R0, -e, k)) / 2e-5
        step = np.linalg.lstsq(dG, -G, rcond=None)[0]
        R0 = R0 @ _expm_skew(step).real
        if np.max(np.abs(step)) < 1e-13:
            break
    res = float(np.max(np.abs(_local_conditions(R0, zero, k))))
    if not np.isfinite(res) or res > 1e-9:
        return None
    adj = _adjugate(_local_jacobian(R0, zero))
    if np.abs(adj).max() < 1e-6 or np.linalg.norm(adj[:, k]) < 1e-3 * np.linalg.norm(adj):
        return None             # corank 2, or column k vanishes (w_k = 0): not a cusp
    return np.array(tt_angles(R0)), joints_of_rotation(R0), res


def _newton_one(q, target):
    """Newton on (q^T M_i q - t_i q.q, q.q - 1) from q; (q, det of the 4x4 Jacobian)."""
    A = _M - np.asarray(target, float)[:, None, None] * np.eye(4)[None]
    for _ in range(12):
        Aq = np.einsum("iab,b->ia", A, q)
        J = np.vstack([2 * Aq, 2 * q])
        dq = np.linalg.solve(J, np.concatenate([Aq @ q, [q @ q - 1]]))
        q = q - dq
        if np.abs(dq).max() < 1e-14:
            break
    return q, float(np.linalg.det(J))


def follow(q, polyline, step=0.004):
    """Follow the DKP solution q (unit quaternion) along a joint polyline (rows X3, Y1, Z2)
    by Newton at joint steps <= ``step``. Returns the end quaternion, or None when the
    Jacobian's sign changes (a singularity: the branch leaves the aspect) or a step jumps
    (more than 0.05 in q)."""
    poly = np.asarray(polyline, float)
    q = np.asarray(q, float).copy()
    s0 = np.sign(_newton_one(q, poly[0])[1])
    for a, b in zip(poly[:-1], poly[1:]):
        n = max(1, int(np.ceil(np.linalg.norm(b - a) / step)))
        for s in np.linspace(0, 1, n + 1)[1:]:
            new, d = _newton_one(q, a + s * (b - a))
            if np.sign(d) != s0 or np.linalg.norm(new - q) > 0.05:
                return None
            q = new
    return q
