import pytest

from vaeloco.shared.keys import Keys, service_of
from vaeloco.shared.zenoh_settings import ENV_CONNECT, ENV_MODE, ZenohSettings, router_settings


def test_keys_name_the_owner_service():
    keys = Keys("anymal_b")
    assert keys.state == "vaeloco/anymal_b/sim/state"
    assert keys.gait_set == "vaeloco/anymal_b/operator/gait/set"
    assert keys.error("wbc") == "vaeloco/anymal_b/wbc/error"
    assert service_of(keys.command) == "wbc"
    assert service_of("other/thing") is None


@pytest.mark.parametrize("bad", ["", "a/b", "*", "robot$", "**"])
def test_robot_names_must_be_one_key_chunk(bad):
    with pytest.raises(ValueError):
        Keys(bad)


def test_settings_default_to_loopback_without_multicast(monkeypatch):
    monkeypatch.delenv(ENV_MODE, raising=False)
    monkeypatch.delenv(ENV_CONNECT, raising=False)
    settings = ZenohSettings.from_env()
    assert settings.connect == ("tcp/127.0.0.1:7447",)
    assert all("127.0.0.1" in ep for ep in settings.listen)
    config = settings.to_config().get_json("scouting/multicast/enabled")
    assert config == "false"


def test_flags_win_over_environment(monkeypatch):
    monkeypatch.setenv(ENV_CONNECT, "tcp/10.0.0.1:7447")
    monkeypatch.setenv(ENV_MODE, "client")
    assert ZenohSettings.from_env().connect == ("tcp/10.0.0.1:7447",)
    assert ZenohSettings.from_env().mode == "client"
    settings = ZenohSettings.from_env(connect="tcp/127.0.0.1:1234,tcp/127.0.0.1:1235")
    assert settings.connect == ("tcp/127.0.0.1:1234", "tcp/127.0.0.1:1235")


def test_unknown_mode_is_refused():
    with pytest.raises(ValueError, match="mode"):
        ZenohSettings(mode="mesh")


def test_router_listens_and_connects_nowhere():
    settings = router_settings("tcp/127.0.0.1:9999")
    assert settings.mode == "router" and settings.connect == ()
