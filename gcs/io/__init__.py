"""Adapters between the ground station's core and the outside world (MAVLink, mocap, telemetry)."""
