import dataclasses
import json

import pytest

from vaeloco.services.operator.envelope import GaitEnvelope, envelope_for, envelope_path
from vaeloco.services.planner.recipe import NO_DEVIATIONS, Deviations
from vaeloco.shared.messages import GaitParams, MessageError
from vaeloco.shared.model_paths import DEFAULT_MODEL, ORIGINAL_MODEL

ENVELOPE = GaitEnvelope(swing_s=(0.15, 0.5), moving_swing_max_s=0.35, stance_s=(0.0, 0.2),
                        amplitude=(1.0, 2.0), vx_max_mps=0.5, vy_max_mps=0.2, wz_max_radps=0.5,
                        source="a test")


def test_the_contract_envelope_is_the_message_ranges():
    contract = GaitEnvelope.contract()
    specs = GaitParams.field_specs()
    assert contract.swing_s == (specs["swing_s"].low, specs["swing_s"].high)
    assert contract.vx_max_mps == specs["vx"].high and contract.wz_max_radps == specs["wz"].high
    assert contract.violations(GaitParams(swing_s=0.1, amplitude=10.0, vx=-1.0)) == []


def test_every_parameter_outside_is_named():
    gait = GaitParams(swing_s=0.1, stance_s=0.3, amplitude=2.5, vx=-0.6, vy=0.1, wz=0.7)
    found = ENVELOPE.violations(gait)
    assert len(found) == 5
    for name in ("swing_s", "stance_s", "amplitude", "|vx|", "|wz|"):
        assert any(line.startswith(name) for line in found), (name, found)
    with pytest.raises(MessageError, match="a test"):
        ENVELOPE.check(gait)


def test_a_twist_needs_a_cadence_no_slower_than_the_moving_limit():
    assert ENVELOPE.violations(GaitParams(swing_s=0.5, amplitude=1.5)) == []  # in place
    found = ENVELOPE.violations(GaitParams(swing_s=0.5, amplitude=1.5, wz=0.1))
    assert len(found) == 1 and "in place" in found[0]
    assert ENVELOPE.violations(GaitParams(swing_s=0.35, amplitude=1.5, wz=0.1)) == []


def test_the_stand_is_always_inside_and_a_small_walking_amplitude_is_not():
    assert ENVELOPE.violations(GaitParams(swing_s=0.25, amplitude=0.0)) == []
    assert ENVELOPE.violations(GaitParams(swing_s=0.25, amplitude=0.5)) != []


def test_corners_are_every_combination_of_the_limits_and_the_stand():
    corners = ENVELOPE.corners(GaitParams(swing_s=0.25, stance_s=0.075))
    assert len(corners) == 2 * 2 * 2 * 8 + 2 * 2 + 1
    assert all(ENVELOPE.violations(c) == [] for c in corners)
    moving = [c for c in corners if c.vx != 0.0]
    assert {c.swing_s for c in moving} == {0.15, 0.35}
    assert len({(c.vx, c.vy, c.wz) for c in moving}) == 8
    in_place = [c for c in corners if c.amplitude > 0 and c.vx == 0.0]
    assert {c.swing_s for c in in_place} == {0.5} and len(in_place) == 4
    assert sum(c.amplitude == 0.0 for c in corners) == 1


def test_a_file_round_trips_and_a_bad_one_is_named(tmp_path):
    path = tmp_path / "envelope_quadrature.json"
    ENVELOPE.save(path)
    assert GaitEnvelope.load(path) == ENVELOPE
    data = json.loads(path.read_text())
    data["swing_s"] = [0.5, 0.15]
    path.write_text(json.dumps(data))
    with pytest.raises(ValueError, match=str(path)):
        GaitEnvelope.load(path)


@pytest.mark.parametrize(("model", "recipe", "deviations"), [
    (DEFAULT_MODEL, "quadrature", NO_DEVIATIONS),
    # the 125/256 as its card runs it
    (ORIGINAL_MODEL, "paper", Deviations(cadence_map=True, twist_feedback_per_s=1.0,
                                         stand_at_zero_amplitude=True))])
def test_the_shipped_models_have_measured_envelopes_that_hold_the_demo(model, recipe,
                                                                        deviations):
    envelope, warning = envelope_for("vae", model, recipe, deviations)
    assert warning is None and envelope_path(model, recipe, deviations).exists()
    assert "corners walked" in envelope.source
    # The demo square's requests (services/scenario) are inside: 312.5 -> 150 ms swings, stance
    # 0 to 75 ms, 0.8 to 1 times the drive amplitude, 0.3 m/s, 0.4 rad/s.
    from vaeloco.launcher import scenario_amplitude
    from vaeloco.services.operator.core import OperatorCore
    from vaeloco.services.scenario.core import scenario_steps

    core = OperatorCore(envelope=envelope)
    for step in scenario_steps("square", scenario_amplitude(model)):
        core.apply_request(json.dumps(step.request).encode())


def test_planners_without_a_measured_envelope_get_the_contract_and_a_warning():
    envelope, warning = envelope_for("expert")
    assert envelope == GaitEnvelope.contract() and "expert" in warning


def test_each_planner_set_up_has_its_own_envelope_file(tmp_path):
    """An envelope measured with our deviations bounds only the planner run with exactly them;
    a set-up without its own file gets the recipe's (with a warning), else the contract."""
    model = tmp_path / "model.pt"
    deviations = Deviations(cadence_map=True, twist_feedback_per_s=1.0)
    path = envelope_path(model, "paper", deviations)
    assert path.name == "envelope_paper_cadence_twist1.json"
    assert envelope_path(model, "paper", NO_DEVIATIONS).name == "envelope_paper.json"
    ENVELOPE.save(path)
    assert envelope_for("vae", model, "paper", deviations) == (ENVELOPE, None)
    envelope, warning = envelope_for("vae", model, "paper")  # the paper's planner: not measured
    assert envelope == GaitEnvelope.contract() and "envelope_paper.json" in warning
    envelope, warning = envelope_for("vae", model, "paper", Deviations(cadence_map=True))
    assert envelope == GaitEnvelope.contract() and "paper + cadence map" in warning
    recipe_own = dataclasses.replace(ENVELOPE, swing_s=(0.2, 0.5), source="the recipe's")
    recipe_own.save(envelope_path(model, "paper"))
    envelope, warning = envelope_for("vae", model, "paper", Deviations(cadence_map=True))
    assert envelope == recipe_own and "measured without the deviations" in warning
    assert envelope_for("vae", model, "paper", deviations) == (ENVELOPE, None)
