"""The ACL, the credential files and the settings that use them (no network here; the real
router is tests/integration/test_access_control.py)."""

import json
import stat

import pytest
import zenoh

from vaeloco.credentials import exists, make
from vaeloco.shared.keys import SERVICES, Keys
from vaeloco.shared.zenoh_access import (
    IDENTITIES,
    USER,
    access_control,
    dictionary_file,
    identity_file,
    read_login,
)
from vaeloco.shared.zenoh_settings import ENV_CREDENTIALS, ZenohSettings, router_settings

KEYS = Keys("anymal_b")


def putters(key: str) -> set[str]:
    """The identities the ACL lets put on ``key``."""
    acl = access_control()
    rules = {r["id"]: r for r in acl["rules"]}
    out = set()
    for policy in acl["policies"]:
        for rule_id in policy["rules"]:
            rule = rules[rule_id]
            if (rule["flows"] == ["ingress"] and "put" in rule["messages"]
                    and any(zenoh.KeyExpr(k).intersects(zenoh.KeyExpr(key))
                            for k in rule["key_exprs"])):
                out.update(policy["subjects"])
    return out


def test_only_the_owner_puts_a_control_key():
    assert putters(KEYS.state) == {"sim"}
    assert putters(KEYS.plan) == putters(KEYS.latent) == {"planner"}
    assert putters(KEYS.command) == {"wbc"}
    assert putters(KEYS.gait) == {"operator"}
    for key in (KEYS.elbo, KEYS.event, KEYS.override):
        assert putters(key) == {"monitor"}
    for service in SERVICES:
        assert putters(KEYS.stats(service)) == putters(KEYS.error(service)) == {service}
        assert putters(KEYS.tick_done(service)) == {service}  # a lockstep ack is its own
    assert putters(KEYS.gait_set) == {USER, "scenario"}
    assert putters(KEYS.push) == {USER, "scenario"}  # the scenario's scripted push
    assert putters(KEYS.reset) == {USER}
    assert putters("vaeloco/anymal_b/sim/anything_else") == set()


def test_every_identity_has_a_subject_and_a_policy_and_the_default_is_deny():
    acl = access_control()
    assert acl["enabled"] and acl["default_permission"] == "deny"
    assert {s["id"] for s in acl["subjects"]} == set(IDENTITIES) == {*SERVICES, USER}
    assert all(s["usernames"] == [s["id"]] for s in acl["subjects"])
    assert {p["id"] for p in acl["policies"]} == set(IDENTITIES)
    ids = [r["id"] for r in acl["rules"]]
    assert len(ids) == len(set(ids))
    config = zenoh.Config()
    config.insert_json5("access_control", json.dumps(acl))  # zenoh accepts it


def test_credentials_are_private_random_and_consistent(tmp_path):
    make(tmp_path / "c", "tcp/127.0.0.1:7999", mount_path="/credentials")
    directory = tmp_path / "c"
    assert exists(directory)
    lines = dict(line.split(":", 1) for line in dictionary_file(directory).read_text().split())
    assert set(lines) == set(IDENTITIES)
    assert len(set(lines.values())) == len(IDENTITIES)
    for identity in IDENTITIES:
        path = identity_file(directory, identity)
        assert stat.S_IMODE(path.stat().st_mode) == 0o600
        assert read_login(directory, identity) == (identity, lines[identity])
        zenoh.Config.from_file(str(path))  # what zenoh-cli's --config reads
    user = json.loads(identity_file(directory, USER).read_text())
    assert user["mode"] == "client" and user["connect"]["endpoints"] == ["tcp/127.0.0.1:7999"]
    router = json.loads((directory / "router.json5").read_text())
    assert router["transport"]["auth"]["usrpwd"]["dictionary_file"] == \
        "/credentials/dictionary.txt"
    assert router["access_control"] == access_control()
    make(directory)  # again: fresh passwords
    assert read_login(directory, USER)[1] != lines[USER]


def test_settings_log_in_with_credentials_and_stay_open_without(tmp_path, monkeypatch):
    directory = make(tmp_path)
    monkeypatch.delenv(ENV_CREDENTIALS, raising=False)
    assert ZenohSettings.from_env().mode == "peer"
    assert ZenohSettings.from_env().to_config().get_json("transport/auth/usrpwd/user") == "null"
    settings = ZenohSettings.from_env(credentials=str(directory), user="wbc")
    assert settings.mode == "client"  # a client of the router, never a peer
    config = settings.to_config()
    assert json.loads(config.get_json("transport/auth/usrpwd/user")) == "wbc"
    assert json.loads(config.get_json("transport/auth/usrpwd/password")) == \
        read_login(directory, "wbc")[1]
    router = router_settings("tcp/127.0.0.1:7999", directory).to_config()
    assert json.loads(router.get_json("access_control/enabled")) is True
    assert json.loads(router.get_json("transport/auth/usrpwd/dictionary_file")) == \
        str(dictionary_file(directory).resolve())
    with pytest.raises(ValueError, match="not a peer"):
        ZenohSettings(mode="peer", credentials=directory)
    with pytest.raises(ValueError, match="unknown identity"):
        ZenohSettings(mode="client", credentials=directory, user="mallory").to_config()
    # A child's environment says whether to log in, so a parent's setting does not leak in.
    monkeypatch.setenv(ENV_CREDENTIALS, str(directory))
    assert ZenohSettings().as_env()[ENV_CREDENTIALS] == ""
    monkeypatch.setenv(ENV_CREDENTIALS, "")
    assert ZenohSettings.from_env().credentials is None


def test_router_json5_runs_a_router_that_refuses_strangers(tmp_path):
    """The zenohd configuration, loaded as zenoh loads it: the `user` login gets in, a session
    without one does not."""
    from vaeloco.launcher import free_port

    endpoint = f"tcp/127.0.0.1:{free_port()}"
    directory = make(tmp_path, endpoint)
    config = zenoh.Config.from_file(str(directory / "router.json5"))
    config.insert_json5("listen/endpoints", json.dumps([endpoint]))
    with zenoh.open(config):
        with zenoh.open(zenoh.Config.from_file(str(identity_file(directory, USER)))):
            pass
        with pytest.raises(zenoh.ZError):
            zenoh.open(ZenohSettings(mode="client", connect=(endpoint,), listen=()).to_config())
