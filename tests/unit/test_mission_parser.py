"""Mission language: lexer, parser, elaboration and static checks (docs/missions.md)."""

from __future__ import annotations

import math
import pickle
import re
from itertools import combinations
from pathlib import Path

import pytest

from gcs.errors import GcsError, MissionParseError
from gcs.mission import (
    Arrive,
    Barrier,
    Goto,
    Hover,
    Issue,
    Land,
    Sleep,
    Takeoff,
    Wait,
    load_mission,
    parse_mission,
)

MISSIONS_DIR = Path(__file__).resolve().parents[2] / "missions"
PATH = "t.mission"
TWO = "vehicle 1, start => (0, 0);\nvehicle 2, start => (10, 0);\n"  # lines 1-2
UP = TWO + "takeoff 1, alt => 1;\ntakeoff 2, alt => 1;\n"  # lines 1-4: both airborne


def parse(text: str):
    return parse_mission(text, PATH)


def commands(text: str, sys_id: int = 1):
    return parse(text).commands_for(sys_id)


# -- declarations -----------------------------------------------------------------------------
def test_vehicle_declarations_record_ids_starts_altitude_and_drca() -> None:
    mission = parse("vehicle 3, start => (-7, 2.5), drca => 1;\n"
                    "vehicle 1 + 1, start => (1e1, -0.5), alt => 1.5, drca => 0;\n"
                    "vehicle 7, start => (0, 0);\n")
    v3, v2, v7 = mission.vehicles
    assert (v3.sys_id, v3.start_ne_m, v3.start_alt_m, v3.drca, v3.line) == (
        3, (-7, 2.5), 0, True, 1)
    assert (v2.sys_id, v2.start_ne_m, v2.start_alt_m, v2.drca, v2.line) == (
        2, (10, -0.5), 1.5, False, 2)
    assert v7.drca is True  # DRCA is on unless switched off
    assert mission.sys_ids == (3, 2, 7)
    assert mission.vehicle(2) is v2
    assert mission.plan == ()


def test_params_record_value_and_location() -> None:
    mission = parse("param eps_m_s => 1.0;\n  param gamma_m => 2 * 3;\nparam turn => \"left\";\n"
                    + TWO)
    assert mission.params == {"eps_m_s": 1.0, "gamma_m": 6.0, "turn": "left"}
    assert mission.param_locations == {"eps_m_s": (1, 7), "gamma_m": (2, 9), "turn": (3, 7)}


def test_name_is_stem_and_path_kept() -> None:
    mission = parse_mission(TWO, "some/dir/demo.mission")
    assert (mission.name, mission.path) == ("demo", "some/dir/demo.mission")


def test_comments_whitespace_and_string_escapes() -> None:
    mission = parse('# header\nparam s => "a\\"b\\\\c";  # trailing\n\n\tvehicle 1,start=>(0,0);#x')
    assert mission.params["s"] == 'a"b\\c'
    assert mission.vehicles[0].line == 4


# -- commands ---------------------------------------------------------------------------------
def test_every_command_builds_its_model_with_location() -> None:
    cmds = commands(UP + "goto 1, (3, 4), speed => 1.0;\n"
                    "  goto 1, (5, 6, 2.5), speed => 0.5;\n"
                    "arrive 1, radius => 0.5, timeout => 20;\n"
                    "arrive 1, timeout => 9;\n"
                    "hover 1, 2;\n"
                    "land 1, speed => 0.3;\n"
                    "wait 1, 1.5;\n"
                    "takeoff 1, alt => 2, speed => 0.25;\n"
                    "land 1;\n")
    assert cmds == (
        Takeoff(1.0, None, 3, 1),
        Goto(3.0, 4.0, None, 1.0, 5, 1),
        Goto(5.0, 6.0, 2.5, 0.5, 6, 3),
        Arrive(20.0, 0.5, 7, 1),
        Arrive(9.0, None, 8, 1),
        Hover(2.0, 9, 1),
        Land(0.3, 10, 1),
        Wait(1.5, 11, 1),
        Takeoff(2.0, 0.25, 12, 1),
        Land(None, 13, 1),
    )


