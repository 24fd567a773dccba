"""Pieces shared by subcommands: exit codes, NAME=VALUE parameter overrides, mission loading."""

from __future__ import annotations

import argparse
from pathlib import Path

from gcs.core.params import DrcaParams
from gcs.errors import MissionParseError
from gcs.mission.model import Mission

EXIT_OK, EXIT_RUN_FAILED, EXIT_BAD_INPUT = 0, 1, 2


def param_override(text: str) -> tuple[str, object]:
    """``--param NAME=VALUE``: numbers become floats, anything else stays a string."""
    name, sep, value = text.partition("=")
    if not sep or not name.strip():
        raise argparse.ArgumentTypeError(f"expected NAME=VALUE, got {text!r}")
    if value.strip().isascii():   # float() would take "٠.٥" (ASCII digits only, as in missions)
        try:
            return name.strip(), float(value)
        except ValueError:
            pass
    return name.strip(), value.strip()


def add_param_flag(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--param", type=param_override, action="append", default=[],
                        metavar="NAME=VALUE", help="override a DRCA parameter (repeatable)")


def load_checked(mission_path: Path,
                 overrides: list[tuple[str, object]]) -> tuple[Mission, DrcaParams]:
    """Parse the mission, build its checked parameters and check its pads (what ``check`` runs).

    Every error is a GcsError whose message names file, line and rule.
    """
    from gcs.checks import check_pads, params_for_mission
    from gcs.mission import load_mission

    try:
        is_file = mission_path.is_file()
    except OSError as exc:  # e.g. a name too long to stat
        raise MissionParseError(str(mission_path), 0, 0,
                                f"cannot read mission file: {exc.strerror or exc}") from exc
    if not is_file:
        raise FileNotFoundError(f"{mission_path}: no such mission file")
    mission = load_mission(mission_path)
    params = params_for_mission(mission, dict(overrides))
    check_pads(mission, params.d_sep_m)
    return mission, params
