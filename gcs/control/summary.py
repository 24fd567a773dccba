"""The one run summary schema and event set: ``sim --lockstep``, ``sim`` (networked), ``run``.

Every run prints the same keys (docs/cli.md, a contract: keys are added, never renamed). A key a
kind of run has no value for is null: a lockstep run has no radio links, lost vehicles or loop
latency; the daemon does not time the avoidance call apart from its tick (``tick_p50_ms``);
``drca-gcs run`` on real vehicles has no true state to grade itself on (``true_*``: the
simulator's truth in a networked ``sim``, the model itself in lockstep).
"""

from __future__ import annotations

from typing import Any

#: Every key of a run summary, in print order.
SUMMARY_KEYS: tuple[str, ...] = (
    "mission", "vehicles", "duration_s", "completed", "collisions", "min_separation_m",
    "min_margin_m", "conflict_reentries", "max_speed_m_s", "log", "failed", "method",
    "compute_ms_mean", "compute_ms_median", "compute_ms_p99",
    "lost_vehicles", "velocity_alarms", "ticks", "overruns", "max_tick_ms",
    "jitter_p50_ms", "jitter_p99_ms", "tick_p50_ms", "tick_p99_ms",
    "mocap_to_setpoint_p50_ms", "mocap_to_setpoint_p99_ms", "prepare_p50_ms",
    "prepare_p99_ms", "rejected", "link_stats",
    "true_collisions", "true_min_separation_m", "belief_agrees_with_truth", "shard",
)


def run_summary(values: dict[str, Any]) -> dict[str, Any]:
    """``values`` as a summary: every key of SUMMARY_KEYS in order, null where not given.
    A key outside the schema is a bug in the caller (ValueError), not a new column."""
    unknown = set(values) - set(SUMMARY_KEYS)
    if unknown:
        raise ValueError(f"run summary: keys outside SUMMARY_KEYS: {sorted(unknown)}")
    return {key: values.get(key) for key in SUMMARY_KEYS}


#: Event kinds the controller logs (gcs.control.controller): every run, lockstep or networked.
EVENT_KINDS: frozenset[str] = frozenset({
    "mission_started", "arm", "takeoff", "land", "disarm", "conflict_entered", "conflict_left",
    "separation_below_d_sep", "run_finished"})

#: Event kinds only a run over radio links has (the daemon: gcs.app, gcs.daemon).
LINK_EVENT_KINDS: frozenset[str] = frozenset({
    "vehicle_frame", "statustext", "link_lost", "link_regained", "airborne", "armed",
    "disarmed", "mode_changed", "disarmed_after_landing", "command_failed", "failsafe",
    "unexpected_disarm", "unexpected_mode", "setpoint_gap", "velocity_monitor_alarm",
    "telemetry_refused", "setpoint_refused", "send_failed", "stopped_by_signal", "start_failed"})

#: Event kinds only the fleet service has (gcs.service), beside the two sets above.
SERVICE_EVENT_KINDS: frozenset[str] = frozenset({
    "vehicle_connected", "rejoined", "run_started", "operator_hold", "operator_land",
    "operator_estop", "service_stopped"})
