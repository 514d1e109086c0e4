"""Eigenfrequencies of the model linearised about statics (MODEL.md section 9).

The linearisation is a central finite-difference Jacobian of ``rhs`` with
respect to the state at the static equilibrium, all dampers 0, deck still,
flexible drive, guides out of contact (default 10 mm backlash: at statics
every guide clearance is the full backlash). The closed forms of section 9
hold the frame fixed; here that is done exactly by keeping only the load's
rows and columns of the Jacobian (the frame's coordinates and velocities
held at their static values), and the full model is compared with the
frame-compliant figures.

FD accuracy: step 1e-6 m (rad); the rounding of a 1e9 N/m spring force at
coordinates ~20 m is ~4e-6 N, so a stiffness entry is off by ~4 N/m against
the smallest relevant one, the pendulum kp = m_L g / l ~ 1.1e6 N/m: 4e-6
relative on omega^2. Truncation is negligible (the forces are piecewise
linear apart from the rope geometry, whose third derivative ~ T / l^3).
Tolerances of 2e-5 relative on frequencies cover it with margin.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from bopcrane import CraneModel, load_params
from bopcrane.statics import solve_equilibrium

G = 9.81
NO_DAMPING = {"leg.c_z": 0.0, "leg.c_y": 0.0, "antilift.c": 0.0, "drive.c": 0.0, "rope.c": 0.0, "guide.c": 0.0}
LOAD = np.r_[6:12, 18:24]  # load coordinates and velocities in x


def linearise(order):
    p = load_params().with_values({**NO_DAMPING, "kinematics.order": order})
    m = CraneModel(p)
    u = np.zeros(24)
    u[2] = 36.0
    q, _ = solve_equilibrium(m, u)
    x0 = np.concatenate([q, np.zeros(12)])
    el = m.element_forces(x0, u)
    assert np.all(el["guide"] == 0.0)          # guides out of contact
    assert np.all(el["leg"][:, 2] > 0.0)       # all legs on their rails
    assert np.all(el["rope_T"] > 0.0)          # both ropes taut
    J = np.empty((24, 24))
    for j in range(24):
        h = 1e-6
        xp, xm = x0.copy(), x0.copy()
        xp[j] += h
        xm[j] -= h
        J[:, j] = (m.rhs(0.0, xp, u) - m.rhs(0.0, xm, u)) / (2 * h)
    return p, m, J


def frequencies(J):
    """Sorted natural frequencies (rad/s) of an undamped linear system x' = J x."""
    lam = np.linalg.eigvals(J)
    # undamped and conservative: eigenvalues +-i omega (or a double 0); the
    # real parts are FD noise (see module docstring), well below 1e-4 omega_max
    assert np.abs(lam.real).max() < 1e-4 * max(1.0, np.abs(lam.imag).max())
    w = np.sort(np.abs(lam.imag))
    return w[1::2]   # each omega appears twice (+-)


def sway_closed_form(p, axis, order):
    """Section 9: M = diag(m_L, I), K = [[kp, -kp a], [-kp a, kp a^2 + m_L g a (+ 2 k d^2)]]."""
    mL = p.load.mass
    l = p.rope.l0 + mL * G / (2 * p.rope.k)   # stretched rope length at statics
    kp = mL * G / l
    a = p.load.size_z / 2   # 10.15 m: the rope ends B on the top face, above the CoM
    sx, sy, sz = p.load.size_x, p.load.size_y, p.load.size_z
    if axis == "Y":
        I, extra = mL * (sy ** 2 + sz ** 2) / 12, 0.0
    else:
        I, extra = mL * (sx ** 2 + sz ** 2) / 12, 2 * p.rope.k * p.rope.half_spacing ** 2
    K = np.array([[kp, -kp * a], [-kp * a, kp * a * a + (mL * G * a if order == 2 else 0.0) + extra]])
    M = np.diag([mL, I])
    return np.sort(np.sqrt(np.abs(np.linalg.eigvals(np.linalg.solve(M, K)).real)))


def yaw_closed_form(p):
    """Bifilar: K = 2 T d^2 / l = m_L g d^2 / l about Z, I = m_L (sx^2 + sy^2) / 12."""
    mL = p.load.mass
    l = p.rope.l0 + mL * G / (2 * p.rope.k)
    Izz = mL * (p.load.size_x ** 2 + p.load.size_y ** 2) / 12
    return math.sqrt(mL * G * p.rope.half_spacing ** 2 / (l * Izz))


@pytest.fixture(scope="module")
def lin2():
    return linearise(2)


@pytest.fixture(scope="module")
def lin1():
    return linearise(1)


def test_stiffness_symmetric(lin2):
    """Conservative forces (deck still, no damping): K = -A dq_ddot/dq is symmetric."""
    p, m, J = lin2
    K = -m.geom.mass_diag[:, None] * J[12:, :12]
    scale = np.sqrt(np.abs(np.outer(np.diag(K), np.diag(K))))
    # relative to sqrt(K_ii K_jj): FD noise ~1e-5 of the smallest diagonal (kp)
    assert np.abs(K - K.T).max() <= 1e-5 * scale.min() + 1e-8 * scale.max()
    assert np.abs(J[12:, 12:]).max() < 1e-6   # no damping, no Coriolis: velocity block ~0


