"""``[zenoh.auth]``: checked when the config loads (one line naming the key and the file), and
turned into Zenoh's own keys (tests/integration/test_zenoh_auth.py runs them on real sessions)."""

from __future__ import annotations

from pathlib import Path

import pytest

from gcs.auth_settings import ZenohAuthSettings
from gcs.errors import ConfigError
from gcs.io.zenoh_auth import auth_inserts
from gcs.io.zenoh_session import zenoh_config
from gcs.settings import ZenohSettings, load_settings


@pytest.fixture
def lab(tmp_path: Path) -> Path:
    (tmp_path / "users.txt").write_text("alice:pw1\nbob:pw2\n")
    (tmp_path / "alice.pw").write_text("pw1\n")
    (tmp_path / "ca.pem").write_text("-----BEGIN CERTIFICATE-----\n")
    (tmp_path / "me.pem").write_text("-----BEGIN CERTIFICATE-----\n")
    (tmp_path / "me.key").write_text("-----BEGIN PRIVATE KEY-----\n")
    return tmp_path


def _load(lab: Path, auth_toml: str) -> ZenohSettings:
    path = lab / "lab.toml"
    path.write_text(f'[gcs]\nlog_dir = "logs"\n\n[zenoh]\nenabled = true\n\n'
                    f'[zenoh.auth]\n{auth_toml}\n\n[[vehicle]]\nsystem_id = 1\n'
                    f'endpoint = "udpin:127.0.0.1:14550"\n')
    return load_settings(path).zenoh


def test_default_is_no_auth_and_no_access_control():
    assert auth_inserts(ZenohSettings().auth, "lab") == {}
    config = zenoh_config(ZenohSettings())
    assert config.get_json("transport/auth/usrpwd/user") == "null"
    assert '"enabled":false' in config.get_json("access_control")


def test_auth_table_loads_with_paths_relative_to_the_config(lab):
    zenoh = _load(lab, 'users_file = "users.txt"\noperators = ["alice"]\n'
                       'user = "alice"\npassword_file = "alice.pw"')
    assert zenoh.auth.users_file == lab / "users.txt"
    assert zenoh.auth.command_users() == ("alice",)
    inserts = auth_inserts(zenoh.auth, "lab")
    assert inserts["transport/auth/usrpwd/password"] == "pw1"
    assert inserts["transport/auth/usrpwd/dictionary_file"] == str(lab / "users.txt")
    assert "pw1" not in repr(zenoh)        # the settings hold the file, not the password


def test_access_control_lets_only_operators_query_commands(lab):
    auth = ZenohAuthSettings(users_file=lab / "users.txt", operators=("alice",))
    acl = auth_inserts(auth, "lab")["access_control"]
    assert acl["enabled"] and acl["default_permission"] == "allow"
    rules = {r["id"]: r for r in acl["rules"]}
    assert rules["cmd-closed"]["permission"] == "deny"
    assert rules["cmd-closed"]["key_exprs"] == ["drca/lab/cmd/**", "drca/lab/cmd"]
    assert rules["cmd-operators"]["messages"] == ["query"]
    subjects = {s["id"]: s for s in acl["subjects"]}
    assert subjects["operator-users"]["usernames"] == ["alice"]       # bob is no operator
    assert {"rules": ["cmd-operators"], "subjects": ["operator-users"]} in acl["policies"]
    assert ZenohAuthSettings(users_file=lab / "users.txt").command_users() == ("alice", "bob")


def test_tls_keys_go_to_both_link_sides(lab):
    auth = ZenohAuthSettings(tls_root_ca_certificate=lab / "ca.pem", tls_certificate=lab / "me.pem",
                             tls_private_key=lab / "me.key", tls_enable_mtls=True,
                             operator_cert_common_names=("op1",))
    inserts = auth_inserts(auth, "lab")
    tls = "transport/link/tls"
    assert inserts[f"{tls}/listen_certificate"] == inserts[f"{tls}/connect_certificate"] \
        == str(lab / "me.pem")
    assert inserts[f"{tls}/enable_mtls"] is True
    subjects = {s["id"]: s for s in inserts["access_control"]["subjects"]}
    assert subjects["operator-certs"]["cert_common_names"] == ["op1"]
    no_cn = ZenohAuthSettings(tls_root_ca_certificate=lab / "ca.pem",
                              tls_certificate=lab / "me.pem", tls_private_key=lab / "me.key",
                              tls_enable_mtls=True)
    assert "access_control" not in auth_inserts(no_cn, "lab")   # any CA-signed client commands


@pytest.mark.parametrize(("toml", "message"), [
    ('users_file = "nope.txt"', r"zenoh\.auth\.users_file: no such file: .*nope\.txt$"),
    ('user = "alice"', r"zenoh\.auth\.password_file: user and password_file go together$"),
    ('password_file = "alice.pw"', r"zenoh\.auth\.user: user and password_file go together$"),
    ('user = "a b"\npassword_file = "alice.pw"', r"zenoh\.auth\.user: letters, digits"),
    ('operators = ["alice"]', r"zenoh\.auth\.operators: needs users_file$"),
    ('users_file = "users.txt"\noperators = ["carol"]',
     r"zenoh\.auth\.operators\[1\]: 'carol' is not a user of .*users\.txt$"),
    ('tls_certificate = "me.pem"', r"zenoh\.auth\.tls_private_key: tls_certificate and"),
    ('tls_enable_mtls = true', r"zenoh\.auth\.tls_enable_mtls: needs tls_root_ca_certificate"),
    ('operator_cert_common_names = ["op1"]',
     r"zenoh\.auth\.operator_cert_common_names: needs tls_enable_mtls = true$"),
    ('password = "pw1"', r"zenoh\.auth\.password: unknown key \(known: operator_cert"),
])
def test_bad_auth_settings_are_one_line_naming_the_key(lab, toml, message):
    with pytest.raises(ConfigError, match=message) as err:
        _load(lab, toml)
    assert "\n" not in str(err.value) and str(err.value).startswith(str(lab / "lab.toml"))


@pytest.mark.parametrize(("text", "where"), [
    ("# ops\nalice:pw\n", ":1: expected user:password"),
    ("alice:pw\n\n", ":2: expected user:password"),
    ("alice\n", ":1: expected user:password"),
    ("", "names no user"),
])
def test_users_file_format_is_zenohs(lab, text, where):
    (lab / "users.txt").write_text(text)
    with pytest.raises(ConfigError, match=f"zenoh.auth.users_file: .*{where}"):
        ZenohAuthSettings(users_file=lab / "users.txt")


def test_empty_password_file_is_refused_when_the_session_opens(lab):
    (lab / "alice.pw").write_text("\n")
    auth = ZenohAuthSettings(user="alice", password_file=lab / "alice.pw")
    with pytest.raises(ConfigError, match=r"zenoh\.auth\.password_file: .*alice\.pw is empty"):
        auth_inserts(auth, "lab")
