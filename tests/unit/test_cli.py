"""The drca-gcs command line: one-line errors with exit 2, and the log commands' contracts."""

from __future__ import annotations

import argparse
import csv
import json
import re
import socket
from pathlib import Path

import pytest

from gcs.cli import main
from gcs.io.ports import free_tcp_port, free_udp_port

MISSIONS = Path(__file__).resolve().parents[2] / "missions"
GOOD = """\
vehicle 1, start => (-5, 0), drca => 1;
vehicle 2, start => (5, 0.5), drca => 1;
takeoff 1, alt => 1.0;
takeoff 2, alt => 1.0;
barrier;
goto 1, (5, 0), speed => 1.0;
goto 2, (-5, 0.5), speed => 1.0;
arrive 1, timeout => 60;
arrive 2, timeout => 60;
barrier;
land 1;
land 2;
"""


def run_cli(capsys, *argv: str) -> tuple[int, str, str]:
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "m.mission"
    path.write_text(text)
    return path


@pytest.mark.parametrize(("mutate", "pattern"), [
    (lambda s: s.replace("(5, 0), speed", "(5, 0 speed"), r":6:15: expected '\)'"),
    (lambda s: s.rstrip().rstrip(";"), r":12:7: expected ';'"),
    (lambda s: s.replace("land 2;", "land 7;"), r":12:\d+: .*unknown vehicle 7"),
    (lambda s: s.replace("(5, 0), speed => 1.0", "(5, 0), speed => -1.0"), r":6:\d+: .*speed"),
    (lambda s: "param eps_m_s => 1.2;\n" + s, r":1:\d+: param eps_m_s: .*flight speed"),
    (lambda s: s.replace("speed => 1.0;\ngoto 2", "speed => 0.5;\ngoto 2")
     .replace("(-5, 0.5), speed => 1.0", "(-5, 0.5), speed => 0.5"), r":6:\d+: param eps_m_s"),
    (lambda s: "param gamma_m => 1.0;\n" + s, r":1:\d+: param gamma_m: .*Theorem 1"),
    (lambda s: "param epsilon => 1.0;\n" + s, r":1:\d+: param epsilon: unknown parameter"),
    # pads: closer than d_sep at the start, or flown / landed onto while a vehicle sits there
    (lambda s: s.replace("start => (5, 0.5)", "start => (-5, 0.6)"),
     r":2:1: vehicle 2: start pad \(-5, 0.6\) is 0.6 m from vehicle 1's \(-5, 0\), closer "
     r"than d_sep 1 m$"),
    (lambda s: "param d_sep_m => 0.7;\n" + s.replace("start => (5, 0.5)", "start => (-5, 0.6)"),
     r":3:1: vehicle 2: start pad .* closer than d_sep 0.7 m$"),
    (lambda s: s.replace("takeoff 2, alt => 1.0;\n", "").replace("goto 2, (-5, 0.5), speed => "
                         "1.0;\n", "").replace("arrive 2, timeout => 60;\n", "")
     .replace("land 2;\n", ""),
     r":5:1: goto: vehicle 1's target \(5, 0\) is on vehicle 2's pad \(5, 0.5\) \(0.5 m, "
     r"closer than d_sep 1 m\) while vehicle 2 is on the ground there$"),
    (lambda s: s.replace("(-5, 0.5), speed", "(5, 0.3), speed"),
     r":12:1: land: vehicle 2's target \(5, 0.3\) is on vehicle 1's pad \(5, 0\)"),
])
@pytest.mark.parametrize("command", ["check", "sim"])
def test_bad_mission_one_line_error_exit_2_nothing_flown(mutate, pattern, command, tmp_path,
                                                         capsys):
    path = write(tmp_path, mutate(GOOD))
    args = [command, path] + (["--lockstep", "--log-dir", tmp_path / "logs"]
                              if command == "sim" else [])
    code, out, err = run_cli(capsys, *args)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f"drca-gcs: error: {path}:")
    assert re.search(pattern, lines[0]), lines[0]
    assert out == ""
    assert not (tmp_path / "logs").exists()     # nothing flew, no log was started


