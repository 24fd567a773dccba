"""The simulator's true vehicle states, as a file: how a run is graded on truth, not on belief.

``sitl-mock --truth-log PATH`` writes it; the networked simulation reads it after the flight to
grade the run by where the vehicles really were (docs/sitl_mock.md). Pure, no I/O policy: the
writer takes an open binary file.

Layout: one JSON header line ``{"format": "drca-truth", "version": 1, "sys_id": [...],
"t0_unix_s": ..., "speedup": ...}`` (the wall clock at simulation time 0 and the simulation's
speed-up, so that the logs of simulators run side by side share one time axis; both optional)
then
records of float64 little-endian ``t_s, n_1, e_1, d_1, ..., n_N, e_N, d_N`` (simulation time,
true NED positions in the simulator's fleet frame). A record cut short by a kill is ignored.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import BinaryIO

import numpy as np

FORMAT, VERSION = "drca-truth", 1


@dataclass(frozen=True, slots=True)
class Truth:
    """A whole truth log: T records of N vehicles."""

    sys_id: tuple[int, ...]
    t_s: np.ndarray
    """(T,) simulation time [s]."""
    pos_ned_m: np.ndarray
    """(T, N, 3) true positions [m; NED, fleet frame]."""
    t0_unix_s: float | None = None
    """Wall clock (Unix time) at simulation time 0 [s]; None: not recorded."""
    speedup: float = 1.0
    """Simulation seconds per wall-clock second."""

    def unix_s(self) -> np.ndarray:
        """(T,) each record's wall-clock time [s] (needs ``t0_unix_s``)."""
        if self.t0_unix_s is None:
            raise ValueError("truth log: no t0_unix_s in its header")
        return np.asarray(self.t0_unix_s + self.t_s / self.speedup)


def write_header(out: BinaryIO, sys_ids: list[int], *, t0_unix_s: float | None = None,
                 speedup: float = 1.0) -> None:
    header: dict[str, object] = {"format": FORMAT, "version": VERSION,
                                 "sys_id": [int(s) for s in sys_ids], "speedup": speedup}
    if t0_unix_s is not None:
        header["t0_unix_s"] = t0_unix_s
    out.write(json.dumps(header).encode() + b"\n")


def write_record(out: BinaryIO, t_s: float, pos_ned_m: np.ndarray) -> None:
    row = np.concatenate(([t_s], np.asarray(pos_ned_m, dtype="<f8").ravel()))
    out.write(row.astype("<f8").tobytes())


def read_truth(data: bytes) -> Truth:
    """Parse a truth log; raises ValueError naming what is wrong with it."""
    head, sep, body = data.partition(b"\n")
    if not sep:
        raise ValueError("truth log: no header line")
    try:
        header = json.loads(head)
    except ValueError as exc:
        raise ValueError(f"truth log: header is not JSON: {exc}") from exc
    if not isinstance(header, dict) or header.get("format") != FORMAT \
            or header.get("version") != VERSION:
        raise ValueError(f"truth log: not a {FORMAT} v{VERSION} file")
    ids = tuple(int(s) for s in header["sys_id"])
    width = 1 + 3 * len(ids)
    rows = np.frombuffer(body[: len(body) // (8 * width) * 8 * width], dtype="<f8")
    rows = rows.reshape(-1, width)
    t0 = header.get("t0_unix_s")
    return Truth(ids, rows[:, 0].copy(), rows[:, 1:].reshape(-1, len(ids), 3).copy(),
                 None if t0 is None else float(t0), float(header.get("speedup", 1.0)))
