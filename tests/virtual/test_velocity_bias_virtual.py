"""The velocity bias against a mock autopilot whose estimate is turned (sitl-mock
--heading-error: PX4 SIH's 20-40 deg on GPS, docs/autopilots.md#velocity-bias), in virtual time.

Two GPS vehicles fly head-on on their own telemetry (no mocap) with the daemon's DRCA (the
barrier) and tests/sitl's margins, each estimate turned by -35 deg (both negative, as the two
PX4s measured: each drifts back towards the line DRCA's left turn leaves). Flown on the
reported velocity, DRCA's prediction misses how the positions move, and the vehicles come well
inside the separation it aims for (d_sep + 2 telemetry_error_m between the estimates), in truth
too: 1.343 m believed, 1.369 m true for d_sep 1.5. With the bias they keep it (2.380 / 2.403 m),
and the vehicles still end where they were sent: the setpoints reach them in their estimates'
terms.
"""

from __future__ import annotations

import asyncio

import numpy as np
import pytest

from gcs.core.params import DrcaParams
from gcs.log.flightlog import read_log
from gcs.settings import DAEMON_DRCA, FleetSettings
from gcs.sim.networked import SIM_HOME
from tests.virtual.memory_sitl import MemorySitl
from tests.virtual.test_daemon_virtual import FAST_START, TICK_S, Flight, _fly
from tests.virtual.virtual_loop import virtual_time

pytestmark = [pytest.mark.timeout(120)]

D_SEP_M, ERROR_M = 1.5, 0.4        # tests/sitl's GPS flights
AIM_M = D_SEP_M + 2 * ERROR_M
HEAD_ON = """\
vehicle 1, start => (-7, 0);
vehicle 2, start => (7, 0);
takeoff 1, alt => 1.0;
takeoff 2, alt => 1.0;
barrier;
goto 1, (7, 0), speed => 1.0;
goto 2, (-7, 0), speed => 1.0;
arrive 1, timeout => 40;
arrive 2, timeout => 40;
barrier;
land 1;
land 2;
"""
TURNED = ("--heading-error", "1:-35", "--heading-error", "2:-35")


async def _head_on(tmp_path, tau_s: float) -> tuple[dict, float, np.ndarray]:
    """(summary, true minimum separation while both fly [m], true end positions (2, 2))."""
    seps: list[float] = []

    async def truth(sitl: MemorySitl, flight: Flight) -> None:
        while True:
            p = [np.asarray(v.flight.pos) for v in sitl.vehicles]
            if min(-p[0][2], -p[1][2]) > 0.5:
                seps.append(float(np.linalg.norm(p[0][:2] - p[1][:2])))
            ends[:] = [x[:2] for x in p]
            await asyncio.sleep(TICK_S)

    ends = np.zeros((2, 2))
    tmp_path.mkdir()
    flight, _ = await _fly(tmp_path, HEAD_ON, flags=(*FAST_START, *TURNED), during=truth,
                           settings={"drca": DrcaParams(**DAEMON_DRCA, d_sep_m=D_SEP_M),
                                     "fleet": FleetSettings(origin=SIM_HOME,
                                                            telemetry_error_m=ERROR_M,
                                                            velocity_bias_tau_s=tau_s)})
    return flight.summary, min(seps), ends.copy()


@virtual_time
async def test_a_turned_estimate_is_flown_on_the_velocity_its_position_follows(tmp_path):
    off, true_off, _ = await _head_on(tmp_path / "off", 0.0)
    on, true_on, ends = await _head_on(tmp_path / "on", 1.0)
    print(f"bias off: believed {off['min_separation_m']:.3f} m, true {true_off:.3f} m; "
          f"on: believed {on['min_separation_m']:.3f} m, true {true_on:.3f} m")
    # the mock reproduces the failure the bias is for: well inside the aim, in truth too
    assert off["min_separation_m"] < AIM_M - 0.3 and true_off < AIM_M - 0.3, off
    assert on["completed"] and on["collisions"] == 0, on
    assert on["min_separation_m"] >= AIM_M - 0.1 and true_on >= D_SEP_M + 0.25, on
    # flown in the estimates' terms, the vehicles still end at the other's start
    np.testing.assert_allclose(ends, [[7.0, 0.0], [-7.0, 0.0]], atol=0.6)
    # and the operator is told, at most once a second per vehicle
    events = [e for e in read_log(tmp_path / "on" / "r.mcap").events
              if e["kind"] == "velocity_bias"]
    assert {e["vehicle"] for e in events} == {1, 2}
    assert all(np.hypot(*e["applied_ne_m_s"]) > 0.2 for e in events)
    for vehicle in (1, 2):
        times = np.array([e["t_s"] for e in events if e["vehicle"] == vehicle])
        assert (np.diff(times) >= 1.0 - 1e-9).all(), times
