"""Static checks that tie a mission to its DRCA parameters, before anything flies.

Errors are MissionParseError pointing at the mission line that caused them, so the CLI prints
``path:line:col: message`` and exits 2.
"""

from __future__ import annotations

import math

from gcs.core.params import DrcaParams, ParamError, params_from_mapping
from gcs.errors import MissionParseError
from gcs.mission.model import Goto, Issue, Land, Mission, Takeoff
from gcs.settings import Settings


def params_for_mission(mission: Mission, overrides: dict[str, object] | None = None,
                       base: DrcaParams | None = None) -> DrcaParams:
    """DrcaParams with the mission's ``param`` lines (then ``overrides``) applied and checked.

    Also enforces eps <= the fastest commanded goto speed (thesis flight test 1).
    """
    values: dict[str, object] = {**mission.params, **(overrides or {})}
    try:
        params = params_from_mapping(values, base)
    except ParamError as exc:
        raise _located(mission, exc.param, f"param {exc}") from exc
    except (TypeError, ValueError) as exc:
        raise MissionParseError(str(mission.path), 1, 1, f"bad parameter value: {exc}") from exc
    gotos = [step.command for step in mission.plan
             if isinstance(step, Issue) and isinstance(step.command, Goto)]
    if gotos:
        fastest = max(gotos, key=lambda g: g.speed_m_s)
        try:
            params.check_flight_speed(fastest.speed_m_s)
        except ParamError as exc:
            if exc.param in mission.param_locations:
                raise _located(mission, exc.param, f"param {exc}") from exc
            raise MissionParseError(str(mission.path), fastest.line, fastest.col,
                                    f"param {exc}") from exc
    return params


def _located(mission: Mission, param: str, message: str) -> MissionParseError:
    name = param.split(".")[0]
    line, col = mission.param_locations.get(name, (1, 1))
    return MissionParseError(str(mission.path), line, col, message)


def check_pads(mission: Mission, d_sep_m: float) -> None:
    """Reject start pads closer than ``d_sep_m`` and a goto or land onto an occupied pad.

    A pad is occupied by a vehicle on the ground there: from its start (when it starts on the
    ground) or its landing, until its next takeoff. The plan is walked in script order, which is
    the order commands are issued; a command is taken as done when it is issued (see
    docs/missions.md, "Pads").
    """
    path = str(mission.path)
    vehicles = mission.vehicles
    for i, b in enumerate(vehicles):
        for a in vehicles[:i]:
            dist = math.dist(a.start_ne_m, b.start_ne_m)
            if dist < d_sep_m:
                raise MissionParseError(
                    path, b.line, b.col,
                    f"vehicle {b.sys_id}: start pad {_ne(b.start_ne_m)} is {dist:.3g} m from "
                    f"vehicle {a.sys_id}'s {_ne(a.start_ne_m)}, closer than d_sep {d_sep_m:g} m")
    ground = {v.sys_id: v.start_ne_m for v in vehicles if v.start_alt_m == 0.0}
    target = {v.sys_id: v.start_ne_m for v in vehicles}
    for step in mission.plan:
        if not isinstance(step, Issue):
            continue
        cmd, sys_id = step.command, step.sys_id
        if isinstance(cmd, Takeoff):
            ground.pop(sys_id, None)
            continue
        if not isinstance(cmd, Goto | Land):
            continue
        if isinstance(cmd, Goto):
            target[sys_id] = (cmd.north_m, cmd.east_m)
        where = target[sys_id]
        for other, pad in ground.items():
            dist = math.dist(pad, where)
            if other != sys_id and dist < d_sep_m:
                raise MissionParseError(
                    path, cmd.line, cmd.col,
                    f"{cmd.kind}: vehicle {sys_id}'s target {_ne(where)} is on vehicle {other}'s "
                    f"pad {_ne(pad)} ({dist:.3g} m, closer than d_sep {d_sep_m:g} m) while "
                    f"vehicle {other} is on the ground there")
        if isinstance(cmd, Land):
            ground[sys_id] = where


def _ne(ne_m: tuple[float, float]) -> str:
    return f"({ne_m[0]:g}, {ne_m[1]:g})"


def check_against_lab(mission: Mission, settings: Settings, *, allow_idle: bool) -> None:
    """The mission against the lab's config: every mission vehicle configured, every configured
    vehicle in the mission (an idle one would be neither avoided nor avoiding: unless
    ``allow_idle``), every goto inside the config's geofence (less its margin)."""
    configured = {v.system_id for v in settings.vehicles}
    flown = {v.sys_id for v in mission.vehicles}
    if missing := sorted(flown - configured):
        raise MissionParseError(str(mission.path), 1, 1,
                                f"vehicle(s) {missing} have no [[vehicle]] in the config "
                                f"(configured: {sorted(configured)})")
    if (idle := sorted(configured - flown)) and not allow_idle:
        raise MissionParseError(str(mission.path), 1, 1,
                                f"configured vehicle(s) {idle} are not in the mission: they "
                                "would be neither avoided nor avoiding (--allow-idle if they "
                                "stay on the ground)")
    fence = settings.drca.geofence
    if fence is None:
        return
    m = fence.margin_m
    for step in mission.plan:
        if not isinstance(step, Issue):
            continue
        cmd = step.command
        if isinstance(cmd, Goto) and not (
                fence.north_min_m + m <= cmd.north_m <= fence.north_max_m - m
                and fence.east_min_m + m <= cmd.east_m <= fence.east_max_m - m):
            raise MissionParseError(
                str(mission.path), cmd.line, cmd.col,
                f"goto ({cmd.north_m:g}, {cmd.east_m:g}) of vehicle {step.sys_id} is outside "
                f"the config's geofence (north {fence.north_min_m:g}..{fence.north_max_m:g}, "
                f"east {fence.east_min_m:g}..{fence.east_max_m:g}, less its {m:g} m margin)")
