"""``drca-gcs check MISSION``: validate a mission and its parameters; nothing flies."""

from __future__ import annotations

import argparse
from pathlib import Path

from gcs.commands.common import EXIT_OK, add_command, add_param_flag, load_checked

EXAMPLES = """\
drca-gcs check missions/scenario1_head_on.mission
drca-gcs check missions/scenario1_head_on.mission --param eps=0.5 --param gamma=4
"""


def add_parser(sub: argparse._SubParsersAction) -> None:
    parser = add_command(sub, "check", "validate a mission and its parameters", EXAMPLES,
                         "Parses and elaborates the mission, builds its DRCA parameters "
                         "(defaults, the mission's param lines, then --param) and checks every "
                         "rule; exit 2 with one line naming the file, line and rule.")
    parser.add_argument("mission", type=Path, help="mission file (docs/missions.md)")
    add_param_flag(parser)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    mission, params = load_checked(args.mission, args.param)
    print(f"{args.mission}: ok: {len(mission.vehicles)} vehicles, "
          f"{len(mission.plan)} plan steps, eps {params.eps_m_s:g} m/s, "
          f"gamma {params.gamma_m:g} m, dt {params.dt_gain_s:.4f} s")
    return EXIT_OK
