"""conflict_entered / conflict_left (gcs.control.tick.ConflictEvents): one pair of events per
episode of conflict, however often the tick's flag flickers inside it, and a leave reported
only once the vehicle has been out of conflict for CONFLICT_CLEAR_S."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from gcs.control.tick import CONFLICT_CLEAR_S, ConflictEvents

TICK_S = 0.02
HOLD_TICKS = round(CONFLICT_CLEAR_S / TICK_S)


def _run(flags: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(T, N) conflict flags at 50 Hz -> (entered, left, reported), each (T, N)."""
    events = ConflictEvents(flags.shape[1])
    out = [(*events.update(k * TICK_S, row), events.reported.copy())
           for k, row in enumerate(flags)]
    return tuple(np.array(x) for x in zip(*out, strict=True))  # type: ignore[return-value]


def test_a_vehicle_flickering_at_the_tick_rate_enters_once_and_leaves_once_after_the_hold():
    flicker = np.arange(100) % 2 == 0               # 2 s in and out of conflict every tick
    flags = np.concatenate((flicker, np.zeros(50, bool)))[:, None]
    entered, left, _ = _run(flags)
    assert np.flatnonzero(entered[:, 0]).tolist() == [0]
    clear_from = 99                                  # the last tick in conflict is 98
    assert np.flatnonzero(left[:, 0]).tolist() == [clear_from + HOLD_TICKS]


def test_a_second_conflict_after_the_hold_is_a_second_pair_of_events():
    flags = np.zeros(3 * HOLD_TICKS + 10, bool)
    flags[:5] = True
    flags[5 + HOLD_TICKS + 2:5 + HOLD_TICKS + 4] = True
    entered, left, _ = _run(flags[:, None])
    assert np.flatnonzero(entered[:, 0]).tolist() == [0, 5 + HOLD_TICKS + 2]
    assert np.flatnonzero(left[:, 0]).tolist() == [5 + HOLD_TICKS, 2 * HOLD_TICKS + 9]


@settings(max_examples=200, deadline=None)
@given(st.integers(1, 4).flatmap(lambda n: st.lists(
    st.lists(st.booleans(), min_size=n, max_size=n), min_size=1, max_size=120)))
def test_events_alternate_and_a_leave_follows_a_full_hold_out_of_conflict(rows):
    flags = np.array(rows, bool)
    entered, left, reported = _run(flags)
    for v in range(flags.shape[1]):
        kinds = [("in" if entered[k, v] else "out") for k in range(len(flags))
                 if entered[k, v] or left[k, v]]
        assert kinds == ["in", "out"] * (len(kinds) // 2) + ["in"] * (len(kinds) % 2)
        for k in range(len(flags)):
            if flags[k, v]:                          # in conflict: reported so
                assert reported[k, v] and not left[k, v]
            clear_for = next((j for j in range(k + 1) if flags[k - j, v]), None)
            if left[k, v]:                           # the hold just completed
                assert clear_for == HOLD_TICKS + 1
            if clear_for is None or clear_for > HOLD_TICKS:
                assert not reported[k, v]            # clear long enough: no conflict reported
