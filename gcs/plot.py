"""The thesis's four figure kinds, drawn from flight logs as PNG (Melander 2010, figures 4.4-6.5).

* ``trajectories.png``: top-down paths (east right, north up), start and end marked.
* ``performance.png``: per vehicle, the in-bound and conflict flags and u_n, u_e over time.
* ``separation.png``: separation minus d_sep per pair (below zero is a collision).
* ``speed.png``: horizontal speed per vehicle.

A second log can be overlaid (dashed), e.g. simulation against flight.
"""

from __future__ import annotations

from itertools import combinations
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure

from gcs.log.flightlog import FlightLog

FIGURES = ("trajectories.png", "performance.png", "separation.png", "speed.png")


def _airborne(log: FlightLog, field: np.ndarray) -> np.ndarray:
    """Mask samples of vehicles that are not airborne with NaN (pads are not trajectories)."""
    present = log.fields["present"] > 0.5
    out = field.astype(float).copy()
    out[~present] = np.nan
    return out


def _label(log: FlightLog, name: str | None) -> str:
    return name or str(log.meta.get("mission", {}).get("name", "run"))


def plot_logs(logs: list[tuple[FlightLog, str | None]], out_dir: str | Path) -> list[Path]:
    """Draw every figure for one log, or two overlaid; returns the files written."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    styles = ("-", "--")
    paths = [out / name for name in FIGURES]
    figs = [_trajectories, _performance, _separation, _speed]
    for path, draw in zip(paths, figs, strict=True):
        fig = draw(logs, styles)
        fig.savefig(path, dpi=110)
        plt.close(fig)
    return paths


def _colors(n: int) -> list[tuple[float, ...]]:
    cmap = plt.get_cmap("tab10")
    return [cmap(i % 10) for i in range(n)]


def _trajectories(logs: list[tuple[FlightLog, str | None]], styles: tuple[str, ...]) -> Figure:
    fig, ax = plt.subplots(figsize=(7, 6))
    for (log, name), style in zip(logs, styles, strict=False):
        pos = log.fields["pos_ned_m"]
        for i, (sys_id, color) in enumerate(zip(log.vehicle_ids, _colors(pos.shape[1]),
                                                strict=True)):
            north, east = pos[:, i, 0], pos[:, i, 1]
            ax.plot(east, north, style, color=color, label=f"{_label(log, name)} v{sys_id}")
            if len(north):
                ax.plot(east[0], north[0], "o", color=color)
                ax.plot(east[-1], north[-1], "s", color=color)
    ax.set_xlabel("east [m]")
    ax.set_ylabel("north [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    ax.set_title("Trajectories (o start, s end)")
    fig.tight_layout()
    return fig


def _performance(logs: list[tuple[FlightLog, str | None]], styles: tuple[str, ...]) -> Figure:
    base = logs[0][0]
    n = len(base.vehicle_ids)
    fig, axes = plt.subplots(n, 2, figsize=(10, 2.2 * n + 0.6), squeeze=False, sharex=True)
    for (log, name), style in zip(logs, styles, strict=False):
        u = _airborne(log, log.fields["u_ne_m_s2"][..., 0]), \
            _airborne(log, log.fields["u_ne_m_s2"][..., 1])
        for i, sys_id in enumerate(log.vehicle_ids[:n]):
            flags, ctrl = axes[i]
            flags.step(log.t_s, log.fields["in_bound"][:, i] + 0.02, style, where="post",
                       label=f"{_label(log, name)} in bound")
            flags.step(log.t_s, log.fields["conflict"][:, i] - 0.02, style, where="post",
                       label=f"{_label(log, name)} conflict")
            flags.set_ylim(-0.2, 1.2)
            flags.set_ylabel(f"v{sys_id} flags")
            ctrl.plot(log.t_s, u[0][:, i], style, label=f"{_label(log, name)} u_n")
            ctrl.plot(log.t_s, u[1][:, i], style, label=f"{_label(log, name)} u_e")
            ctrl.set_ylabel("u [m/s^2]")
    axes[0][0].legend(fontsize=7)
    axes[0][1].legend(fontsize=7)
    axes[-1][0].set_xlabel("t [s]")
    axes[-1][1].set_xlabel("t [s]")
    fig.suptitle("Algorithm performance")
    fig.tight_layout()
    return fig


def _separation(logs: list[tuple[FlightLog, str | None]], styles: tuple[str, ...]) -> Figure:
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for (log, name), style in zip(logs, styles, strict=False):
        pos = log.fields["pos_ned_m"][..., :2]
        present = log.fields["present"] > 0.5
        ids = log.vehicle_ids
        for (i, j), color in zip(combinations(range(len(ids)), 2),
                                 _colors(len(ids) * len(ids)), strict=False):
            sep = np.linalg.norm(pos[:, i] - pos[:, j], axis=1) - log.d_sep_m
            sep[~(present[:, i] & present[:, j])] = np.nan
            ax.plot(log.t_s, sep, style, color=color,
                    label=f"{_label(log, name)} v{ids[i]}-v{ids[j]}")
    ax.axhline(0.0, color="k", linewidth=1)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("separation - d_sep [m]")
    ax.set_title("Separation minus d_sep (below zero: collision)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    return fig


def _speed(logs: list[tuple[FlightLog, str | None]], styles: tuple[str, ...]) -> Figure:
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for (log, name), style in zip(logs, styles, strict=False):
        speed = np.linalg.norm(log.fields["vel_ned_m_s"][..., :2], axis=2)
        for i, (sys_id, color) in enumerate(zip(log.vehicle_ids, _colors(speed.shape[1]),
                                                strict=True)):
            ax.plot(log.t_s, speed[:, i], style, color=color,
                    label=f"{_label(log, name)} v{sys_id}")
    s_max = logs[0][0].meta["params"]["s_max_m_s"]
    ax.axhline(s_max, color="k", linestyle=":", label="s_max")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("horizontal speed [m/s]")
    ax.set_title("Speed")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    return fig
