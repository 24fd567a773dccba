"""README.md's "Using it" section, run on a temporary copy of the repository, as a new user would.

Every command of the section is in PLAN (a new README line without a plan entry fails the test).
How each one is run:

* run fully, exactly as written: check, both sims (the networked one is real time, ~25 s),
  export, both plots, sitl-mock with the flags of config/lab.toml (in the background), run (the
  daemon flies config/lab.toml's mission on that sitl-mock, ~35 s);
* run fully with smaller documented arguments, to keep the test short: compare (one encounter
  instead of the thesis set), sweep (3 points instead of 8), preflight (``--vehicle 1``);
* run fully on ports chosen at run time: the copy's config/lab.toml has its vehicle and mocap
  ports replaced by free ones (committed in the copy), and sitl-mock gets the same ones;
* run fully but on a port chosen at run time and without multicast scouting (tests never rely on
  multicast or fixed TCP ports): dashboard (until it prints its URL, then Ctrl-C: exit 0) and
  watch (2 s, then Ctrl-C: exit 0);
* checked without running: ``make bench`` as ``make -n bench`` (the recipe expands; the studies
  take ~9 min and have their own tests), ``docker compose up --build`` (needs a Docker daemon;
  the compose file is checked by tests/unit/test_compose.py).

Afterwards ``git status --porcelain`` of the copy must be empty: nothing tracked changed and
nothing untracked appeared outside the ignored logs/ and out/. The flight logs the commands wrote
are then read with the ``mcap`` library (daemon vs lockstep: the same channels and schemas).
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import shlex
import shutil
import signal
import struct
import subprocess
import sys
import time
from pathlib import Path

import pytest
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Message
from mcap.stream_reader import StreamReader

from gcs.io.ports import free_tcp_port, free_udp_port, free_udp_ports
from gcs.log.flightlog import read_log

pytestmark = [pytest.mark.integration, pytest.mark.slow]

ROOT = Path(__file__).resolve().parents[2]
#: README command (after ``.venv/bin/``) -> (how it is run, the arguments swapped in).
PLAN: dict[str, tuple[str, dict[str, str]]] = {
    "drca-gcs check missions/scenario1_head_on.mission": ("run", {}),
    "drca-gcs sim missions/scenario1_head_on.mission --json":
        ("run", {"--json": "--json --zenoh-listen tcp/127.0.0.1:{tcp_port}"}),
    "drca-gcs sim missions/scenario1_head_on.mission --lockstep --json": ("run", {}),
    "drca-gcs export logs/scenario1_head_on_lockstep.mcap --csv out/scenario1.csv": ("run", {}),
    "drca-gcs plot logs/scenario1_head_on_lockstep.mcap --out out/scenario1": ("run", {}),
    "drca-gcs plot logs/scenario1_head_on_networked.mcap --overlay "
    "logs/scenario1_head_on_lockstep.mcap --out out/cmp": ("run", {}),
    "drca-gcs compare --sets thesis --methods drca,orca,none":
        ("run", {"--sets thesis": "--sets scenario1_head_on"}),
    "drca-gcs sweep missions/scenario3_static_obstacle.mission --param eps=0.2:1.6:0.2 "
    "--csv out/eps.csv": ("run", {"eps=0.2:1.6:0.2": "eps=0.2:1.0:0.4"}),
    "sitl-mock --mission missions/scenario4_four_vehicle.mission --gcs none "
    "--mocap 127.0.0.1:25000 &": ("background", {
        "--mocap 127.0.0.1:25000": "--mocap 127.0.0.1:{mocap_port} --base-port {udp_base}"}),
    "drca-gcs preflight --config config/lab.toml": ("run", {"lab.toml": "lab.toml --vehicle 1"}),
    "drca-gcs run --config config/lab.toml": ("run", {}),
    "make bench": ("run", {"make bench": "make -n bench"}),
    "drca-gcs dashboard --port 8080": ("until_url", {
        "8080": "{tcp_port} --zenoh-connect tcp/127.0.0.1:{zenoh_port}"}),
    "drca-gcs watch": ("for_2_s", {"watch": "watch --zenoh-connect tcp/127.0.0.1:{zenoh_port}"}),
    "docker compose up --build": ("not_run", {}),
}


def readme_commands() -> list[str]:
    text = (ROOT / "README.md").read_text()
    block = text.split("## Using it", 1)[1].split("```sh", 1)[1].split("```", 1)[0]
    lines = [line.split("  #", 1)[0].strip() for line in block.splitlines()]
    return [line.removeprefix(".venv/bin/") for line in lines if line]


def _copy_repo(dest: Path) -> None:
    """The worktree's tracked files (as they are now) in a fresh git repository."""
    files = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, check=True,
                           capture_output=True).stdout.decode().split("\0")
    for name in filter(None, files):
        src = ROOT / name
        if src.is_file():
            (dest / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / name, follow_symlinks=False)
    git = ["git", "-c", "user.name=t", "-c", "user.email=t@t"]
    subprocess.run([*git, "init", "-q"], cwd=dest, check=True)
    subprocess.run([*git, "add", "-A"], cwd=dest, check=True)
    subprocess.run([*git, "commit", "-q", "-m", "copy"], cwd=dest, check=True)
    bin_dir = dest / ".venv" / "bin"          # the README's .venv/bin/, on this interpreter
    bin_dir.mkdir(parents=True)
    for script, module in (("drca-gcs", "gcs"), ("sitl-mock", "sitl_mock")):
        (bin_dir / script).write_text(f'#!/bin/sh\nexec "{sys.executable}" -m {module} "$@"\n')
        (bin_dir / script).chmod(0o755)


