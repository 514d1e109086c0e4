"""Deck-motion terms of the equations of motion (MODEL.md sections 1, 4, 9).

1. A second formulation of the inertial terms: each body is replaced by 8
   point masses m/8 at (+-a, +-b, +-c), a = sqrt(sigma_x / m) etc. (same mass,
   CoM and second moments as Geometry.sigmaF / sigmaL). For random q, q_dot,
   q_ddot and a random smooth deck trajectory (all six pose coordinates
   moving), each point's inertial position r0(t) = r_D(t) + R_D(t) s(p, q(t))
   is differentiated twice in time by an 8th-order central difference, and
   the generalised inertial force sum S^T R_D^T m_i (r0_ddot - g0) must equal
   A q_ddot - (f - Q_elements) from the model (d'Alembert: Lagrange's
   equations of E are exactly sum S^T R_D^T m_i r0_ddot = Q).
2. Gravity: deck still and tilted, q_dot = 0: the non-element part of f is
   m R_D^T g0 on translations and 0 on rotations (gravity acts at the CoM).
3. Constant deck velocity changes nothing; a constant deck acceleration a
   acts as gravity g0 - a (statics and a dynamic run from that equilibrium);
   a slowly tilted deck ends at the static solution under tilted gravity.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from bopcrane import CraneModel, load_params
from bopcrane.integrate import rk4_step
from bopcrane.model import deck_rotation
from bopcrane.statics import solve_equilibrium, static_inputs

G = 9.81
G0 = np.array([0.0, 0.0, -G])
FD8 = np.array([-1 / 560, 8 / 315, -1 / 5, 8 / 5, -205 / 72, 8 / 5, -1 / 5, 8 / 315, -1 / 560])


def rot(psi, theta, phi):
    """R_D = Rz(psi) Ry(theta) Rx(phi), written out independently of the model."""
    cz, sz = math.cos(psi), math.sin(psi)
    cy, sy = math.cos(theta), math.sin(theta)
    cx, sx = math.cos(phi), math.sin(phi)
    return (np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
            @ np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
            @ np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]]))


class Trajectory:
    """Deck pose (6,) = P0 + sum_j A_j sin(w_j t + ph_j) per coordinate, exact derivatives."""

    def __init__(self, rng):
        self.P0 = np.array([3.0, -2.0, 36.0, 0.3, -0.05, 0.08])
        amp = np.array([1.5, 1.0, 0.8, 0.05, 0.04, 0.06])
        self.A = rng.uniform(0.5, 1.0, (6, 3)) * amp[:, None]
        self.w = rng.uniform(0.3, 1.5, (6, 3))
        self.ph = rng.uniform(0, 2 * np.pi, (6, 3))

    def pose(self, t, k=0):
        arg = self.w * t + self.ph
        d = [np.sin, np.cos, lambda a: -np.sin(a)][k](arg) * self.w ** k
        return (self.P0 if k == 0 else 0.0) + (self.A * d).sum(axis=1)

    def u(self, t):
        u = np.zeros(24)
        u[0:6], u[6:12], u[12:18] = self.pose(t), self.pose(t, 1), self.pose(t, 2)
        return u


def point_masses(sig, m):
    a, b, c = np.sqrt(np.asarray(sig) / m)
    P = np.array([(i * a, j * b, k * c) for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)])
    return P, np.full(8, m / 8)


def s_lin(qb, P):
    w = np.array([qb[5], qb[4], qb[3]])
    return qb[:3] + P + np.cross(w, P)


def generalised(P, F):
    """sum S^T F in q order [Fx, Fy, Fz, M_psi, M_theta, M_phi], S = ds/dq (linear s)."""
    M = np.cross(P, F).sum(axis=0)
    return np.concatenate([F.sum(axis=0), M[::-1]])


def generalised_order2(qb, P, F):
    """J^T F with J = ds2/dq (MODEL.md 3): adds 1/2 ((w.p) F + p (w.F) - 2 w (p.F))."""
    w = np.array([qb[5], qb[4], qb[3]])
    M = np.cross(P, F).sum(axis=0)
    M = M + 0.5 * sum((w @ p) * f + p * (w @ f) - 2 * w * (p @ f) for p, f in zip(P, F))
    return np.concatenate([F.sum(axis=0), M[::-1]])


def element_part(m, x, u):
    """Generalised element forces (12,), computed here from the model's point forces."""
    el = m.element_forces(x, u)
    gen = (lambda qb, P, F: generalised(P, F)) if m.order == 1 else generalised_order2
    q = x[:12]
    return np.concatenate([gen(q[:6], m.geom.pF, el["FF"]), gen(q[6:], m.geom.pL, el["FL"])])