def test_vehicle_id_may_be_an_expression() -> None:
    mission = parse(TWO + "my $v = 1;\ntakeoff $v + 1, alt => 1;\n")
    assert mission.plan == (Issue(2, Takeoff(1.0, None, 4, 1)),)


def test_wait_is_allowed_on_the_ground_and_hover_zero_is_allowed() -> None:
    assert commands(TWO + "wait 1, 0;\ntakeoff 1, alt => 1;\nhover 1, 0;\n") == (
        Wait(0.0, 3, 1), Takeoff(1.0, None, 4, 1), Hover(0.0, 5, 1))


def test_barrier_and_sleep_steps() -> None:
    mission = parse(TWO + "barrier;\nsleep 1.5;\nbarrier 2, 1;\nsleep 0;\n")
    assert mission.plan == (Barrier(None, 3, 1), Sleep(1.5, 4, 1), Barrier((2, 1), 5, 1),
                            Sleep(0.0, 6, 1))


def test_commands_to_different_vehicles_interleave_in_script_order() -> None:
    mission = parse(UP + "goto 2, (1, 1), speed => 1;\nhover 1, 3;\n")
    assert [(s.sys_id, s.command.kind) for s in mission.plan if isinstance(s, Issue)] == [
        (1, "takeoff"), (2, "takeoff"), (2, "goto"), (1, "hover")]


# -- expressions and variables ----------------------------------------------------------------
@pytest.mark.parametrize(("expr", "value"), [
    ("1 + 2 * 3", 7.0),
    ("(1 + 2) * 3", 9.0),
    ("10 - 4 - 3", 3.0),
    ("12 / 4 / 3", 1.0),
    ("-2 * -3", 6.0),
    ("- (4 - 6)", 2.0),
    ("+5", 5.0),
    ("2.5e1", 25.0),
    ("sqrt(16) + abs(-1)", 5.0),
    ("min(2, 3) * max(2, 3)", 6.0),
    ("sqrt(3 * 3 + 4 * 4)", 5.0),
    ("1 < 2", 1.0), ("2 <= 1", 0.0), ("2 > 1", 1.0), ("1 >= 1", 1.0), ("1 == 1", 1.0),
    ("1 != 1", 0.0), ("1 + 1 == 2", 1.0),
])
def test_expression_values(expr: str, value: float) -> None:
    (cmd,) = commands(UP.replace("takeoff 2, alt => 1;\n", "") + f"hover 1, 100 + ({expr});\n")[1:]
    assert isinstance(cmd, Hover)
    assert cmd.duration_s == pytest.approx(100 + value)


def test_variables_reassignment_and_block_scoping() -> None:
    cmds = commands(UP + "my $x = 2;\n$x = $x * 3;\n"
                    "for my $i (1..1) { my $x = 100; hover 1, $x; $x = 1; }\n"
                    "hover 1, $x;\n"
                    "repeat 1 { $x = $x + 1; }\n"
                    "hover 1, $x;\n")
    assert [c.duration_s for c in cmds if isinstance(c, Hover)] == [100.0, 6.0, 7.0]


def test_my_inside_a_loop_is_fresh_each_iteration() -> None:
    cmds = commands(UP + "for my $i (1..3) { my $y = $i * 2; hover 1, $y; }\n")
    assert [c.duration_s for c in cmds if isinstance(c, Hover)] == [2.0, 4.0, 6.0]


# -- loops ------------------------------------------------------------------------------------
def test_for_loop_is_inclusive_and_addresses_vehicles() -> None:
    mission = parse(TWO + "my $n = 2;\nfor my $v (1..$n) { takeoff $v, alt => $v / 2; }\n")
    assert mission.plan == (Issue(1, Takeoff(0.5, None, 4, 21)),
                            Issue(2, Takeoff(1.0, None, 4, 21)))


def test_for_loop_with_first_after_last_runs_zero_times() -> None:
    cmds = commands(UP + "for my $i (3..2) { hover 1, 1; }\n")
    assert cmds == (Takeoff(1.0, None, 3, 1),)


