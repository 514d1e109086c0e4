"""Plots of results and the paper's Figs. 9-12 (MODEL.md section 5)."""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.stem + ".tmp" + path.suffix)
    fig.savefig(tmp, dpi=110)
    os.replace(tmp, path)
    return path


def _col(res, name: str, prefix: str = "") -> np.ndarray:
    return res[prefix + name]


def plot_results(res: np.ndarray, path: str | Path, *, title: str = "", prefix: str = "") -> Path:
    """Main outputs of a run in one PNG: leg forces, ropes, guides, drives.

    ``prefix`` is prepended to the output names (``"crane."`` for SSP results).
    """
    plt = _plt()
    t = res["time"]
    fig, ax = plt.subplots(4, 1, figsize=(10, 11), sharex=True)
    for k in range(1, 5):
        ax[0].plot(t, _col(res, f"P{k}.Fz", prefix) / 1e6, lw=0.8, label=f"P{k}.Fz")
    ax[0].set_ylabel("leg force Fz [MN]")
    for i in (1, 2):
        ax[1].plot(t, _col(res, f"rope{i}.F", prefix) / 1e6, lw=0.8, label=f"rope{i}.F")
    ax[1].set_ylabel("rope tension [MN]")
    ax[2].plot(t, _col(res, "guide.Fx_sum", prefix) / 1e3, lw=0.8, label="guide.Fx_sum")
    ax[2].plot(t, _col(res, "guide.Fy_sum", prefix) / 1e3, lw=0.8, label="guide.Fy_sum")
    ax[2].set_ylabel("guide forces [kN]")
    ax[3].plot(t, _col(res, "drive.F1", prefix) / 1e3, lw=0.8, label="drive.F1")
    ax[3].plot(t, _col(res, "drive.F4", prefix) / 1e3, lw=0.8, label="drive.F4")
    ax[3].set_ylabel("drive force [kN]")
    ax[3].set_xlabel("time [s]")
    for a in ax:
        a.grid(True, alpha=0.3)
        a.legend(loc="upper right", fontsize=8, ncol=4)
    if title:
        ax[0].set_title(title)
    fig.tight_layout()
    out = _save(fig, Path(path))
    plt.close(fig)
    return out


def plot_panels(panels: list[tuple[str, list[tuple[str, np.ndarray, np.ndarray]], float]], path: str | Path,
                *, title: str) -> Path:
    """Stacked panels ``(ylabel, curves, scale)`` sharing the time axis."""
    plt = _plt()
    fig, axes = plt.subplots(len(panels), 1, figsize=(10, 3.2 * len(panels) + 0.6), sharex=True, squeeze=False)
    for ax, (ylabel, curves, scale) in zip(axes[:, 0], panels):
        for label, t, y in curves:
            ax.plot(t, y / scale, lw=0.8, label=label)
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
    axes[0, 0].set_title(title)
    axes[-1, 0].set_xlabel("time [s]")
    fig.tight_layout()
    out = _save(fig, Path(path))
    plt.close(fig)
    return out
