"""Hostile and broken mission and config files (issue 10, points 5 and 6): seeded mutations of the
shipped files, through what the CLI runs, never end in a traceback, a multi-line message, a
second of CPU or 200 MB; the bad configs of the issue are one line naming their key. The bench
run (``bench/fuzz.py``, BENCHMARKS.md) is the same code with 50,000 mission cases."""

from __future__ import annotations

import os
import subprocess
import sys
from collections import Counter
from pathlib import Path

import pytest

from bench.fuzz import (
    BAD_CONFIGS,
    LIMIT_MB,
    LIMIT_S,
    Case,
    ConfigFuzz,
    FileCaseClass,
    MissionFuzz,
    run_class,
)
from gcs.errors import ConfigError
from gcs.settings import load_settings

ROOT = Path(__file__).resolve().parents[2]
MISSION_CASES = 2_100
CONFIG_CASES = 700


def _assert_clean(cls: FileCaseClass, n: int) -> Counter[str]:
    tally = run_class(cls, n, seed=20261216)
    counts = tally.counts
    assert sum(counts.values()) == n
    bad = {k: v for k, v in counts.items() if k not in ("accepted", "rejected")}
    assert not bad, f"{bad}; first of each: {tally.examples}"
    assert tally.worst_cpu_s < LIMIT_S
    return counts


def test_mission_mutations_are_accepted_or_rejected_in_one_line_fast(tmp_path):
    counts = _assert_clean(MissionFuzz(tmp_path), MISSION_CASES)
    # the mutations do reach past the lexer: many break a rule, many stay valid missions
    assert counts["rejected"] > MISSION_CASES // 4 and counts["accepted"] > MISSION_CASES // 10


def test_config_mutations_are_accepted_or_rejected_in_one_line_fast(tmp_path):
    counts = _assert_clean(ConfigFuzz(tmp_path), CONFIG_CASES)
    assert counts["rejected"] > CONFIG_CASES // 2 and counts["accepted"] > CONFIG_CASES // 20


@pytest.mark.parametrize("name", sorted(BAD_CONFIGS))
def test_bad_config_is_one_line_naming_its_key(tmp_path, name):
    expected, data = BAD_CONFIGS[name]
    path = tmp_path / "case.toml"
    path.write_bytes(data)
    with pytest.raises(ConfigError) as info:
        load_settings(path)
    message = str(info.value)
    assert "\n" not in message and message.startswith(f"{path}: ")
    assert expected in message, message


def test_config_that_is_a_directory_or_unreadable_is_one_line(tmp_path):
    with pytest.raises(ConfigError, match=r": cannot read config file: Is a directory$"):
        load_settings(tmp_path)
    with pytest.raises(ConfigError, match=r"nope.toml: no such config file$"):
        load_settings(tmp_path / "nope.toml")
    with pytest.raises(ConfigError, match=r"aaaa: cannot read config file: File name too long$"):
        load_settings(tmp_path / ("a" * 5000))


def test_mission_path_that_cannot_be_stat_ed_is_one_line(tmp_path):
    from gcs.commands.common import load_checked
    from gcs.errors import MissionParseError

    with pytest.raises(MissionParseError, match=r"aaaa:0:0: cannot read mission file: File name "
                                                r"too long$"):
        load_checked(tmp_path / ("a" * 5000), [])


def test_relative_paths_resolve_against_the_config_directory(tmp_path, monkeypatch):
    conf = tmp_path / "conf"
    conf.mkdir()
    (conf / "c.toml").write_text('[gcs]\nlog_dir = "out/logs"\nmission = "../m.mission"\n'
                                 '[[vehicle]]\nsystem_id = 1\nendpoint = "udpout:h:1"\n')
    monkeypatch.chdir(ROOT)
    settings = load_settings(Path(os.path.relpath(conf / "c.toml", ROOT)))
    assert settings.log_dir.resolve() == conf / "out" / "logs"
    assert settings.mission is not None and settings.mission.resolve() == tmp_path / "m.mission"
    assert not (conf / "out").exists()      # checked writable, not created


