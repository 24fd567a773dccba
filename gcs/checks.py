"""Static checks that tie a mission to its DRCA parameters, before anything flies.

Errors are MissionParseError pointing at the mission line that caused them, so the CLI prints
``path:line:col: message`` and exits 2.
"""

from __future__ import annotations

from gcs.core.params import DrcaParams, ParamError, params_from_mapping
from gcs.errors import MissionParseError
from gcs.mission.model import Goto, Issue, Mission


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
