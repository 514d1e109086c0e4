"""Energy conservation with every damper at 0 and the deck still (MODEL.md 9).

The energy is written here from MODEL.md sections 1-4, not taken from the
model: kinetic 1/2 q_dot^T A q_dot (deck still, linear s(p): exact), gravity
m g z0(CoM) with r0 = r_D + R_D c, and the elastic potentials of every
element on the second-order points s2(p): legs (rail contact, antilift),
lateral rollers, flexible drives, ropes, guides (one-sided with backlash).

Also checked pointwise: the model's static force f(q) equals -dV/dq of this
potential (a central difference), the statement that makes the force laws
and the generalised-force Jacobians J = ds2/dq consistent.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from bopcrane import CraneModel, load_params
from bopcrane.integrate import rk4_step
from bopcrane.statics import solve_equilibrium

G = 9.81
NO_DAMPING = {"leg.c_z": 0.0, "leg.c_y": 0.0, "antilift.c": 0.0, "drive.c": 0.0, "rope.c": 0.0, "guide.c": 0.0}
SX = np.array([-1.0, 1.0, 1.0, -1.0])
SY = np.array([-1.0, -1.0, 1.0, 1.0])


def rot(psi, theta, phi):
    cz, sz = math.cos(psi), math.sin(psi)
    cy, sy = math.cos(theta), math.sin(theta)
    cx, sx = math.cos(phi), math.sin(phi)
    Rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    Ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    Rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    return Rz @ Ry @ Rx


class Energy:
    """Total energy of the crane on a still deck, from MODEL.md alone."""

    def __init__(self, p, u):
        self.p, self.u = p, np.asarray(u, float)
        self.order = p.kinematics.order
        zF, zL = p.frame.z_cm, p.load.z_cm
        legs = np.column_stack([p.leg.half_span_x * SX, p.leg.half_span_y * SY, np.zeros(4)])
        self.rail = legs
        rx = p.rope.half_spacing * np.array([-1.0, 1.0])
        A = np.column_stack([rx, np.zeros(2), np.full(2, p.rope.top_z)])
        B = np.column_stack([rx, np.zeros(2), np.full(2, zL + p.load.size_z / 2)])
        gp = np.array([(p.load.size_x / 2 * SX[k], p.load.size_y / 2 * SY[k], zL + lev * p.guide.level_offset)
                       for k in range(4) for lev in (1.0, -1.0)])
        self.gsx, self.gsy = np.repeat(SX, 2), np.repeat(SY, 2)
        self.pF_leg = legs - [0, 0, zF]
        self.pF_A = A - [0, 0, zF]
        self.pL_B = B - [0, 0, zL]
        self.pF_g = gp - [0, 0, zF]
        self.pL_g = gp - [0, 0, zL]
        mF, mL = p.frame.mass, p.load.mass
        s = np.array([p.load.size_x, p.load.size_y, p.load.size_z]) ** 2
        IL = mL / 12 * np.array([s[1] + s[2], s[0] + s[2], s[0] + s[1]])
        self.A = np.array([mF, mF, mF, p.frame.Izz, p.frame.Iyy, p.frame.Ixx,
                           mL, mL, mL, IL[2], IL[1], IL[0]])
        self.R = rot(*self.u[3:6])
        self.mF, self.mL = mF, mL

    def pts(self, qb, P):
        c = qb[:3]
        w = np.array([qb[5], qb[4], qb[3]])
        out = c + P + np.cross(w, P)
        if self.order == 2:
            out = out + 0.5 * np.cross(w, np.cross(w, P))
        return out

    def potential(self, q):
        p = self.p
        qF, qL = q[:6], q[6:]
        V = 0.0
        # gravity: m g times the height in {0} of the CoM
        for m, c in ((self.mF, qF[:3]), (self.mL, qL[:3])):
            V += m * G * (self.u[2] + (self.R @ c)[2])
        # legs
        uleg = self.pts(qF, self.pF_leg) - self.rail
        for k in range(4):
            uz = uleg[k, 2]
            if uz < 0:
                V += 0.5 * p.leg.k_z * uz ** 2
            elif uz > p.antilift.gap:
                V += 0.5 * p.antilift.k * (uz - p.antilift.gap) ** 2
            V += 0.5 * p.leg.k_y * uleg[k, 1] ** 2
        for k, di in ((0, 18), (3, 21)):
            V += 0.5 * p.drive.k * (uleg[k, 0] - self.u[di]) ** 2
        # ropes
        d = self.pts(qF, self.pF_A) - self.pts(qL, self.pL_B)
        for l in np.linalg.norm(d, axis=1):
            if l > p.rope.l0:
                V += 0.5 * p.rope.k * (l - p.rope.l0) ** 2
        # guides
        ug = self.pts(qL, self.pL_g) - self.pts(qF, self.pF_g)
        for pen in np.r_[self.gsx * ug[:, 0] - p.guide.backlash_x, self.gsy * ug[:, 1] - p.guide.backlash_y]:
            if pen > 0:
                V += 0.5 * p.guide.k * pen ** 2
        return V

    def kinetic(self, qd):
        return 0.5 * float(qd @ (self.A * qd))

    def __call__(self, x):
        return self.kinetic(x[12:]) + self.potential(x[:12])


def still_deck(phi=0.0, theta=0.0):
    u = np.zeros(24)
    u[2] = 36.0
    u[4], u[5] = theta, phi
    return u


def perturbed_start(m, u, backlash_free):
    q, _ = solve_equilibrium(m, u)
    x = np.concatenate([q, np.zeros(12)])
    # load: sway in X and Y, yaw, a small pitch and roll; frame: a velocity
    x[6:12] += [0.02, -0.015, 0.004, 0.01, 0.002, -0.003]
    x[12:18] += [0.003, -0.002, 0.001, 1e-4, -2e-4, 2e-4]
    x[18:24] += [-0.05, 0.03, 0.01, 0.01, 0.0, 0.004]
    return x


def run(m, x, u, T, h):
    xs = [x]
    n = int(round(T / h))
    for k in range(n):
        x = rk4_step(m, k * h, x, h, lambda t: u)
        xs.append(x)
    return np.array(xs)


@pytest.mark.parametrize("order", [1, 2])
def test_force_is_minus_gradient_of_potential(order):
    """f(q) = -dV/dq at a random configuration (guides, ropes, legs all active)."""
    p = load_params(guide__backlash_x=0.002, guide__backlash_y=0.003, kinematics__order=order).with_values(NO_DAMPING)
    m = CraneModel(p)
    u = still_deck(phi=0.004, theta=-0.003)
    u[18], u[21] = 0.002, -0.001
    rng = np.random.default_rng(7)
    q, _ = solve_equilibrium(m, u)
    q = q + rng.normal(0, 1, 12) * np.r_[1e-3, 1e-3, 5e-4, 1e-4, 1e-4, 1e-4, 0.02, 0.02, 3e-3, 2e-3, 1e-3, 1e-3]
    E = Energy(p, u)
    x = np.concatenate([q, np.zeros(12)])
    el = m.element_forces(x, u)
    assert np.count_nonzero(el["guide"]) >= 4      # the guides are exercised
    f = m.f_static(q, u)
    grad = np.empty(12)
    for j in range(12):
        h = 1e-7
        qp, qm = q.copy(), q.copy()
        qp[j] += h
        qm[j] -= h
        grad[j] = (E.potential(qp) - E.potential(qm)) / (2 * h)
    # V ~ 4e8 J is evaluated to ~1e-7 J; over 2h = 2e-7 that is ~0.5 N noise
    # on forces of 1e6 N; plus O(h^2) truncation at contact kinks (none
    # crossed by +-1e-7 m at these penetrations). 5 N / 50 N m is the bound.
    scale = np.r_[np.full(3, 5.0), np.full(3, 50.0), np.full(3, 5.0), np.full(3, 50.0)]
    assert np.all(np.abs(f + grad) < scale), (f + grad)


@pytest.mark.parametrize("order", [1, 2])
def test_energy_conserved_guides_off(order):
    """Large backlash: no contact switching; RK4's energy error shrinks as h^4 or faster."""
    p = load_params(guide__backlash_x=1.0, guide__backlash_y=1.0, kinematics__order=order).with_values(NO_DAMPING)
    m = CraneModel(p)
    # still but tilted: exercises R_D in gravity. Order 1 has no equilibrium
    # on a rolled deck without guides (neutral roll), so pitch only there.
    u = still_deck(phi=0.003 if order == 2 else 0.0, theta=0.002)
    x0 = perturbed_start(m, u, True)
    E = Energy(p, u)
    E0 = E(x0)
    pert = E0 - E(np.concatenate([solve_equilibrium(m, u)[0], np.zeros(12)]))
    assert pert > 1e3   # J: the perturbation is a real one
    drift = {}
    for h in (2e-3, 1e-3):
        xs = run(m, x0, u, 1.5, h)
        e = np.array([E(x) for x in xs[::50]]) - E0
        drift[h] = np.abs(e).max()
    # h = 1e-3: the drift is set by the stiff frame modes that the frame's
    # velocity kick excites (140-370 rad/s, omega h up to 0.37; RK4's energy
    # error per step ~ (omega h)^6 / 72 of their share): measured 5e-5 of the
    # perturbation energy, bounded by 2e-4. A missing or wrong term of the
    # equations (a force not derived from the potential) drifts by O(1).
    assert drift[1e-3] < 2e-4 * pert, (drift, pert)
    # order: halving h divides it by >= 2^3.5 (measured 29.5-31.8 ~ 2^5, the
    # h^5 global energy error of RK4 on oscillatory modes)
    assert drift[2e-3] / drift[1e-3] > 2 ** 3.5, drift