@pytest.mark.parametrize("seed", [1, 2, 3])
@pytest.mark.parametrize("order", [1, 2])
def test_inertial_terms_point_mass_formulation(seed, order):
    rng = np.random.default_rng(seed)
    m = CraneModel(load_params(kinematics__order=order))
    g = m.geom
    traj = Trajectory(rng)
    t0 = rng.uniform(0, 10)
    q0 = g.qnom + rng.normal(0, 1, 12) * np.r_[[0.01] * 3, [0.01] * 3, [0.05] * 3, [0.02] * 3]
    qd0 = rng.normal(0, 1, 12) * np.r_[[0.1] * 3, [0.02] * 3, [0.3] * 3, [0.05] * 3]
    qdd0 = rng.normal(0, 1, 12) * np.r_[[0.5] * 3, [0.1] * 3, [1.0] * 3, [0.2] * 3]
    bodies = [(slice(0, 6), *point_masses(g.sigmaF, g.mass_diag[0])),
              (slice(6, 12), *point_masses(g.sigmaL, g.mass_diag[6]))]
    # the 8 points reproduce mass, CoM (0) and the diagonal second moments
    for (sl, P, mi), sig in zip(bodies, (g.sigmaF, g.sigmaL)):
        np.testing.assert_allclose((mi[:, None] * P).sum(axis=0), 0.0, atol=1e-9)
        np.testing.assert_allclose((mi[:, None, None] * P[:, :, None] * P[:, None, :]).sum(axis=0),
                                   np.diag(sig), rtol=1e-12, atol=1e-6)

    def r0(t, sl, P):
        tau = t - t0
        q = q0 + qd0 * tau + 0.5 * qdd0 * tau ** 2
        pose = traj.pose(t)
        return pose[:3] + s_lin(q[sl], P) @ rot(*pose[3:6]).T

    hs = 1e-2
    R0 = rot(*traj.pose(t0)[3:6])
    Qin = np.empty(12)
    for sl, P, mi in bodies:
        acc = sum(c * r0(t0 + (k - 4) * hs, sl, P) for k, c in enumerate(FD8)) / hs ** 2
        F = mi[:, None] * ((acc - G0) @ R0)     # m_i R_D^T (r0_ddot - g0), rows
        Qin[sl] = generalised(P, F)
    x = np.concatenate([q0, qd0])
    u = traj.u(t0)
    f, _ = m._f_and_forces(x, u)
    lhs = g.mass_diag * qdd0 - (f - element_part(m, x, u))
    # FD accuracy: truncation (w hs)^8 ~ 1e-14 relative; rounding
    # eps |r0| / hs^2 ~ 1e-10 m/s^2, x 5.5e5 kg ~ 1e-4 N, x 10 m lever ~ 1e-3 N m.
    # Inertial forces are ~6e6 N / 1e7 N m: 1e-2 N and 0.1 N m bound it
    # (measured 3e-5 N, 5e-5 N m; dropping any one deck term fails by >> 1 N).
    np.testing.assert_allclose(lhs[[0, 1, 2, 6, 7, 8]], Qin[[0, 1, 2, 6, 7, 8]], rtol=0, atol=1e-2)
    np.testing.assert_allclose(lhs[[3, 4, 5, 9, 10, 11]], Qin[[3, 4, 5, 9, 10, 11]], rtol=0, atol=1e-1)
    # the deck terms are a large part of it (the test is not all gravity)
    assert np.abs(Qin[6:9] - (g.mass_diag[6] * (R0.T @ -G0))).max() > 1e4


def test_deck_rotation_matches_independent_form():
    rng = np.random.default_rng(0)
    for _ in range(5):
        a = rng.uniform(-0.5, 0.5, 3)
        np.testing.assert_allclose(deck_rotation(*a), rot(*a), atol=1e-15)


