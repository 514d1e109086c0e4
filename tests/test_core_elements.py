"""Force elements on hand-built states against numbers worked out by hand from
MODEL.md section 3 (default parameters unless stated).

Each state is a small displacement of the nominal configuration, so every
expected force is a one-line product of a default stiffness / damping and a
displacement / velocity that can be read off the state. Comparisons are to
1e-9 relative (the arithmetic is a handful of float operations; coordinates
~20 m carry rounding 4e-15 m, i.e. ~4e-6 N through 1e9 N/m).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from bopcrane import CraneModel, load_params

QNOM = np.array([0, 0, 18.2, 0, 0, 0, 0, 0, 11.15, 0, 0, 0], dtype=float)
ATOL = 1e-4   # N: rounding of k u at 20 m coordinates is ~4e-6 N (see above)


def state(dqF=(), dqL=(), qdF=(), qdL=()):
    x = np.concatenate([QNOM, np.zeros(12)])
    for off, vals in ((0, dqF), (6, dqL), (12, qdF), (18, qdL)):
        for i, v in enumerate(vals):
            x[off + i] += v
    return x


def inputs(d1=0.0, d1d=0.0, d4=0.0, d4d=0.0):
    u = np.zeros(24)
    u[2] = 36.0
    u[18], u[19], u[21], u[22] = d1, d1d, d4, d4d
    return u


@pytest.fixture(scope="module")
def model():
    return CraneModel(load_params())


def forces(m, x, u=None):
    return m.element_forces(x, inputs() if u is None else u)


# -- legs ------------------------------------------------------------------------

@pytest.mark.parametrize("vz, expected", [
    (0.5, 1.0e9 * 0.001 - 1.0e6 * 0.5),     # 5e5 N: spring minus damper
    (-0.3, 1.0e9 * 0.001 + 1.0e6 * 0.3),    # pressing in: damper adds
    (2.0, 0.0),                              # receding fast: [1e6 - 2e6]+ = 0, no pull
])
def test_leg_rail_contact_with_damper_clipping(model, vz, expected):
    el = forces(model, state(dqF=(0, 0, -0.001), qdF=(0, 0, vz)))
    np.testing.assert_allclose(el["leg"][:, 2], expected, atol=ATOL, rtol=1e-9)


@pytest.mark.parametrize("dz, vz, expected", [
    (0.008, 0.01, -(1.0e9 * 0.003 + 1.0e6 * 0.01)),  # lift 8 mm > gap 5 mm: antilift pulls down
    (0.008, -5.0, 0.0),                                # falling back fast: [3e6 - 5e6]+ = 0
    (0.003, 1.0, 0.0),                                 # inside the gap: free
    (0.003, -1.0, 0.0),
])
def test_leg_antilift(model, dz, vz, expected):
    el = forces(model, state(dqF=(0, 0, dz), qdF=(0, 0, vz)))
    np.testing.assert_allclose(el["leg"][:, 2], expected, atol=ATOL, rtol=1e-9)


def test_leg_lateral_rollers(model):
    el = forces(model, state(dqF=(0, 0.002, -0.001), qdF=(0, -0.1, 0)))
    # F_y = -k_y u_y - c_y u_y_dot = -5e8 * 0.002 + 5e5 * 0.1 on every leg
    np.testing.assert_allclose(el["leg"][:, 1], -5.0e8 * 0.002 + 5.0e5 * 0.1, atol=ATOL, rtol=1e-9)


@pytest.mark.parametrize("order", [1, 2])
def test_leg_rolled_frame_kinematics(order):
    """Frame rolled by phi = 1e-4 and lowered 1 mm: per leg p = (4 sx, 4.5 sy, -18.2),
    u_y = -phi p_z (+ order 2: -p_y phi^2 / 2), u_z = -0.001 + phi p_y (+ -p_z phi^2 / 2)."""
    m = CraneModel(load_params(kinematics__order=order))
    phi = 1e-4
    el = forces(m, state(dqF=(0, 0, -0.001, 0, 0, phi)))
    sy = np.array([-1, -1, 1, 1.0])
    py, pz = 4.5 * sy, -18.2
    c2 = 0.5 * phi ** 2 if order == 2 else 0.0
    uy = -phi * pz - py * c2
    uz = -0.001 + phi * py - pz * c2
    np.testing.assert_allclose(el["leg"][:, 1], -5.0e8 * uy, atol=ATOL, rtol=1e-9)
    np.testing.assert_allclose(el["leg"][:, 2], -1.0e9 * uz, atol=ATOL, rtol=1e-9)
    assert np.all(el["leg"][:, 2] > 0)   # all still pressed: 1 mm -+ 0.45 mm


@pytest.mark.parametrize("order", [1, 2])
def test_flexible_drives(order):
    """F_x = -k_d (u_x - delta) - c_d (u_x_dot - delta_dot) at legs 1 and 4 only;
    frame yawed by psi: u_x(P_k) = x - psi p_y (+ order 2: -p_x psi^2 / 2)."""
    m = CraneModel(load_params(kinematics__order=order))
    psi = 1e-3
    u = inputs(d1=0.001, d1d=0.01, d4=-0.002)
    el = forces(m, state(dqF=(0.003, 0, -0.001, psi), qdF=(0.02,)), u)
    px, py = np.array([-4.0, 4.0, 4.0, -4.0]), np.array([-4.5, -4.5, 4.5, 4.5])
    ux = 0.003 - psi * py - (0.5 * px * psi ** 2 if order == 2 else 0.0)
    F1 = -2.0e8 * (ux[0] - 0.001) - 5.0e5 * (0.02 - 0.01)
    F4 = -2.0e8 * (ux[3] + 0.002) - 5.0e5 * (0.02 - 0.0)
    assert el["leg"][0, 0] == pytest.approx(F1, abs=ATOL, rel=1e-9)
    assert el["leg"][3, 0] == pytest.approx(F4, abs=ATOL, rel=1e-9)
    assert el["leg"][1, 0] == 0.0 and el["leg"][2, 0] == 0.0   # legs 2, 3 roll freely
    # order 1 vs 2 differ by k_d p_x psi^2 / 2 = 400 N: the test sees the term
    assert abs(F1 - (-2.0e8 * (0.003 + psi * -4.5 * -1 - 0.001) - 5.0e5 * 0.01)) == pytest.approx(
        2.0e8 * 2.0 * psi ** 2 if order == 2 else 0.0, abs=1e-6)


def test_rigid_drive_has_no_element_force():
    m = CraneModel(load_params(drive__mode=1))
    el = forces(m, state(dqF=(0.003,)), inputs(d1=0.001))
    assert el["leg"][0, 0] == 0.0 and el["leg"][3, 0] == 0.0  # the multipliers carry it


# -- ropes -----------------------------------------------------------------------

@pytest.mark.parametrize("vz, expected", [
    (-0.1, 1.0e8 * (4.7 - 4.673) + 3.0e5 * 0.1),   # load moving down: l_dot = +0.1
    (0.0, 1.0e8 * (4.7 - 4.673)),
    (10.0, 0.0),                                    # [2.7e6 - 3e6]+ = 0
])
def test_rope_taut(model, vz, expected):
    el = forces(model, state(qdL=(0, 0, vz)))     # nominal: l = 26 - 21.3 = 4.7 m
    np.testing.assert_allclose(el["rope_l"], 4.7, atol=1e-12)
    np.testing.assert_allclose(el["rope_T"], expected, atol=ATOL, rtol=1e-9)
    np.testing.assert_allclose(el["rope_dir"], [[0, 0, 1], [0, 0, 1]], atol=1e-15)
    np.testing.assert_allclose(el["FL"][:2], [[0, 0, expected]] * 2, atol=ATOL, rtol=1e-9)
    np.testing.assert_allclose(el["FF"][4:6], [[0, 0, -expected]] * 2, atol=ATOL, rtol=1e-9)


def test_rope_slack_even_when_damper_would_pull(model):
    # load raised 0.1 m: l = 4.6 < l0; k (l - l0) + c l_dot = -7.3e6 + 9e6 > 0
    # with l_dot = 30 m/s, yet a slack rope carries nothing
    el = forces(model, state(dqL=(0, 0, 0.1), qdL=(0, 0, -30.0)))
    np.testing.assert_allclose(el["rope_l"], 4.6, atol=1e-12)
    assert np.all(el["rope_T"] == 0.0)


def test_rope_inclined(model):
    # load shifted 0.3 m in X: d = A - B = (-0.3, 0, 4.7) for both ropes
    el = forces(model, state(dqL=(0.3,)))
    l = math.hypot(0.3, 4.7)
    T = 1.0e8 * (l - 4.673)
    e = np.array([-0.3, 0, 4.7]) / l
    np.testing.assert_allclose(el["rope_T"], T, rtol=1e-9)
    np.testing.assert_allclose(el["rope_dir"], [e, e], atol=1e-14)
    np.testing.assert_allclose(el["FL"][:2], [T * e] * 2, rtol=1e-9, atol=ATOL)
    np.testing.assert_allclose(el["FF"][4:6], [-T * e] * 2, rtol=1e-9, atol=ATOL)


# -- guides ----------------------------------------------------------------------
# rows of el["guide"]: guide k = 1..4, each level upper then lower;
# guides 1, 4 on the -X side, 2, 3 on +X; 1, 2 on -Y, 3, 4 on +Y.
MINUS_X = np.array([1, 1, 0, 0, 0, 0, 1, 1], bool)
MINUS_Y = np.array([1, 1, 1, 1, 0, 0, 0, 0], bool)
UPPER = np.array([1, 0] * 4, bool)


def _check_guides(el, Fx, Fy):
    np.testing.assert_allclose(el["guide"][:, 0], Fx, atol=ATOL, rtol=1e-9)
    np.testing.assert_allclose(el["guide"][:, 1], Fy, atol=ATOL, rtol=1e-9)
    assert np.all(el["guide"][:, 2] == 0.0)
    np.testing.assert_allclose(el["FL"][2:], el["guide"], atol=0)     # on the load
    np.testing.assert_allclose(el["FF"][6:], -el["guide"], atol=0)    # reaction on the frame


@pytest.mark.parametrize("x, vx, f_plus, f_minus", [
    # x = +15 mm > bx = 10 mm: +X guides (2, 3) push back, damper adds while penetrating
    (0.015, 0.02, -(1e8 * 0.005 + 5e5 * 0.02), 0.0),
    (0.015, -0.02, -(1e8 * 0.005 - 5e5 * 0.02), 0.0),   # withdrawing: damper subtracts
    (0.015, -1.5, 0.0, 0.0),                             # withdrawing fast: clipped, no pull
    # x = -15 mm: -X guides (1, 4): F = [k (-u - b) - c u_dot]+
    (-0.015, 0.02, 0.0, 1e8 * 0.005 - 5e5 * 0.02),
    (-0.015, -0.02, 0.0, 1e8 * 0.005 + 5e5 * 0.02),
    (0.005, 0.5, 0.0, 0.0),                              # inside the backlash: free
    (-0.0099, -0.5, 0.0, 0.0),
])
def test_guides_x_with_backlash(model, x, vx, f_plus, f_minus):
    el = forces(model, state(dqL=(x,), qdL=(vx,)))
    _check_guides(el, np.where(MINUS_X, f_minus, f_plus), 0.0)


@pytest.mark.parametrize("y, vy, f_plus, f_minus", [
    (0.012, -0.01, -(1e8 * 0.002 - 5e5 * 0.01), 0.0),   # +Y guides (3, 4)
    (-0.012, -0.01, 0.0, 1e8 * 0.002 + 5e5 * 0.01),     # -Y guides (1, 2)
    (-0.012, 0.5, 0.0, 0.0),                             # clipped
])
def test_guides_y_with_backlash(model, y, vy, f_plus, f_minus):
    el = forces(model, state(dqL=(0, y), qdL=(0, vy)))
    _check_guides(el, 0.0, np.where(MINUS_Y, f_minus, f_plus))


def test_guides_without_backlash():
    m = CraneModel(load_params(guide__backlash_x=0.0, guide__backlash_y=0.0))
    el = forces(m, state(dqL=(0.001, -0.002), qdL=(0.01, 0.0)))
    Fx = np.where(MINUS_X, 0.0, -(1e8 * 0.001 + 5e5 * 0.01))
    Fy = np.where(MINUS_Y, 1e8 * 0.002, 0.0)
    _check_guides(el, Fx, Fy)
    # centred, at rest: nothing (contact needs u strictly beyond the backlash)
    el = forces(m, state())
    _check_guides(el, 0.0, 0.0)


@pytest.mark.parametrize("order", [1, 2])
def test_guides_pitched_load(order):
    """Load pitched by theta = 2 mrad: at the guide levels p_z = +-8 m,
    u_x = theta p_z (+ order 2: -p_x theta^2 / 2), p_x = 2.4 sx: the upper
    level hits the +X guides, the lower the -X guides (a couple)."""
    m = CraneModel(load_params(kinematics__order=order))
    th = 0.002
    el = forces(m, state(dqL=(0, 0, 0, 0, th)))
    px = np.repeat([-2.4, 2.4, 2.4, -2.4], 2)
    pz = np.where(UPPER, 8.0, -8.0)
    ux = th * pz - (0.5 * px * th ** 2 if order == 2 else 0.0)
    sx = np.sign(px)
    pen = sx * ux - 0.010
    Fx = np.where(pen > 0, -sx * 1e8 * pen, 0.0)
    assert np.count_nonzero(Fx) == 4
    _check_guides(el, Fx, 0.0)
    assert el["guide"][:, 0].sum() == pytest.approx(0.0, abs=ATOL)   # a pure couple
