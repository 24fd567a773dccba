"""Free loopback ports for the endpoints that tests, benches and ``drca-gcs sim --networked``
open at run time.

A port is drawn at random from below the kernel's ephemeral range
(``/proc/sys/net/ipv4/ip_local_port_range``) and checked by binding it. A port the kernel
handed out by ``bind(0)`` lies inside that range, and once released it can be handed out again,
at once, as the source port of any client socket that connects or sends without binding (an
ArduPilot SITL ``udpclient:``, a TCP connect): a test saw the daemon's ``udpin:`` port taken so
between the draw and the bind. Below the range, only another process's explicit bind can take
it.
"""
from __future__ import annotations

import random
import socket
from pathlib import Path

LOWEST_PORT = 20000
EPHEMERAL_RANGE = Path("/proc/sys/net/ipv4/ip_local_port_range")
ATTEMPTS = 500

_rng = random.SystemRandom()


def _ephemeral_low() -> int:
    """The first port of the kernel's ephemeral range (32768 where it cannot be read)."""
    try:
        return int(EPHEMERAL_RANGE.read_text().split()[0])
    except (OSError, ValueError, IndexError):
        return 32768


def _bindable(kind: int, host: str, ports: range) -> bool:
    socks: list[socket.socket] = []
    try:
        for port in ports:
            sock = socket.socket(socket.AF_INET, kind)
            socks.append(sock)
            sock.bind((host, port))
        return True
    except OSError:
        return False
    finally:
        for sock in socks:
            sock.close()


def _free_ports(kind: int, n: int, host: str) -> int:
    top = max(_ephemeral_low(), LOWEST_PORT + 1000) - n
    for _ in range(ATTEMPTS):
        base = _rng.randint(LOWEST_PORT, top)
        if _bindable(kind, host, range(base, base + n)):
            return base
    name = "UDP" if kind == socket.SOCK_DGRAM else "TCP"
    raise OSError(f"no {n} consecutive free {name} ports on {host} in {LOWEST_PORT}-{top + n}")


def free_udp_port(host: str = "127.0.0.1") -> int:
    """A UDP port free right now (the caller binds it soon after)."""
    return _free_ports(socket.SOCK_DGRAM, 1, host)


def free_udp_ports(n: int, host: str = "127.0.0.1") -> int:
    """First of ``n`` consecutive UDP ports free right now (sitl-mock's base port scheme)."""
    return _free_ports(socket.SOCK_DGRAM, n, host)


def free_tcp_port(host: str = "127.0.0.1") -> int:
    """A TCP port free right now (the caller listens on it soon after)."""
    return _free_ports(socket.SOCK_STREAM, 1, host)
