"""Figures of the design study (matplotlib, Agg backend)."""

from __future__ import annotations

from pathlib import Path

import matplotlib
import matplotlib.ticker

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

_LABELS = {
    "accumulator_1_volume": ("accumulator 1 volume [L]", 1e3),
    "damper_1_coefficient": ("damper 1 coefficient [kN s/m]", 1e-3),
    "accumulator_2_volume": ("accumulator 2 volume [L]", 1e3),
    "damper_2_coefficient": ("damper 2 coefficient [kN s/m]", 1e-3),
}


def _save(fig, path: Path) -> str:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp.png")
    fig.savefig(tmp, dpi=110, bbox_inches="tight")
    plt.close(fig)
    tmp.replace(path)
    return str(path)


def landscape(result: dict, title: str, path: Path) -> str:
    """Contours of log10 of the penalised objective on the grid, feasible region, and the optimiser's path."""
    grid = result["grid"]
    (nx, x), (ny, y) = [(k, np.asarray(v)) for k, v in grid["axes"].items()]
    values = np.asarray(grid["values"], dtype=float)
    feasible = np.asarray(grid["feasible"], dtype=bool)
    sx, sy = _LABELS[nx][1], _LABELS[ny][1]
    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    z = np.log10(np.clip(values, 1e-12, None)).T
    cs = ax.contourf(x * sx, y * sy, z, levels=30, cmap="viridis")
    fig.colorbar(cs, ax=ax, label=f"log10 penalised objective [{result['objective_name']}]")
    ax.contour(x * sx, y * sy, feasible.T.astype(float), levels=[0.5], colors="w", linewidths=1.5)
    path_x = [h["design"][nx] * sx for h in result["history"]]
    path_y = [h["design"][ny] * sy for h in result["history"]]
    ax.plot(path_x, path_y, "o-", color="tab:red", ms=3, label="L-BFGS path")
    bx, by = grid["best_design"][nx] * sx, grid["best_design"][ny] * sy
    ax.plot(bx, by, "s", color="orange", ms=8, mfc="none", mew=2, label="grid best")
    ax.plot(path_x[-1], path_y[-1], "*", color="tab:red", ms=14, label="gradient optimum")
    ax.set_xscale("log")
    ax.set_yscale("log")
    for axis in (ax.xaxis, ax.yaxis):
        axis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        axis.set_major_formatter(matplotlib.ticker.ScalarFormatter())
    ax.set_xlabel(_LABELS[nx][0])
    ax.set_ylabel(_LABELS[ny][0])
    ax.set_title(f"{title} (white line: feasible boundary)")
    ax.legend(loc="best", fontsize=8)
    return _save(fig, path)


def time_histories(t, series: dict, ylabel: str, title: str, path: Path) -> str:
    fig, ax = plt.subplots(figsize=(7.5, 3.6))
    for label, y in series.items():
        ax.plot(t, y, label=label, lw=1)
    ax.set_xlabel("time [s]")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return _save(fig, path)


def distributions(samples: dict, path: Path) -> str:
    fig, axes = plt.subplots(1, len(samples), figsize=(5 * len(samples), 3.6))
    for ax, (label, (values, unit)) in zip(np.atleast_1d(axes), samples.items()):
        values = np.asarray(values)
        ax.hist(values, bins=30, color="tab:blue", alpha=0.8)
        ax.axvline(values.mean(), color="k", label=f"mean {values.mean():.4g}")
        ax.axvline(np.quantile(values, 0.95), color="tab:red", ls="--",
                   label=f"p95 {np.quantile(values, 0.95):.4g}")
        ax.set_xlabel(f"{label} [{unit}]")
        ax.set_ylabel("loads")
        ax.legend(fontsize=8)
    fig.suptitle("Distribution over sampled vehicle loads at the optimum designs")
    return _save(fig, path)


def load_shift(shift: dict, path: Path) -> str:
    m = np.asarray(shift["sprung_mass_kg"])
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    label, scale = _LABELS[shift["variable"]]
    ax.plot(m, np.asarray(shift["best_value"]) * scale, "o-", label=f"best {label}")
    ax.set_xlabel("sprung mass per corner [kg]")
    ax.set_ylabel(label)
    ax2 = ax.twinx()
    ax2.plot(m, shift["effective_damping_ratio"], "s--", color="tab:red", label="effective damping ratio")
    ax2.set_ylabel("effective damping ratio of the ride design [-]", color="tab:red")
    ax.set_title("Ride optimum and damping ratio against load")
    fig.legend(loc="upper center", fontsize=8, bbox_to_anchor=(0.5, 0.9))
    return _save(fig, path)
