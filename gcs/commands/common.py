"""Pieces shared by subcommands: exit codes, the parser of a command, NAME=VALUE parameter
overrides (with the same short aliases as ``sweep``), mission loading, and run log names."""

from __future__ import annotations

import argparse
import datetime as dt
import os
from pathlib import Path

from gcs.core.params import DrcaParams
from gcs.errors import GcsError, MissionParseError
from gcs.logging_setup import LOG_FORMATS
from gcs.mission.model import Mission

EXIT_OK, EXIT_RUN_FAILED, EXIT_BAD_INPUT, EXIT_INTERRUPTED = 0, 1, 2, 130

#: The short names of DrcaParams fields that --param of check, sim and sweep accept
#: (the table is gcs.studies.sweep.ALIASES; spelled here for the help text).
ALIAS_NAMES = ("eps", "dt", "gamma", "d_sep", "s_max", "u_max")


def add_command(sub: argparse._SubParsersAction[argparse.ArgumentParser], name: str,
                summary: str, examples: str, details: str = "") -> argparse.ArgumentParser:
    """A subcommand parser with help, a description, examples (epilog) and -v/-q."""
    parser: argparse.ArgumentParser = sub.add_parser(
        name, help=summary, description=f"{summary}. {details}".strip(),
        epilog="examples:\n" + "".join(f"  {line}\n" for line in examples.strip().splitlines()),
        formatter_class=argparse.RawDescriptionHelpFormatter)
    add_verbosity(parser, default=argparse.SUPPRESS)
    return parser


def add_verbosity(parser: argparse.ArgumentParser, default: object) -> None:
    """``-v`` INFO, ``-vv`` DEBUG lines on stderr; ``-q`` no progress display; ``--log-format``.

    On the main parser and on every subcommand's (``default`` SUPPRESS there), so that both
    ``drca-gcs -v run ...`` and ``drca-gcs run ... -v`` work."""
    parser.add_argument("-v", "--verbose", action="count",
                        default=0 if default is None else default,
                        help="-v: INFO lines (connects, arming, mission), -vv: DEBUG")
    parser.add_argument("-q", "--quiet", action="store_true",
                        default=False if default is None else default,
                        help="no progress display (it is also off when stderr is not a terminal)")
    parser.add_argument("--log-format", choices=LOG_FORMATS,
                        default="text" if default is None else default,
                        help="log lines on stderr as text, or JSON lines (one object a record: "
                             "time, level, logger, message, extra fields; implies -q)")


class Override(tuple[str, object]):
    """``(name, value)`` of one ``--param``, remembering the text typed (for error messages)."""

    text: str


def param_override(text: str) -> tuple[str, object]:
    """``--param NAME=VALUE`` (NAME a field or an alias): numbers become floats, else strings."""
    name, sep, value = text.partition("=")
    if not sep or not name.strip():
        raise argparse.ArgumentTypeError(f"expected NAME=VALUE, got {text!r}")
    from gcs.studies.sweep import ALIASES

    name = ALIASES.get(name.strip(), name.strip())
    parsed: object = value.strip()
    if value.strip().isascii():   # float() would take "٠.٥" (ASCII digits only, as in missions)
        try:
            parsed = float(value)
        except ValueError:
            pass
    override = Override((name, parsed))
    override.text = text.strip()
    return override


def add_param_flag(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--param", type=param_override, action="append", default=[],
                        metavar="NAME=VALUE",
                        help="override a DRCA parameter, a DrcaParams field or an alias "
                             f"({', '.join(ALIAS_NAMES)}); repeatable")


def checked_params(mission: Mission, overrides: list[tuple[str, object]],
                   base: DrcaParams | None = None) -> DrcaParams:
    """The mission's parameters with ``--param`` applied; a rule broken by an override is
    blamed on ``--param NAME=VALUE``, one broken by the mission on its line."""
    from gcs.checks import params_for_mission

    try:
        return params_for_mission(mission, dict(overrides), base=base)
    except MissionParseError as exc:
        if not overrides:
            raise
        params_for_mission(mission, {}, base=base)    # the mission alone: raises if it is to blame
        flags = " ".join(f"--param {getattr(o, 'text', '='.join(map(str, o)))}"
                         for o in overrides)
        message = exc.message.removeprefix("param ")
        if "unknown parameter" in message:
            message += f"; aliases: {', '.join(ALIAS_NAMES)}"
        raise GcsError(f"{flags}: {message}") from exc


def load_checked(mission_path: Path, overrides: list[tuple[str, object]],
                 base: DrcaParams | None = None) -> tuple[Mission, DrcaParams]:
    """Parse the mission, build its checked parameters (on ``base``: a lab config's
    ``[drca]``, else the defaults) and check its pads (what ``check`` runs).

    Every error is a GcsError whose message names file, line and rule.
    """
    from gcs.checks import check_pads
    from gcs.mission import load_mission

    try:
        is_file = mission_path.is_file()
    except OSError as exc:  # e.g. a name too long to stat
        raise MissionParseError(str(mission_path), 0, 0,
                                f"cannot read mission file: {exc.strerror or exc}") from exc
    if not is_file:
        raise FileNotFoundError(f"{mission_path}: no such mission file")
    mission = load_mission(mission_path)
    params = checked_params(mission, overrides, base)
    check_pads(mission, params.d_sep_m)
    return mission, params


def run_log_path(log_dir: Path, mission: str, mode: str, now: dt.datetime | None = None) -> Path:
    """``LOG_DIR/MISSION_MODE_YYYYmmddTHHMMSSZ.mcap``: a new file per run, never overwritten."""
    stamp = (now or dt.datetime.now(dt.UTC)).strftime("%Y%m%dT%H%M%SZ")
    path = log_dir / f"{mission}_{mode}_{stamp}.mcap"
    k = 1
    while path.exists() or path.with_suffix(".tlog").exists():
        k += 1
        path = log_dir / f"{mission}_{mode}_{stamp}_{k}.mcap"
    return path


def link_latest(log_path: Path, mission: str, mode: str) -> Path:
    """``LOG_DIR/MISSION_MODE.mcap`` -> the newest run's log (a symlink, replaced atomically)."""
    link = log_path.parent / f"{mission}_{mode}.mcap"
    if link.exists() and not link.is_symlink():
        return log_path                  # a real file of that name is the user's: leave it
    tmp = link.with_name(f".{link.name}.{os.getpid()}")
    tmp.unlink(missing_ok=True)
    tmp.symlink_to(log_path.name)
    tmp.replace(link)
    return link
