"""Statics of the crane against the closed forms of MODEL.md section 9.

Level deck: every leg, rope and guide force and both CoM heights have a
closed form. Rolled / pitched deck: the answer is checked against force and
moment balance computed here from the element forces, and (guides out of
contact) against the tilted-gravity pendulum solution derived from the
kinematics of MODEL.md section 1.

Tolerances. Newton stops at a scaled residual of 1e-11 of the body weight
(bopcrane.statics.RESIDUAL_TOL), i.e. ~5e-5 N on the load and ~7e-6 N on the
frame; the stiffest spring is 1e9 N/m, so positions are settled to ~1e-14 m
and forces to ~1e-4 N. Tolerances below are set well above these figures but
far below any physically meaningful error (1 N on 6e6 N, 1e-9 m).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from bopcrane import OUTPUT_INFO, CraneModel, load_params, static_equilibrium
from bopcrane.statics import solve_equilibrium

G = 9.81
M_F, M_L = 73_955.0, 550_000.0
W = (M_F + M_L) * G          # 6 120 998.55 N
SX = np.array([-1.0, 1.0, 1.0, -1.0])
SY = np.array([-1.0, -1.0, 1.0, 1.0])


def deck_u(phi=0.0, theta=0.0, delta1=0.0, delta4=0.0):
    u = np.zeros(24)
    u[2] = 36.0
    u[4], u[5] = theta, phi
    u[18], u[21] = delta1, delta4
    return u


def rot_x(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def rot_y(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def s2(qb, p, order):
    """MODEL.md section 1: s(p) = c + p + w x p (+ 1/2 w x (w x p) at order 2), w = (phi, theta, psi)."""
    c = np.asarray(qb[:3])
    w = np.array([qb[5], qb[4], qb[3]])
    out = c + p + np.cross(w, p)
    if order == 2:
        out = out + 0.5 * np.cross(w, np.cross(w, p))
    return out


# -- level deck ------------------------------------------------------------------

@pytest.fixture(scope="module")
def level():
    return static_equilibrium(load_params())


def test_level_deck_closed_forms(level):
    eq = level
    # 1e-6 N on 1.5e6 N: ~1e-12 relative, above the Newton residual (1e-4 N
    # absolute is reached; the figures are exact sums of k u with u settled).
    assert sum(eq[f"P{k}.Fz"] for k in range(1, 5)) == pytest.approx(6_120_998.55, abs=1e-3)
    assert W == pytest.approx(6_120_998.55, abs=1e-6)
    for k in range(1, 5):
        # every leg takes W/4 by the double symmetry of the legs about the CoMs
        assert eq[f"P{k}.Fz"] == pytest.approx(1_530_249.6375, abs=1e-3)
        assert eq[f"P{k}.Fx"] == pytest.approx(0.0, abs=1e-3)
        assert eq[f"P{k}.Fy"] == pytest.approx(0.0, abs=1e-3)
    for i in (1, 2):
        # two ropes share m_L g; elongation T / rope.k
        assert eq[f"rope{i}.F"] == pytest.approx(M_L * G / 2, abs=1e-3)
        assert eq[f"rope{i}.F"] == pytest.approx(2_697_750.0, abs=1e-3)
        assert eq[f"rope{i}.elongation"] == pytest.approx(0.0269775, abs=1e-11)
    guide = [v for n, v in eq.items() if n.startswith("guide")]
    assert len(guide) == 18 and max(abs(v) for v in guide) == 0.0  # out of contact: exactly 0
    assert eq["drive.F1"] == pytest.approx(0.0, abs=1e-3) and eq["drive.F4"] == pytest.approx(0.0, abs=1e-3)
    assert eq["deck_load.Fz"] == pytest.approx(-6_120_998.55, abs=1e-3)
    for n in ("Fx", "Fy", "Mx", "My", "Mz"):
        # moments: W/4 at +-4.0 / +-4.5 m cancel; 1e-2 N m is rounding of 1.5e6 N x 4.5 m
        assert eq[f"deck_load.{n}"] == pytest.approx(0.0, abs=1e-2)
    # heights: legs compress W / (4 leg.k_z); rope tops 7.8 m above the frame
    # CoM, rope ends 10.15 m above the load CoM (MODEL.md section 9)
    zf = 18.2 - W / (4 * 1.0e9)
    assert zf == pytest.approx(18.2 - 1.5302496e-3, abs=1e-10)
    assert eq["frame.z"] == pytest.approx(zf, abs=1e-11)
    assert eq["load.z"] == pytest.approx(zf + 7.8 - (4.673 + 0.0269775) - 10.15, abs=1e-11)
    for b in ("frame", "load"):
        for n in ("x", "y", "psi", "theta", "phi"):
            assert eq[f"{b}.{n}"] == pytest.approx(0.0, abs=1e-12)


def test_rigid_drive_level_deck_same(level):
    """With delta = 0 the drives carry nothing, so rigid and flexible agree."""
    rig = static_equilibrium(load_params(drive__mode=1))
    for n, v in level.items():
        # forces / moments to 1e-3 N (Newton residual), lengths and angles to 1e-11
        force = OUTPUT_INFO[n][0] in ("N", "N.m")
        assert rig[n] == pytest.approx(v, abs=1e-3 if force else 1e-11), n
    assert rig["drive.F1"] == pytest.approx(0.0, abs=1e-3)


# -- tilted deck -------------------------------------------------------------------

def _solve(order, backlash, u):
    p = load_params(kinematics__order=order, guide__backlash_x=backlash, guide__backlash_y=backlash)
    m = CraneModel(p)
    q, _ = solve_equilibrium(m, u)
    x = np.concatenate([q, np.zeros(12)])
    return p, m, q, m.element_forces(x, u)


def _gd(u):
    """Gravity in {D} axes for a deck at rest: R_D^T g0, R_D = Ry(theta) Rx(phi)."""
    R = rot_y(u[4]) @ rot_x(u[5])
    return R.T @ np.array([0.0, 0.0, -G])


def _balance_checks(m, q, el, u, order):
    """Force balance of the load and of the whole crane, from element forces."""
    gd = _gd(u)
    # the load: ropes + guides + weight = 0, each component. 1e-3 N against
    # weight 5.4e6 N: the Newton residual is ~5e-5 N.
    assert np.abs(el["FL"].sum(axis=0) + M_L * gd).max() < 1e-3
    # the whole crane: legs + total weight = 0 (rope and guide pairs cancel)
    assert np.abs(el["leg"].sum(axis=0) + (M_F + M_L) * gd).max() < 2e-3
    # the model's own residual is small too (scaled like the solver)
    f = m.f_static(q, u)
    assert np.abs(f[:3]).max() < 1e-3 and np.abs(f[6:9]).max() < 1e-3
    assert np.abs(f[3:6]).max() < 1e-2 and np.abs(f[9:]).max() < 1e-2  # N m, lever arms ~ 10 m


@pytest.mark.parametrize("axis", ["roll", "pitch"])
def test_order1_tilted_deck_leans_on_guides(axis):
    """Order 1: roll about the rope line is neutral, so on a tilted deck the
    load sways into the guides and the guides carry what the ropes cannot.

    Checked: Newton converged to an equilibrium (residual, force balance of
    the load and of the whole crane computed here from the element forces),
    only the down-hill guides are in contact, at both levels, and guides plus
    ropes balance gravity's lateral component. For roll the load's sway y and
    roll phi are also solved by hand: the order-1 lateral statics of the load
    given the frame pose the model found (two unknowns; force balance and the
    order-1 moment balance about the load CoM; two guides per level in
    contact, equal by the X symmetry; rope lateral stiffness T / l).
    """
    tilt = 0.01
    u = deck_u(phi=tilt) if axis == "roll" else deck_u(theta=tilt)
    p, m, q, el = _solve(1, 0.010, u)
    _balance_checks(m, q, el, u, 1)
    gd = _gd(u)
    j = 1 if axis == "roll" else 0            # lateral axis: Y for roll, X for pitch
    gl = M_L * gd[j]                           # gravity's lateral pull on the load
    side = -1.0 if gl < 0 else 1.0             # the side of the guides it is pushed to
    gk = el["guide"][:, j].reshape(4, 2)       # (guide k, level upper/lower)
    hit = (SY if axis == "roll" else SX) == side
    assert np.all(gk[~hit] == 0.0)             # up-hill guides: exactly out of contact
    assert np.all(-side * gk[hit] > 1e3)       # down-hill guides push back, > 1 kN each
    rope_lat = el["FL"][:2, j].sum()
    assert gk.sum() + rope_lat == pytest.approx(-gl, abs=1e-3)   # Newton residual ~5e-5 N
    assert abs(gk.sum()) > 0.2 * abs(gl)       # a real share, not a numerical crumb
    if axis != "roll":
        return
    qF, qL = q[:6], q[6:]
    a = p.load.size_z / 2                      # 10.15: rope ends above the load CoM
    lev, bl, kg = p.guide.level_offset, p.guide.backlash_y, p.guide.k
    # order 1: a point at height h (CoM-relative) has y = y_c - phi h
    hA = p.rope.top_z - p.frame.z_cm
    hu = p.load.z_cm + lev - p.frame.z_cm
    hl = p.load.z_cm - lev - p.frame.z_cm
    A_y, Fu_y, Fl_y = (qF[1] - qF[5] * h for h in (hA, hu, hl))
    sA = np.array([s2(qF, pf, 1) for pf in m.geom.pF[4:6]])
    sB = np.array([s2(qL, pl, 1) for pl in m.geom.pL[:2]])
    tau = -M_L * gd[2] / (2 * (sA - sB)[:, 2].mean())   # T / l from 2 T d_z / l = -m_L gd_z

    def residual(z):
        y, ph = z
        R = 2 * tau * (A_y - (y - a * ph))                        # two ropes, lateral
        Gu = 2 * kg * (side * (y - lev * ph - Fu_y) - bl) * -side  # two guides, upper
        Gl = 2 * kg * (side * (y + lev * ph - Fl_y) - bl) * -side  # two guides, lower
        # force; moment about X at the CoM, order 1: -h F_y at height h
        return np.array([R + Gu + Gl + gl, -a * R - lev * Gu + lev * Gl])

    r0 = residual(np.zeros(2))
    Mlin = np.column_stack([residual(np.eye(2)[i]) - r0 for i in range(2)])
    y, ph = np.linalg.solve(Mlin, -r0)
    # 1e-9 m / rad: the reduced problem is the model's exact order-1 load
    # statics given the frame (linear), so only rounding separates them.
    assert qL[1] == pytest.approx(y, abs=1e-9)
    assert qL[5] == pytest.approx(ph, abs=1e-9)
    # and the guide forces then follow from the guide law
    assert gk[hit, 0] == pytest.approx(kg * (side * (y - lev * ph - Fu_y) - bl) * -side, rel=1e-6)


def test_order1_rolled_deck_without_guides_has_no_equilibrium():
    """Order 1, guides far away (1 m): no restoring roll moment exists, the
    rope's lateral force has a moment about the CoM that nothing balances,
    so Newton must fail rather than return a fake equilibrium."""
    from bopcrane.errors import StaticsError

    p = load_params(kinematics__order=1, guide__backlash_x=1.0, guide__backlash_y=1.0)
    with pytest.raises(StaticsError):
        solve_equilibrium(CraneModel(p), deck_u(phi=0.01))


def test_order2_rolled_deck_pendulum_closed_form():
    """Order 2, guides out of contact (1 m backlash): the load hangs along the
    tilted gravity. Derivation (MODEL.md sections 1, 3): with guide forces 0,
    force balance 2 T e = -m_L gd gives T = m_L g / 2 and e = (0, sin phi, cos phi)
    exactly; the rotational virtual work at B, p = (+-1.2, 0, a), with
    d s2 / d alpha = (0, -a, -a alpha) gives -a T (sin phi + alpha cos phi) = 0,
    i.e. load roll alpha = -tan(phi) (the exact rigid rotation would give
    -phi: 3e-7 rad apart, the order-2 truncation). Then
    B = A - l e, l = l0 + T / rope.k, and c_L = B - s2-offset(B) with offset
    (0, -alpha a, a (1 - alpha^2 / 2)); A from the frame pose found.
    """
    phi = 0.01
    u = deck_u(phi=phi)
    p, m, q, el = _solve(2, 1.0, u)
    assert np.all(el["guide"] == 0.0)
    _balance_checks(m, q, el, u, 2)
    qF, qL = q[:6], q[6:]
    a = 10.15
    T = M_L * G / 2
    assert el["rope_T"] == pytest.approx([T, T], abs=1e-3)   # Newton residual ~5e-5 N
    alpha = -math.tan(phi)
    assert qL[5] == pytest.approx(alpha, abs=1e-12)            # 1e-12 rad: Newton settles to rounding
    assert abs(alpha + phi) < 4e-7                             # the order-2 truncation, phi^3 / 3
    e = np.array([0.0, math.sin(phi), math.cos(phi)])
    assert np.abs(el["rope_dir"] - e).max() < 1e-12
    l = p.rope.l0 + T / p.rope.k
    A = np.array([s2(qF, pf, 2) for pf in m.geom.pF[4:6]]).mean(axis=0)
    cL = A - l * e - np.array([0.0, -alpha * a, a * (1 - alpha ** 2 / 2)])
    # 1e-11 m: the closed form is exact for the model; the rest is rounding
    assert qL[:3] == pytest.approx(cL, abs=1e-11)
    # the familiar pendulum offset: ~ -(l tan(phi) + a tan(phi)) relative to A
    assert qL[1] - A[1] == pytest.approx(-(l + a) * math.tan(phi), rel=1e-4)  # rel 1e-4 = phi^2 terms
    assert qL[[3, 4]] == pytest.approx([0.0, 0.0], abs=1e-12) and qL[0] == pytest.approx(0.0, abs=1e-12)
    # whole-crane moment balance about the {D} origin with the physical lever
    # arms: legs at their displaced points, weights at the CoMs. The model's
    # rotational balance is the order-2 virtual work, which differs from the
    # physical moment by -1/2 w x (sum p x F) per body, which vanishes to
    # first order here (w parallel to sum p x F) and leaves O(w^2) x 1e7 N m
    # ~ 1e3 N m: that bound on a 1.4e6 N m tilting moment (measured 27 N m).
    sP = el["sF"][:4]
    mom = np.cross(sP, el["leg"]).sum(axis=0) + np.cross(qF[:3], M_F * _gd(u)) + np.cross(qL[:3], M_L * _gd(u))
    assert np.abs(mom).max() < 1e3


@pytest.mark.parametrize("order", [1, 2])
def test_pitched_deck_linear_pendulum(order):
    """Pitched deck, guides out of contact: the sway-pitch stiffness of MODEL.md
    section 9 (x couples with +kp a here since B_x = x + a theta) loaded by
    gravity's X component m_L g (theta_D + theta_F) in the frame's axes,
    solved for the load relative to the frame. Order 1 drops m_L g a.
    Tolerance: the relation is the linearisation, neglected terms are of
    relative order theta = 1e-2 times the (small) coupling to the +-8 %
    differential rope tension; measured 1.5e-3 (order 1) and 5e-5 (order 2),
    bounded by 5e-3 and 5e-4."""
    th = 0.01
    u = deck_u(theta=th)
    p, m, q, el = _solve(order, 1.0, u)
    assert np.all(el["guide"] == 0.0)
    _balance_checks(m, q, el, u, order)
    qF, qL = q[:6], q[6:]
    a, d = 10.15, p.rope.half_spacing
    l = p.rope.l0 + M_L * G / (2 * p.rope.k)
    kp = M_L * G / l
    K = np.array([[kp, kp * a], [kp * a, kp * a * a + (M_L * G * a if order == 2 else 0.0) + 2 * p.rope.k * d * d]])
    rhs = np.array([M_L * G * (th + qF[4]), 0.0])
    dx, dth = np.linalg.solve(K, rhs)
    hz = qL[2] - qF[2]
    rel_x = qL[0] - (qF[0] + qF[4] * hz)
    rel_th = qL[4] - qF[4]
    tol = 5e-3 if order == 1 else 5e-4
    assert rel_x == pytest.approx(dx, rel=tol)
    assert rel_th == pytest.approx(dth, rel=tol)
    # the drives hold the whole crane along X: P1.Fx + P4.Fx = -(m_F + m_L) g sin(theta)
    assert el["leg"][[0, 3], 0].sum() == pytest.approx(-W * math.sin(th), abs=2e-3)
    assert el["leg"][[1, 2], 0].tolist() == [0.0, 0.0]


def test_quasi_statics_through_grazing_guide_contact():
    """Regression: on operational_45 the quasi-static load touches a guide at
    about 5.7 s with 5e-7 m of penetration; a Jacobian by differences across
    that contact onset made Newton stall. The tangent is now that of the
    frozen contact states (semi-smooth Newton): every point converges, and the
    solution at 5.7 s is an equilibrium with the guide lightly in contact."""
    from deck_motion import DeckMotion

    from bopcrane import quasi_static
    from bopcrane.statics import RESIDUAL_TOL, _Residual

    p = load_params()
    deck = DeckMotion.from_table("operational", 45)
    qs = quasi_static(p, deck, np.arange(0.0, 8.0 + 1e-9, 0.1))
    i = int(np.argmin(np.abs(qs["time"] - 5.7)))
    guides = [n for n in qs.dtype.names if n.startswith("guide") and ".lower." in n]
    touching = [n for n in guides if qs[n][i] != 0.0]
    assert touching, "the case no longer grazes a guide at 5.7 s: choose another time"
    # a light contact: tens of newtons against a 5.4e6 N load
    assert max(abs(qs[n][i]) for n in touching) < 1e3
    m = CraneModel(p)
    u = np.zeros(24)
    u[:18] = deck.signals(5.7)
    q = np.array([qs[f"{b}.{c}"][i] for b in ("frame", "load") for c in ("x", "y", "z", "psi", "theta", "phi")])
    res = _Residual(m, u)
    assert res.norm(res(q)) < RESIDUAL_TOL
