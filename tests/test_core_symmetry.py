"""Mirror symmetries of the crane under symmetric deck motion (MODEL.md 9).

The geometry is symmetric under y -> -y (legs at +-4.5, guides at +-2.75,
ropes at y = 0, drives at legs 1 and 4 on both rails). Heave and pitch are
symmetric under that mirror, so y, psi and phi of both bodies must stay 0;
with default backlash the load hits the X guides under pitch, and those
impacts must not break the symmetry either. Under roll only, no term of the
equations forces x, theta or psi (the deck's angular velocity is along X, the
guides hit in Y at x = +-2.4 symmetrically), although the drives make the
geometry asymmetric in x.

Tolerance 1e-12 m / rad: the static start is symmetric to rounding
(~1e-16), and with nothing forcing the antisymmetric coordinates they can
only carry rounding; a missing term, a wrong sign or a slip of index would
show at the size of the motion (mm, mrad).
"""
from __future__ import annotations

import numpy as np
import pytest

from bopcrane import load_params, simulate
from deck_motion import DeckMotion

TOL = 1e-12


KERNELS = pytest.mark.parametrize("kernel", ["numpy", "auto"])   # reference and compiled paths


def run(a3, a5, a6, kernel, T=2.0):
    deck = DeckMotion(a3, a5, a6, period=10.0, z0=36.0, ramp_time=0.0)
    return simulate(load_params(), deck, T, output_interval=0.01, kernel=kernel)


@KERNELS
def test_heave_only_keeps_y_psi_phi_zero(kernel):
    res = run(0.4458, 0.0, 0.0, kernel)          # survival heave, no ramp: 0.18 m/s^2 peak
    assert np.ptp(res["load.z"]) > 1e-4  # there is motion
    assert np.ptp(res["P1.Fz"]) > 1e4
    for b in ("frame", "load"):
        for n in ("y", "psi", "phi"):
            assert np.abs(res[f"{b}.{n}"]).max() < TOL, (b, n)
        # x and theta are not forced either (no X load at all under heave)
        for n in ("x", "theta"):
            assert np.abs(res[f"{b}.{n}"]).max() < TOL, (b, n)
    for k in range(1, 5):
        assert np.abs(res[f"P{k}.Fy"]).max() < 1e-2     # N: k_y x rounding
    assert np.abs(res["guide.Fy_sum"]).max() == 0.0
    # symmetric pairs carry equal forces
    np.testing.assert_allclose(res["P1.Fz"], res["P4.Fz"], rtol=0, atol=1e-4)
    np.testing.assert_allclose(res["P2.Fz"], res["P3.Fz"], rtol=0, atol=1e-4)


@KERNELS
def test_pitch_only_keeps_y_psi_phi_zero_through_impacts(kernel):
    res = run(0.0, 0.0061 * 4, 0.0, kernel)      # strong pitch: the load reaches the X guides
    assert np.abs(res["guide.Fx_sum"]).max() > 1e4          # impacts happened
    for b in ("frame", "load"):
        for n in ("y", "psi", "phi"):
            assert np.abs(res[f"{b}.{n}"]).max() < TOL, (b, n)
    assert np.abs(res["guide.Fy_sum"]).max() == 0.0
    np.testing.assert_allclose(res["P1.Fz"], res["P4.Fz"], rtol=0, atol=1e-3)


@KERNELS
def test_roll_only_keeps_x_theta_psi_zero(kernel):
    res = run(0.0, 0.0, 0.0138 * 2, kernel)      # strong roll: the load reaches the Y guides
    assert np.abs(res["guide.Fy_sum"]).max() > 1e4
    for b in ("frame", "load"):
        for n in ("x", "theta", "psi"):
            assert np.abs(res[f"{b}.{n}"]).max() < TOL, (b, n)
    assert np.abs(res["guide.Fx_sum"]).max() == 0.0
    assert np.abs(res["drive.F1"]).max() < 1e-2 and np.abs(res["drive.F4"]).max() < 1e-2
