"""Build the FMUs and the SSP, and the main job (FMI side: imports pythonfmu/fmpy lazily)."""
from __future__ import annotations

from pathlib import Path


def build_all(out_dir: str | Path) -> dict[str, Path]:
    """Write ``bopcrane.fmu``, ``deck_motion.fmu`` and ``BOPCrane.ssp`` into ``out_dir``."""
    from bopcrane_fmu.build import build_all as build_fmus
    from bopcrane_ssp.pack import pack_ssp

    out = Path(out_dir)
    paths = dict(build_fmus(out))
    paths["ssp"] = pack_ssp(out, paths)
    return paths


def run_main_job(out_dir: str | Path, *, duration: float = 60.0, parameter_set: str = "operational_45",
                 step: float = 0.01) -> Path:
    """Build everything, run ``parameter_set`` coupled with the FMPy master, write CSV and plots."""
    from .cosim import run_ssp

    out = Path(out_dir)
    paths = build_all(out / "build")
    for p in paths.values():
        print(f"wrote {p}")
    res_dir = out / "cosim"
    print(f"running {paths['ssp']} ({parameter_set}, {duration:g} s, step {step:g} s) with the FMPy master")
    res = run_ssp(paths["ssp"], parameter_set=parameter_set, stop_time=duration, step=step, out_dir=res_dir,
                  progress=True)
    from .studies import format_summary, summary

    crane = {n[len("crane."):]: res[n] for n in res.dtype.names if n.startswith("crane.")}
    print(format_summary(summary(crane)))
    print(f"wrote {res_dir / 'results.csv'} and {res_dir / 'results.png'}")
    return res_dir
