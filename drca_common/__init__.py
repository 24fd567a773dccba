"""What the ground station and the vehicle emulators share, and nothing else.

Pure, no I/O: the quadrotor and double-integrator models (``dynamics``), the MAVLink codec
(``mavlink_codec``, pymavlink as a sans-I/O bytes <-> message codec) and the mocap datagram format
(``mocap_wire``). ``gcs`` and ``sitl_mock`` both import it; it imports neither (beyond the pure
``gcs.core`` constants), so the package graph runs one way: gcs never imports sitl_mock.
"""
