"""RK4 at the default step against the adaptive reference (scipy DOP853,
rtol 1e-10) on the six Table 1 cases, compared as MODEL.md section 10 says:

- guide backlash 0 (guides always in contact, no impacts): point by point
  over the whole run;
- default backlash: point by point before the first guide impact, and by
  statistics (extremes, mean, standard deviation) after it, with the spread of
  four tight integrators as the tolerance.

The 60 s versions of all six cases are in ``tests/studies/table1_study.py``.
"""
import numpy as np
import pytest
from deck_motion import DeckMotion

from bopcrane import load_params, simulate
from bopcrane.studies import ZERO_BY_SYMMETRY, compare_runs, first_impact, statistics_check

CASES = [f"{c}_{h}" for c in ("operational", "survival") for h in (0, 45, 90)]

# Point-by-point bound, share of the output's range: twice the 5e-5 that
# MODEL.md section 10 reports for RK4 h = 1e-3 against a tight integrator in an
# independent implementation (60 s, backlash 0). RK4's global error at
# h = 1e-3 is ~(omega h)^4 on the smooth parts; the guides at backlash 0 switch
# side at u = 0 with a jump of the damping force, where RK4 is locally first
# order, which is why the guide sums are the largest errors.
POINT_TOL = 1e-4
# Outputs that are zero by symmetry (guide.Fy_sum at heading 0, guide.Fx_sum at
# heading 90) carry only rounding noise, which the adaptive integrator's error
# control lets grow to ~1e-12 m of sway: 1e8 N/m guides turn it into ~0.1 N.
# compare_runs reports them as None; they are checked to stay below
# ZERO_BY_SYMMETRY (1 N) in the RK4 run instead.


def _deck(case):
    cond, head = case.rsplit("_", 1)
    return DeckMotion.from_table(cond, int(head))


def _rel_errors(ref, run, until=np.inf):
    err = compare_runs(ref, run, until=until, window_range=True)
    m = ref["time"] < until
    for n, e in err.items():
        if e is None:
            assert np.abs(run[n][m]).max() < ZERO_BY_SYMMETRY, n
    return {n: e for n, e in err.items() if e is not None}


@pytest.mark.parametrize("case", CASES)
def test_backlash0_point_by_point(case, capsys):
    p = load_params(guide__backlash_x=0.0, guide__backlash_y=0.0)
    deck = _deck(case)
    rk = simulate(p, deck, 20.0)  # the 10 s ramp and a full period at amplitude
    ad = simulate(p, deck, 20.0, method="adaptive", rtol=1e-10)
    err = _rel_errors(ad, rk)
    with capsys.disabled():
        print(f"\n{case} backlash 0, 20 s, rk4 vs adaptive (share of range): "
              + ", ".join(f"{n} {e:.1e}" for n, e in err.items()))
    for n, e in err.items():
        assert e < POINT_TOL, (n, e)


@pytest.mark.parametrize("case", CASES)
def test_default_backlash_before_first_impact(case, capsys):
    p = load_params()
    deck = _deck(case)
    rk = simulate(p, deck, 10.0)
    ad = simulate(p, deck, 10.0, method="adaptive", rtol=1e-10)
    ti = first_impact(ad)
    # MODEL.md: the first impacts come at about 3-4 s, during the ramp
    assert 2.0 < ti < 6.0
    assert first_impact(rk) == ti  # same grid: the same first recorded contact
    # the range of the window before the impact (small: the ramp), not of the run
    err = _rel_errors(ad, rk, until=ti)
    with capsys.disabled():
        print(f"\n{case} default backlash, before the first impact at {ti:.2f} s (share of the window's range): "
              + ", ".join(f"{n} {e:.1e}" for n, e in err.items()))
    for n, e in err.items():
        assert e < POINT_TOL, (n, e)


def test_default_backlash_statistics_after_first_impact(capsys):
    """operational_45, 60 s: after the first impact RK4 h = 1e-3 and the tight
    integrators (adaptive rtol 1e-10 and 1e-11, RK4 h = 2.5e-4 and 1.25e-4)
    follow different trajectories; each statistic of P1.Fz of the RK4 run must
    lie within the spread of the tight ones about their middle."""
    r = statistics_check(load_params(), _deck("operational_45"), 60.0, "P1.Fz")
    with capsys.disabled():
        print(f"\noperational_45, P1.Fz after the first impact at {r['first_impact']:.2f} s "
              f"(range {r['range']:.0f} N):")
        for k, v in r["stats"].items():
            print(f"  {k:<5} rk4 {v['candidate']:12.0f}  tight {[round(x) for x in v['tight']]}  "
                  f"|error| {v['error']:8.0f} N ({v['error'] / r['range']:.1%} of range)  "
                  f"spread {v['spread']:8.0f} N")
    for k in ("min", "max", "mean", "std"):  # MODEL.md section 10: extremes, standard deviation
        v = r["stats"][k]
        assert v["error"] <= v["spread"], (k, v)
    # the statistics are not vacuous: the runs did part after the first impact
    assert r["stats"]["max"]["spread"] > 1.0
