"""``drca-gcs serve``: the long-running fleet service (docs/daemon.md, "The fleet service")."""