def test_nested_loops_unroll_in_order() -> None:
    cmds = commands(UP + "for my $i (1..2) { for my $j (1..3) { hover 1, 10 * $i + $j; } }\n")
    assert [c.duration_s for c in cmds[1:]] == [11, 12, 13, 21, 22, 23]


def test_repeat_runs_n_times_and_zero_times() -> None:
    cmds = commands(UP + "repeat 3 { hover 1, 1; }\nrepeat 0 { hover 1, 9; }\n")
    assert [c.duration_s for c in cmds[1:]] == [1, 1, 1]


def test_while_loop_runs_until_condition_false() -> None:
    cmds = commands(UP + "my $k = 0;\nwhile ($k < 3) { $k = $k + 1; hover 1, $k; }\n")
    assert [c.duration_s for c in cmds[1:]] == [1, 2, 3]


def test_loop_elaboration_tracks_ground_state_per_iteration() -> None:
    # Touch and go: takeoff/land repeated; hover is legal only between them.
    cmds = commands(TWO + "repeat 2 { takeoff 1, alt => 1; hover 1, 1; land 1; wait 1, 2; }\n")
    assert [c.kind for c in cmds] == ["takeoff", "hover", "land", "wait"] * 2


# -- errors -----------------------------------------------------------------------------------
def expect_error(text: str, line: int, col: int, message: str) -> MissionParseError:
    with pytest.raises(MissionParseError, match=rf"^{re.escape(f'{PATH}:{line}:{col}: ')}"
                                                 rf"{message}") as info:
        parse(text)
    assert (info.value.path, info.value.line, info.value.col) == (PATH, line, col)
    return info.value


SYNTAX_ERRORS = [
    # (source, line, col, message regex)
    ("vehicle 1, start => (0, 0)\ntakeoff 1, alt => 1;", 1, 27, "expected ';'"),
    ("vehicle 1, start => (0, 0) takeoff 1;", 1, 28, "expected ';' .*found 'takeoff'"),
    (TWO + "}", 3, 1, "expected a statement, found '}'"),
    (TWO + "fly 1;", 3, 1, "unknown statement 'fly'"),
    (TWO + "42;", 3, 1, "expected a statement, found number 42"),
    (TWO + 'param x => "abc', 3, 12, "unterminated string"),
    (TWO + 'param x => "a\\qb";', 3, 14, r"unknown escape '\\q'"),
    (TWO + "my $x = 1 @ 2;", 3, 11, "unexpected character '@'"),
    (TWO + "my $ = 1;", 3, 4, "expected a variable name after '\\$'"),
    (TWO + "my $x = foo(1);", 3, 9, r"unknown function 'foo' \(known: abs, max, min, sqrt\)"),
    (TWO + "my $x = speed;", 3, 9, "unexpected 'speed'"),
    (TWO + "my $x = sqrt(1, 2);", 3, 9, r"sqrt\(\) takes 1 argument\(s\), got 2"),
    (TWO + "my $x = 1 < 2 < 3;", 3, 15, "comparisons cannot be chained"),
    (TWO + "my $x = (1 + 2;", 3, 15, "expected '\\)' to close the parenthesis"),
    (TWO + "my $x = ;", 3, 9, "expected an expression, found ';'"),
    (TWO + "my x = 1;", 3, 4, "expected a variable"),
    (TWO + "$x == 1;", 3, 4, "expected '=' after \\$x"),
    (TWO + "repeat 2 { wait 1, 1;", 3, 22, "expected '}' to close the block"),
    (TWO + "for $i (1..2) { }", 3, 5, "expected 'my' after 'for'"),
    (TWO + "for my $i (1, 2) { }", 3, 13, "expected '..' in the range"),
    (TWO + "while 1 { }", 3, 7, "expected '\\(' after 'while'"),
    (TWO + "goto 1, speed => 1, (0, 0);", 3, 21, "goto: positional argument after an option"),
    (TWO + "goto 1, (0, 0), speed 1;", 3, 17, "unexpected 'speed' \\(an option is written "
                                              "'speed => value'"),
    (TWO + "repeat 1 { vehicle 3, start => (0, 0); }", 3, 12, "'vehicle' is only allowed at the "
                                                          "top level"),
    (TWO + "repeat 1 { param a => 1; }", 3, 12, "'param' is only allowed at the top level"),
    (TWO + "param => 1;", 3, 7, "expected a parameter name"),
]