def test_frame_fixed_matches_closed_forms(lin2):
    p, m, J = lin2
    w = frequencies(J[np.ix_(LOAD, LOAD)])
    roll = sway_closed_form(p, "Y", 2)
    pitch = sway_closed_form(p, "X", 2)
    yaw = yaw_closed_form(p)
    vert = math.sqrt(2 * p.rope.k / p.load.mass)    # frame fixed: the ropes alone
    expected = np.sort(np.r_[roll, pitch, yaw, vert])
    np.testing.assert_allclose(w, expected, rtol=2e-5)
    # the closed forms give these numbers (computed from MODEL.md's formulas)
    np.testing.assert_allclose(roll, [0.74857, 3.17201], atol=1e-5)
    np.testing.assert_allclose(pitch, [1.23056, 4.86723], atol=1e-5)
    assert yaw == pytest.approx(0.823, abs=5e-4)
    assert vert == pytest.approx(19.07, abs=5e-3)
    # plain sqrt(g / l) = 1.449 only as rope.k -> infinity (MODEL.md)
    assert math.sqrt(G / p.rope.l0) == pytest.approx(1.449, abs=5e-4)


def test_full_model_against_model_md_numbers(lin2):
    """The full model (frame free on legs, rollers and drives) against the
    figures printed in MODEL.md section 9, to their 3-decimal rounding.

    NOTE for the lead: these printed figures (0.748, 3.160, 1.227, 4.835,
    18.607) are the frame-compliant ones; MODEL.md's own sway formula with
    the frame fixed gives 0.7486, 3.1720, 1.2306, 4.8672 (checked above), and
    'ropes in series with legs' sqrt(k_s / m_L) gives 18.6097. The text
    'closed forms that hold the frame fixed' does not match its numbers.
    """
    p, m, J = lin2
    w = frequencies(J)
    low = w[:6]
    printed = np.array([0.748, 0.823, 1.227, 3.160, 4.835, 18.607])
    # 6e-4: half a unit of the 3rd decimal plus the FD noise (1e-5 relative)
    np.testing.assert_allclose(low, printed, atol=6e-4)
    # frame compliance: constraining the frame can only raise frequencies
    # (Rayleigh's theorem of constraint); the sway/yaw shift is below 1 %,
    # the vertical one is the legs in series (2.5 %, next test)
    fixed = frequencies(J[np.ix_(LOAD, LOAD)])
    assert np.all(low <= fixed * (1 + 1e-6))
    shift = fixed / low - 1
    assert np.all(shift[:5] < 1e-2) and 0.02 < shift[5] < 0.03
    # roll pair 0.11 % / 0.39 %, yaw ~0, pitch pair 0.28 % / 0.67 %: the 3.16
    # and 4.84 modes rotate the load about its CoM and load the frame's top
    # through the ropes; the bifilar yaw barely moves the frame
    assert shift[3] > 2e-3 and shift[4] > 5e-3


def test_vertical_mode_two_dof_closed_form(lin2):
    """Load on ropes in series with the legs: M = diag(m_F, m_L),
    K = [[4 k_z + 2 k_r, -2 k_r], [-2 k_r, 2 k_r]] (the vertical coordinates
    decouple from all others by the double symmetry)."""
    p, m, J = lin2
    mF, mL, kz, kr = p.frame.mass, p.load.mass, p.leg.k_z, p.rope.k
    K = np.array([[4 * kz + 2 * kr, -2 * kr], [-2 * kr, 2 * kr]])
    w2 = np.sort(np.sqrt(np.linalg.eigvals(np.linalg.solve(np.diag([mF, mL]), K)).real))
    w = frequencies(J)
    for wi in w2:
        assert np.min(np.abs(w / wi - 1)) < 2e-5
    assert w2[0] == pytest.approx(18.607, abs=5e-4)
    # massless-frame limit: springs in series 1 / (1 / 2 k_r + 1 / 4 k_z)
    ks = 1.0 / (1.0 / (2 * kr) + 1.0 / (4 * kz))
    assert math.sqrt(ks / mL) == pytest.approx(18.6097, abs=1e-4)
    assert w2[0] < math.sqrt(ks / mL)  # the frame's mass lowers it slightly (0.016 %)


def test_order1_roll_mode_neutral(lin1):
    """Order 1: the load's roll about the rope line has no stiffness; the rest
    follows section 9's K with m_L g a dropped."""
    p, m, J = lin1
    w = frequencies(J)
    # neutral: 0 up to FD noise (sqrt(4 N m / 2e7 kg m^2) ~ 5e-4 rad/s)
    assert w[0] < 1e-3
    assert w[1] > 0.8
    wf = frequencies(J[np.ix_(LOAD, LOAD)])
    roll = sway_closed_form(p, "Y", 1)
    assert roll[0] == pytest.approx(0.0, abs=1e-6)   # the singular 2x2 K
    expected = np.sort(np.r_[roll[1], sway_closed_form(p, "X", 1), yaw_closed_form(p),
                             math.sqrt(2 * p.rope.k / p.load.mass)])
    assert wf[0] < 1e-3
    np.testing.assert_allclose(wf[1:], expected, rtol=2e-5)
