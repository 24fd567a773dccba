"""Run-time ports come from below the kernel's ephemeral range, so a released port cannot be
handed out again as some client socket's source port before its user binds it."""
from __future__ import annotations

import socket

import pytest

from gcs.io import ports


def _ephemeral_low() -> int:
    return int(ports.EPHEMERAL_RANGE.read_text().split()[0])


@pytest.mark.parametrize(("draw", "kind", "n"),
                         [(ports.free_udp_port, socket.SOCK_DGRAM, 1),
                          (ports.free_tcp_port, socket.SOCK_STREAM, 1),
                          (lambda: ports.free_udp_ports(4), socket.SOCK_DGRAM, 4)])
def test_ports_are_drawn_below_the_ephemeral_range_and_are_free(draw, kind, n):
    drawn = {draw() for _ in range(50)}
    assert len(drawn) > 40                                  # random, not one fixed port
    for base in drawn:
        assert ports.LOWEST_PORT <= base and base + n - 1 < _ephemeral_low()
        for port in range(base, base + n):
            with socket.socket(socket.AF_INET, kind) as sock:
                sock.bind(("127.0.0.1", port))


def test_consecutive_ports_skip_a_run_that_has_one_taken(monkeypatch):
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as held:
        held.bind(("127.0.0.1", 0))
        low = held.getsockname()[1]
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as taken:
        taken.bind(("127.0.0.1", ports.LOWEST_PORT + 2))
        draws = iter([ports.LOWEST_PORT, ports.LOWEST_PORT + 3])
        monkeypatch.setattr(ports._rng, "randint", lambda a, b: next(draws))
        assert ports.free_udp_ports(4) == ports.LOWEST_PORT + 3
    assert low >= _ephemeral_low()          # what bind(0) gives lies inside the range


def test_no_free_run_is_an_error_naming_the_range(monkeypatch):
    monkeypatch.setattr(ports, "_bindable", lambda kind, host, run: False)
    with pytest.raises(OSError, match=r"no 3 consecutive free UDP ports on 127\.0\.0\.1 in 20000-"):
        ports.free_udp_ports(3)