def test_bad_param_flag_names_the_parameter(tmp_path, capsys):
    code, _, err = run_cli(capsys, "check", write(tmp_path, GOOD), "--param", "eps_m_s=2")
    assert code == 2 and "eps_m_s" in err and "s_max" in err
    code, _, err = run_cli(capsys, "check", write(tmp_path, GOOD), "--param", "eps_m_s")
    assert code == 2 and "expected NAME=VALUE" in err


def test_sim_json_summary_keys_and_log_commands(tmp_path, capsys):
    log = tmp_path / "run.mcap"
    code, out, _ = run_cli(capsys, "sim", write(tmp_path, GOOD), "--lockstep", "--json",
                           "--log", log)
    assert code == 0
    summary = json.loads(out)
    for key in ("mission", "vehicles", "duration_s", "completed", "collisions",
                "min_separation_m", "min_margin_m", "conflict_reentries", "max_speed_m_s", "log"):
        assert key in summary
    assert summary["completed"] and summary["collisions"] == 0 and summary["log"] == str(log)

    code, _, _ = run_cli(capsys, "export", log, "--csv", tmp_path / "out.csv")
    assert code == 0
    with open(tmp_path / "out.csv") as fh:
        rows = list(csv.DictReader(fh))
    contract = ["t_s", "vehicle", "north_m", "east_m", "down_m", "vn_m_s", "ve_m_s", "vd_m_s",
                "des_vn_m_s", "des_ve_m_s", "u_n_m_s2", "u_e_m_s2", "sp_vn_m_s", "sp_ve_m_s",
                "in_bound", "conflict", "mode"]
    assert list(rows[0].keys())[:len(contract)] == contract
    assert len(rows) == 2 * round(summary["duration_s"] * 50 + 1)
    assert {r["vehicle"] for r in rows} == {"1", "2"}
    assert {r["mode"] for r in rows} >= {"free", "maneuver"}

    code, out, _ = run_cli(capsys, "plot", log, "--overlay", log, "--out", tmp_path / "fig")
    assert code == 0
    for name in ("trajectories", "performance", "separation", "speed"):
        png = tmp_path / "fig" / f"{name}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000


def test_export_of_a_non_log_is_a_one_line_error(tmp_path, capsys):
    bogus = tmp_path / "x.mcap"
    bogus.write_bytes(b"not an mcap file at all")
    code, _, err = run_cli(capsys, "export", bogus, "--csv", tmp_path / "o.csv")
    assert code == 2 and len(err.strip().splitlines()) == 1 and str(bogus) in err


def test_every_shipped_mission_checks(capsys):
    for path in sorted(MISSIONS.glob("*.mission")):
        code, out, err = run_cli(capsys, "check", path)
        assert code == 0, err
        assert out.startswith(f"{path}: ok")


# ---- the first hour of a lab user: every mistake is one line and the documented exit code ----

def _lab_config(tmp_path: Path, *, vehicle_port: int, mocap_port: int) -> Path:
    path = tmp_path / "lab.toml"
    path.write_text(f"""\
[gcs]
connect_timeout_s = 0.5
log_dir = "{tmp_path / 'logs'}"
[mocap]
source = "udp"
listen = "127.0.0.1:{mocap_port}"
[[vehicle]]
system_id = 1
endpoint = "udpout:127.0.0.1:{vehicle_port}"
""")
    return path