def test_energy_conserved_guides_in_contact():
    """Backlash 0: the guides are in contact all the time (at each level one of
    each X and Y pair pushes), so their potential is exercised; the contact
    switches only where u crosses 0, where the force is continuous."""
    p = load_params(guide__backlash_x=0.0, guide__backlash_y=0.0).with_values(NO_DAMPING)
    m = CraneModel(p)
    u = still_deck()
    q, _ = solve_equilibrium(m, u)
    x0 = np.concatenate([q, np.zeros(12)])
    x0[18:24] += [0.02, -0.03, 0.01, 0.004, 0.002, -0.003]   # a kick to the load
    E = Energy(p, u)
    E0 = E(x0)
    pert = E0 - E(np.concatenate([q, np.zeros(12)]))
    xs = run(m, x0, u, 1.0, 1e-3)
    guide_pe = []
    for x in xs[::20]:
        el = m.element_forces(x, u)
        guide_pe.append(np.sum(el["guide"][:, :2] ** 2) / (2 * p.guide.k))
    assert max(guide_pe) > 1e-2 * pert  # the guides store a real share of the energy
    e = np.array([E(x) for x in xs[::20]]) - E0
    # guide modes ~ sqrt(4 k_g / m_L) ~ 27 rad/s (and on the frame higher):
    # omega h small; the kinks of one-sided contact at u = 0 cost RK4 order
    # locally. 1e-4 of the perturbation energy bounds it (measured 1.1e-5).
    assert np.abs(e).max() < 1e-4 * pert, (np.abs(e).max(), pert)
