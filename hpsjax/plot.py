"""Figures: time histories, design landscapes, the load Monte Carlo and the ride-handling plane (matplotlib).

matplotlib is imported when a figure is drawn, not with hpsjax (the core does not need it; install the `plot`
extra). Every function returns the `matplotlib.figure.Figure`; with `path` it also writes the figure as a PNG
(atomically: a temporary file in the same folder, then a rename; the folder is created) and closes it.
"""

from __future__ import annotations

import os

import numpy as np

from hpsjax._checks import short_repr

# display unit and scale of design variables by the field they live in
_FIELD_UNITS = {
    "accumulator_volumes": ("L", 1e3),
    "damper_coefficients": ("kN s/m", 1e-3),
    "bypass_coefficients": ("kN s/m", 1e-3),
    "piston_area": ("cm^2", 1e4),
    "tyre_stiffness": ("kN/m", 1e-3),
}


PLOT_EXTRA = "the figures need matplotlib, which is not installed: pip install 'hpsjax[plot]'"


def matplotlib_available() -> bool:
    """Whether matplotlib can be imported (the `plot` extra); checked before a run that will draw."""
    import importlib.util

    return importlib.util.find_spec("matplotlib") is not None


def pyplot():
    """`matplotlib.pyplot`, with the Agg backend (no display needed) unless MPLBACKEND names another.

    The one place hpsjax imports matplotlib; without it, an ImportError that names the `plot` extra.
    """
    try:
        import matplotlib
    except ImportError as error:
        raise ImportError(PLOT_EXTRA) from error

    if not os.environ.get("MPLBACKEND"):
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save(fig, path: str | os.PathLike[str], dpi: int = 110) -> str:
    """Write `fig` as a PNG at `path` atomically (`hpsjax._files.atomic_write`: folder created, the user's
    umask's permissions) and close it; returns the path."""
    from hpsjax._files import atomic_write

    plt = pyplot()
    try:
        atomic_write(path, lambda tmp: fig.savefig(tmp, format="png", dpi=dpi, bbox_inches="tight"))
    finally:
        plt.close(fig)
    return str(path)


def _finish(fig, path):
    if path is not None:
        save(fig, path)
    return fig


def variable_label(name: str, path: str | None = None) -> tuple[str, float]:
    """Axis label and display scale of a design variable (by the field its path names)."""
    field = (path or name).split(".")[-1].split("[")[0]
    for key, (unit, scale) in _FIELD_UNITS.items():
        if key in field or key.rstrip("s") in name:
            return f"{name.replace('_', ' ')} [{unit}]", scale
    return name.replace("_", " "), 1.0


def time_histories(t, series: dict, ylabel: str, title: str = "", path=None):
    """Several time histories on one axis: `series` maps a label to an array over `t` (s)."""
    if not isinstance(series, dict):
        raise TypeError(f"series = {short_repr(series)} is not a dict: expected {{label: values over t}}")
    n = np.shape(t)
    for label, y in series.items():
        if np.shape(y) != n or len(n) != 1:
            raise ValueError(
                f"series[{label!r}] has shape {np.shape(y)}: expected the shape of t, {n} (one value per time, s)"
            )
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7.5, 3.6))
    for label, y in series.items():
        ax.plot(np.asarray(t), np.asarray(y), label=label, lw=1)
    ax.set_xlabel("time [s]")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return _finish(fig, path)


def landscape(summary: dict, title: str = "", path=None, paths: dict | None = None):
    """Contours of log10 of the penalised objective of a two-variable grid (`hpsjax.design.run_study`'s
    summary: `grid`, `history`), the feasible boundary, the optimiser's path and both optima."""
    import matplotlib.ticker

    plt = pyplot()
    grid = summary["grid"]
    if grid is None or len(grid["axes"]) != 2:
        raise ValueError("landscape needs a grid over exactly two design variables")
    (nx, x), (ny, y) = [(k, np.asarray(v)) for k, v in grid["axes"].items()]
    paths = paths or {}
    (lx, sx), (ly, sy) = variable_label(nx, paths.get(nx)), variable_label(ny, paths.get(ny))
    values = np.asarray(grid["values"], dtype=float)
    feasible = np.asarray(grid["feasible"], dtype=bool)
    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    z = np.log10(np.clip(values, 1e-12, None)).T
    cs = ax.contourf(x * sx, y * sy, z, levels=30, cmap="viridis")
    fig.colorbar(cs, ax=ax, label=f"log10 penalised objective [{summary['objective_name']}]")
    if feasible.any() and not feasible.all():
        ax.contour(x * sx, y * sy, feasible.T.astype(float), levels=[0.5], colors="w", linewidths=1.5)
    path_x = [h["design"][nx] * sx for h in summary["history"]]
    path_y = [h["design"][ny] * sy for h in summary["history"]]
    ax.plot(path_x, path_y, "o-", color="tab:red", ms=3, label="L-BFGS path")
    ax.plot(
        grid["best_design"][nx] * sx,
        grid["best_design"][ny] * sy,
        "s",
        color="orange",
        ms=8,
        mfc="none",
        mew=2,
        label="grid best",
    )
    ax.plot(path_x[-1], path_y[-1], "*", color="tab:red", ms=14, label="gradient optimum")
    ax.set_xscale("log")
    ax.set_yscale("log")
    for axis in (ax.xaxis, ax.yaxis):
        axis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        axis.set_major_formatter(matplotlib.ticker.ScalarFormatter())
    ax.set_xlabel(lx)
    ax.set_ylabel(ly)
    ax.set_title(f"{title} (white line: feasible boundary)")
    ax.legend(loc="best", fontsize=8)
    return _finish(fig, path)