HEAD_ON = str(MISSIONS / "scenario1_head_on.mission")
#: (argv, exit code, pattern the one stderr line must match); {tmp} and {port} are filled in.
MISTAKES = [
    (["check", HEAD_ON, "--bogus"], 2, r"^drca-gcs: error: check: unrecognized arguments: --bogus"),
    (["chek", HEAD_ON], 2, r"^drca-gcs: error: argument COMMAND: invalid choice: 'chek'"),
    (["check", "{tmp}/nope.mission"], 2, r"nope\.mission: no such mission file"),
    (["check", HEAD_ON, "--param", "eps=5"], 2,
     r"^drca-gcs: error: --param eps=5: eps_m_s: .*s_max"),          # not mission:1:1
    (["sim", HEAD_ON, "--lockstep", "--param", "eps=5", "--log-dir", "{tmp}/logs"], 2,
     r"^drca-gcs: error: --param eps=5: "),
    (["check", HEAD_ON, "--param", "epsilon=1"], 2, r"--param epsilon=1: .*unknown.*aliases"),
    (["check", HEAD_ON, "--param", "eps"], 2, r"expected NAME=VALUE"),
    (["sim", HEAD_ON, "--lockstep", "--max-duration-s", "0"], 2, r"--max-duration-s must be > 0"),
    (["sim", HEAD_ON, "--method", "orca"], 2, r"need --lockstep"),
    (["sim", HEAD_ON, "--no-zenoh", "--zenoh-listen", "tcp/127.0.0.1:7448"], 2,
     r"^drca-gcs: error: --no-zenoh contradicts --zenoh-listen"),
    (["sim", HEAD_ON, "--lockstep", "--zenoh-listen", "tcp/127.0.0.1:7448"], 2,
     r"--zenoh-listen, --zenoh-connect, --shard and --speedup need the networked run"),
    (["sim", HEAD_ON, "--shard", "a/b"], 2, r"^drca-gcs: error: --shard: must be one key segment"),
    (["sim", HEAD_ON, "--shard", "a", "--no-zenoh"], 2, r"--shard: .* drop --no-zenoh"),
    (["sim", HEAD_ON, "--shard-peer", "b"], 2, r"--shard-peer and --shard-fleet need --shard"),
    (["sim", HEAD_ON, "--shard", "a", "--shard-peer", "a"], 2,
     r"^drca-gcs: error: --shard-peer: must be another shard's id"),
    (["sim", HEAD_ON, "--speedup", "0"], 2, r"--speedup: must be in \[0\.1, 100\]"),
    (["sim", HEAD_ON, "--zenoh-listen", "127.0.0.1:7448"], 2,
     r"^drca-gcs: error: --zenoh-listen 127\.0\.0\.1:7448: expected PROTOCOL/HOST:PORT"),
    (["export", "{tmp}/missing.mcap", "--csv", "{tmp}/o.csv"], 2, r"missing\.mcap: no such"),
    (["plot", "{tmp}/missing.mcap", "--out", "{tmp}/fig"], 2, r"missing\.mcap: no such"),
    (["compare", "--methods", "drca,rvo"], 2, r"--methods: unknown rvo"),
    (["compare", "--sets", "nosuchset"], 2, r"unknown encounter or set 'nosuchset'"),
    (["sweep", HEAD_ON, "--param", "bogus=1:2:1", "--csv", "{tmp}/s.csv"], 2,
     r"--param 'bogus': unknown"),
    (["sweep", HEAD_ON, "--param", "eps=1:0:1", "--csv", "{tmp}/s.csv"], 2, r"bad range '1:0:1'"),
    (["run", "--config", "{tmp}/nope.toml"], 2, r"nope\.toml"),
    (["preflight", "--config", "{config}"], 2,
     r"^drca-gcs: error: preflight: vehicle 1: no heartbeat on udpout:127\.0\.0\.1:\d+ "
     r"within 0\.5 s"),                                      # no vehicle up: no ExceptionGroup
    (["dashboard", "--port", "{busy}", "--no-multicast"], 2,
     r"^drca-gcs: error: --host 127\.0\.0\.1 --port \d+: cannot listen: .*in use"),
    (["dashboard", "--port", "70000"], 2, r"--port 70000: not a TCP port"),
    (["watch", "--once", "--zenoh-connect", "127.0.0.1:7447"], 2,
     r"^drca-gcs: error: --zenoh-connect 127\.0\.0\.1:7447: expected PROTOCOL/HOST:PORT"),
    (["watch", "--once", "--zenoh-connect", "tcp/127.0.0.1"], 2, r"expected PROTOCOL/HOST:PORT"),
]


@pytest.mark.parametrize(("argv", "code", "pattern"), MISTAKES,
                         ids=[" ".join(m[0][:3]) for m in MISTAKES])
