"""Mission executor: guidance law, sequencing, barriers, failure (pure; no event loop)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from gcs.errors import MissionParseError, MissionRuntimeError
from gcs.mission import Guidance, MissionExecutor, load_mission, parse_mission

MISSIONS_DIR = Path(__file__).resolve().parents[2] / "missions"
PATH = "x.mission"
DT_S = 0.02
S_MAX = 1.25


def executor(text: str, **kwargs: float) -> MissionExecutor:
    return MissionExecutor(parse_mission(text, PATH), s_max_m_s=kwargs.pop("s_max_m_s", S_MAX),
                           **kwargs)


class Sim:
    """Ideal vehicles for tests: the velocity equals v_d, the floor is down = 0."""

    def __init__(self, ex: MissionExecutor) -> None:
        self.ex = ex
        self.pos = np.array([[*v.start_ne_m, -v.start_alt_m] for v in ex.mission.vehicles])
        self.vel = np.zeros_like(self.pos)
        self.t_s = 0.0
        self.k = 0
        self.log: list[tuple[float, Guidance]] = []

    @property
    def on_ground(self) -> np.ndarray:
        return self.pos[:, 2] >= -1e-9

    def tick(self) -> Guidance:
        g = self.ex.tick(self.t_s, self.pos, self.vel, self.on_ground)
        self.log.append((self.t_s, g))
        self.vel = np.array(g.vel_des_ned_m_s)
        self.pos = self.pos + self.vel * DT_S
        self.pos[:, 2] = np.minimum(self.pos[:, 2], 0.0)
        self.k += 1
        self.t_s = self.k * DT_S
        return g

    def run_until(self, done, max_s: float = 200.0) -> Guidance:
        while self.t_s <= max_s:
            g = self.tick()
            if done(g):
                return g
        raise AssertionError("condition never held")

    def actions(self) -> list[tuple[float, int, str]]:
        return [(round(t, 6), i, a) for t, g in self.log for i, a in g.actions]


def ticks_at(ex: MissionExecutor, t_s: float, pos, on_ground=None) -> Guidance:
    pos = np.asarray(pos, dtype=float)
    ground = pos[:, 2] >= 0.0 if on_ground is None else np.asarray(on_ground)
    return ex.tick(t_s, pos, np.zeros_like(pos), ground)


AIR = "vehicle 1, start => (0, 0), alt => 1;\n"          # airborne from the start, no takeoff
AIR2 = AIR + "vehicle 2, start => (0, 10), alt => 1;\n"


# -- takeoff and land -------------------------------------------------------------------------
def test_takeoff_arms_climbs_at_speed_then_holds() -> None:
    ex = executor("vehicle 1, start => (2, 3);\ntakeoff 1, alt => 1.0;\nhover 1, 5;\n")
    g = ticks_at(ex, 0.0, [[2, 3, 0]])
    assert g.actions == ((0, "arm"), (0, "takeoff")) and g.phase == ("takeoff",)
    assert g.vel_des_ned_m_s[0] == pytest.approx([0, 0, -0.5])   # climb at the default 0.5 m/s
    assert g.carrot_ned_m[0] == pytest.approx([2, 3, -1])
    g = ticks_at(ex, 1.0, [[2.1, 3, -0.5]])
    assert g.phase == ("takeoff",) and g.actions == ()
    assert g.vel_des_ned_m_s[0] == pytest.approx([-0.1, 0, -0.5])  # holds (north, east)
    g = ticks_at(ex, 1.9, [[2, 3, -0.96]])                          # within 0.05 m: done
    assert g.phase == ("hover",)
    assert g.vel_des_ned_m_s[0] == pytest.approx([0, 0, -0.04])    # P-law on the altitude


def test_takeoff_needs_to_be_off_the_ground() -> None:
    ex = executor("vehicle 1, start => (0, 0);\ntakeoff 1, alt => 0.04;\n")
    g = ticks_at(ex, 0.0, [[0, 0, 0]], on_ground=[True])
    assert g.phase == ("takeoff",)
    g = ticks_at(ex, 0.1, [[0, 0, -0.01]], on_ground=[False])
    assert g.phase == ("idle",) and g.completed


def test_takeoff_and_land_speeds_default_to_climb_speed_or_the_option() -> None:
    text = "vehicle 1, start => (0, 0);\ntakeoff 1, alt => 1;\n"
    g = ticks_at(executor(text, climb_speed_m_s=0.25), 0.0, [[0, 0, 0]])
    assert g.vel_des_ned_m_s[0, 2] == pytest.approx(-0.25)
    g = ticks_at(executor(text.replace("alt => 1", "alt => 1, speed => 0.8")), 0.0, [[0, 0, 0]])
    assert g.vel_des_ned_m_s[0, 2] == pytest.approx(-0.8)
    g = ticks_at(executor(AIR + "land 1, speed => 0.3;\n"), 0.0, [[0, 0, -1]])
    assert g.vel_des_ned_m_s[0, 2] == pytest.approx(0.3)


def test_land_descends_then_disarms_on_touchdown() -> None:
    ex = executor(AIR + "land 1;\n")
    g = ticks_at(ex, 0.0, [[0, 0, -1]])
    assert g.actions == ((0, "land"),) and g.phase == ("land",)
    assert g.vel_des_ned_m_s[0] == pytest.approx([0, 0, 0.5])
    g = ticks_at(ex, 1.0, [[0, 0, -0.5]])
    assert g.actions == () and g.phase == ("land",) and not g.completed
    assert g.carrot_ned_m[0, 2] == pytest.approx(-0.5)
    g = ticks_at(ex, 2.0, [[0, 0, 0]], on_ground=[True])
    assert g.actions == ((0, "disarm"),) and g.phase == ("ground",) and g.completed
    assert np.all(g.vel_des_ned_m_s == 0.0)


def test_touch_and_go_disarms_and_rearms() -> None:
    ex = executor("vehicle 1, start => (0, 0);\n"
                  "repeat 2 { takeoff 1, alt => 1; land 1; }\n")
    sim = Sim(ex)
    sim.run_until(lambda g: g.completed)
    events = [a for _, _, a in sim.actions()]
    assert events == ["arm", "takeoff", "land", "disarm", "arm", "takeoff", "land", "disarm"]


def test_ground_vehicle_without_commands_gets_zero_velocity() -> None:
    ex = executor("vehicle 1, start => (0, 0);\nvehicle 2, start => (9, 9);\nwait 2, 3;\n")
    g = ticks_at(ex, 0.0, [[0.2, 0, 0], [9, 9, 0]])
    assert g.phase == ("ground", "ground")
    assert np.all(g.vel_des_ned_m_s == 0.0)
    assert g.carrot_ned_m[0] == pytest.approx([0.2, 0, 0])  # on the ground it follows the vehicle
    assert not g.completed
    assert ticks_at(ex, 3.0, [[0.2, 0, 0], [9, 9, 0]]).completed


# -- goto, arrive, hover ----------------------------------------------------------------------
def test_carrot_moves_from_the_vehicle_to_the_waypoint_at_speed() -> None:
    ex = executor(AIR + "goto 1, (10, 0), speed => 0.8;\n")
    g = ticks_at(ex, 5.0, [[1, 0, -1]])                        # starts at the vehicle, at t = 5
    assert g.carrot_ned_m[0] == pytest.approx([1, 0, -1])
    assert g.vel_des_ned_m_s[0] == pytest.approx([0.8, 0, 0])
    g = ticks_at(ex, 7.5, [[2.8, 0.1, -1]])
    assert g.carrot_ned_m[0] == pytest.approx([3, 0, -1])      # 1 + 0.8 * 2.5
    # v_d = v_carrot + k_p (carrot - pos)
    assert g.vel_des_ned_m_s[0] == pytest.approx([0.8 + 0.2, -0.1, 0])
    assert g.phase == ("goto",)


def test_goto_completes_when_the_carrot_arrives_and_the_next_command_starts_that_tick() -> None:
    ex = executor(AIR + "goto 1, (2, 0), speed => 1;\nhover 1, 1;\n")
    ticks_at(ex, 0.0, [[0, 0, -1]])
    assert ticks_at(ex, 1.98, [[1.5, 0, -1]]).phase == ("goto",)
    g = ticks_at(ex, 2.0, [[1.6, 0, -1]])
    assert g.phase == ("hover",)
    assert g.carrot_ned_m[0] == pytest.approx([1.6, 0, -1])   # hover holds where the vehicle is
    assert ticks_at(ex, 2.98, [[1.6, 0, -1]]).phase == ("hover",)
    g = ticks_at(ex, 3.0, [[1.6, 0, -1]])
    assert g.phase == ("idle",) and g.completed


def test_horizontal_velocity_is_saturated_to_s_max() -> None:
    ex = executor(AIR + "goto 1, (100, 0), speed => 1;\n", k_p_1_s=2.0)
    ticks_at(ex, 0.0, [[0, 0, -1]])
    g = ticks_at(ex, 10.0, [[0, -3, -1.5]])
    v = g.vel_des_ned_m_s[0]
    assert np.hypot(v[0], v[1]) == pytest.approx(S_MAX)
    assert v[1] / v[0] == pytest.approx(6 / 21)                 # direction kept: (1 + 2*10, 2*3)
    assert v[2] == pytest.approx(0.5)   # 0.5 m too high: k_p * 0.5 = 1 m/s down, clipped


def test_goto_with_altitude_moves_the_carrot_in_3d() -> None:
    ex = executor(AIR + "goto 1, (3, 0, 5), speed => 1;\n")
    g = ticks_at(ex, 0.0, [[0, 0, -1]])
    assert g.vel_des_ned_m_s[0] == pytest.approx([0.6, 0, -0.8])
    g = ticks_at(ex, 2.5, [[1.5, 0, -3]])
    assert g.carrot_ned_m[0] == pytest.approx([1.5, 0, -3])
    assert ticks_at(ex, 5.0, [[3, 0, -5]]).completed


def test_goto_without_altitude_keeps_the_altitude_setpoint_not_the_measurement() -> None:
    ex = executor(AIR + "hover 1, 1;\ngoto 1, (5, 0), speed => 1;\n")
    ticks_at(ex, 0.0, [[0, 0, -1]])                 # setpoint: 1 m up
    g = ticks_at(ex, 1.0, [[0.2, 0, -0.9]])         # goto starts with the vehicle 10 cm low
    assert g.phase == ("goto",)
    assert g.carrot_ned_m[0] == pytest.approx([0.2, 0, -1])  # measured (n, e), setpoint alt
    assert g.vel_des_ned_m_s[0] == pytest.approx([1, 0, -0.1])


def test_arrive_waits_for_the_vehicle_itself() -> None:
    ex = executor(AIR + "goto 1, (2, 0), speed => 1;\narrive 1, timeout => 10;\nhover 1, 1;\n")
    ticks_at(ex, 0.0, [[0, 0, -1]])
    g = ticks_at(ex, 2.0, [[1.0, 0, -1]])      # carrot arrived, vehicle 1 m behind
    assert g.phase == ("goto",) and g.carrot_ned_m[0] == pytest.approx([2, 0, -1])
    assert g.vel_des_ned_m_s[0] == pytest.approx([1.0, 0, 0])  # pure P-law toward the waypoint
    assert ticks_at(ex, 3.0, [[1.69, 0, -1]]).phase == ("goto",)
    assert ticks_at(ex, 3.1, [[1.71, 0, -1]]).phase == ("hover",)   # within 0.3 m


@pytest.mark.parametrize(("option", "kwargs", "arrived"), [
    ("", {}, False), ("", {"arrive_radius_m": 0.5}, True), (", radius => 0.5", {}, True)])
def test_arrive_radius_option_and_executor_default(option: str, kwargs: dict[str, float],
                                                   arrived: bool) -> None:
    ex = executor(AIR + f"hover 1, 1;\narrive 1, timeout => 5{option};\nwait 1, 9;\n", **kwargs)
    ticks_at(ex, 0.0, [[0, 0, -1]])                  # the hover holds (0, 0, 1 m up)
    g = ticks_at(ex, 1.0, [[0.45, 0, -1]])           # arrive starts 0.45 m from it
    assert g.phase == (("hover",) if arrived else ("goto",))


def test_arrive_timeout_fails_the_mission_and_points_at_the_command() -> None:
    text = (AIR2 + "goto 1, (1, 0), speed => 1;\n"
            "  arrive 1, timeout => 3;\n"
            "goto 2, (0, 20), speed => 1;\n")
    ex = executor(text)
    pos = np.array([[0, 0, -1], [0, 10, -1]], dtype=float)
    ticks_at(ex, 0.0, pos)
    assert ticks_at(ex, 1.0, pos).phase == ("goto", "goto")   # goto done, arrive starts
    g = ticks_at(ex, 4.0, pos)                   # 3 s into the arrive: not yet
    assert g.failed is None
    g = ticks_at(ex, 4.02, pos + np.array([[0, 0, 0], [0, 4.02, 0]]))
    assert g.failed is not None
    assert g.failed.startswith(f"{PATH}:4:3: arrive timeout: vehicle 1 not within 0.3 m of "
                               "(north 1.00, east 0.00, alt 1.00) after 3 s")
    assert isinstance(ex.error, MissionRuntimeError) and str(ex.error) == g.failed
    assert g.phase == ("hover", "hover") and not g.completed
    # every airborne vehicle holds where it was at the failing tick, from now on
    g = ticks_at(ex, 10.0, pos + np.array([[0, 0, 0], [0, 4.5, 0]]))
    assert g.failed is not None and g.phase == ("hover", "hover")
    assert g.carrot_ned_m == pytest.approx(np.array([[0, 0, -1], [0, 14.02, -1]]))


def test_failure_lets_a_landing_vehicle_finish_and_disarm() -> None:
    ex = executor(AIR2 + "goto 1, (1, 0), speed => 1;\narrive 1, timeout => 1;\nland 2;\n")
    assert ticks_at(ex, 0.0, [[0, 0, -1], [0, 10, -1]]).actions == ((1, "land"),)
    ticks_at(ex, 1.0, [[0, 0, -1], [0, 10, -0.5]])
    g = ticks_at(ex, 2.5, [[0, 0, -1], [0, 10, -0.2]])
    assert g.failed is not None and g.phase == ("hover", "land")
    g = ticks_at(ex, 3.0, [[0, 0, -1], [0, 10, 0]], on_ground=[False, True])
    assert g.actions == ((1, "disarm"),) and g.phase == ("hover", "ground")


# -- script flow ------------------------------------------------------------------------------
def test_commands_to_different_vehicles_run_concurrently() -> None:
    ex = executor(AIR2 + "goto 1, (4, 0), speed => 1;\ngoto 2, (4, 10), speed => 0.5;\n")
    g = ticks_at(ex, 0.0, [[0, 0, -1], [0, 10, -1]])
    assert g.phase == ("goto", "goto")
    assert g.vel_des_ned_m_s[:, 0] == pytest.approx([1.0, 0.5])


def test_barrier_waits_for_every_vehicle_then_releases_on_the_same_tick() -> None:
    ex = executor(AIR2 + "hover 1, 5;\nhover 2, 1;\nbarrier;\nhover 2, 2;\n")
    pos = [[0, 0, -1], [0, 10, -1]]
    ticks_at(ex, 0.0, pos)
    assert ticks_at(ex, 3.0, pos).phase == ("hover", "idle")   # 2 is done, 1 is not
    g = ticks_at(ex, 5.0, pos)
    assert g.phase == ("idle", "hover")                        # barrier released at t = 5
    assert ticks_at(ex, 6.98, pos).phase == ("idle", "hover")
    assert ticks_at(ex, 7.0, pos).completed


def test_barrier_on_a_subset_ignores_the_others() -> None:
    ex = executor(AIR2 + "hover 1, 50;\nhover 2, 1;\nbarrier 2;\nhover 2, 1;\n")
    pos = [[0, 0, -1], [0, 10, -1]]
    ticks_at(ex, 0.0, pos)
    assert ticks_at(ex, 1.0, pos).phase == ("hover", "hover")  # second hover of 2 started
    assert ticks_at(ex, 2.0, pos).phase == ("hover", "idle")


def test_sleep_pauses_the_script_not_the_queues() -> None:
    ex = executor(AIR2 + "goto 1, (10, 0), speed => 1;\nsleep 2;\ngoto 2, (5, 10), speed => 1;\n")
    pos = [[0, 0, -1], [0, 10, -1]]
    g = ticks_at(ex, 10.0, pos)                # first tick: mission start is t = 10
    assert g.phase == ("goto", "idle")
    assert ticks_at(ex, 11.98, pos).phase == ("goto", "idle")
    g = ticks_at(ex, 12.0, pos)
    assert g.phase == ("goto", "goto")
    assert ex.t0_s == 10.0


def test_completed_only_when_plan_and_queues_are_done() -> None:
    ex = executor(AIR + "sleep 1;\nhover 1, 1;\n")
    pos = [[0, 0, -1]]
    assert not ticks_at(ex, 0.0, pos).completed
    assert not ticks_at(ex, 1.0, pos).completed   # sleep over, hover just started
    assert ticks_at(ex, 2.0, pos).completed


def test_idle_vehicle_holds_its_last_setpoint() -> None:
    ex = executor(AIR + "goto 1, (1, 0), speed => 1;\n")
    ticks_at(ex, 0.0, [[0, 0, -1]])
    g = ticks_at(ex, 5.0, [[1.2, 0.1, -1.1]])
    assert g.phase == ("idle",)
    assert g.carrot_ned_m[0] == pytest.approx([1, 0, -1])
    assert g.vel_des_ned_m_s[0] == pytest.approx([-0.2, -0.1, 0.1])


def test_zero_length_commands_chain_within_one_tick() -> None:
    ex = executor(AIR + "hover 1, 0;\ngoto 1, (0, 0), speed => 1;\nbarrier;\nhover 1, 0;\n")
    assert ticks_at(ex, 0.0, [[0, 0, -1]]).completed


# -- interface --------------------------------------------------------------------------------
def test_goto_faster_than_s_max_is_rejected_at_construction() -> None:
    mission = parse_mission(AIR + "goto 1, (5, 0), speed => 2;\n", PATH)
    with pytest.raises(MissionParseError, match=rf"^{PATH}:2:1: goto: speed 2 m/s exceeds "):
        MissionExecutor(mission, s_max_m_s=S_MAX)


@pytest.mark.parametrize("kwargs", [{"s_max_m_s": 0.0}, {"s_max_m_s": S_MAX, "k_p_1_s": -1.0},
                                    {"s_max_m_s": np.inf}, {"s_max_m_s": S_MAX,
                                                            "arrive_radius_m": 0.0}])
def test_bad_gains_are_rejected(kwargs: dict[str, float]) -> None:
    with pytest.raises(ValueError, match="must be finite and > 0"):
        MissionExecutor(parse_mission(AIR, PATH), **kwargs)


def test_inputs_are_checked() -> None:
    ex = executor(AIR2)
    pos = np.zeros((2, 3))
    with pytest.raises(ValueError, match=r"pos_ned_m must have shape \(2, 3\), got \(3,\)"):
        ex.tick(0.0, np.zeros(3), pos, np.zeros(2, bool))
    with pytest.raises(ValueError, match=r"on_ground must have shape \(2,\), got \(1,\)"):
        ex.tick(0.0, pos, pos, np.zeros(1, bool))
    with pytest.raises(ValueError, match="pos_ned_m must be finite"):
        ex.tick(0.0, np.full((2, 3), np.nan), pos, np.zeros(2, bool))
    ex.tick(1.0, pos, pos, np.zeros(2, bool))
    with pytest.raises(ValueError, match="time went backwards"):
        ex.tick(0.5, pos, pos, np.zeros(2, bool))


def test_guidance_arrays_are_read_only_and_inputs_untouched() -> None:
    ex = executor(AIR + "goto 1, (3, 0), speed => 1;\n")
    pos = np.array([[0.0, 0.0, -1.0]])
    before = pos.copy()
    g = ticks_at(ex, 0.0, pos)
    assert np.array_equal(pos, before)
    with pytest.raises(ValueError):
        g.vel_des_ned_m_s[0, 0] = 1.0
    assert ex.sys_ids == (1,) and ex.drca_enabled.tolist() == [True]


# -- whole missions ---------------------------------------------------------------------------
def fly(path: Path) -> Sim:
    sim = Sim(MissionExecutor(load_mission(path), s_max_m_s=S_MAX))
    g = sim.run_until(lambda g: g.completed or g.failed is not None, max_s=300.0)
    assert g.failed is None and g.completed
    return sim


@pytest.mark.parametrize("path", sorted(MISSIONS_DIR.glob("*.mission")), ids=lambda p: p.stem)
def test_every_mission_flies_to_completion_with_ideal_tracking(path: Path) -> None:
    sim = fly(path)
    n = len(sim.ex.sys_ids)
    events = sim.actions()
    for i in range(n):
        mine = [a for _, j, a in events if j == i]
        assert mine[:2] == ["arm", "takeoff"] and mine[-2:] == ["land", "disarm"]
    assert np.all(sim.on_ground)
    assert sim.log[-1][1].phase == ("ground",) * n


def test_scenario1_golden_timeline() -> None:
    sim = fly(MISSIONS_DIR / "scenario1_head_on.mission")
    # takeoff 0.95 m at 0.5 m/s (1.9 s), 14.14 m at 1 m/s, arrive, 1 m descent at 0.5 m/s
    land_t = [t for t, i, a in sim.actions() if a == "land"]
    assert land_t == pytest.approx([16.06, 16.06], abs=DT_S)
    assert sim.t_s == pytest.approx(18.08, abs=2 * DT_S)
    assert sim.pos[:, :2] == pytest.approx(np.array([[5, 5], [-5, -5]]), abs=0.01)


def test_execution_is_deterministic() -> None:
    a = fly(MISSIONS_DIR / "touch_and_go.mission")
    b = fly(MISSIONS_DIR / "touch_and_go.mission")
    assert len(a.log) == len(b.log)
    for (ta, ga), (tb, gb) in zip(a.log, b.log, strict=True):
        assert ta == tb and ga.phase == gb.phase and ga.actions == gb.actions
        assert np.array_equal(ga.vel_des_ned_m_s, gb.vel_des_ned_m_s)


def test_abandoned_vehicle_no_longer_blocks_barriers():
    from gcs.mission import MissionExecutor, parse_mission

    mission = parse_mission(
        "vehicle 1, start => (0, 0);\nvehicle 2, start => (10, 0);\n"
        "takeoff 1, alt => 1;\ntakeoff 2, alt => 1;\nbarrier;\n"
        "goto 1, (0, 5), speed => 1;\ngoto 2, (10, 5), speed => 1;\nbarrier;\n"
        "land 1;\nland 2;\n")
    ex = MissionExecutor(mission, s_max_m_s=1.25)
    pos = np.array([[0.0, 0.0, 0.0], [10.0, 0.0, 0.0]])
    ground = np.array([True, True])
    g = ex.tick(0.0, pos, np.zeros((2, 3)), ground)
    ex.abandon(2)
    pos = np.array([[0.0, 0.0, -1.0], [10.0, 0.0, 0.0]])
    phases = []
    for k in range(1, 400):
        g = ex.tick(k * 0.02, pos, np.zeros((2, 3)), np.array([False, True]))
        phases.append(g.phase[0])
        pos[0] += g.vel_des_ned_m_s[0] * 0.02
    assert "goto" in phases            # vehicle 1 went on without waiting for 2
    assert g.phase[1] in ("idle", "ground")   # no command of its own ran after abandon
