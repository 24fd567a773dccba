"""drca-gcs command line: sim, check, export, plot.

Bad input (mission, parameter, flag) prints one line to stderr and exits 2; see docs/cli.md.
Exit codes: 0 ok; 1 the run finished but did not complete its mission or had a collision;
2 bad input, nothing flown.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path

from gcs.core.params import ParamError
from gcs.errors import GcsError

EXIT_OK, EXIT_RUN_FAILED, EXIT_BAD_INPUT = 0, 1, 2


class _Parser(argparse.ArgumentParser):
    """argparse that reports bad flags in one line with exit code 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        raise SystemExit(_fail(f"{self.prog}: {message}"))


def _fail(message: str) -> int:
    print(f"drca-gcs: error: {message}", file=sys.stderr)
    return EXIT_BAD_INPUT


def _param_override(text: str) -> tuple[str, object]:
    name, sep, value = text.partition("=")
    if not sep or not name:
        raise argparse.ArgumentTypeError(f"expected NAME=VALUE, got {text!r}")
    try:
        return name.strip(), float(value)
    except ValueError:
        return name.strip(), value.strip()


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="drca-gcs", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    sim = sub.add_parser("sim", help="fly a mission in simulation")
    sim.add_argument("mission", type=Path)
    sim.add_argument("--lockstep", action="store_true",
                     help="deterministic, faster than real time, no network")
    sim.add_argument("--json", action="store_true", help="print one JSON summary object")
    sim.add_argument("--log-dir", type=Path, default=Path("logs"),
                     help="directory of the flight log (default: logs/)")
    sim.add_argument("--log", type=Path, help="flight log path (overrides --log-dir)")
    sim.add_argument("--path", choices=("velocity", "acceleration"), default="velocity",
                     help="command path (default: Boeing additive velocity)")
    sim.add_argument("--no-drca", action="store_true", help="fly with no avoidance at all")
    sim.add_argument("--param", type=_param_override, action="append", default=[],
                     metavar="NAME=VALUE", help="override a DRCA parameter (repeatable)")
    sim.add_argument("--command-delay-s", type=float, default=0.0,
                     help="delay every setpoint by this long (delay study)")
    sim.add_argument("--max-duration-s", type=float, default=600.0)

    check = sub.add_parser("check", help="validate a mission and its parameters")
    check.add_argument("mission", type=Path)
    check.add_argument("--param", type=_param_override, action="append", default=[],
                       metavar="NAME=VALUE")

    export = sub.add_parser("export", help="flight log to CSV")
    export.add_argument("log", type=Path)
    export.add_argument("--csv", type=Path, required=True, metavar="OUT")

    plot = sub.add_parser("plot", help="draw the thesis's figures from flight logs")
    plot.add_argument("log", type=Path)
    plot.add_argument("--overlay", type=Path, help="second log drawn dashed (e.g. flight)")
    plot.add_argument("--out", type=Path, required=True, metavar="DIR")
    return parser


def _load(mission_path: Path, overrides: list[tuple[str, object]]):
    from gcs.checks import params_for_mission
    from gcs.mission import load_mission

    if not mission_path.is_file():
        raise FileNotFoundError(f"{mission_path}: no such mission file")
    mission = load_mission(mission_path)
    return mission, params_for_mission(mission, dict(overrides))


def _cmd_check(args: argparse.Namespace) -> int:
    mission, params = _load(args.mission, args.param)
    print(f"{args.mission}: ok: {len(mission.vehicles)} vehicles, "
          f"{len(mission.plan)} plan steps, eps {params.eps_m_s:g} m/s, "
          f"gamma {params.gamma_m:g} m, dt {params.dt_gain_s:.4f} s")
    return EXIT_OK


def _cmd_sim(args: argparse.Namespace) -> int:
    from gcs.sim.lockstep import SimOptions, run_lockstep

    mission, params = _load(args.mission, args.param)
    if not args.lockstep:
        return _fail("networked sim is not available yet (issue 4); use --lockstep")
    if args.command_delay_s < 0:
        return _fail(f"--command-delay-s must be >= 0, got {args.command_delay_s}")
    log_path = args.log or args.log_dir / f"{mission.name}.mcap"
    options = SimOptions(path=args.path, drca_enabled=not args.no_drca,
                         command_delay_s=args.command_delay_s,
                         max_duration_s=args.max_duration_s)
    summary = run_lockstep(mission, params, options=options, log_path=log_path)
    if args.json:
        print(json.dumps(summary.to_json()))
    else:
        for key, value in summary.to_json().items():
            print(f"{key:20s} {value}")
    ok = summary.completed and summary.collisions == 0
    return EXIT_OK if ok else EXIT_RUN_FAILED


def _cmd_export(args: argparse.Namespace) -> int:
    from gcs.log.export import write_csv
    from gcs.log.flightlog import read_log

    rows = write_csv(read_log(args.log), args.csv)
    print(f"{args.csv}: {rows} rows")
    return EXIT_OK


def _cmd_plot(args: argparse.Namespace) -> int:
    from gcs.log.flightlog import read_log
    from gcs.plot import plot_logs

    logs = [(read_log(args.log), args.log.stem)]
    if args.overlay:
        logs.append((read_log(args.overlay), args.overlay.stem))
    for path in plot_logs(logs, args.out):
        print(path)
    return EXIT_OK


COMMANDS = {"sim": _cmd_sim, "check": _cmd_check, "export": _cmd_export, "plot": _cmd_plot}


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``drca-gcs`` console script."""
    try:
        args = build_parser().parse_args(argv)
        return COMMANDS[args.command](args)
    except SystemExit as exc:
        return int(exc.code or 0)
    except (GcsError, ParamError, FileNotFoundError) as exc:
        return _fail(str(exc))
    except ValueError as exc:  # e.g. a file that is not a flight log
        return _fail(str(exc))


if __name__ == "__main__":
    sys.exit(main())
