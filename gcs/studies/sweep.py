"""Parameter sensitivity and command-delay sweeps of one mission (thesis section 5.2.5).

Up to two axes at a time, their Cartesian product flown in lockstep, one result row per point.
An axis is ``NAME=RANGE``: NAME a DrcaParams field or one of its short aliases (ALIASES), or
``dt_rel`` (dt as a multiple of s_max/u_max, the thesis's unit for dt), ``delay`` (the command
delay of SimOptions, a multiple of the control tick) or ``orca_tau`` (ORCA's time horizon [s],
for ``method="orca"``). RANGE is ``start:stop:step`` (stop
included), a comma list, or one value. An axis with one value is a fixed override, not a swept
axis: ``u_max=2:10:1`` alone keeps dt = 0.4 s_max/u_max derived (so dt follows u_max), while
``u_max=2:10:1`` with ``dt=0.0883`` holds dt in seconds, as an explicit dt does.

A point whose parameters break a rule (eps > s_max, gamma below the Theorem 1 spacing, a goto
faster than s_max, ...) is not flown: its row has status "rejected" and the rule in ``rule``. A
flown point has status "ok" (mission completed), or "failed" (e.g. an arrive timeout: a vehicle
did not reach its goal within the study window) with the message in ``rule``.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from gcs.checks import params_for_mission
from gcs.core.params import DrcaParams
from gcs.errors import ConfigError, GcsError
from gcs.mission import Mission
from gcs.sim.lockstep import SimOptions
from gcs.studies.compare import COLUMNS, Run, fly_mission

ALIASES = {"eps": "eps_m_s", "dt": "dt_s", "gamma": "gamma_m", "d_sep": "d_sep_m",
           "s_max": "s_max_m_s", "u_max": "u_max_m_s2"}
SPECIAL = {"dt_rel": "dt_rel", "delay": "command_delay_s", "orca_tau": "orca_time_horizon_s"}
_OPTION_KEYS = ("dt_rel", "command_delay_s", "orca_time_horizon_s")
MAX_AXES = 2
MAX_POINTS = 2000
RESULT_COLUMNS = tuple(c for c in COLUMNS if c not in ("encounter", "set", "seed", "failed"))


@dataclass(frozen=True, slots=True)
class Axis:
    """One swept quantity."""

    name: str
    """As given on the command line (an alias, a field name, dt_rel or delay)."""
    key: str
    """DrcaParams field name, "dt_rel" or "command_delay_s"."""
    values: tuple[float, ...]


def parse_values(text: str) -> tuple[float, ...]:
    """``start:stop:step`` (stop included, to within step/1000), ``a,b,c`` or one number."""
    try:
        if ":" in text:
            start, stop, step = (float(x) for x in text.split(":"))
            if not step > 0 or stop < start:
                raise ConfigError(f"range {text!r}: need step > 0 and stop >= start")
            count = math.floor((stop - start) / step + 1e-3) + 1
            return tuple(round(start + k * step, 12) for k in range(count))
        return tuple(float(x) for x in text.split(","))
    except ValueError as exc:
        raise ConfigError(f"bad range {text!r}: expected start:stop:step or a,b,c") from exc


def parse_axis(spec: str) -> Axis:
    """``NAME=RANGE`` -> Axis; unknown names are a ConfigError listing the known ones."""
    name, sep, values = spec.partition("=")
    name = name.strip()
    if not sep:
        raise ConfigError(f"--param {spec!r}: expected NAME=RANGE, e.g. eps=0.2:1.6:0.2")
    fields = {f.name for f in dataclasses.fields(DrcaParams)} - {"geofence"}
    key = ALIASES.get(name) or SPECIAL.get(name) or (name if name in fields else None)
    if key is None:
        known = sorted({*ALIASES, *SPECIAL, *fields})
        raise ConfigError(f"--param {name!r}: unknown (known: {', '.join(known)})")
    return Axis(name, key, parse_values(values))


def points(axes: Sequence[Axis]) -> list[dict[str, float]]:
    """The Cartesian product of the axes, as ``{axis key: value}`` per point, in order."""
    if not 1 <= len(axes) <= MAX_AXES:
        raise ConfigError(f"sweep one or two quantities at a time, got {len(axes)}")
    keys = [a.key for a in axes]
    if len(set(keys)) != len(keys):
        raise ConfigError(f"the same quantity is swept twice: {', '.join(keys)}")
    out = [dict(zip(keys, combo, strict=True))
           for combo in itertools.product(*(a.values for a in axes))]
    if len(out) > MAX_POINTS:
        raise ConfigError(f"{len(out)} points is more than {MAX_POINTS}; use coarser ranges")
    return out


def point_params(mission: Mission, point: dict[str, float],
                 base: SimOptions | None = None) -> tuple[DrcaParams, SimOptions]:
    """DrcaParams and SimOptions of one point; raises GcsError naming the broken rule."""
    overrides: dict[str, object] = {k: v for k, v in point.items() if k not in _OPTION_KEYS}
    params = params_for_mission(mission, overrides)
    if "dt_rel" in point:
        overrides["dt_s"] = point["dt_rel"] * params.s_max_m_s / params.u_max_m_s2
        params = params_for_mission(mission, overrides)
    delay_s = point.get("command_delay_s", 0.0)
    ticks = delay_s / params.tick_s
    if delay_s < 0 or abs(ticks - round(ticks)) > 1e-6:
        raise ConfigError(f"delay: {delay_s:g} s must be >= 0 and a multiple of the control "
                          f"tick {params.tick_s:g} s")
    options = dataclasses.replace(base or SimOptions(), command_delay_s=delay_s)
    if "orca_time_horizon_s" in point:
        tau_s = point["orca_time_horizon_s"]
        if not (math.isfinite(tau_s) and tau_s > 0):
            raise ConfigError(f"orca_tau: {tau_s:g} s must be > 0")
        options = dataclasses.replace(options, orca_time_horizon_s=tau_s)
    return params, options


def run_sweep(mission: Mission, axes: Sequence[Axis], *, method: str = "drca",
              base: SimOptions | None = None,
              progress: Callable[[str], None] | None = None) -> list[tuple[dict[str, Any],
                                                                            Run | None]]:
    """Fly every point; returns (row, run) per point, run None when rejected."""
    out: list[tuple[dict[str, Any], Run | None]] = []
    for k, point in enumerate(points(axes)):
        row: dict[str, Any] = {"point": k}
        row |= {a.name: point[a.key] for a in axes}
        try:
            params, options = point_params(mission, point, base)
            run: Run | None = fly_mission(mission, method, params=params, options=options)
        except GcsError as exc:
            row |= {"status": "rejected", "rule": str(exc)}
            run = None
        else:
            assert run is not None
            failed = run.row["failed"]
            row |= {"status": "failed" if failed else "ok", "rule": failed or ""}
            row |= {c: run.row[c] for c in RESULT_COLUMNS}
        out.append((row, run))
        if progress is not None:
            progress(" ".join(f"{a.name}={point[a.key]:g}" for a in axes) + f" {row['status']}"
                     + (f" ({row['rule']})" if row["status"] == "rejected" else ""))
    return out


def csv_columns(axes: Sequence[Axis]) -> list[str]:
    """Columns of the sweep CSV: point, the axes, status, rule, then every result column."""
    return ["point", *(a.name for a in axes), "status", "rule", *RESULT_COLUMNS]


def csv_value(value: Any) -> Any:
    """CSV cell: empty for missing or non-finite numbers."""
    if value is None or (isinstance(value, float) and not np.isfinite(value)):
        return ""
    return value
