"""``drca-gcs check MISSION``: validate a mission and its parameters; nothing flies."""

from __future__ import annotations

import argparse
from pathlib import Path

from gcs.commands.common import EXIT_OK, add_command, add_param_flag, load_checked

EXAMPLES = """\
drca-gcs check missions/scenario1_head_on.mission
drca-gcs check missions/scenario1_head_on.mission --param eps=0.5 --param gamma=4
drca-gcs check missions/scenario4_four_vehicle.mission --config config/lab.toml
"""


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = add_command(sub, "check", "validate a mission and its parameters", EXAMPLES,
                         "Parses and elaborates the mission, builds its DRCA parameters "
                         "(the defaults, or --config's [drca]; the mission's param lines; then "
                         "--param) and checks every rule; exit 2 with one line naming the file, "
                         "line and rule.")
    parser.add_argument("mission", type=Path, help="mission file (docs/missions.md)")
    add_param_flag(parser)
    parser.add_argument("--config", type=Path, help="also check the mission against this lab "
                        "config: its vehicles, its geofence (docs/config.md)")
    parser.add_argument("--allow-idle", action="store_true",
                        help="with --config: configured vehicles the mission does not fly are "
                             "allowed (they must stay on the ground: nothing avoids them)")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    settings = None
    if args.config is not None:
        from gcs.settings import load_settings

        settings = load_settings(args.config)
    mission, params = load_checked(args.mission, args.param,
                                   None if settings is None else settings.drca)
    if settings is not None:
        from gcs.checks import check_against_lab

        check_against_lab(mission, settings, allow_idle=args.allow_idle)
    print(f"{args.mission}: ok: {len(mission.vehicles)} vehicles, "
          f"{len(mission.plan)} plan steps, eps {params.eps_m_s:g} m/s, "
          f"gamma {params.gamma_m:g} m, dt {params.dt_gain_s:.4f} s, maneuver {params.maneuver}")
    return EXIT_OK