def _free_ports_in_lab_config(repo: Path) -> dict[str, int]:
    """Swap config/lab.toml's fixed ports (vehicles 18570-18573, mocap 25000, Zenoh 7447) for
    free ones in the copy, committed there; returns them for the sitl-mock command."""
    ports = {"udp_base": free_udp_ports(4), "mocap_port": free_udp_port()}
    lab = repo / "config" / "lab.toml"
    text = lab.read_text()
    for k in range(4):
        text = text.replace(f"127.0.0.1:{18570 + k}\"", f"127.0.0.1:{ports['udp_base'] + k}\"")
    text = text.replace("tcp/127.0.0.1:7447", f"tcp/127.0.0.1:{free_tcp_port()}")
    lab.write_text(text.replace("127.0.0.1:25000", f"127.0.0.1:{ports['mocap_port']}"))
    git = ["git", "-c", "user.name=t", "-c", "user.email=t@t"]
    subprocess.run([*git, "commit", "-q", "-am", "free ports"], cwd=repo, check=True)
    return ports


def _start(cmd: str, repo: Path, env: dict[str, str]) -> subprocess.Popen:
    """In its own process group, so a signal reaches the command and all it started."""
    return subprocess.Popen(shlex.split(cmd), cwd=repo, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)


def _stop(proc: subprocess.Popen, sig: int = signal.SIGINT) -> tuple[int, str, str]:
    if proc.poll() is None:
        os.killpg(proc.pid, sig)
    out, err = proc.communicate(timeout=30)
    return proc.returncode, out, err


def _run_one(kind: str, cmd: str, repo: Path, env: dict[str, str],
             background: list[subprocess.Popen]) -> tuple[int, str, str]:
    if kind == "run":
        done = subprocess.run(shlex.split(cmd), cwd=repo, env=env, capture_output=True,
                              text=True, timeout=240)
        return done.returncode, done.stdout, done.stderr
    if kind == "background":
        proc = _start(cmd.removesuffix("&").strip(), repo, env)
        background.append(proc)
        assert proc.stdout is not None
        for line in proc.stdout:              # sitl-mock prints its ports, then "mocap ..."
            if line.startswith("mocap"):
                return 0, "", ""
        return _stop(proc)
    proc = _start(cmd, repo, env)
    if kind == "until_url":
        assert proc.stdout is not None
        line = proc.stdout.readline()
        assert re.match(r"dashboard http://127\.0\.0\.1:\d+/ fleet lab", line), line
    else:
        time.sleep(2.0)
    return _stop(proc)


@pytest.fixture(scope="module")
def readme_run(tmp_path_factory):
    repo = tmp_path_factory.mktemp("fresh_clone")
    _copy_repo(repo)
    ports = _free_ports_in_lab_config(repo)
    env = {**os.environ, "PYTHONPATH": str(repo)}
    env.pop("CI", None)
    results: dict[str, tuple[int, str, str, float]] = {}
    background: list[subprocess.Popen] = []
    try:
        for line in readme_commands():
            kind, swaps = PLAN[line]
            cmd = ".venv/bin/" + line if line.startswith(("drca-gcs", "sitl-mock")) else line
            for old, new in swaps.items():
                cmd = cmd.replace(old, new.format(tcp_port=free_tcp_port(),
                                                  zenoh_port=free_tcp_port(), **ports))
            t0 = time.monotonic()
            if kind == "not_run":
                results[line] = (0, "", "", 0.0)
                continue
            code, out, err = _run_one(kind, cmd, repo, env, background)
            results[line] = (code, out, err, time.monotonic() - t0)
    finally:
        for proc in background:
            _stop(proc, signal.SIGTERM)
    status = subprocess.run(["git", "status", "--porcelain"], cwd=repo, check=True,
                            capture_output=True, text=True).stdout
    return repo, results, status


