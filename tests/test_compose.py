"""compose.yaml, checked statically (no Docker engine here): it parses, its services are the
launcher's, and each command is one the `vaeloco` CLI accepts."""

import re
import subprocess
import sys
from pathlib import Path

import click
import pytest
import yaml

from vaeloco.cli import main
from vaeloco.launcher import LaunchPlan

ROOT = Path(__file__).resolve().parents[1]


def compose() -> dict:
    return yaml.safe_load((ROOT / "compose.yaml").read_text())


def interpolate(token: str) -> str:
    """Docker compose's ${VAR:-default} with the default."""
    return re.sub(r"\$\{[A-Z_]+:-([^}]*)\}", r"\1", token)


RUN_SPECIFIC = {"--duration", "--file-name", "--out"}  # per run (launcher) or per volume (compose)


def launcher_args() -> dict[str, list[str]]:
    plan = LaunchPlan("anymal_b", duration_s=10.0, record_dir=Path("runs"), foxglove_port=8765)
    plan.build()
    return dict(plan.services)


def launcher_services() -> list[str]:
    return list(launcher_args())


def options(args: list[str]) -> dict[str, str]:
    pairs = {}
    for i, token in enumerate(args):
        if token.startswith("--"):
            value = args[i + 1] if i + 1 < len(args) and not args[i + 1].startswith("--") else ""
            pairs[token] = value
    return {k: v for k, v in pairs.items() if k not in RUN_SPECIFIC}


def test_compose_runs_the_launchers_services_behind_a_zenoh_router():
    services = compose()["services"]
    assert services["router"]["image"].startswith("eclipse/zenoh")
    assert services["router"]["ports"] == ["7447:7447"]  # no REST port: it would bypass the ACL
    assert sorted(set(services) - {"router"}) == sorted(launcher_services())


@pytest.mark.parametrize("service", launcher_services())
def test_each_container_runs_the_same_cli_command(service):
    spec = compose()["services"][service]
    command = [interpolate(t) for t in spec["command"]]
    assert command[:5] == ["vaeloco", "run", service, "--robot", "anymal_b"]
    assert options(command[5:]) == options(launcher_args()[service])
    # The CLI parses it exactly as `vaeloco run` does for the launcher (no unknown options).
    parse_run(command[2:])
    assert spec["environment"]["VAELOCO_ZENOH_CONNECT"] == "tcp/router:7447"
    assert spec["environment"]["VAELOCO_ZENOH_MODE"] == "client"


def test_every_container_logs_in_and_the_router_enforces_the_acl(tmp_path):
    """Each container sees the credentials folder at /credentials and logs in from it; the
    router's configuration is the one `vaeloco credentials make --mount-path /credentials`
    writes (the dictionary there, the generated ACL)."""
    from vaeloco.credentials import make
    from vaeloco.shared.zenoh_access import access_control

    services = compose()["services"]
    mount = "${VAELOCO_CREDENTIALS_DIR:-./credentials}:/credentials:ro"
    for name, spec in services.items():
        assert mount in spec["volumes"], name
        if name != "router":
            assert spec["environment"]["VAELOCO_CREDENTIALS"] == "/credentials", name
    assert services["router"]["command"] == ["-c", "/credentials/router.json5"]
    router = yaml.safe_load((make(tmp_path, mount_path="/credentials") / "router.json5")
                            .read_text())  # JSON, which YAML reads
    assert router["transport"]["auth"]["usrpwd"]["dictionary_file"] == \
        "/credentials/dictionary.txt"
    assert router["access_control"] == access_control()
    offline = yaml.safe_load((ROOT / "compose.offline.yaml").read_text())["services"]
    assert offline["local-router"]["command"][-2:] == ["--credentials", "/credentials"]
    assert mount in offline["local-router"]["volumes"]
    assert offline["local-foxglove"]["environment"]["VAELOCO_CREDENTIALS"] == "/credentials"


def parse_run(argv: list[str]) -> click.Context:
    """Parse ``vaeloco run <service> <options>`` down to the service's own options."""
    ctx = main.make_context("vaeloco", ["run"])
    run = main.get_command(ctx, "run")
    run_ctx = run.make_context("run", list(argv), parent=ctx)
    service = run.get_command(run_ctx, argv[0])
    if service is None:
        raise click.UsageError(f"no service {argv[0]!r}")
    return service.make_context(argv[0], list(argv[1:]), parent=run_ctx)


def test_a_wrong_command_would_be_caught():
    with pytest.raises(click.UsageError):
        parse_run(["sim", "--no-such-flag"])
    with pytest.raises(click.UsageError):  # an option of another service
        parse_run(["sim", "--planner-mode", "vae"])
    with pytest.raises(click.UsageError):
        parse_run(["simulator"])
    assert parse_run(["planner", "--planner-mode", "vae"]).params["planner_mode"] == "vae"


def test_image_dependencies_are_the_projects_with_torchs_cpu_pin():
    """The image's dependency layer installs what docker/requirements.py prints (the real build
    is tests/integration/test_compose_up.py)."""
    printed = subprocess.run([sys.executable, str(ROOT / "docker" / "requirements.py")],
                             capture_output=True, text=True, check=True).stdout.split()
    assert "torch==2.13.0" in printed and any(p.startswith("mujoco") for p in printed)
    assert "docker/requirements.py" in (ROOT / "Dockerfile").read_text()


def test_the_planners_deviations_come_from_the_environment_compose_passes(monkeypatch):
    """compose passes each of our deviations as an empty-by-default variable: empty, the
    planner parses as with no option (off, like the launcher's default); set, `vaeloco run
    planner` takes it; the launcher's own services never inherit one."""
    from vaeloco.launcher import service_environment
    from vaeloco.services.planner.recipe import DEVIATION_ENVVARS

    environment = compose()["services"]["planner"]["environment"]
    command = [interpolate(t) for t in compose()["services"]["planner"]["command"]][2:]
    for variable in DEVIATION_ENVVARS.values():
        assert interpolate(environment[variable]) == "", variable
        monkeypatch.setenv(variable, "")
    defaults = parse_run(command).params
    assert not defaults["cadence_map"] and not defaults["stand_at_zero_amplitude"]
    assert defaults["joint_lead_s"] == 0.0 and defaults["twist_feedback_per_s"] == 0.0
    assert defaults["latent_cutoff_hz"] == 10.0  # the paper's (§IV-C)
    for variable, value in (("VAELOCO_CADENCE_MAP", "1"), ("VAELOCO_JOINT_LEAD_S", "0.015"),
                            ("VAELOCO_TWIST_FEEDBACK_PER_S", "1"),
                            ("VAELOCO_STAND_AT_ZERO_AMPLITUDE", "1"),
                            ("VAELOCO_LATENT_CUTOFF_HZ", "40")):
        monkeypatch.setenv(variable, value)
    params = parse_run(command).params
    assert params["cadence_map"] and params["stand_at_zero_amplitude"]
    assert params["joint_lead_s"] == 0.015 and params["twist_feedback_per_s"] == 1.0
    assert params["latent_cutoff_hz"] == 40.0
    monkeypatch.setenv("VAELOCO_TWIST_FEEDBACK_PER_S", "50")  # out of range: a usage error
    with pytest.raises(click.BadParameter):
        parse_run(command)
    assert not set(DEVIATION_ENVVARS.values()) & set(service_environment({}))
    for other in ("up", "evaluate"):  # only the service reads them
        assert all(p.envvar is None for p in main.get_command(None, other).params
                   if p.name in DEVIATION_ENVVARS)
