"""``drca-gcs check MISSION``: validate a mission and its parameters; nothing flies."""

from __future__ import annotations

import argparse
from pathlib import Path

from gcs.commands.common import EXIT_OK, add_param_flag, load_checked


def add_parser(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("check", help="validate a mission and its parameters")
    parser.add_argument("mission", type=Path)
    add_param_flag(parser)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    mission, params = load_checked(args.mission, args.param)
    print(f"{args.mission}: ok: {len(mission.vehicles)} vehicles, "
          f"{len(mission.plan)} plan steps, eps {params.eps_m_s:g} m/s, "
          f"gamma {params.gamma_m:g} m, dt {params.dt_gain_s:.4f} s")
    return EXIT_OK
