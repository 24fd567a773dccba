"""The drca-gcs command line: one-line errors with exit 2, and the log commands' contracts."""

from __future__ import annotations

import csv
import json
import re
from pathlib import Path

import pytest

from gcs.cli import main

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
