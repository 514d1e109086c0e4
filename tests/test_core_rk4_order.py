"""RK4 converges with order 4 as h -> 0 (MODEL.md 9).

Case without contact switching: guide backlash 1 m (the load's sway stays
far inside), legs always pressed (1.5 mm static compression, heave
accelerations of 0.1 g at most), ropes taut, antilift open; so the right-hand
side is smooth along the trajectory and the classical error constant
applies. Survival, heading 45 (heave, pitch and roll all moving), no ramp,
1 s from t0 = 2 s starting at the static equilibrium at t0.

Errors at h = 4, 2, 1 ms against h = 0.25 ms (whose own error is 1/256 of
the 1 ms one). Accepted slope log2(e(h) / e(h/2)) in [3.5, 4.5]: the
asymptotic regime needs omega h small for every excited mode; the stiffest
(frame on its legs, up to 370 rad/s) has omega h = 1.5 at 4 ms, where RK4's
error constant is still within ~10 % of its limit (measured 4.06-4.11).
"""
from __future__ import annotations

import numpy as np
import pytest

from bopcrane import load_params, simulate
from deck_motion import DeckMotion

Q_NAMES = [f"{b}.{n}" for b in ("frame", "load") for n in ("x", "y", "z", "psi", "theta", "phi")]


@pytest.mark.parametrize("kernel", ["numpy", "auto"])
def test_rk4_order_four(kernel):
    p = load_params(guide__backlash_x=1.0, guide__backlash_y=1.0)
    deck = DeckMotion.from_table("survival", 45, ramp_time=0.0)
    final = {}
    for h in (4e-3, 2e-3, 1e-3, 2.5e-4):
        res = simulate(p, deck, 1.0, t0=2.0, step=h, output_interval=1.0, kernel=kernel)
        assert np.all(res["guide.Fx_sum"] == 0.0) and np.all(res["guide.Fy_sum"] == 0.0)
        final[h] = res[-1]
    q = {h: np.array([final[h][n] for n in Q_NAMES]) for h in final}
    F = {h: np.array([final[h][n] for n in ("P1.Fz", "P3.Fz", "rope1.F", "rope2.F")]) for h in final}
    ref_q, ref_F = q[2.5e-4], F[2.5e-4]
    eq = [np.abs(q[h] - ref_q).max() for h in (4e-3, 2e-3, 1e-3)]
    eF = [np.abs(F[h] - ref_F).max() for h in (4e-3, 2e-3, 1e-3)]
    # the errors are far above rounding (coordinates ~20 m: 4e-15 m;
    # forces 1e6 N: 1e-9 N), so the slopes are measurable
    assert eq[-1] > 1e-12 and eF[-1] > 1e-5
    slopes_q = np.log2(np.array(eq[:-1]) / np.array(eq[1:]))
    slopes_F = np.log2(np.array(eF[:-1]) / np.array(eF[1:]))
    assert np.all((slopes_q > 3.5) & (slopes_q < 4.5)), (eq, slopes_q)
    assert np.all((slopes_F > 3.5) & (slopes_F < 4.5)), (eF, slopes_F)
    # and the default step is accurate in absolute terms: 1e-9 m, 1 N
    assert eq[-1] < 1e-9 and eF[-1] < 1.0
