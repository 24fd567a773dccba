"""Figures of the studies (PNG): per-encounter trajectories, summary bars, sweep curves and maps.

Top-down views have east to the right and north up, as gcs/plot.py.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from gcs.studies.compare import Run
from gcs.studies.sweep import Axis

METHOD_COLORS = {"drca": "tab:blue", "drca_acc": "tab:green", "orca": "tab:orange",
                 "none": "tab:gray"}
SWEEP_METRICS = (("min_margin_m", "min separation - d_sep [m]"), ("time_ratio", "arrival time / T"),
                 ("extra_path", "extra path (flown / straight - 1)"),
                 ("lateral_left_m", "max deviation left [m]"),
                 ("lateral_right_m", "max deviation right [m]"),
                 ("reaction_range_m", "range when first deviating [m]"),
                 ("wrong_side", "vehicles passing on the wrong side"),
                 ("reversals", "lateral accel. reversals"), ("effort_m_s", "effort [m/s]"),
                 ("collisions", "collisions"))


def _save(fig: Any, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def _num(value: Any) -> float:
    return float("nan") if value is None or value == "" else float(value)


def plot_encounter(runs: Sequence[Run], path: Path) -> Path:
    """One panel per method: every vehicle's path, starts (o) and goals (x)."""
    fig, axes = plt.subplots(1, len(runs), figsize=(4.2 * len(runs), 4.4), squeeze=False)
    for ax, run in zip(axes[0], runs, strict=True):
        trace = run.trace_ne_m
        ax.plot(trace[:, :, 1], trace[:, :, 0], lw=0.7)
        first = np.array([_first_finite(trace[:, i]) for i in range(trace.shape[1])])
        ax.plot(first[:, 1], first[:, 0], "o", ms=3, color="k")
        ax.plot(run.goals_ne_m[:, 1], run.goals_ne_m[:, 0], "x", ms=4, color="k")
        r = run.row
        ax.set_title(f"{r['method']}: {r['collisions']} collisions, arrived 6x "
                     f"{_num(r['arrived_6x']):.2f}", fontsize=9)
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("east [m]")
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("north [m]")
    fig.suptitle(runs[0].row["encounter"])
    fig.tight_layout()
    return _save(fig, path)


def _first_finite(track: np.ndarray) -> np.ndarray:
    ok = np.flatnonzero(np.isfinite(track[:, 0]))
    return track[ok[0]] if ok.size else np.array([np.nan, np.nan])


def plot_summary(rows: Sequence[dict[str, Any]], path: Path) -> Path:
    """Grouped bars per encounter and method for the headline metrics."""
    encounters = list(dict.fromkeys(r["encounter"] for r in rows))
    methods = list(dict.fromkeys(r["method"] for r in rows))
    panels = (("collisions", "collisions (pair encounters)", "symlog"),
              ("min_margin_m", "min separation - d_sep [m]", "linear"),
              ("arrived_6x", "arrived within 6 T (share)", "linear"),
              ("extra_path", "extra path", "linear"), ("effort_m_s", "effort [m/s]", "linear"),
              ("compute_ms_median", "avoidance call, median [ms]", "log"))
    fig, axes = plt.subplots(len(panels), 1, figsize=(max(8, 0.7 * len(encounters)), 14),
                             sharex=True)
    x = np.arange(len(encounters))
    width = 0.8 / len(methods)
    lookup = {(r["encounter"], r["method"]): r for r in rows}
    for ax, (key, label, scale) in zip(axes, panels, strict=True):
        for k, method in enumerate(methods):
            vals = [_num(lookup[(e, method)][key]) if (e, method) in lookup else np.nan
                    for e in encounters]
            ax.bar(x + (k - (len(methods) - 1) / 2) * width, vals, width, label=method,
                   color=METHOD_COLORS.get(method))
        ax.set_yscale(scale)
        ax.set_ylabel(label, fontsize=8)
        ax.grid(alpha=0.3, axis="y")
    axes[0].legend(ncol=len(methods), fontsize=8)
    axes[-1].set_xticks(x, encounters, rotation=45, ha="right", fontsize=8)
    fig.tight_layout()
    return _save(fig, path)


