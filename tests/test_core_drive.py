"""Drives at legs 1 and 4: rigid (constraints, eq. 7) vs flexible (eq. 6).

Statics with delta1 != delta4 (MODEL.md 9): the frame must yaw by
psi = (delta1 - delta4) / (2 * 4.5) (order 1), which the lateral rollers of
the four legs resist with K_r = k_y sum p_x^2 = 64 k_y. Rigid: the drives
carry the whole moment, F1 = -F4 = K_r psi / 9. Flexible: the drives'
yaw stiffness K_d = drive.k * 2 * 4.5^2 acts in series with K_r, so
F_flex = F_rigid K_d / (K_d + K_r): the error decays as K_r / K_d, i.e. 1/k,
and the ratio e(k) / e(2k) = (2 K_d + K_r) / (K_d + K_r) -> 2.

The rigid-drive statics at the default tolerance are a regression test
(the constraint rows were once scaled below rounding, found by this file);
the equilibria are verified here independently of the solver's stopping rule.
"""
from __future__ import annotations

import numpy as np
import pytest

from bopcrane import CraneModel, load_params
from bopcrane.integrate import rk4_step
from bopcrane.outputs import OUTPUT_NAMES, outputs
from bopcrane.statics import _Residual, solve_equilibrium

D1, D4 = 0.01, -0.005
HALF_Y = 4.5


def inputs(d1=D1, d4=D4):
    u = np.zeros(24)
    u[2] = 36.0
    u[18], u[21] = d1, d4
    return u


def rigid_statics(order, u):
    m = CraneModel(load_params(drive__mode=1, kinematics__order=order))
    q, F = solve_equilibrium(m, u)
    # verify independently of the solver's stopping rule: force rows to 1e-10
    # of the weight (7e-5 N on the frame; the solver stops at 1e-11),
    # constraints to the solver's 1e-12 m
    r = _Residual(m, u)(np.concatenate([q, F]))
    mF, mL = m.geom.mass_diag[0], m.geom.mass_diag[6]
    W = np.r_[np.full(6, mF), np.full(6, mL)] * 9.81 * np.r_[1, 1, 1, 10, 10, 10, 1, 1, 1, 10, 10, 10]
    assert np.abs(r[:12] / W).max() < 1e-10
    x = np.concatenate([q, np.zeros(12)])
    el = m.element_forces(x, u)
    ux = el["sF"][[0, 3], 0] - m.geom.rail[[0, 3], 0]
    assert np.abs(ux - u[[18, 21]]).max() < 1e-12
    return m, q, F, el


@pytest.mark.parametrize("d1, d4", [(D1, D4), (0.01, 0.01), (1e-3, 0.0)])
def test_rigid_statics_nonzero_delta_default_tolerance(d1, d4):
    # regression: the constraint rows were scaled so that the default tolerance
    # asked |u_x - delta| < 1e-20 m, below rounding; now 1e-12 m
    m = CraneModel(load_params(drive__mode=1))
    q, F = solve_equilibrium(m, inputs(d1, d4))
    el = m.element_forces(np.concatenate([q, np.zeros(12)]), inputs(d1, d4))
    ux = el["sF"][[0, 3], 0] - m.geom.rail[[0, 3], 0]
    assert np.abs(ux - np.array([d1, d4])).max() < 1e-12


@pytest.mark.parametrize("order", [1, 2])
def test_rigid_statics_closed_form(order):
    m, q, F, el = rigid_statics(order, inputs())
    ky = 5.0e8
    psi = (D1 - D4) / (2 * HALF_Y)
    Kr = ky * np.sum(np.array([4.0] * 4) ** 2)
    F1 = Kr * psi / (2 * HALF_Y)
    # order 1 is the exact linear answer (1e-9: Newton settling); order 2
    # adds relative O(psi) = 1.7e-3 geometric terms of which ~2e-6 survive
    # in the force (measured), bound 1e-5
    tol = 1e-9 if order == 1 else 1e-5
    assert q[3] == pytest.approx(psi, rel=1e-6 if order == 2 else 1e-9)
    assert F[0] == pytest.approx(F1, rel=tol)
    assert F[1] == pytest.approx(-F1, rel=tol)
    # the load's bifilar suspension follows the frame's yaw: no static moment
    assert q[9] == pytest.approx(q[3], rel=1e-6 if order == 2 else 1e-7)


