"""``[zenoh.auth]``: who may connect to the service's Zenoh session and who may command it
(docs/config.md, docs/service.md).

Two independent Zenoh mechanisms, either or both:

* **user/password** (Zenoh ``transport.auth.usrpwd``). The service names a ``users_file`` of
  ``user:password`` lines: every session that connects to it must present one of them, or it is
  not let in at all. A client names its own ``user`` and a ``password_file``.
* **TLS with client certificates** (Zenoh ``transport.link.tls``, ``enable_mtls``). Listen and
  connect on ``tls/HOST:PORT`` endpoints; with ``tls_enable_mtls`` the service accepts only
  clients whose certificate the ``tls_root_ca_certificate`` signed.

A session whose settings name who may command (``users_file``, ``operator_cert_common_names``)
also turns on Zenoh's access control: queries on ``drca/<fleet>/cmd/**`` are let in only from
the ``operators`` (user names; default every user of ``users_file``) and the
``operator_cert_common_names``; everyone else still sees telemetry. With mTLS and no common
names, every certificate the CA signed may command. Passwords are read from their files when
the session opens, never kept in the settings (their repr is logged).
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass
from pathlib import Path

from gcs.errors import ConfigError

_USER_RE = re.compile(r"[A-Za-z0-9_.@-]+", re.ASCII)
PREFIX = "zenoh.auth"


@dataclass(frozen=True, slots=True)
class ZenohAuthSettings:
    """Zenoh authentication and command authorisation; all off by default (loopback only)."""

    user: str | None = None
    """User name this process presents when it connects (needs ``password_file``)."""
    password_file: Path | None = None
    """File whose first line is ``user``'s password (keep it mode 0600)."""
    users_file: Path | None = None
    """Service side: ``user:password`` lines; every session connecting here must be one."""
    operators: tuple[str, ...] = ()
    """Users of ``users_file`` allowed to command (``drca/<fleet>/cmd/**``); empty: all."""
    tls_root_ca_certificate: Path | None = None
    """PEM CA that signs the service's and the clients' certificates."""
    tls_certificate: Path | None = None
    """PEM certificate of this process (listening and, with mTLS, connecting)."""
    tls_private_key: Path | None = None
    """PEM private key of ``tls_certificate``."""
    tls_enable_mtls: bool = False
    """Client certificates on ``tls/`` links: a listener requires one signed by the root CA,
    a connecting session presents ``tls_certificate`` (both sides set it)."""
    operator_cert_common_names: tuple[str, ...] = ()
    """Client certificate common names (CN) allowed to command."""

    def __post_init__(self) -> None:
        for name in ("password_file", "users_file", "tls_root_ca_certificate",
                     "tls_certificate", "tls_private_key"):
            _check_readable(getattr(self, name), name)
        if (self.user is None) != (self.password_file is None):
            raise ConfigError(f"{PREFIX}.{'password_file' if self.user else 'user'}: "
                              "user and password_file go together")
        for i, who in enumerate((self.user, *self.operators)):
            if who is not None and not _USER_RE.fullmatch(who):
                key = "user" if i == 0 else f"operators[{i}]"
                raise ConfigError(f"{PREFIX}.{key}: letters, digits and _ . @ - only, "
                                  f"got {who!r}")
        if (self.tls_certificate is None) != (self.tls_private_key is None):
            missing = "tls_private_key" if self.tls_certificate else "tls_certificate"
            raise ConfigError(f"{PREFIX}.{missing}: tls_certificate and tls_private_key "
                              "go together")
        if self.tls_enable_mtls and (self.tls_root_ca_certificate is None
                                     or self.tls_certificate is None):
            raise ConfigError(f"{PREFIX}.tls_enable_mtls: needs tls_root_ca_certificate, "
                              "tls_certificate and tls_private_key")
        if self.operator_cert_common_names and not self.tls_enable_mtls:
            raise ConfigError(f"{PREFIX}.operator_cert_common_names: needs "
                              "tls_enable_mtls = true")
        if self.operators and self.users_file is None:
            raise ConfigError(f"{PREFIX}.operators: needs users_file")
        if self.users_file is not None:
            known = set(read_users(self.users_file))
            for i, name in enumerate(self.operators, 1):
                if name not in known:
                    raise ConfigError(f"{PREFIX}.operators[{i}]: {name!r} is not a user of "
                                      f"{self.users_file}")

    @property
    def enabled(self) -> bool:
        """Anything set at all (the default is no authentication)."""
        return self != ZenohAuthSettings()

    @property
    def guards_commands(self) -> bool:
        """True when these settings name who may command (``users_file``, operator CNs): the
        session then runs the access control of ``cmd/**``."""
        return self.users_file is not None or bool(self.operator_cert_common_names)

    def command_users(self) -> tuple[str, ...]:
        """User names that may query ``cmd/**``: ``operators``, else every user."""
        if self.operators or self.users_file is None:
            return self.operators
        return tuple(read_users(self.users_file))

    def password(self) -> str | None:
        """``user``'s password, read now from ``password_file``."""
        if self.password_file is None:
            return None
        text = _read(self.password_file, "password_file")
        password = text.splitlines()[0].strip() if text.strip() else ""
        if not password:
            raise ConfigError(f"{PREFIX}.password_file: {self.password_file} is empty")
        return password


def read_users(path: Path) -> list[str]:
    """The user names of a ``user:password`` file, one a line (Zenoh takes no comments)."""
    users = []
    for n, line in enumerate(_read(path, "users_file").splitlines(), 1):
        user, sep, password = line.partition(":")
        if not sep or not _USER_RE.fullmatch(user) or not password:
            raise ConfigError(f"{PREFIX}.users_file: {path}:{n}: expected user:password")
        users.append(user)
    if not users:
        raise ConfigError(f"{PREFIX}.users_file: {path} names no user")
    return users


def _check_readable(path: Path | None, key: str) -> None:
    if path is None:
        return
    if not path.is_file():
        raise ConfigError(f"{PREFIX}.{key}: no such file: {path}")
    if not os.access(path, os.R_OK):
        raise ConfigError(f"{PREFIX}.{key}: {path} is not readable")


def _read(path: Path, key: str) -> str:
    try:
        return path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{PREFIX}.{key}: cannot read {path}: "
                          f"{getattr(exc, 'strerror', None) or exc}") from exc