@pytest.mark.parametrize(("text", "line", "col", "message"), SYNTAX_ERRORS)
def test_syntax_errors_point_at_the_problem(text: str, line: int, col: int, message: str) -> None:
    expect_error(text, line, col, message)


STATIC_ERRORS = [
    ("", 1, 1, "no vehicles declared"),
    ("my $a = 1;\n", 1, 1, "no vehicles declared"),
    (TWO + "takeoff 7, alt => 1;", 3, 9, r"takeoff: unknown vehicle 7 \(declared: 1, 2\)"),
    (UP + "barrier 1, 3;", 5, 12, r"barrier: unknown vehicle 3 \(declared: 1, 2\)"),
    ("takeoff 1, alt => 1;", 1, 9, r"takeoff: unknown vehicle 1 \(declared: none\)"),
    (TWO + "vehicle 2, start => (5, 5);", 3, 1, r"duplicate vehicle 2 \(first declared at line 2"),
    (TWO + "takeoff 1, alt => 1;\nvehicle 3, start => (5, 5);", 4, 1,
     "vehicle declarations must come before the first command .takeoff at 3:1."),
    ("vehicle 0, start => (0, 0);", 1, 9, "vehicle id must be a positive integer, got 0"),
    ("vehicle 1.5, start => (0, 0);", 1, 9, "vehicle id must be a positive integer, got 1.5"),
    ("vehicle 256, start => (0, 0);", 1, 9, "vehicle id must be in 1..255, got 256"),
    ("vehicle 1;", 1, 1, "vehicle: missing option 'start => ...'"),
    ("vehicle 1, start => (0, 0, 1);", 1, 21, r"vehicle: start must be \(north, east\), got 3 "),
    ("vehicle 1, start => 5;", 1, 21, r"vehicle: start must be \(north, east\), got 5.0"),
    ("vehicle 1, start => (0, 0), strat => 1;", 1, 29,
     r"vehicle: unknown option 'strat' \(expected: start, alt, drca\)"),
    ("vehicle 1, start => (0, 0), drca => 2;", 1, 29, "vehicle: drca must be 0 or 1, got 2"),
    ("vehicle 1, start => (0, 0), alt => -1;", 1, 36, "vehicle: alt must be >= 0, got -1"),
    (UP + "goto 1, (5, 5), speed => -1;", 5, 26, "goto: speed must be > 0, got -1"),
    (UP + "goto 1, (5, 5), speed => 0;", 5, 26, "goto: speed must be > 0, got 0"),
    (UP + "goto 1, (5, 5), sped => 1;", 5, 17, r"goto: unknown option 'sped' \(expected: speed\)"),
    (UP + "goto 1, (5, 5);", 5, 1, "goto: missing option 'speed => ...'"),
    (UP + "goto 1, (5, 5), speed => 1, speed => 2;", 5, 29, "goto: option 'speed' given twice"),
    (UP + "goto 1, (5, 5, -1), speed => 1;", 5, 9, "goto: alt must be > 0, got -1"),
    (UP + "goto 1, (5, 5, 1, 2), speed => 1;", 5, 9,
     r"goto: position must be \(north, east\) or \(north, east, alt\), got 4 values"),
    (UP + "goto 1, 5, speed => 1;", 5, 9, "goto: position must be .*, got 5.0"),
    (UP + "goto 1, speed => 1;", 5, 1, r"goto: expected 2 argument\(s\) \(vehicle, position\), "
                                       "got 1"),
    (TWO + "takeoff 1;", 3, 1, "takeoff: missing option 'alt => ...'"),
    (TWO + "takeoff 1, alt => -1;", 3, 19, "takeoff: alt must be > 0, got -1"),
    (TWO + "takeoff 1, alt => 1, speed => -0.5;", 3, 31, "takeoff: speed must be > 0, got -0.5"),
    (UP + "arrive 1;", 5, 1, "arrive: missing option 'timeout => ...'"),
    (UP + "arrive 1, timeout => -5;", 5, 22, "arrive: timeout must be > 0, got -5"),
    (UP + "arrive 1, timeout => 5, radius => 0;", 5, 35, "arrive: radius must be > 0, got 0"),
    (UP + "hover 1, -1;", 5, 10, "hover: seconds must be >= 0, got -1"),
    (UP + "hover 1;", 5, 1, r"hover: expected 2 argument\(s\) \(vehicle, seconds\), got 1"),
    (UP + "hover 1, 1, speed => 2;", 5, 13, r"hover: unknown option 'speed' \(hover takes no "),
    (TWO + "wait 1, -2;", 3, 9, "wait: seconds must be >= 0, got -2"),
    (UP + "land 1, speed => -1;", 5, 18, "land: speed must be > 0, got -1"),
    (UP + "land 1, 2;", 5, 1, r"land: expected 1 argument\(s\) \(vehicle\), got 2"),
    (TWO + "hover 1, 1;", 3, 1, r"hover: vehicle 1 is on the ground here \(take off first, or "
                                "use 'wait'\\)"),
    (TWO + "goto 2, (1, 1), speed => 1;", 3, 1, "goto: vehicle 2 is on the ground here"),
    (TWO + "arrive 1, timeout => 3;", 3, 1, "arrive: vehicle 1 is on the ground here"),
    (TWO + "land 1;", 3, 1, "land: vehicle 1 is already on the ground"),
    (UP + "land 1;\nland 1;", 6, 1, "land: vehicle 1 is already on the ground"),
    (UP + "sleep -1;", 5, 7, "sleep: seconds must be >= 0, got -1"),
    (TWO + "my $x = $y + 1;", 3, 9, r"undefined variable \$y"),
    (TWO + "$z = 1;", 3, 1, r"assignment to undeclared variable \$z"),
    (TWO + "my $x = 1;\nmy $x = 2;", 4, 1, r"\$x is already declared in this scope"),
    (TWO + "for my $i (1..2) { }\nmy $y = $i;", 4, 9, r"undefined variable \$i"),
    (TWO + "my $x = (1, 2) + 1;", 3, 9, "left operand of '\\+' must be a number, got a position"),
    (TWO + 'my $x = 2 * "a";', 3, 13, "right operand of '\\*' must be a number, got string 'a'"),
    (TWO + 'my $x = ("a", 1);', 3, 10, "position coordinate must be a number"),
    (TWO + "my $x = 1 / (2 - 2);", 3, 11, "division by zero"),
    (TWO + "my $x = sqrt(-4);", 3, 9, r"sqrt\(\) of a negative number \(-4\)"),
    (TWO + "my $x = 1e999;", 3, 9, "number is not finite"),
    (TWO + "my $x = 1e300 * 1e300;", 3, 15, "number is not finite"),
    (TWO + "for my $i (1..2.5) { }", 3, 15, "for: last bound must be an integer, got 2.5"),
    (TWO + "repeat -1 { }", 3, 8, "repeat: count must be an integer >= 0, got -1"),
    (TWO + "my $k = 0;\nwhile ($k < 1) { }", 4, 1, "while: more than 10000 iterations"),
    (TWO + "while (1) { my $a = 1; }", 3, 1, "while: more than 10000 iterations"),
    (TWO + 'while ("a") { }', 3, 8, "while: condition must be a number"),
    (TWO + "for my $i (1..200000) { }", 3, 1, "the script runs more than 100000 statements"),
    ("param a => 1;\nparam a => 2;\n" + TWO, 2, 7, r"param a set twice \(first at 1:7\)"),
    ("param a => (1, 2);\n" + TWO, 1, 12, "param a: value must be a number or a string"),
]