def test_each_mistake_is_one_line_with_its_exit_code(argv, code, pattern, tmp_path, capsys):
    config = _lab_config(tmp_path, vehicle_port=free_udp_port(), mocap_port=free_udp_port())
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        fill = {"tmp": str(tmp_path), "config": str(config),
                "busy": str(busy.getsockname()[1])}
        got, _out, err = run_cli(capsys, *(a.format(**fill) for a in argv))
    lines = err.strip().splitlines()
    assert got == code, err
    assert len(lines) == 1, err
    assert "error: drca-gcs" not in lines[0]                       # no double prefix
    assert lines[0].startswith("drca-gcs: error: ") and re.search(pattern, lines[0]), lines[0]
    assert "Traceback" not in err and not list(tmp_path.glob("**/*.mcap"))   # nothing flew


def test_bare_command_prints_usage_and_version_works(capsys):
    code, _, err = run_cli(capsys)
    assert code == 2 and err.startswith("usage: drca-gcs") and "check" in err and "sim" in err
    code, out, _ = run_cli(capsys, "--version")
    assert code == 0 and re.fullmatch(r"drca-gcs \d+\.\d+\.\d+\S*\n", out)


def test_every_command_has_help_text_and_an_example(capsys):
    from gcs.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    assert set(sub.choices) == {"check", "sim", "run", "preflight", "export", "plot", "compare",
                                "sweep", "dashboard", "watch", "serve", "fly", "status",
                                "abort", "hold", "land", "estop"}
    for name, command in sub.choices.items():
        assert command.epilog and f"drca-gcs {name} " in command.epilog, name
        undocumented = [a.option_strings or a.dest for a in command._actions
                        if not a.help and a.dest != "help"]
        assert not undocumented, (name, undocumented)


def test_check_and_sim_accept_the_sweep_aliases(tmp_path, capsys):
    code, out, _ = run_cli(capsys, "check", HEAD_ON, "--param", "eps=0.5", "--param", "gamma=4")
    assert code == 0 and "eps 0.5 m/s" in out and "gamma 4 m" in out
    code, out, _ = run_cli(capsys, "sim", HEAD_ON, "--lockstep", "--json", "--param", "eps=0.5",
                           "--log", tmp_path / "a.mcap")
    assert code == 0 and json.loads(out)["completed"]
    from gcs.log.flightlog import read_log

    assert read_log(tmp_path / "a.mcap").meta["params"]["eps_m_s"] == 0.5


def test_runs_get_their_own_log_and_say_where_it_went(tmp_path, capsys):
    logs = tmp_path / "logs"
    for _ in range(2):
        code, out, err = run_cli(capsys, "sim", HEAD_ON, "--lockstep", "--json", "--log-dir", logs)
        assert code == 0
    files = sorted(p.name for p in logs.iterdir())
    runs = [f for f in files if re.fullmatch(r"scenario1_head_on_lockstep_\d{8}T\d{6}Z(_2)?\.mcap",
                                             f)]
    assert len(runs) == 2 and "scenario1_head_on_lockstep.mcap" in files, files
    newest = logs / "scenario1_head_on_lockstep.mcap"
    assert newest.is_symlink() and str(logs / newest.readlink()) == json.loads(out)["log"]
    assert err.strip() == f"drca-gcs: log {json.loads(out)['log']} (newest lockstep run: {newest})"


def test_verbose_gives_info_lines(tmp_path, capsys):
    import logging

    try:
        code, _, _ = run_cli(capsys, "-v", "check", HEAD_ON)
        assert code == 0 and logging.getLogger().level == logging.INFO
        code, _, _ = run_cli(capsys, "check", HEAD_ON, "-vv")
        assert code == 0 and logging.getLogger().level == logging.DEBUG
    finally:
        logging.getLogger().setLevel(logging.WARNING)


def test_estop_refuses_without_yes_and_status_says_when_no_service_answers(capsys):
    code, out, err = run_cli(capsys, "estop", "2")
    assert code == 2 and out == "" and "add --yes" in err
    nobody = f"tcp/127.0.0.1:{free_tcp_port()}"
    code, out, err = run_cli(capsys, "status", "--zenoh-connect", nobody, "--fleet", "none",
                             "--timeout-s", "0.5")
    assert code == 1 and out == "" and "no service answered within 0.5 s" in err
