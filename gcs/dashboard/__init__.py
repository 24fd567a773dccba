"""``drca-gcs dashboard``: a live web view of a fleet's Zenoh telemetry (docs/telemetry.md)."""
