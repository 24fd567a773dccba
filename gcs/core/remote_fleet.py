"""The other shards' vehicles: obstacles that every vehicle of this shard avoids (docs/sharding.md).

A shard is one daemon and the vehicles of its MAVLink network(s). Each publishes its vehicles'
fused states every tick; this table keeps, per remote vehicle (shard, system id), the newest
sample that passed the gate (finite, plausible, a separation in range, measured no later than
:data:`FUTURE_TOLERANCE_S` ahead of our clock). At a tick each remote vehicle is an obstacle at its
sampled position, moving at its sampled velocity, with the separation its own shard gave it grown
by the age of the sample as a stale vehicle's is (gcs.core.fleet_state): d_sep + 2 min(speed
age, cap), so the pair rule keeps d_sep from everywhere it may have gone since. A vehicle not
heard of for ``forget_s`` is dropped (its shard is gone; its autopilot's failsafe has it).

Each sample also carries the velocity its shard wants the vehicle to fly (v_d), so that the
barrier's deadlock breaking sees a blocked remote vehicle as blocked, and every shard orders a
border pair alike (:meth:`Obstacles.priority`: by shard id, then system id). With the row index
instead, each shard put its own vehicles first: both sides of a blocked border pair yielded, or
both waited for the other to step aside.

Pure numpy; times are Unix seconds given by the caller (shards share a clock: docs/sharding.md).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from gcs.core.plausibility import Plausibility

#: A sample measured later than this ahead of our clock is refused (clock skew, forgery) [s].
FUTURE_TOLERANCE_S = 0.5
#: A remote separation above this is refused as absurd [m].
MAX_REMOTE_D_SEP_M = 50.0


@dataclass(frozen=True, slots=True)
class Obstacles:
    """M remote vehicles as one tick sees them (rows)."""

    pos_ned_m: np.ndarray
    """(M, 3) sampled position [m; NED, fleet frame]."""
    vel_ned_m_s: np.ndarray
    """(M, 3) sampled velocity [m/s; NED]."""
    vel_des_ned_m_s: np.ndarray
    """(M, 3) the velocity its shard wanted it to fly (v_d) [m/s; NED]."""
    d_sep_m: np.ndarray
    """(M,) separation, grown by the sample's age [m]."""
    age_s: np.ndarray
    """(M,) now - the sample's measurement time [s]."""
    cooperating: np.ndarray
    """(M,) bool: its own shard flies it on DRCA setpoints (it does its half of every pair);
    otherwise (holding on its autopilot, landing, lost, ``drca => 0``) it does not maneuver."""
    shard: np.ndarray
    """(M,) str: the shard it belongs to."""
    sys_id: np.ndarray
    """(M,) its system id in that shard."""
    own_shard: str = ""
    """The shard that sees them (ours)."""

    def __len__(self) -> int:
        return len(self.d_sep_m)

    @staticmethod
    def none() -> Obstacles:
        return Obstacles(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0),
                         np.zeros(0), np.zeros(0, bool), np.zeros(0, str), np.zeros(0, np.int64))

    def priority(self, own_ids: np.ndarray) -> np.ndarray:
        """(N + M,) rank of our N vehicles, then these M, by (shard id, system id): the same
        order of any two vehicles in every shard."""
        names = np.concatenate((np.full(len(own_ids), self.own_shard), self.shard.astype(str)))
        ids = np.concatenate((np.asarray(own_ids, np.int64), self.sys_id))
        rank = np.empty(len(ids), np.int64)
        rank[np.lexsort((ids, names))] = np.arange(len(ids))
        return rank


@dataclass(slots=True)
class _ShardTable:
    """One remote shard's vehicles, rows sorted by system id."""

    ids: np.ndarray
    pos: np.ndarray
    vel: np.ndarray
    vel_des: np.ndarray
    d_sep: np.ndarray
    t_unix: np.ndarray
    coop: np.ndarray

    def columns(self) -> tuple[np.ndarray, ...]:
        return (self.ids, self.pos, self.vel, self.vel_des, self.d_sep, self.t_unix, self.coop)

    def rows(self, keep: np.ndarray) -> _ShardTable:
        return _ShardTable(*(column[keep] for column in self.columns()))


@dataclass(slots=True)
class RemoteStats:
    samples: int = 0
    """Vehicle samples accepted."""
    rejected_samples: int = 0
    """Vehicle samples refused by the gate (each costs that sample only)."""
    old_samples: int = 0
    """Samples older than the one kept (delivered out of order): ignored."""
    forgotten: int = 0
    """Remote vehicles dropped after ``forget_s`` unheard."""