@pytest.mark.parametrize("order", [1, 2])
def test_flexible_converges_to_rigid_as_one_over_k(order):
    u = inputs()
    _, _, F_rig, _ = rigid_statics(order, u)
    Kr = 5.0e8 * 64.0
    errs, ks = [], []
    for n in range(0, 11, 2):
        k = 2.0e8 * 2.0 ** n
        m = CraneModel(load_params(drive__k=k, kinematics__order=order))
        # with k up to 2e11 N/m the rounding of k u_x at |s_x| ~ 4 m is
        # ~1e-4 N, 1.4e-10 of the frame weight: 1e-9 is the reachable tolerance
        q, _ = solve_equilibrium(m, u, tol=1e-9)
        el = m.element_forces(np.concatenate([q, np.zeros(12)]), u)
        Ff = el["leg"][[0, 3], 0]
        Kd = k * 2 * HALF_Y ** 2
        # the series-spring closed form, exact at order 1 (1e-10: the
        # solver's settling), order 2 adds O(psi^2) terms (measured 8e-7)
        np.testing.assert_allclose(Ff, F_rig * Kd / (Kd + Kr), rtol=1e-10 if order == 1 else 2e-6)
        errs.append(np.abs(Ff - F_rig).max())
        ks.append(k)
    # error ratio for k -> 4k (n += 2): (4 K_d + K_r) / (K_d + K_r) -> 4, i.e. 1/k
    ratios = np.array(errs[:-1]) / np.array(errs[1:])
    Kd = np.array(ks[:-1]) * 2 * HALF_Y ** 2
    np.testing.assert_allclose(ratios, (4 * Kd + Kr) / (Kd + Kr), rtol=1e-5)
    assert ratios[-1] > 3.95   # asymptotic 1/k regime reached at k ~ 1e11 N/m
    assert errs[-1] / np.abs(F_rig).max() < 5e-3
    # the doubling ratio the lead asked for: e(k) / e(2k) ~ 2 at k = 1e11
    k = ks[-1] / 2
    m = CraneModel(load_params(drive__k=k, kinematics__order=order))
    q, _ = solve_equilibrium(m, u, tol=1e-9)
    e_half = np.abs(m.element_forces(np.concatenate([q, np.zeros(12)]), u)["leg"][[0, 3], 0] - F_rig).max()
    assert e_half / errs[-1] == pytest.approx(2.0, abs=0.02)


def test_equal_deltas_split_is_determinate():
    """delta1 = delta4: the frame just translates, no drive force for any k (MODEL.md 9)."""
    for k in (2e8, 2e9):
        m = CraneModel(load_params(drive__k=k))
        q, _ = solve_equilibrium(m, inputs(0.01, 0.01))
        el = m.element_forces(np.concatenate([q, np.zeros(12)]), inputs(0.01, 0.01))
        # 1e-3 N: Newton residual; the translation is 0.01 m exactly
        np.testing.assert_allclose(el["leg"][[0, 3], 0], 0.0, atol=1e-3)
        assert q[0] == pytest.approx(0.01, abs=1e-12)
    m, q, F, _ = rigid_statics(2, inputs(0.01, 0.01))
    np.testing.assert_allclose(F, 0.0, atol=1e-3)   # rigid: the multipliers vanish too
    assert q[0] == pytest.approx(0.01, abs=1e-12)


def test_rigid_dynamics_keeps_the_constraint():
    """Moving deltas (delta(0) = 0, delta_dot(0) = 0: the static start is
    consistent). The constraint is imposed at acceleration level with
    Baumgarte feedback (rate 50 /s); the exact solution keeps it exactly, so
    only RK4's local errors (~h^5) and rounding enter, and the feedback stops
    them accumulating. Bound 1e-9 m (1e-7 of the 10 mm stroke; measured
    1.2e-12 m)."""
    m = CraneModel(load_params(drive__mode=1))

    def dr(t):
        return np.array([0.01 * (1 - np.cos(2 * t)), 0.02 * np.sin(2 * t), 0.04 * np.cos(2 * t),
                         0.004 * (1 - np.cos(3 * t)), 0.012 * np.sin(3 * t), 0.036 * np.cos(3 * t)])

    def ufun(t):
        u = np.zeros(24)
        u[2] = 36.0
        u[18:] = dr(t)
        return u

    q, _ = solve_equilibrium(m, ufun(0.0))
    x = np.concatenate([q, np.zeros(12)])
    h = 1e-3
    worst, worst_v = 0.0, 0.0
    for k in range(1500):
        x = rk4_step(m, k * h, x, h, ufun)
        t = (k + 1) * h
        el = m.element_forces(x, ufun(t))
        ux = el["sF"][[0, 3], 0] - m.geom.rail[[0, 3], 0]
        vx = m._drive_rows(x[:6]) @ x[12:]
        d = dr(t)
        worst = max(worst, np.abs(ux - d[[0, 3]]).max())
        worst_v = max(worst_v, np.abs(vx - d[[1, 4]]).max())
    assert worst < 1e-9
    assert worst_v < 1e-8      # m/s: same reasoning one derivative up
    assert x[0] > 0.005        # the frame really moved with the drives
    o = outputs(m, x, ufun(t))
    F1, P1 = o[OUTPUT_NAMES.index("drive.F1")], o[OUTPUT_NAMES.index("P1.Fx")]
    assert F1 == P1 and abs(F1) > 1e6   # the multiplier is reported as the leg force