@pytest.mark.parametrize("order", [1, 2])
def test_gravity_generalised_force(order):
    rng = np.random.default_rng(11)
    m = CraneModel(load_params(kinematics__order=order))
    u = np.zeros(24)
    u[0:6] = [1.0, -2.0, 36.0, 0.2, 0.03, -0.04]   # still, tilted and turned
    q = m.geom.qnom + rng.normal(0, 1e-2, 12)
    x = np.concatenate([q, np.zeros(12)])
    f, _ = m._f_and_forces(x, u)
    fg = f - element_part(m, x, u)
    R = rot(*u[3:6])
    for sl, mass in ((slice(0, 3), m.geom.mass_diag[0]), (slice(6, 9), m.geom.mass_diag[6])):
        # 1e-6 N: rounding of the element-force sum (~1e6 N) subtracted back
        np.testing.assert_allclose(fg[sl], mass * (R.T @ G0), atol=1e-6)
    np.testing.assert_allclose(fg[[3, 4, 5, 9, 10, 11]], 0.0, atol=1e-5)   # N m, same rounding x lever


# -- constant velocity, constant acceleration, slow tilt ----------------------------

def test_constant_deck_velocity_changes_nothing():
    """Galilean invariance: a deck translating at constant velocity (any pose)."""
    m = CraneModel(load_params())
    rng = np.random.default_rng(5)
    still = np.zeros(24)
    still[0:6] = [0.0, 0.0, 36.0, 0.1, 0.02, -0.03]
    v = np.array([1.3, -0.7, 0.4])

    def moving(t):
        u = still.copy()
        u[0:3] += v * t
        u[6:9] = v
        return u

    x = np.concatenate([m.geom.qnom + rng.normal(0, 1e-3, 12), rng.normal(0, 1e-2, 12)])
    # pointwise: identical right-hand side (velocity of {D} enters no term)
    assert np.array_equal(m.rhs(0.0, x, moving(2.0)), m.rhs(0.0, x, still))
    # along a run: identical trajectories
    q0, _ = solve_equilibrium(m, still)
    xa = xb = np.concatenate([q0, np.zeros(12)])
    for k in range(100):
        xa = rk4_step(m, k * 1e-3, xa, 1e-3, moving)
        xb = rk4_step(m, k * 1e-3, xb, 1e-3, lambda t: still)
    assert np.array_equal(xa, xb)


def test_vertical_deck_acceleration_is_heavier_gravity():
    az = 1.5
    m = CraneModel(load_params())
    u = np.zeros(24)
    u[2], u[14] = 36.0, az
    q, _ = solve_equilibrium(m, u)
    el = m.element_forces(np.concatenate([q, np.zeros(12)]), u)
    gz = G + az
    mF, mL = m.geom.mass_diag[0], m.geom.mass_diag[6]
    # closed forms of MODEL.md 9 with g -> g + a_z; Newton residual ~1e-4 N
    np.testing.assert_allclose(el["leg"][:, 2], (mF + mL) * gz / 4, atol=1e-3)
    np.testing.assert_allclose(el["rope_T"], mL * gz / 2, atol=1e-3)
    assert q[2] == pytest.approx(18.2 - (mF + mL) * gz / (4 * 1e9), abs=1e-11)
    l = 4.673 + mL * gz / (2 * 1e8)
    assert q[8] == pytest.approx(q[2] + 7.8 - l - 10.15, abs=1e-11)


def _equivalent_tilt(a):
    """A still deck pose (theta, phi) and a vertical acceleration a'_z whose
    R^T (g0 - a') equals g0 - a on a level deck: R^T e_z must be (a_x, a_y, g) / |t|."""
    t = G0 - a
    n = np.linalg.norm(t)
    theta = -math.asin(a[0] / n)
    phi = math.atan2(a[1], G)
    return theta, phi, n - G


@pytest.mark.parametrize("order", [1, 2])
def test_horizontal_deck_acceleration_is_tilted_gravity(order):
    """Level deck accelerating by a = (a_x, a_y, 0) vs a still tilted deck with
    the same apparent gravity in {D}: the same equilibrium. Guides at default
    backlash: the load leans on them in both."""
    a = np.array([0.3, -0.2, 0.0])
    m = CraneModel(load_params(kinematics__order=order))
    ua = np.zeros(24)
    ua[2] = 36.0
    ua[12:15] = a
    qa, _ = solve_equilibrium(m, ua)
    th, ph, az = _equivalent_tilt(a)
    ut = np.zeros(24)
    ut[2], ut[4], ut[5], ut[14] = 36.0, th, ph, az
    np.testing.assert_allclose(rot(0, th, ph).T @ (G0 - [0, 0, az]), G0 - a, atol=1e-14)
    qt, _ = solve_equilibrium(m, ut, q0=qa)
    # both are the same algebraic problem up to rounding of gd (1e-16 g):
    # equal to the solver's settling, ~1e-12 m (guide contact 1e8 N/m, residual 1e-4 N)
    np.testing.assert_allclose(qt, qa, atol=1e-10)
    el = m.element_forces(np.concatenate([qa, np.zeros(12)]), ua)
    mF, mL = m.geom.mass_diag[0], m.geom.mass_diag[6]
    np.testing.assert_allclose(el["leg"].sum(axis=0), -(mF + mL) * (G0 - a), atol=2e-3)
    assert np.count_nonzero(el["guide"]) > 0   # leaning on the guides: a real lateral load