@pytest.mark.parametrize(("text", "line", "col", "message"), STATIC_ERRORS)
def test_static_checks_point_at_the_problem(text: str, line: int, col: int, message: str) -> None:
    expect_error(text, line, col, message)


def test_error_in_a_loop_points_at_the_command_inside_it() -> None:
    err = expect_error(UP + "for my $i (1..3) {\n  goto 1, (0, 0), speed => 2 - $i;\n}", 6, 28,
                       "goto: speed must be > 0, got 0")
    assert err.message == "goto: speed must be > 0, got 0"


def test_parse_error_is_a_gcs_error_and_a_value_error_and_pickles() -> None:
    err = expect_error(TWO + "fly;", 3, 1, "unknown statement")
    assert isinstance(err, GcsError) and isinstance(err, ValueError)
    assert str(err) == f"{PATH}:3:1: unknown statement 'fly'"
    clone = pickle.loads(pickle.dumps(err))
    assert (type(clone), str(clone), clone.line) == (MissionParseError, str(err), 3)


# -- files ------------------------------------------------------------------------------------
# -- limits (gcs/mission/limits.py, docs/missions.md "Limits") ---------------------------------
LIMIT_ERRORS = [
    (TWO + "sleep " + "(" * 65 + "1" + ")" * 65 + ";", 3, 71, "nested too deep: more than 64"),
    (TWO + "repeat 1 {" * 65 + "}" * 65, 3, 650, "nested too deep"),
    (TWO + "sleep " + "-" * 65 + "1;", 3, 71, "nested too deep"),
    (TWO + "sleep " + "+".join(["1"] * 66) + ";", 3, 136, "nested too deep"),
    (TWO + "sleep 0;" * 10_001, 3, 79_985, "more than 10000 statements in the script"),
    (TWO + "barrier " + "1," * 25_000 + "1;", 3, 49_986, "more than 50000 tokens"),
    (TWO + 'param s => "' + "a" * 1025 + '";', 3, 12, "string longer than 1024 characters"),
    (TWO + "sleep " + "1" * 257 + ";", 3, 7, "number longer than 256 characters"),
    (TWO + "my $" + "a" * 256 + " = 1;", 3, 4, "name longer than 256 characters"),
    (TWO + "for my $i (1..20000) { sleep " + "+".join(["1"] * 10) + "; }", 3, 42,
     "the script evaluates more than 200000 expression terms"),
    ("vehicle \uff11, start => (0, 0);", 1, 9, "unexpected character '\uff11'"),
    ("vehicle 1, start => (-\u0667.\u06f5, 0);", 1, 23, "unexpected character '\u0667'"),
]


