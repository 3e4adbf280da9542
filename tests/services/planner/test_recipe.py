"""The VAE planner's deviations from the paper as one value: named, passed on the command line
and read back the same."""

import pytest
from click.testing import CliRunner

from vaeloco.cli import main
from vaeloco.services.planner.recipe import NO_DEVIATIONS, Deviations

ALL = Deviations(cadence_map=True, joint_lead_s=0.015, twist_feedback_per_s=1.0,
                 stand_at_zero_amplitude=True)


def test_labels_and_folder_suffixes_name_every_deviation_and_nothing_else():
    assert NO_DEVIATIONS.label("paper") == "paper" and NO_DEVIATIONS.folder_suffix() == ""
    assert NO_DEVIATIONS.planner_args() == []
    assert ALL.label("paper") == ("paper + cadence map + joint lead 15 ms + twist feedback 1/s "
                                  "+ stance at amplitude 0")
    assert ALL.folder_suffix() == "_cadence_lead15ms_twist1_stand0"
    cutoff = Deviations(latent_cutoff_hz=40.0)
    assert cutoff.label("paper") == "paper + latent cut-off 40 Hz"
    assert cutoff.folder_suffix() == "_cutoff40hz"
    assert Deviations(latent_cutoff_hz=10.0) == NO_DEVIATIONS  # the paper's cut-off


@pytest.mark.parametrize("service", ["planner", "operator"])  # operator: the envelope's file
@pytest.mark.parametrize("deviations", [NO_DEVIATIONS, ALL, Deviations(joint_lead_s=0.03),
                                        Deviations(twist_feedback_per_s=2.5),
                                        Deviations(latent_cutoff_hz=40.0)])
def test_the_launchers_planner_arguments_give_the_service_the_same_deviations(
        service, deviations, monkeypatch):
    import vaeloco.services.operator.node as operator_node
    import vaeloco.services.planner.node as planner_node

    seen = {}
    monkeypatch.setattr({"planner": planner_node, "operator": operator_node}[service], "main",
                        lambda *args, deviations, **kwargs: seen.update(d=deviations))
    result = CliRunner().invoke(main, ["run", service, "--planner-mode", "vae",
                                       *deviations.planner_args()])
    assert result.exit_code == 0, result.output
    assert seen["d"] == deviations


def test_a_recorded_config_gives_its_deviations_and_older_ones_count_as_off():
    recorded = {"recipe": "paper", "cadence_map": True, "twist_feedback_per_s": 1.0, "seed": 0}
    assert Deviations.from_mapping(recorded) == Deviations(cadence_map=True,
                                                           twist_feedback_per_s=1.0)
