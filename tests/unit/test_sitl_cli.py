"""sitl-mock flag parsing (no sockets)."""

from __future__ import annotations

import pytest

from sitl_mock.cli import build_parser, config_from_args


def cfg(*argv: str):
    return config_from_args(build_parser().parse_args(list(argv)))


def test_defaults_follow_px4_sitl_ports():
    c = cfg("--vehicles", "3")
    assert [c.vehicle_port(v.sys_id) for v in c.vehicles] == [18570, 18571, 18572]
    assert [c.gcs_target(v.sys_id) for v in c.vehicles] == [("127.0.0.1", 14540 + i)
                                                            for i in range(3)]
    assert {v.flavour for v in c.vehicles} == {"px4"}
    assert len({v.start_ned_m for v in c.vehicles}) == 3  # distinct grid positions


def test_faults_and_overrides_per_vehicle():
    c = cfg("--vehicles", "3", "--autopilot", "ardupilot", "--loss", "0.1", "--loss", "2:0.5",
            "--latency-ms", "20", "--command-delay-s", "3:2.5", "--velocity-bug", "2:swap-xy",
            "--heading-error", "3:-35",
            "--sensor-fault", "3:gps@12", "--param", "DISARM_DELAY=2", "--gcs", "none",
            "--signing-key", "00" * 32, "--gcs-mode", "shared")
    v1, v2, v3 = c.vehicles
    assert (v1.faults.loss, v2.faults.loss, v3.faults.loss) == (0.1, 0.5, 0.1)
    assert v1.faults.latency_s == pytest.approx(0.02)
    assert (v1.faults.command_delay_s, v3.faults.command_delay_s) == (0.0, 2.5)
    assert (v1.velocity_bug, v2.velocity_bug) == (None, "swap-xy")
    assert (v1.heading_error_deg, v3.heading_error_deg) == (0.0, -35.0)
    assert v3.sensor_fault.sensor == "gps" and v3.sensor_fault.at_s == 12
    assert v1.params == (("DISARM_DELAY", 2.0),)
    assert c.gcs is None and c.signing_key == bytes(32)


def test_start_positions():
    c = cfg("--start", "1,2;3,4,5")
    assert [v.start_ned_m for v in c.vehicles] == [(1.0, 2.0, -0.0), (3.0, 4.0, -5.0)]


def test_mission_start_positions(tmp_path):
    path = tmp_path / "two.mission"
    path.write_text("vehicle 3, start => (-5, 2);\nvehicle 7, start => (4, 1), alt => 1.5;\n"
                    "land 7;\n")
    c = cfg("--mission", str(path), "--base-port", "20000")
    assert [(v.sys_id, v.start_ned_m) for v in c.vehicles] == [(3, (-5.0, 2.0, -0.0)),
                                                              (7, (4.0, 1.0, -1.5))]
    assert c.vehicle_port(7) == 20006


@pytest.mark.parametrize(("argv", "flag"), [
    (["--vehicles", "x"], "--vehicles"),
    (["--vehicles", "300"], "--vehicles"),
    (["--loss", "1.5"], "--loss"),
    (["--gcs", "nohost"], "--gcs"),
    (["--autopilot", "inav"], "--autopilot"),
    (["--vehicles", "2", "--velocity-bug", "5:negate"], "--velocity-bug"),
    (["--velocity-bug", "1:upside-down"], "--velocity-bug"),
    (["--heading-error", "1:200"], "--heading-error"),
    (["--signing-key", "abcd"], "--signing-key"),
    (["--start", "1,2", "--vehicles", "3"], "--vehicles"),
    (["--vehicles", "60", "--base-port", "14580"], "--gcs"),  # pushes into its own ports
    (["--mission", "/nonexistent.mission"], "--mission"),
    (["--bogus"], "--bogus"),
    (["--param", "COM_OF_LOSS_T=1", "--autopilot", "ardupilot"], "--param"),
])
def test_bad_flags_exit_2_with_one_line(argv, flag, capsys):
    with pytest.raises(SystemExit) as exc:
        cfg(*argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and flag in err and err.startswith("sitl-mock: error:")


def test_realistic_by_default_ideal_and_warmup_flags():
    c = cfg("--vehicles", "2", "--autopilot", "ardupilot")
    assert all(not v.ideal and v.ekf_warmup_s is None for v in c.vehicles)
    c = cfg("--ideal", "--ekf-warmup-s", "2.5")
    assert c.vehicles[0].ideal and c.vehicles[0].ekf_warmup_s == 2.5
    # the realistic parameter sets: ArduCopter 4.7 calls its system id MAV_SYSID
    assert cfg("--autopilot", "ardupilot", "--param", "FS_GCS_ENABLE=1").vehicles[0].params
    assert cfg("--param", "RTL_RETURN_ALT=10").vehicles[0].params == (("RTL_RETURN_ALT", 10.0),)


@pytest.mark.parametrize(("argv", "flag"), [
    (["--ekf-warmup-s", "-1"], "--ekf-warmup-s"),
    (["--ideal", "--param", "RTL_RETURN_ALT=10"], "--param"),  # not in the --ideal set
])
def test_bad_realism_flags_exit_2(argv, flag, capsys):
    with pytest.raises(SystemExit) as exc:
        cfg(*argv)
    assert exc.value.code == 2 and flag in capsys.readouterr().err
