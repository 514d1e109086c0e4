"""Cost of the compiled kernel against the numpy reference.

Prints the cost of one right-hand side (numpy, C through Python, C inside the
RK4 loop) and the real-time factor of ``simulate`` (RK4, h = 1e-3 s, outputs
every 0.01 s) on operational_45. The numpy run is shorter (``--numpy-seconds``,
default 5 s; its cost per simulated second is constant).

Usage::

    python tests/benchmarks/bench_kernel.py [--seconds 60] [--numpy-seconds 5]
"""
from __future__ import annotations

import argparse
import time

import numpy as np

import bopcrane
from bopcrane import kernel
from bopcrane.model import CraneModel
from deck_motion import DeckMotion


def _per_call(fn, n: int) -> float:
    fn()
    t = time.perf_counter()
    for _ in range(n):
        fn()
    return (time.perf_counter() - t) / n


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=60.0, help="simulated time of the C run, s")
    ap.add_argument("--numpy-seconds", type=float, default=5.0, help="simulated time of the numpy run, s")
    args = ap.parse_args(argv)

    params = bopcrane.load_params()
    model = CraneModel(params)
    deck = DeckMotion.from_table("operational", 45)
    u = np.zeros(24)
    u[:18] = deck.signals(12.3)
    x = np.zeros(24)
    x[:12] = model.geom.qnom
    x[12:] = 1e-3

    print(f"compiled kernel available: {kernel.available()}" + ("" if kernel.available() else f" ({kernel.IMPORT_ERROR})"))
    t_np = _per_call(lambda: model.rhs(0.0, x, u), 2000)
    print(f"rhs numpy                 : {t_np * 1e6:8.2f} us")
    if kernel.available():
        km = kernel.KernelModel(model)
        t_c = _per_call(lambda: km.rhs(x, u), 50000)
        print(f"rhs C (one Python call)   : {t_c * 1e6:8.2f} us   ({t_np / t_c:.0f}x)")
        N = 20000
        U = np.tile(u, (2 * N + 1, 1))
        t = time.perf_counter()
        km.run(x, U, N, 1e-3, N + 1)
        t_loop = (time.perf_counter() - t) / (4 * N)
        print(f"rhs C (inside the RK4 loop): {t_loop * 1e6:8.3f} us   ({t_np / t_loop:.0f}x)")

    def rtf(seconds, which):
        t = time.perf_counter()
        bopcrane.simulate(params, deck, seconds, kernel=which)
        wall = time.perf_counter() - t
        return seconds / wall, wall

    r_np, w_np = rtf(args.numpy_seconds, "numpy")
    print(f"RK4 RTF numpy ({args.numpy_seconds:g} s of operational_45): {r_np:8.2f}   ({w_np:.1f} s wall, "
          f"{w_np / (args.numpy_seconds / 1e-3) * 1e6:.0f} us/step)")
    if kernel.available():
        r_c, w_c = rtf(args.seconds, "c")
        print(f"RK4 RTF C     ({args.seconds:g} s of operational_45): {r_c:8.1f}   ({w_c:.2f} s wall, "
              f"{w_c / (args.seconds / 1e-3) * 1e6:.2f} us/step, outputs included)   ({r_c / r_np:.0f}x)")


if __name__ == "__main__":
    main()
