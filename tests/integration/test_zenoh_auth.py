"""Zenoh authentication of remote operators, with real sessions (docs/service.md).

A "service" session with ``[zenoh.auth]`` on declares the queryable ``drca/<fleet>/cmd/fly``
(and a telemetry queryable beside it); operators get their reply, a session without (or with
wrong) credentials cannot connect, and an authenticated non-operator sees telemetry but gets no
reply from ``cmd/**`` and cannot pose as the service there. Every session is built by our own
``zenoh_config`` (the code path of the daemon and the commands), multicast off, explicit
127.0.0.1 endpoints on ports chosen at run time.
"""

from __future__ import annotations

import contextlib
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import zenoh

from gcs.auth_settings import ZenohAuthSettings
from gcs.io.ports import free_tcp_port
from gcs.io.zenoh_session import zenoh_config
from gcs.settings import ZenohSettings

pytestmark = pytest.mark.integration

FLEET = "test"
CMD_KEY = f"drca/{FLEET}/cmd/fly"
STATUS_KEY = f"drca/{FLEET}/status"
QUERY_TIMEOUT_S = 1.0
#: Declarations travel asynchronously: a reply that must come is awaited up to this [s].
ROUTED_WITHIN_S = 10.0


def _settings(*, listen: str | None = None, connect: str | None = None,
              auth: ZenohAuthSettings | None = None) -> ZenohSettings:
    return ZenohSettings(enabled=True, fleet=FLEET, mode="client" if connect else "peer",
                         listen=(listen,) if listen else (), connect=(connect,) if connect else (),
                         multicast_scouting=False, connect_timeout_s=2.0,
                         auth=auth or ZenohAuthSettings())


@contextlib.contextmanager
def _session(settings: ZenohSettings) -> Iterator[zenoh.Session]:
    session = zenoh.open(zenoh_config(settings))
    try:
        yield session
    finally:
        session.close()


@contextlib.contextmanager
def _service(endpoint: str, auth: ZenohAuthSettings) -> Iterator[zenoh.Session]:
    """A peer listening on ``endpoint`` that answers ``cmd/fly`` and ``status``."""
    with _session(_settings(listen=endpoint, auth=auth)) as session:
        fly = session.declare_queryable(CMD_KEY, lambda q: q.reply(q.key_expr, b"accepted"))
        status = session.declare_queryable(STATUS_KEY, lambda q: q.reply(q.key_expr, b"idle"))
        try:
            yield session
        finally:
            fly.undeclare()
            status.undeclare()


def _replies(session: zenoh.Session, key: str) -> list[bytes]:
    out = []
    for reply in session.get(key, timeout=QUERY_TIMEOUT_S):
        if reply.ok is not None:
            out.append(reply.ok.payload.to_bytes())
    return out


def _eventually(session: zenoh.Session, key: str) -> list[bytes]:
    """The replies on ``key`` once there are any (a machine under load routes late)."""
    deadline = time.monotonic() + ROUTED_WITHIN_S
    while not (replies := _replies(session, key)) and time.monotonic() < deadline:
        time.sleep(0.1)
    return replies


def _cannot_connect(settings: ZenohSettings) -> None:
    with pytest.raises(zenoh.ZError, match="Unable to connect"):
        zenoh.open(zenoh_config(settings)).close()


# --- user/password -------------------------------------------------------------------------

@pytest.fixture
def users(tmp_path: Path) -> dict[str, Path]:
    (tmp_path / "users.txt").write_text("operator:s3cret\nviewer:look\n")
    files = {"users": tmp_path / "users.txt"}
    for name, password in (("operator", "s3cret"), ("viewer", "look"), ("wrong", "guess")):
        files[name] = tmp_path / f"{name}.password"
        files[name].write_text(password + "\n")
    return files


def _as(user: str, password_file: Path) -> ZenohAuthSettings:
    return ZenohAuthSettings(user=user, password_file=password_file)


def test_usrpwd_operator_commands_others_cannot(users):
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    service_auth = ZenohAuthSettings(users_file=users["users"], operators=("operator",))
    with _service(endpoint, service_auth):
        with _session(_settings(connect=endpoint, auth=_as("operator", users["operator"]))) as op:
            assert _eventually(op, CMD_KEY) == [b"accepted"]
            assert _replies(op, STATUS_KEY) == [b"idle"]
        with _session(_settings(connect=endpoint, auth=_as("viewer", users["viewer"]))) as viewer:
            assert _eventually(viewer, STATUS_KEY) == [b"idle"]   # telemetry stays open
            assert _replies(viewer, CMD_KEY) == []                # commands do not
        _cannot_connect(_settings(connect=endpoint))                            # no credentials
        _cannot_connect(_settings(connect=endpoint, auth=_as("operator", users["wrong"])))


