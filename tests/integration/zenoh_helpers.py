"""Test-side Zenoh: isolated sessions (no multicast, explicit 127.0.0.1 endpoints on run-time
ports, so two test runs on one machine never see each other) and a recording listener."""

from __future__ import annotations

import contextlib
import json
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import zenoh

from gcs.io.ports import free_tcp_port
from gcs.io.zenoh_session import Keys
from gcs.settings import ZenohSettings

FLEET = "test"
#: For tests that fly without telemetry: the default would listen on tcp/127.0.0.1:7447,
#: which tests never use (two runs at once would collide; tests/conftest.py holds it).
NO_ZENOH = ZenohSettings(enabled=False)


def endpoint() -> str:
    return f"tcp/127.0.0.1:{free_tcp_port()}"


def daemon_zenoh(*, listen: str | None = None, connect: str | None = None,
                 mode: str = "peer", rate_hz: float = 20.0) -> ZenohSettings:
    return ZenohSettings(enabled=True, fleet=FLEET, mode=mode, multicast_scouting=False,
                         listen=(listen,) if listen else (),
                         connect=(connect,) if connect else (), rate_hz=rate_hz)


def session_config(mode: str, *, listen: str | None = None,
                   connect: str | None = None) -> zenoh.Config:
    config = zenoh.Config()
    config.insert_json5("mode", json.dumps(mode))
    config.insert_json5("scouting/multicast/enabled", "false")
    config.insert_json5("listen/endpoints", json.dumps([listen] if listen else []))
    config.insert_json5("connect/endpoints", json.dumps([connect] if connect else []))
    return config


@dataclass
class Recording:
    """Samples as they arrived: (arrival monotonic s, key, decoded JSON)."""

    samples: list[tuple[float, str, Any]] = field(default_factory=list)
    liveliness: list[tuple[float, str, str]] = field(default_factory=list)
    lock: threading.Lock = field(default_factory=threading.Lock)

    def of(self, key: str) -> list[tuple[float, Any]]:
        with self.lock:
            return [(t, p) for t, k, p in self.samples if k == key]

    def alive(self, key: str) -> bool | None:
        """Last liveliness change of ``key``: True (PUT), False (DELETE), None (never seen)."""
        with self.lock:
            changes = [kind for _, k, kind in self.liveliness if k == key]
        return None if not changes else changes[-1] == "PUT"


@contextlib.contextmanager
def listener(mode: str, *, connect: str | None = None, listen: str | None = None,
             fleet: str = FLEET) -> Iterator[tuple[zenoh.Session, Recording]]:
    """A separate session recording everything under ``drca/<fleet>/`` and its tokens."""
    rec = Recording()
    keys = Keys(fleet)

    def on_sample(sample: zenoh.Sample) -> None:
        payload = json.loads(sample.payload.to_bytes())
        with rec.lock:
            rec.samples.append((time.monotonic(), str(sample.key_expr), payload))

    def on_token(sample: zenoh.Sample) -> None:
        with rec.lock:
            rec.liveliness.append((time.monotonic(), str(sample.key_expr),
                                   "PUT" if sample.kind == zenoh.SampleKind.PUT else "DELETE"))

    with zenoh.open(session_config(mode, connect=connect, listen=listen)) as session:
        session.declare_subscriber(keys.all, on_sample)
        session.liveliness().declare_subscriber(keys.all, on_token, history=True)
        yield session, rec


def query_status(session: zenoh.Session, fleet: str = FLEET,
                 timeout_s: float = 3.0) -> list[dict[str, Any]]:
    """Blocking ``status`` query (call it through asyncio.to_thread)."""
    replies = session.get(Keys(fleet).status, timeout=timeout_s)
    return [json.loads(r.ok.payload.to_bytes()) for r in replies if r.ok is not None]


def write_daemon_config(path: Path, ports: dict[int, int], mocap_port: int, log_dir: Path,
                        zenoh_table: ZenohSettings) -> Path:
    """A ``drca-gcs run`` TOML config for sitl-mock vehicles on ``ports``."""
    z = zenoh_table
    lines = [f'[gcs]\nlog_dir = "{log_dir}"\n', f'[mocap]\nlisten = "127.0.0.1:{mocap_port}"\n',
             f'[zenoh]\nenabled = true\nfleet = "{z.fleet}"\nmode = "{z.mode}"\n'
             f"connect = {json.dumps(list(z.connect))}\nlisten = {json.dumps(list(z.listen))}\n"
             f"multicast_scouting = false\nrate_hz = {z.rate_hz}\n"]
    lines += [f'[[vehicle]]\nsystem_id = {s}\nendpoint = "udpout:127.0.0.1:{p}"\n'
              for s, p in sorted(ports.items())]
    path.write_text("".join(lines))
    return path