@pytest.mark.parametrize(("text", "line", "col", "message"), LIMIT_ERRORS)
def test_limits_are_located_one_line_errors(text: str, line: int, col: int, message: str) -> None:
    expect_error(text, line, col, message)


def test_limits_leave_room_for_what_they_bound() -> None:
    ok = parse(TWO + "sleep " + "(" * 60 + "1" + ")" * 60 + ";\n" + "repeat 1 {" * 60 + "}" * 60)
    assert ok.plan == (Sleep(1.0, 3, 1),)


def test_text_and_file_over_one_mib_are_refused_before_parsing(tmp_path: Path) -> None:
    big = TWO + "sleep 1; " * 120_000                                  # > 1 MiB
    with pytest.raises(MissionParseError, match=r"^t.mission:0:0: mission file larger than "
                                                r"1048576 bytes$"):
        parse(big)
    path = tmp_path / "big.mission"
    path.write_text(big.replace("\n", " ") * 9)                       # 10 MB on one line
    with pytest.raises(MissionParseError, match=r":0:0: mission file larger than"):
        load_mission(path)


def test_non_utf8_file_is_one_located_line(tmp_path: Path) -> None:
    path = tmp_path / "bad.mission"
    path.write_bytes(TWO.encode() + b"# \xff\n")
    with pytest.raises(MissionParseError, match=r":0:0: cannot read mission file: 'utf-8' codec"):
        load_mission(path)


def test_load_mission_reads_file(tmp_path: Path) -> None:
    path = tmp_path / "hop.mission"
    path.write_text(UP + "land 1;\n", encoding="utf-8")
    mission = load_mission(path)
    assert (mission.name, mission.path) == ("hop", str(path))
    assert mission.commands_for(1)[-1] == Land(None, 5, 1)