def test_usrpwd_non_operator_cannot_pose_as_the_service(users):
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    service_auth = ZenohAuthSettings(users_file=users["users"], operators=("operator",))
    with _service(endpoint, service_auth), \
            _session(_settings(connect=endpoint, auth=_as("viewer", users["viewer"]))) as viewer, \
            _session(_settings(connect=endpoint, auth=_as("operator", users["operator"]))) as op:
        fake = viewer.declare_queryable(f"drca/{FLEET}/cmd/land",
                                        lambda q: q.reply(q.key_expr, b"fake"))
        control = viewer.declare_queryable(f"drca/{FLEET}/viewer/echo",
                                           lambda q: q.reply(q.key_expr, b"echo"))
        # the viewer's declarations do reach the operator (declared after the fake one) ...
        assert _eventually(op, f"drca/{FLEET}/viewer/echo") == [b"echo"]
        # ... but not the one under cmd/**
        assert _replies(op, f"drca/{FLEET}/cmd/land") == []
        fake.undeclare()
        control.undeclare()


def test_every_user_commands_when_no_operators_are_named(users):
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    with _service(endpoint, ZenohAuthSettings(users_file=users["users"])), \
            _session(_settings(connect=endpoint, auth=_as("viewer", users["viewer"]))) as viewer:
        assert _eventually(viewer, CMD_KEY) == [b"accepted"]


# --- TLS with client certificates ----------------------------------------------------------

def _openssl(*args: str, cwd: Path) -> None:
    subprocess.run(["openssl", *args], cwd=cwd, check=True, capture_output=True, timeout=30)


def _signed(cwd: Path, name: str, cn: str, *, san: str | None = None) -> None:
    _openssl("req", "-newkey", "rsa:2048", "-nodes", "-keyout", f"{name}.key", "-out",
             f"{name}.csr", "-subj", f"/CN={cn}", cwd=cwd)
    ext = cwd / f"{name}.ext"
    ext.write_text(f"subjectAltName={san}\n" if san else "basicConstraints=CA:FALSE\n")
    _openssl("x509", "-req", "-in", f"{name}.csr", "-CA", "ca.pem", "-CAkey", "ca.key",
             "-CAcreateserial", "-out", f"{name}.pem", "-days", "2", "-extfile", ext.name,
             cwd=cwd)


@pytest.fixture(scope="module")
def pki(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A CA, the service's certificate for 127.0.0.1, client certificates operator1, viewer."""
    cwd = tmp_path_factory.mktemp("pki")
    _openssl("req", "-x509", "-newkey", "rsa:2048", "-nodes", "-keyout", "ca.key", "-out",
             "ca.pem", "-days", "2", "-subj", "/CN=drca-test-ca", cwd=cwd)
    _signed(cwd, "service", "drca-gcs", san="IP:127.0.0.1")
    _signed(cwd, "operator1", "operator1")
    _signed(cwd, "viewer", "viewer")
    return cwd


def _tls(pki: Path, name: str | None, **kw: object) -> ZenohAuthSettings:
    certs = {} if name is None else {"tls_certificate": pki / f"{name}.pem",
                                     "tls_private_key": pki / f"{name}.key",
                                     "tls_enable_mtls": True}
    return ZenohAuthSettings(tls_root_ca_certificate=pki / "ca.pem", **certs, **kw)  # type: ignore[arg-type]


def test_mtls_operator_certificate_commands_others_cannot(pki):
    endpoint = f"tls/127.0.0.1:{free_tcp_port()}"
    service_auth = _tls(pki, "service", operator_cert_common_names=("operator1",))
    with _service(endpoint, service_auth):
        with _session(_settings(connect=endpoint, auth=_tls(pki, "operator1"))) as op:
            assert _eventually(op, CMD_KEY) == [b"accepted"]
        with _session(_settings(connect=endpoint, auth=_tls(pki, "viewer"))) as viewer:
            assert _eventually(viewer, STATUS_KEY) == [b"idle"]
            assert _replies(viewer, CMD_KEY) == []
        _cannot_connect(_settings(connect=endpoint, auth=_tls(pki, None)))   # no certificate
