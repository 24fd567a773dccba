"""The control tick shared by the daemon and the simulation (pure: core + mission, no I/O)."""