def load_distributions(samples: dict, title: str = "Distribution over sampled vehicle loads", path=None):
    """Histograms of per-load results with their mean and p95: `samples` maps a label to (values, unit)."""
    if not isinstance(samples, dict) or not samples:
        raise ValueError(f"samples = {short_repr(samples)}: expected a non-empty dict {{label: (values, unit)}}")
    for label, entry in samples.items():
        if not isinstance(entry, (tuple, list)) or len(entry) != 2 or not np.size(entry[0]):
            raise ValueError(
                f"samples[{label!r}] = {short_repr(entry)}: expected (values, unit) with at least one value"
            )
    plt = pyplot()
    fig, axes = plt.subplots(1, len(samples), figsize=(5 * len(samples), 3.6))
    for ax, (label, (values, unit)) in zip(np.atleast_1d(axes), samples.items()):
        values = np.asarray(values)
        ax.hist(values, bins=30, color="tab:blue", alpha=0.8)
        ax.axvline(values.mean(), color="k", label=f"mean {values.mean():.4g}")
        ax.axvline(np.quantile(values, 0.95), color="tab:red", ls="--", label=f"p95 {np.quantile(values, 0.95):.4g}")
        ax.set_xlabel(f"{label} [{unit}]")
        ax.set_ylabel("loads")
        ax.legend(fontsize=8)
    fig.suptitle(title)
    return _finish(fig, path)


def optimum_versus_load(shift: dict, path=None):
    """The best value of one variable against the sprung mass, and the design's damping ratio
    (`hpsjax.design.optimum_versus_load`)."""
    plt = pyplot()
    m = np.asarray(shift["sprung_mass_kg"])
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    label, scale = variable_label(shift["variable"])
    ax.plot(m, np.asarray(shift["best_value"]) * scale, "o-", label=f"best {label}")
    ax.set_xlabel("sprung mass per strut [kg]")
    ax.set_ylabel(label)
    ax2 = ax.twinx()
    ax2.plot(m, shift["effective_damping_ratio"], "s--", color="tab:red", label="effective damping ratio")
    ax2.set_ylabel("effective damping ratio of the design [-]", color="tab:red")
    ax.set_title("Optimum and damping ratio against load")
    fig.legend(loc="upper center", fontsize=8, bbox_to_anchor=(0.5, 0.9))
    return _finish(fig, path)


def ride_handling_plane(points: dict, curve: list | None = None, path=None):
    """Ride (x: Wk RMS heave acceleration, m/s^2) against handling (y: RMS roll angle, shown in degrees) for
    named strategies, `points` = {name: (ride, roll_rad)}, and optionally a curve of (ride, roll_rad) pairs."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.0, 4.6))
    if curve:
        ax.plot(
            [c[0] for c in curve], [np.degrees(c[1]) for c in curve], "o-", color="0.5", ms=3, label="passive blends"
        )
    for i, (name, (ride, roll)) in enumerate(points.items()):
        ax.plot(ride, np.degrees(roll), "s" if name.startswith("passive") else "D", ms=7, color=f"C{i}", label=name)
    ax.set_xlabel("Wk RMS heave acceleration [m/s^2]")
    ax.set_ylabel("RMS roll angle [deg]")
    ax.set_title("Ride-handling plane (lower left is better)", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    return _finish(fig, path)


__all__ = [
    "PLOT_EXTRA",
    "landscape",
    "load_distributions",
    "matplotlib_available",
    "optimum_versus_load",
    "pyplot",
    "ride_handling_plane",
    "save",
    "time_histories",
    "variable_label",
]
