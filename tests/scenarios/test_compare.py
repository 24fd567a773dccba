"""The comparison harness and the sweep, flown on small encounters (no method's score asserted)."""

from __future__ import annotations

import csv
import math

import pytest

from gcs.cli import main
from gcs.log.flightlog import read_log
from gcs.studies import compare, encounters
from gcs.studies.metrics import METRIC_NAMES
from gcs.studies.sweep import csv_columns, parse_axis

MISSION3 = str(encounters.MISSIONS_DIR / "scenario3_static_obstacle.mission")
FINITE = ("min_separation_m", "max_speed_m_s", "compute_ms_mean", "compute_ms_median",
          "compute_ms_p99", "effort_m_s", "arrived_2x", "arrived_6x", "reversals")


@pytest.fixture(scope="module")
def head_on_runs():
    (enc,) = encounters.select(["scenario1_head_on"])
    return {m: compare.fly(enc, m) for m in compare.METHODS}


@pytest.mark.parametrize("method", compare.METHODS)
def test_every_method_flies_and_yields_finite_metrics(head_on_runs, method):
    row = head_on_runs[method].row
    assert set(compare.COLUMNS) <= set(row)
    for key in FINITE:
        assert math.isfinite(row[key]), key
    assert row["method"] == method and row["vehicles"] == 2
    assert head_on_runs[method].trace_ne_m.shape[1:] == (2, 2)


def test_no_avoidance_collides_head_on(head_on_runs):
    """A property of the encounter: the vehicles' straight paths cross."""
    assert head_on_runs["none"].row["collisions"] >= 1
    assert head_on_runs["none"].row["min_separation_m"] < 1.0


def test_methods_share_the_encounter_and_the_vehicle_model(head_on_runs):
    starts = {m: r.trace_ne_m[-1] for m, r in head_on_runs.items()}
    assert all(r.row["completed"] for r in head_on_runs.values())
    assert len({r.goals_ne_m.tobytes() for r in head_on_runs.values()}) == 1
    assert starts["none"].shape == starts["drca"].shape


@pytest.mark.parametrize(("method", "algorithms"),
                         [("drca", ["drca"]), ("orca", ["orca"]), ("none", [])])
def test_sim_logs_the_active_algorithm(method, algorithms, tmp_path):
    log = tmp_path / "run.mcap"
    code = main(["sim", "missions/scenario1_head_on.mission", "--lockstep", "--json",
                 "--method", method, "--log", str(log)])
    assert code in (0, 1)
    meta = read_log(log).meta
    assert meta["algorithms"] == algorithms and meta["method"] == method


def test_no_drca_flag_still_means_no_avoidance(tmp_path):
    log = tmp_path / "run.mcap"
    assert main(["sim", "missions/scenario1_head_on.mission", "--lockstep", "--no-drca",
                 "--log", str(log)]) == 1  # it collides
    assert read_log(log).meta["algorithms"] == []
    assert main(["sim", "missions/scenario1_head_on.mission", "--lockstep", "--no-drca",
                 "--method", "orca", "--log", str(log)]) == 2


def test_compare_command_writes_table_csv_figures_and_section(tmp_path):
    bench = tmp_path / "BENCHMARKS.md"
    out = tmp_path / "figs"
    assert main(["compare", "--sets", "scenario2_hover_in_path", "--methods", "drca,none",
                 "--out", str(out), "--write", str(bench), "--quiet"]) == 0
    rows = list(csv.DictReader((out / "compare.csv").read_text().splitlines()))
    assert [r["method"] for r in rows] == ["drca", "none"]
    assert (out / "compare_summary.png").stat().st_size > 0
    assert (out / "compare_scenario2_hover_in_path.png").stat().st_size > 0
    text = bench.read_text()
    assert "<!-- compare:start -->" in text and "--seed" in text and "| drca |" in text


def test_compare_rejects_unknown_methods_and_sets(tmp_path, capsys):
    assert main(["compare", "--methods", "drca,rvo", "--out", str(tmp_path)]) == 2
    assert main(["compare", "--sets", "nowhere", "--out", str(tmp_path)]) == 2
    assert "nowhere" in capsys.readouterr().err


def test_sweep_csv_has_one_row_per_point_and_rejected_points_carry_the_rule(tmp_path):
    out_csv = tmp_path / "eps.csv"
    code = main(["sweep", MISSION3, "--param", "eps=0.6,1.2", "--csv", str(out_csv),
                 "--out", str(tmp_path / "figs"), "--write", str(tmp_path / "B.md"),
                 "--quiet"])
    assert code == 0
    with out_csv.open() as fh:
        reader = csv.DictReader(fh)
        rows = list(reader)
        assert reader.fieldnames == csv_columns([parse_axis("eps=0.6,1.2")])
    assert [float(r["eps"]) for r in rows] == [0.6, 1.2]
    assert rows[0]["status"] == "ok" and rows[0]["collisions"] == "0"
    assert rows[1]["status"] == "rejected" and "eps" in rows[1]["rule"]
    assert rows[1]["min_separation_m"] == ""
    assert set(METRIC_NAMES) <= set(rows[0])
    assert (tmp_path / "figs" / "sweep_scenario3_static_obstacle_eps_trajectories.png").exists()


def test_delay_sweep_two_axes_and_off_tick_delay_is_rejected(tmp_path):
    out_csv = tmp_path / "grid.csv"
    assert main(["sweep", MISSION3, "--param", "gamma=1.5,6", "--delay", "0,0.01",
                 "--csv", str(out_csv), "--out", str(tmp_path), "--quiet"]) == 0
    rows = list(csv.DictReader(out_csv.read_text().splitlines()))
    assert len(rows) == 4
    status = {(float(r["gamma"]), float(r["delay"])): (r["status"], r["rule"]) for r in rows}
    assert status[(6.0, 0.0)][0] == "ok"
    assert status[(1.5, 0.0)][0] == "rejected" and "Theorem 1" in status[(1.5, 0.0)][1]
    assert status[(6.0, 0.01)][0] == "rejected" and "tick" in status[(6.0, 0.01)][1]


def test_sweep_needs_an_axis(tmp_path):
    assert main(["sweep", MISSION3, "--csv", str(tmp_path / "x.csv"),
                 "--out", str(tmp_path)]) == 2


def test_command_delay_holds_back_horizontal_setpoints_only():
    from gcs.checks import params_for_mission
    from gcs.sim.lockstep import SimOptions, run_lockstep

    (enc,) = encounters.select(["scenario1_head_on"])
    params = params_for_mission(enc.mission)
    tracks = {}
    for delay_s in (0.0, 1.0):
        rows = []
        options = SimOptions(command_delay_s=delay_s, max_duration_s=6.0,
                             observer=lambda s, rows=rows: rows.append(s.pos_ned_m.copy()))
        run_lockstep(enc.mission, params, options=options)
        tracks[delay_s] = rows
    k_1s, k_5s = 50, 250
    # the climb is not delayed; the horizontal departure after takeoff is
    assert tracks[1.0][k_1s][0, 2] == pytest.approx(tracks[0.0][k_1s][0, 2], abs=1e-9)
    moved = {d: float(abs(t[k_5s][0, 0] - t[0][0, 0])) for d, t in tracks.items()}
    assert moved[1.0] < moved[0.0]