#: ``python -m gcs`` that writes its own peak RSS (VmHWM, this process's memory after exec, not
#: the forking test process's, which ru_maxrss of a child would include) to the file in argv[1].
_MEASURED_GCS = """
import atexit, runpy, sys
path = sys.argv.pop(1)
def hwm():
    with open("/proc/self/status") as f:
        kb = next(line.split()[1] for line in f if line.startswith("VmHWM:"))
    with open(path, "w") as out:
        out.write(kb)
atexit.register(hwm)
sys.argv[0] = "gcs"
runpy.run_module("gcs", run_name="__main__", alter_sys=True)
"""


def _cli(tmp_path: Path, args: list[str]) -> tuple[int, str, list[str], float]:
    """``python -m gcs ARGS`` -> (exit code, stdout, stderr lines, peak RSS [MB])."""
    err_path, out_path, hwm_path = tmp_path / "stderr", tmp_path / "stdout", tmp_path / "hwm"
    with err_path.open("wb") as err, out_path.open("wb") as out:
        proc = subprocess.run([sys.executable, "-c", _MEASURED_GCS, str(hwm_path), *args],
                              stdout=out, stderr=err, cwd=ROOT, check=False,
                              env={**os.environ, "PYTHONPATH": str(ROOT)})
    return (proc.returncode, out_path.read_text(), err_path.read_text().splitlines(),
            int(hwm_path.read_text()) / 1024.0)


def _subprocess_cases() -> list[tuple[str, type[FileCaseClass], Case]]:
    fixed = {c.kind: c for c in MissionFuzz(ROOT).cases(6, 0)}
    head = (ROOT / "missions" / "scenario1_head_on.mission").read_bytes()
    deep = Case("nest_parens", head + b"sleep " + b"(" * 300 + b"1" + b")" * 300 + b";\n")
    return [
        ("10 MB one-line mission", MissionFuzz, fixed["big_one_line"]),
        ("unicode digits", MissionFuzz, fixed["unicode_start"]),
        ("two vehicles on one pad", MissionFuzz, fixed["pads"]),
        ("300-deep parentheses", MissionFuzz, deep),
        ("non-UTF-8 config", ConfigFuzz, Case("x", BAD_CONFIGS["non_utf8"][1])),
        ("mocap.listen port", ConfigFuzz, Case("x", BAD_CONFIGS["listen_port"][1])),
        ("deep TOML arrays", ConfigFuzz, Case("x", BAD_CONFIGS["deep_arrays"][1])),
    ]


@pytest.mark.parametrize(("label", "cls", "case"), _subprocess_cases(),
                         ids=[c[0] for c in _subprocess_cases()])
def test_cli_rejects_in_one_stderr_line_with_exit_2_under_the_memory_limit(
        tmp_path, label, cls, case):
    path = tmp_path / f"case{cls.suffix}"
    path.write_bytes(case.data)
    code, out, err, peak_mb = _cli(tmp_path, cls(tmp_path).cli_args(path))
    assert code == 2 and out == "", (label, code, out, err)
    assert len(err) == 1 and err[0].startswith(f"drca-gcs: error: {path}:"), err
    assert peak_mb < LIMIT_MB, peak_mb


@pytest.mark.parametrize("cls_name", ["MavlinkFuzz", "MocapFuzz"])
def test_hostile_datagrams_cost_one_sample_never_the_state(tmp_path, cls_name):
    """The datagram classes of bench/fuzz.py, fewer cases: no traceback, and the state a tick
    would fly on stays finite and plausible after every datagram."""
    import bench.fuzz_datagrams as datagrams

    cls = getattr(datagrams, cls_name)(tmp_path)
    tally = run_class(cls, 3_000, seed=20261216)
    bad = {k: v for k, v in tally.counts.items() if k not in ("accepted", "rejected")}
    assert not bad, f"{bad}; first of each: {tally.examples}"
    assert tally.counts["rejected"] > 1_000, tally.counts     # the hostile cases reach the gates
    assert cls.alive()            # and the genuine traffic between them still reaches state
