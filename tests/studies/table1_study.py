"""The six Table 1 cases: RK4 (h = 1e-3 s) against the adaptive reference.

For each case (60 s, ramp 10 s, flexible drive, order 2) with the default
backlash and with backlash 0: min / max of the main outputs, the first guide
impact, and the RK4-vs-adaptive difference compared as MODEL.md section 10
says (point by point with backlash 0 over the whole run; with backlash
point by point before the first impact and by extremes after it, next to the
spread of two tight adaptive integrators, rtol 1e-10 and 1e-11).

Usage: python tests/studies/table1_study.py [--duration 60] [--cases operational_45 ...]
"""
import argparse
import time

from deck_motion import DeckMotion

from bopcrane import load_params, simulate
from bopcrane.studies import COMPARE_NAMES, compare_runs, extremes, first_impact, statistics_check


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--cases", nargs="*", default=[f"{c}_{h}" for c in ("operational", "survival")
                                                  for h in (0, 45, 90)])
    args = ap.parse_args()
    base = load_params()
    for case in args.cases:
        cond, head = case.rsplit("_", 1)
        deck = DeckMotion.from_table(cond, int(head))
        for backlash in (None, 0.0):
            p = base if backlash is None else base.with_values(
                {"guide.backlash_x": backlash, "guide.backlash_y": backlash})
            t0 = time.perf_counter()
            rk = simulate(p, deck, args.duration)
            t1 = time.perf_counter()
            ad = simulate(p, deck, args.duration, method="adaptive", rtol=1e-10)
            t2 = time.perf_counter()
            label = f"{case}, backlash {'default' if backlash is None else '0'}"
            print(f"\n== {label}  (rk4 {t1 - t0:.1f} s wall, adaptive {t2 - t1:.1f} s wall)")
            ti = first_impact(ad)
            print(f"first guide impact: rk4 {first_impact(rk):.3f} s, adaptive {ti:.3f} s")
            ex = extremes(rk)
            print(f"{'output':<18}{'min':>14}{'max':>14}")
            for n in COMPARE_NAMES:
                print(f"{n:<18}{ex[n][0]:>14.6g}{ex[n][1]:>14.6g}")
            fmt = lambda err: ", ".join(f"{n} {'zero by symmetry' if e is None else f'{e:.2e}'}"  # noqa: E731
                                        for n, e in err.items())
            if backlash == 0.0:
                print("rk4 vs adaptive, point by point over the whole run (share of range): "
                      + fmt(compare_runs(ad, rk)))
            else:
                print(f"rk4 vs adaptive, point by point before the first impact (t < {ti:.2f} s), share of "
                      f"the window's range: " + fmt(compare_runs(ad, rk, until=ti, window_range=True)))
                print("                                                     share of the run's range: "
                      + fmt(compare_runs(ad, rk, until=ti)))
                r = statistics_check(p, deck, args.duration, "P1.Fz")
                print(f"after the first impact: statistics of P1.Fz, rk4 h = 1e-3 vs the tight integrators "
                      f"(adaptive 1e-10, 1e-11, rk4 2.5e-4, 1.25e-4); range {r['range']:.0f} N")
                for k, v in r["stats"].items():
                    ok = "within" if v["error"] <= v["spread"] else "OUTSIDE"
                    print(f"  {k:<5} rk4 {v['candidate']:12.0f} tight {[round(x) for x in v['tight']]} "
                          f"|error| {v['error']:7.0f} N = {v['error'] / r['range']:.1%} of range, "
                          f"spread {v['spread']:7.0f} N ({ok})")

if __name__ == "__main__":
    main()