def test_load_mission_errors_carry_the_file_path(tmp_path: Path) -> None:
    path = tmp_path / "bad.mission"
    path.write_text(TWO + "hover 1, 1;\n", encoding="utf-8")
    with pytest.raises(MissionParseError, match=rf"^{re.escape(str(path))}:3:1: hover"):
        load_mission(path)


def test_load_mission_missing_file(tmp_path: Path) -> None:
    path = tmp_path / "nope.mission"
    with pytest.raises(MissionParseError, match=rf"^{re.escape(str(path))}:0:0: cannot read"):
        load_mission(path)


MISSION_FILES = sorted(MISSIONS_DIR.glob("*.mission"))


def test_the_five_missions_exist() -> None:
    assert {p.stem for p in MISSION_FILES} >= {
        "scenario1_head_on", "scenario2_hover_in_path", "scenario3_static_obstacle",
        "scenario4_four_vehicle", "touch_and_go"}


@pytest.mark.parametrize("path", MISSION_FILES, ids=lambda p: p.stem)
def test_every_mission_file_loads_and_follows_the_recipe(path: Path) -> None:
    mission = load_mission(path)
    assert path.read_text(encoding="utf-8").startswith("#"), "header comment"
    for a, b in combinations(mission.vehicles, 2):
        assert math.dist(a.start_ne_m, b.start_ne_m) > 6.0, (a.sys_id, b.sys_id)
    for sys_id in mission.sys_ids:
        kinds = [c.kind for c in mission.commands_for(sys_id)]
        assert kinds[0] in ("takeoff", "wait") and "takeoff" in kinds, sys_id
        assert kinds[-1] == "land", sys_id
    assert any(isinstance(s, Barrier) for s in mission.plan)
    for goto_index, step in enumerate(mission.plan):
        if isinstance(step, Issue) and isinstance(step.command, Goto):
            later = [s.command for s in mission.plan[goto_index + 1:]
                     if isinstance(s, Issue) and s.sys_id == step.sys_id]
            assert isinstance(later[0], Arrive), "every goto is followed by an arrive"


def test_scenario1_is_exactly_head_on() -> None:
    mission = load_mission(MISSIONS_DIR / "scenario1_head_on.mission")
    v1, v2 = mission.vehicles
    g1 = next(c for c in mission.commands_for(1) if isinstance(c, Goto))
    g2 = next(c for c in mission.commands_for(2) if isinstance(c, Goto))
    assert (g1.north_m, g1.east_m) == v2.start_ne_m and (g2.north_m, g2.east_m) == v1.start_ne_m
    assert g1.speed_m_s == g2.speed_m_s == 1.0


def test_scenario4_carrots_all_reach_the_origin_together() -> None:
    mission = load_mission(MISSIONS_DIR / "scenario4_four_vehicle.mission")
    times = []
    for decl in mission.vehicles:
        goto = next(c for c in mission.commands_for(decl.sys_id) if isinstance(c, Goto))
        # the straight path passes through the origin ...
        assert goto.north_m == -decl.start_ne_m[0] and goto.east_m == -decl.start_ne_m[1]
        times.append(math.hypot(*decl.start_ne_m) / goto.speed_m_s)
    speeds = [next(c for c in mission.commands_for(s) if isinstance(c, Goto)).speed_m_s
              for s in mission.sys_ids]
    assert sorted(speeds) == [0.3, 0.3, 1.0, 1.0]
    assert times == pytest.approx([12.5] * 4)  # ... and every carrot gets there at t = 12.5 s


def test_scenario3_obstacle_does_not_run_drca() -> None:
    s2 = load_mission(MISSIONS_DIR / "scenario2_hover_in_path.mission")
    s3 = load_mission(MISSIONS_DIR / "scenario3_static_obstacle.mission")
    assert [v.drca for v in s2.vehicles] == [True, True]
    assert [v.drca for v in s3.vehicles] == [False, True]
    assert s2.plan == s3.plan
