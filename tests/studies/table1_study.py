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
from bopcrane.studies import COMPARE_NAMES, compare_runs, extremes, first_impact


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
            if backlash == 0.0:
                err = compare_runs(ad, rk)
                print("rk4 vs adaptive, point by point over the whole run (share of range): "
                      + ", ".join(f"{n} {e:.2e}" for n, e in err.items()))
            else:
                err = compare_runs(ad, rk, until=ti)
                print(f"rk4 vs adaptive, point by point before the first impact (t < {ti:.2f} s): "
                      + ", ".join(f"{n} {e:.2e}" for n, e in err.items()))
                ad2 = simulate(p, deck, args.duration, method="adaptive", rtol=1e-11)
                e_rk, e_ad, e_ad2 = extremes(rk, after=ti), extremes(ad, after=ti), extremes(ad2, after=ti)
                print(f"after the first impact: extremes of P1.Fz (min / max / std, N)")
                for lab, e in (("rk4", e_rk), ("adaptive 1e-10", e_ad), ("adaptive 1e-11", e_ad2)):
                    print(f"  {lab:<16}{e['P1.Fz'][0]:>14.1f}{e['P1.Fz'][1]:>14.1f}{e['P1.Fz'][2]:>12.1f}")
                d_rk = max(abs(e_rk["P1.Fz"][i] - e_ad["P1.Fz"][i]) for i in range(2))
                d_tight = max(abs(e_ad2["P1.Fz"][i] - e_ad["P1.Fz"][i]) for i in range(2))
                print(f"  |extreme difference| rk4-adaptive {d_rk:.1f} N, two tight integrators {d_tight:.1f} N")


if __name__ == "__main__":
    main()