@dataclass
class RemoteFleet:
    """The newest accepted state of every remote vehicle; see the module docstring."""

    forget_s: float = 30.0
    uncertainty_cap_m: float = 2.0
    own_shard: str = ""
    """Ours (for :meth:`Obstacles.priority`)."""
    plausibility: Plausibility = field(default_factory=Plausibility)
    stats: RemoteStats = field(default_factory=RemoteStats)
    _shards: dict[str, _ShardTable] = field(default_factory=dict)

    def __len__(self) -> int:
        return sum(len(t.ids) for t in self._shards.values())

    @property
    def shards(self) -> list[str]:
        return sorted(self._shards)

    def update(self, shard: str, sys_id: np.ndarray, pos_ned_m: np.ndarray,
               vel_ned_m_s: np.ndarray, vel_des_ned_m_s: np.ndarray, d_sep_m: np.ndarray,
               t_unix_s: np.ndarray, cooperating: np.ndarray, now_unix_s: float) -> int:
        """Take one message's samples of ``shard``'s vehicles; returns how many were accepted.

        Arrays are rows of samples: (K,), (K, 3), (K, 3), (K, 3), (K,), (K,), (K,). A sample
        refused by the gate leaves that vehicle's previous one in place; of two samples of one
        vehicle in a message the later row wins.
        """
        pos, vel = np.asarray(pos_ned_m, float), np.asarray(vel_ned_m_s, float)
        vel_des = np.asarray(vel_des_ned_m_s, float)
        d_sep, t = np.asarray(d_sep_m, float), np.asarray(t_unix_s, float)
        with np.errstate(all="ignore"):
            ok = (self.plausibility.sample_ok(pos, vel)
                  & self.plausibility.velocity_ok(vel_des) & np.isfinite(d_sep)
                  & (d_sep >= 0.0) & (d_sep <= MAX_REMOTE_D_SEP_M) & np.isfinite(t)
                  & (t <= now_unix_s + FUTURE_TOLERANCE_S))
        new = _ShardTable(np.asarray(sys_id, np.int64), pos, vel, vel_des, d_sep, t,
                          np.asarray(cooperating, bool))
        old = self._shards.get(shard)
        if ok.all() and self._replaces(old, new):       # the usual message: every vehicle again
            self._shards[shard] = new
            self.stats.samples += len(new.ids)
            return len(new.ids)
        self.stats.rejected_samples += int((~ok).sum())
        new = new.rows(ok)
        _, last = np.unique(new.ids[::-1], return_index=True)   # the later row of a duplicate
        new = new.rows(len(new.ids) - 1 - last)
        if old is not None:
            at = np.searchsorted(old.ids, new.ids)
            seen = (at < len(old.ids)) & (old.ids[np.minimum(at, len(old.ids) - 1)] == new.ids)
            older = np.zeros(len(new.ids), bool)
            older[seen] = new.t_unix[seen] < old.t_unix[at[seen]]
            self.stats.old_samples += int(older.sum())
            new = new.rows(~older)
            rest = old.rows(~np.isin(old.ids, new.ids))
            merged = _ShardTable(*(np.concatenate((a, b)) for a, b in zip(
                rest.columns(), new.columns(), strict=True)))
        else:
            merged = new
        self._shards[shard] = merged.rows(np.argsort(merged.ids, kind="stable"))
        self.stats.samples += len(new.ids)
        return len(new.ids)

    @staticmethod
    def _replaces(old: _ShardTable | None, new: _ShardTable) -> bool:
        """``new`` (all accepted) can simply replace ``old``: its ids strictly increasing (so
        unique and in the table's order) and, if ``old`` exists, the same ids, none older."""
        ids = new.ids
        if len(ids) > 1 and not bool((ids[1:] > ids[:-1]).all()):
            return False
        return old is None or (np.array_equal(old.ids, ids)
                               and not bool((new.t_unix < old.t_unix).any()))

    def obstacles(self, now_unix_s: float) -> Obstacles:
        """Every remote vehicle heard of within ``forget_s``, its separation grown by its age."""
        tables, names = [], []
        for shard in list(self._shards):
            table = self._shards[shard]
            live = now_unix_s - table.t_unix <= self.forget_s
            if not live.all():
                self.stats.forgotten += int((~live).sum())
                table = table.rows(live)
                if len(table.ids):
                    self._shards[shard] = table
                else:
                    del self._shards[shard]
                    continue
            tables.append(table)
            names.append(np.full(len(table.ids), shard))
        if not tables:
            return Obstacles.none()
        ids, pos, vel, vel_des, d_sep, t_unix, coop = (
            np.concatenate(column) for column in zip(*(t.columns() for t in tables), strict=True))
        age = np.maximum(now_unix_s - t_unix, 0.0)
        speed = np.linalg.norm(vel[:, :2], axis=1)
        growth = 2.0 * np.minimum(speed * age, self.uncertainty_cap_m)
        return Obstacles(pos, vel, vel_des, d_sep + growth, age, coop, np.concatenate(names),
                         ids, self.own_shard)


def nearest_m(pos_ned_m: np.ndarray, present: np.ndarray, obstacles: Obstacles,
              obstacle_present: np.ndarray) -> float:
    """Smallest horizontal distance between a present own vehicle and a present obstacle [m];
    inf if there is no such pair."""
    own = np.asarray(pos_ned_m)[np.asarray(present, bool), :2]
    other = obstacles.pos_ned_m[np.asarray(obstacle_present, bool), :2]
    if not len(own) or not len(other):
        return float("inf")
    # |a - b|^2 = |a|^2 + |b|^2 - 2 a.b, one matrix product for every pair; positions are
    # plausible (|x| <= 1 km), so the cancellation error is far below a millimetre
    d2 = (own * own).sum(1)[:, None] + (other * other).sum(1)[None, :] - 2.0 * own @ other.T
    return float(np.sqrt(max(float(d2.min()), 0.0)))
