"""One ``--model``: ``vaeloco up --model X`` hands X to every service that uses the VAE, and
each of them runs with it."""

from __future__ import annotations

import contextlib
from pathlib import Path

from click.testing import CliRunner

from vaeloco import launcher
from vaeloco.cli import main
from vaeloco.services.planner.recipe import Deviations
from vaeloco.shared.model_paths import ORIGINAL_MODEL

MODEL = ORIGINAL_MODEL  # any checkpoint other than the default


class FakeLauncher:
    """Records the plan instead of starting processes."""

    plans: list[launcher.LaunchPlan] = []

    def __init__(self, plan: launcher.LaunchPlan, port: int, verbose: bool = False) -> None:
        self.plan, self.endpoint = plan, f"tcp/127.0.0.1:{port}"
        FakeLauncher.plans.append(plan)

    @contextlib.contextmanager
    def running(self):
        yield self

    def supervise(self) -> int:
        return 0


def test_up_hands_the_model_to_planner_monitor_and_scenario(monkeypatch):
    monkeypatch.setattr(launcher, "Launcher", FakeLauncher)
    result = CliRunner().invoke(main, ["up", "--model", str(MODEL), "--port", "0",
                                       "--duration", "1"])
    assert result.exit_code == 0, result.output
    services = dict(FakeLauncher.plans[-1].services)
    for service in ("planner", "monitor", "scenario", "operator"):  # operator: its envelope
        args = services[service]
        assert args[args.index("--model") + 1] == str(MODEL), (service, args)
    assert "--model" not in services["sim"] + services["wbc"]


def test_run_monitor_and_planner_take_the_model(monkeypatch):
    seen: dict[str, object] = {}
    import vaeloco.services.monitor.node as monitor_node
    import vaeloco.services.planner.node as planner_node

    monkeypatch.setattr(monitor_node, "main", lambda robot, config: seen.update(monitor=config))
    monkeypatch.setattr(planner_node, "main",
                        lambda robot, mode, stand, model_path, recipe, deviations: seen.update(
                            planner=model_path, deviations=deviations))
    runner = CliRunner()
    for argv in (["run", "monitor", "--model", str(MODEL)],
                 ["run", "planner", "--planner-mode", "vae", "--model", str(MODEL),
                  "--joint-lead-s", "0.03", "--twist-feedback-per-s", "1",
                  "--stand-at-zero-amplitude"]):
        result = runner.invoke(main, argv)
        assert result.exit_code == 0, result.output
    assert Path(seen["monitor"].model_path) == MODEL
    assert Path(seen["planner"]) == MODEL
    assert seen["deviations"] == Deviations(joint_lead_s=0.03, twist_feedback_per_s=1.0,
                                            stand_at_zero_amplitude=True)
    refused = runner.invoke(main, ["run", "planner", "--planner-mode", "vae",
                                   "--joint-lead-s", "0.2"])
    assert refused.exit_code == 2 and "--joint-lead-s" in refused.output


def test_up_hands_the_deviations_to_the_planner_and_to_the_operator_only(monkeypatch):
    """The planner walks with them; the operator picks the envelope measured with them."""
    monkeypatch.setattr(launcher, "Launcher", FakeLauncher)
    result = CliRunner().invoke(main, ["up", "--recipe", "paper", "--joint-lead-s", "0.03",
                                       "--twist-feedback-per-s", "1",
                                       "--stand-at-zero-amplitude", "--port", "0",
                                       "--duration", "1"])
    assert result.exit_code == 0, result.output
    assert ("recipe paper + joint lead 30 ms + twist feedback 1/s + stance at amplitude 0"
            in result.output)
    services = dict(FakeLauncher.plans[-1].services)
    args = services["planner"]
    assert args[args.index("--joint-lead-s") + 1] == "0.03"
    assert args[args.index("--twist-feedback-per-s") + 1] == "1"
    assert "--stand-at-zero-amplitude" in args
    assert services["operator"][services["operator"].index("--recipe"):] == args[
        args.index("--recipe"):]  # the same recipe, deviations and model
    for option in ("--joint-lead-s", "--twist-feedback-per-s", "--stand-at-zero-amplitude"):
        assert not any(option in args for name, args in services.items()
                       if name not in ("planner", "operator"))


def test_up_hands_the_cadence_map_option_to_the_planner_only_when_there_is_one(monkeypatch,
                                                                                tmp_path):
    import json
    import shutil

    from vaeloco.shared.cadence_map import CadenceMap, cadence_map_path
    from vaeloco.shared.model_paths import file_sha256

    monkeypatch.setattr(launcher, "Launcher", FakeLauncher)
    model = tmp_path / "model.pt"
    shutil.copy(MODEL, model)
    argv = ["up", "--model", str(model), "--recipe", "paper", "--cadence-map", "--port", "0",
            "--duration", "1"]
    refused = CliRunner().invoke(main, argv)
    assert refused.exit_code == 2 and "calibrate-cadence" in refused.output
    cadence = CadenceMap((0.1, 0.5), (0.12, 0.45))
    cadence_map_path(model, "paper").write_text(
        json.dumps(cadence.to_json("paper", file_sha256(model))))
    result = CliRunner().invoke(main, argv)
    assert result.exit_code == 0, result.output
    assert "recipe paper + cadence map" in result.output
    services = dict(FakeLauncher.plans[-1].services)
    assert "--cadence-map" in services["planner"] and "--cadence-map" in services["operator"]
    assert not any("--cadence-map" in args for name, args in services.items()
                   if name not in ("planner", "operator"))


def test_services_get_mujoco_without_gl_unless_the_user_chose_one(monkeypatch):
    """No service renders: where vaeloco picked OSMesa itself, its services import MuJoCo
    without GL; a MUJOCO_GL the user set is passed on as it is."""
    import vaeloco
    from vaeloco.launcher import service_environment

    monkeypatch.setattr(vaeloco, "RENDERING_DEFAULTED", True)
    monkeypatch.setenv("MUJOCO_GL", "osmesa")
    assert service_environment({})["MUJOCO_GL"] == "disable"
    monkeypatch.setattr(vaeloco, "RENDERING_DEFAULTED", False)
    monkeypatch.setenv("MUJOCO_GL", "egl")
    assert service_environment({})["MUJOCO_GL"] == "egl"
