"""Every mission flown in lockstep with each DRCA kernel, on the thesis's maneuver and on the
daemon's default barrier (gcs.settings.DAEMON_DRCA): the same flight, to 1e-9."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from gcs.checks import params_for_mission
from gcs.mission import load_mission
from gcs.settings import DAEMON_DRCA
from gcs.sim.lockstep import SimOptions, TickSample, run_lockstep

MISSIONS = sorted((Path(__file__).resolve().parents[2] / "missions").glob("*.mission"))


def _fly(path: Path, kernel: str, command_path: str, maneuver: str):
    mission = load_mission(path)
    overrides = DAEMON_DRCA if maneuver == "barrier" else {}
    params = dataclasses.replace(params_for_mission(mission, overrides), kernel=kernel)
    ticks: list[TickSample] = []
    summary = run_lockstep(mission, params, options=SimOptions(path=command_path,
                                                               observer=ticks.append))
    return summary, ticks


CASES = [(p, path, maneuver) for maneuver in ("all_turn_left", "barrier") for p in MISSIONS
         for path in ("velocity", "acceleration")
         if path == "velocity" or p.stem == "scenario4_four_vehicle"]


@pytest.mark.parametrize(("mission", "command_path", "maneuver"), CASES,
                         ids=[f"{p.stem}-{c}-{m}" for p, c, m in CASES])
def test_numba_kernel_flies_the_same_trajectories(mission, command_path, maneuver):
    ref, ref_ticks = _fly(mission, "numpy", command_path, maneuver)
    out, out_ticks = _fly(mission, "numba", command_path, maneuver)
    assert len(out_ticks) == len(ref_ticks) and out.duration_s == ref.duration_s
    assert (out.completed, out.collisions, out.conflict_reentries) == \
        (ref.completed, ref.collisions, ref.conflict_reentries)
    in_bound_ticks = 0
    for a, b in zip(ref_ticks, out_ticks, strict=True):
        np.testing.assert_allclose(b.pos_ned_m, a.pos_ned_m, rtol=0, atol=1e-9,
                                   err_msg=f"t = {a.t_s:.2f} s")
        np.testing.assert_allclose(b.vel_ned_m_s, a.vel_ned_m_s, rtol=0, atol=1e-9,
                                   err_msg=f"t = {a.t_s:.2f} s")
        np.testing.assert_array_equal(b.output.drca.mode, a.output.drca.mode)
        in_bound_ticks += int(a.output.drca.in_bound.any())
    assert in_bound_ticks > 0 or len(ref_ticks[0].pos_ned_m) == 1   # DRCA had work to do
