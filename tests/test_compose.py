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
    assert "7447:7447" in services["router"]["ports"]
    assert "8000:8000" in services["router"]["ports"]
    assert sorted(set(services) - {"router"}) == sorted(launcher_services())


@pytest.mark.parametrize("service", launcher_services())
def test_each_container_runs_the_same_cli_command(service):
    spec = compose()["services"][service]
    command = [interpolate(t) for t in spec["command"]]
    assert command[:5] == ["vaeloco", "run", service, "--robot", "anymal_b"]
    assert options(command[5:]) == options(launcher_args()[service])
    # The CLI parses it exactly as `vaeloco run` does for the launcher (no unknown options).
    ctx = main.make_context("vaeloco", command[1:2], resilient_parsing=False)
    run = main.get_command(ctx, "run")
    run.make_context("run", command[2:], parent=ctx)
    assert spec["environment"]["VAELOCO_ZENOH_CONNECT"] == "tcp/router:7447"


def test_a_wrong_command_would_be_caught():
    ctx = main.make_context("vaeloco", ["run"])
    with pytest.raises(click.UsageError):
        main.get_command(ctx, "run").make_context("run", ["sim", "--no-such-flag"], parent=ctx)


def test_image_dependencies_are_the_projects_with_torchs_cpu_pin():
    """The image's dependency layer installs what docker/requirements.py prints (the real build
    is tests/integration/test_compose_up.py)."""
    printed = subprocess.run([sys.executable, str(ROOT / "docker" / "requirements.py")],
                             capture_output=True, text=True, check=True).stdout.split()
    assert "torch==2.13.0" in printed and any(p.startswith("mujoco") for p in printed)
    assert "docker/requirements.py" in (ROOT / "Dockerfile").read_text()