def plot_sweep_1d(axis: Axis, results: Sequence[tuple[dict[str, Any], Run | None]],
                  out_dir: Path, stem: str) -> list[Path]:
    """Metrics against the swept value, and every point's trajectories overlaid."""
    values = np.array([row[axis.name] for row, _ in results], dtype=float)
    flown = np.array([run is not None for _, run in results])
    fig, axes = plt.subplots(2, 5, figsize=(18, 6.5), sharex=True)
    for ax, (key, label) in zip(axes.flat, SWEEP_METRICS, strict=True):
        y = np.array([_num(row.get(key)) for row, _ in results])
        ax.plot(values[flown], y[flown], "o-", ms=3)
        for v in values[~flown]:
            ax.axvspan(v - 1e-9, v + 1e-9, color="tab:red", lw=2, alpha=0.5)
        ax.set_title(label, fontsize=9)
        ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel(axis.name)
    fig.suptitle(f"{stem}: red lines = rejected points")
    fig.tight_layout()
    paths = [_save(fig, out_dir / f"{stem}.png")]
    paths.append(plot_overlay(axis, results, out_dir / f"{stem}_trajectories.png"))
    return paths


def plot_overlay(axis: Axis, results: Sequence[tuple[dict[str, Any], Run | None]],
                 path: Path) -> Path:
    """Goal vehicles' paths of every flown point, coloured by the swept value (thesis fig. 5.6)."""
    flown = [(row[axis.name], run) for row, run in results if run is not None]
    fig, ax = plt.subplots(figsize=(7, 6))
    if flown:
        lo, hi = min(v for v, _ in flown), max(v for v, _ in flown)
        cmap = plt.get_cmap("viridis")
        norm = matplotlib.colors.Normalize(lo, hi if hi > lo else lo + 1.0)
        for value, run in flown:
            goal = np.isfinite(run.goals_ne_m[:, 0])
            tr = run.trace_ne_m
            ax.plot(tr[:, goal, 1], tr[:, goal, 0], color=cmap(norm(value)), lw=0.9)
            ax.plot(tr[:, ~goal, 1], tr[:, ~goal, 0], color=cmap(norm(value)), lw=0.6, ls=":")
        run0 = flown[0][1]
        others = ~np.isfinite(run0.goals_ne_m[:, 0])
        start = np.array([_first_finite(run0.trace_ne_m[:, i])
                          for i in range(run0.trace_ne_m.shape[1])])
        ax.plot(start[others, 1], start[others, 0], "ks", ms=6, label="vehicles without goal")
        fig.colorbar(matplotlib.cm.ScalarMappable(norm=norm, cmap=cmap), ax=ax, label=axis.name)
        ax.legend(fontsize=8)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("east [m]")
    ax.set_ylabel("north [m]")
    ax.grid(alpha=0.3)
    ax.set_title(f"trajectories for each {axis.name}")
    fig.tight_layout()
    return _save(fig, path)


def plot_sweep_2d(axes_: Sequence[Axis], results: Sequence[tuple[dict[str, Any], Run | None]],
                  out_dir: Path, stem: str) -> list[Path]:
    """Heat maps of four metrics over the two swept values; rejected points blank."""
    a, b = axes_
    grid_shape = (len(a.values), len(b.values))
    fig, axs = plt.subplots(1, 4, figsize=(18, 4.5))
    for ax, key in zip(axs, ("min_margin_m", "time_ratio", "lateral_right_m", "reversals"),
                       strict=True):
        grid = np.array([_num(row.get(key)) for row, _ in results]).reshape(grid_shape)
        im = ax.imshow(grid.T, origin="lower", aspect="auto",
                       extent=(-0.5, len(a.values) - 0.5, -0.5, len(b.values) - 0.5))
        ax.set_xticks(range(len(a.values)), [f"{v:g}" for v in a.values], fontsize=7)
        ax.set_yticks(range(len(b.values)), [f"{v:g}" for v in b.values], fontsize=7)
        ax.set_xlabel(a.name)
        ax.set_ylabel(b.name)
        ax.set_title(key, fontsize=9)
        fig.colorbar(im, ax=ax)
    fig.suptitle(f"{stem}: blank = rejected or undefined")
    fig.tight_layout()
    return [_save(fig, out_dir / f"{stem}.png")]
