"""``[zenoh.auth]`` into a Zenoh 1.x session config (docs/service.md, gcs/auth_settings.py).

* user/password: ``transport/auth/usrpwd/{user,password,dictionary_file}``;
* TLS: ``transport/link/tls/{root_ca_certificate,listen_*,connect_*,enable_mtls}``;
* access control (a session that authenticates whoever connects): telemetry stays open to every
  connected session; the ``query`` of ``drca/<fleet>/cmd/**`` is denied to everyone but the
  operator subjects (user names, certificate common names); declaring a queryable or replying
  there is denied to every remote session, so nobody can pose as the service.

Zenoh resolves an allow rule and a deny rule matching the same message in favour of the allow
(``default_permission`` is ``allow`` here); tests/integration/test_zenoh_auth.py pins that.
"""

from __future__ import annotations

import json
from typing import Any

import zenoh

from gcs.auth_settings import ZenohAuthSettings

#: The operator commands' queryables live under this, below ``drca/<fleet>/``.
CMD_SEGMENT = "cmd"


def apply_auth(config: zenoh.Config, auth: ZenohAuthSettings, fleet: str) -> None:
    """Insert the authentication and access-control keys of ``auth`` into ``config``."""
    for key, value in auth_inserts(auth, fleet).items():
        config.insert_json5(key, json.dumps(value))


def auth_inserts(auth: ZenohAuthSettings, fleet: str) -> dict[str, Any]:
    """The Zenoh config keys (``a/b/c``) and values for ``auth`` (reads the password file)."""
    out: dict[str, Any] = {}
    if auth.user is not None:
        out["transport/auth/usrpwd/user"] = auth.user
        out["transport/auth/usrpwd/password"] = auth.password()
    if auth.users_file is not None:
        out["transport/auth/usrpwd/dictionary_file"] = str(auth.users_file)
    tls = "transport/link/tls"
    if auth.tls_root_ca_certificate is not None:
        out[f"{tls}/root_ca_certificate"] = str(auth.tls_root_ca_certificate)
    if auth.tls_certificate is not None and auth.tls_private_key is not None:
        for side in ("listen", "connect"):
            out[f"{tls}/{side}_certificate"] = str(auth.tls_certificate)
            out[f"{tls}/{side}_private_key"] = str(auth.tls_private_key)
    if auth.tls_enable_mtls:
        out[f"{tls}/enable_mtls"] = True
    if auth.guards_commands:
        out["access_control"] = access_control(auth, fleet)
    return out


def access_control(auth: ZenohAuthSettings, fleet: str) -> dict[str, Any]:
    """Zenoh ``access_control``: only operators may query ``drca/<fleet>/cmd/**``."""
    cmd_keys = [f"drca/{fleet}/{CMD_SEGMENT}/**", f"drca/{fleet}/{CMD_SEGMENT}"]
    rules: list[dict[str, Any]] = [
        {"id": "cmd-closed", "permission": "deny", "flows": ["ingress"],
         "messages": ["query", "declare_queryable", "reply"], "key_exprs": cmd_keys},
        {"id": "cmd-operators", "permission": "allow", "flows": ["ingress"],
         "messages": ["query"], "key_exprs": cmd_keys},
    ]
    subjects: list[dict[str, Any]] = [{"id": "everyone"}]
    operators: list[str] = []
    if users := auth.command_users():
        subjects.append({"id": "operator-users", "usernames": list(users)})
        operators.append("operator-users")
    if auth.operator_cert_common_names:
        subjects.append({"id": "operator-certs",
                         "cert_common_names": list(auth.operator_cert_common_names)})
        operators.append("operator-certs")
    policies: list[dict[str, Any]] = [{"rules": ["cmd-closed"], "subjects": ["everyone"]}]
    if operators:
        policies.append({"rules": ["cmd-operators"], "subjects": operators})
    return {"enabled": True, "default_permission": "allow", "rules": rules,
            "subjects": subjects, "policies": policies}