def test_constant_deck_acceleration_run_stays_put():
    """From the quasi-static equilibrium under a constant deck acceleration
    the crane stays there: the equilibrium is exact (Newton residual 1e-11 of
    the weight ~ 1e-10 m/s^2), so over 0.5 s it can move ~1e-11 m; RK4 keeps
    a fixed point of the ODE fixed. Bound 1e-9 m / rad."""
    a = np.array([0.3, -0.2, 1.0])
    m = CraneModel(load_params())
    u0 = np.zeros(24)
    u0[2] = 36.0
    u0[12:15] = a

    def ufun(t):
        u = u0.copy()
        u[0:3] += 0.5 * a * t * t
        u[6:9] = a * t
        return u

    q, _ = solve_equilibrium(m, u0)
    x = np.concatenate([q, np.zeros(12)])
    h = 1e-3
    for k in range(500):
        x = rk4_step(m, k * h, x, h, ufun)
    assert np.abs(x[:12] - q).max() < 1e-9
    assert np.abs(x[12:]).max() < 1e-8    # m/s, rad/s: ~ residual x time


def test_slow_tilt_reaches_tilted_static_solution():
    """Tilt the deck from level to (theta, phi) = (4, 3) mrad with a C2
    smoothstep over 2 s, hold 3 s, compare with the static solution at the
    final pose. Guides without backlash (always in contact, so no vibro-impact)
    and more damping (guide.c = 3e6, drive.c = 5e6, rope.c = 3e6 N s/m; still
    well inside RK4's stability at h = 1e-3) make the response settle: the
    slowest modes left are the frame + load surge on the drives (15 rad/s)
    and sway on the rollers (19 rad/s), decaying at ~2 /s (from the damped
    linearisation), so after the 3 s hold the leftover is ~e^-6 of the ramp's
    excitation. Tolerance 1 % of each coordinate's static offset (measured
    3e-3), plus 1e-9 for the coordinates that do not move (yaw ~1e-11)."""
    th1, ph1, Tr, Th = 0.004, 0.003, 2.0, 3.0
    p = load_params(guide__backlash_x=0.0, guide__backlash_y=0.0, guide__c=3.0e6, rope__c=3.0e6,
                    drive__c=5.0e6)
    m = CraneModel(p)

    def ufun(t):
        tau = min(max(t / Tr, 0.0), 1.0)
        s = tau ** 3 * (10 - 15 * tau + 6 * tau * tau)
        sd = 30 * tau ** 2 * (1 - tau) ** 2 / Tr
        sdd = 60 * tau * (1 - tau) * (1 - 2 * tau) / Tr ** 2
        u = np.zeros(24)
        u[2] = 36.0
        u[4], u[10], u[16] = th1 * s, th1 * sd, th1 * sdd
        u[5], u[11], u[17] = ph1 * s, ph1 * sd, ph1 * sdd
        return u

    q0, _ = solve_equilibrium(m, ufun(0.0))
    x = np.concatenate([q0, np.zeros(12)])
    h = 1e-3
    n = int(round((Tr + Th) / h))
    for k in range(n):
        x = rk4_step(m, k * h, x, h, ufun)
    qs, _ = solve_equilibrium(m, static_inputs(ufun(Tr + Th)), q0=x[:12])
    offset = np.abs(qs - q0)   # the load moves ~0.1 mm (guides) and rotates ~5 urad
    assert offset[6] > 1e-4 and offset[7] > 5e-5 and offset[10] > 2e-6   # a real tilt response
    err = np.abs(x[:12] - qs)
    assert np.all(err <= 1e-2 * offset + 1e-9), (err, offset)
    # and the static solution carries the tilted weight (closed form)
    el = m.element_forces(np.concatenate([qs, np.zeros(12)]), static_inputs(ufun(Tr + Th)))
    W = p.frame.mass + p.load.mass
    np.testing.assert_allclose(el["leg"].sum(axis=0), -W * (rot(0, th1, ph1).T @ G0), atol=2e-3)