@pytest.mark.timeout(600)
def test_every_readme_command_works_on_a_fresh_copy(readme_run):
    repo, results, status = readme_run
    assert set(readme_commands()) == set(PLAN), "README and PLAN differ"
    for line, (code, _out, err, took_s) in results.items():
        print(f"{took_s:6.1f} s  rc {code}  {line}")
        assert code == 0, f"{line}: exit {code}\n{err[-2000:]}"
    assert status == "", f"the commands changed the repository:\n{status}"
    sim = json.loads(results["drca-gcs sim missions/scenario1_head_on.mission --json"][1])
    assert sim["completed"] and sim["collisions"] == 0
    assert re.fullmatch(r"logs/scenario1_head_on_networked_\d{8}T\d{6}Z\.mcap", sim["log"])
    assert f"drca-gcs: log {sim['log']}" in results[
        "drca-gcs sim missions/scenario1_head_on.mission --json"][2]
    assert (repo / "out" / "eps.csv").is_file()
    assert (repo / "out" / "compare" / "compare.md").is_file()
    assert len(list((repo / "out" / "scenario1").glob("*.png"))) == 4


def _channels(path: Path) -> tuple[dict[str, str], list[int]]:
    with open(path, "rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        assert summary is not None and summary.chunk_indexes, path
        topics = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
        times = [m.log_time for _, _, m in reader.iter_messages()]
    return topics, times


@pytest.mark.timeout(600)
def test_daemon_and_lockstep_logs_have_the_same_foxglove_channels(readme_run):
    repo, _, _ = readme_run
    daemon = (repo / "logs" / "scenario1_head_on_networked.mcap").resolve()
    lockstep = (repo / "logs" / "scenario1_head_on_lockstep.mcap").resolve()
    d_topics, d_times = _channels(daemon)
    l_topics, l_times = _channels(lockstep)
    assert d_topics == l_topics
    assert {d_topics[t] for t in ("/drca/vehicle/1/scene", "/drca/events", "/tf")} == {
        "foxglove.SceneUpdate", "foxglove.Log", "foxglove.FrameTransform"}
    assert d_topics["/drca/vehicle/2"] == "drca.VehicleState"
    day_ns = 86_400 * 10**9
    for times, path in ((d_times, daemon), (l_times, lockstep)):
        assert abs(min(times) - time.time_ns()) < day_ns, path      # Unix ns, not from 0
        assert max(times) - min(times) < 120 * 10**9
    d_log, l_log = read_log(daemon), read_log(lockstep)
    # flown on mocap: at (nearly) every tick, not necessarily the last one (a CI run had it on
    # telemetry: a 0.1 s gap in the frames of a simulator sharing 2 cores with 3 other workers)
    on_mocap = (d_log.labels["source"] == "mocap").all(axis=1)
    assert on_mocap.mean() > 0.95 and d_log.fields["age_s"][-1].max() < 1, on_mocap.mean()
    kinds = {e["kind"] for e in l_log.events}
    assert {"mission_started", "arm", "takeoff", "land", "run_finished"} <= kinds
    assert kinds <= {e["kind"] for e in d_log.events}            # the daemon logs the same events
    run_log = (repo / "logs" / "scenario4_four_vehicle_run.mcap").resolve()
    assert _channels(run_log)[0].keys() >= {f"/drca/vehicle/{i}/scene" for i in (1, 2, 3, 4)}


@pytest.mark.timeout(120)
def test_a_killed_networked_sim_leaves_a_readable_log(tmp_path):
    """kill -9 of drca-gcs (and its sitl-mock, same process group) mid-flight."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen([sys.executable, "-m", "gcs", "sim",
                             str(ROOT / "missions" / "scenario1_head_on.mission"),
                             "--log-dir", str(tmp_path), "--no-zenoh", "-v"], env=env,
                            cwd=tmp_path,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    assert proc.stderr is not None
    for line in proc.stderr:
        if "mission scenario1_head_on started" in line:
            break
    time.sleep(4.0)
    os.killpg(proc.pid, signal.SIGKILL)
    killed_ns = time.time_ns()
    proc.communicate(timeout=30)
    (path,) = tmp_path.glob("scenario1_head_on_networked_*.mcap")
    log = read_log(path)
    assert log.truncated and len(log.t_s) > 100
    last_ns = 0
    with open(path, "rb") as fh:                     # and the mcap library reads it as well
        with contextlib.suppress(McapError, EOFError, struct.error):
            for rec in StreamReader(fh).records:
                if isinstance(rec, Message):
                    last_ns = max(last_ns, rec.log_time)
    assert (killed_ns - last_ns) / 1e9 <= 1.0 + 0.2   # lost at most the 0.5 s flush + scheduling
