"""The QP assembled from named blocks: the same solutions as the inlined QP it replaced, on
recorded ticks, and the two formulations stacking the same blocks.

``recorded/qp_cases.npz``: 203 consecutive ``WholeBodyQp.solve`` calls recorded from closed loops
with the former single-function QP, each sequence from a fresh QP (so warm starts replay alike):
four feet (ANYmal B sway), three feet (ANYmal C, LF lifted), a trot (two and four feet), both
formulations, and three ticks whose hard problem is infeasible (knees spinning at 30 rad/s on
four feet: the weighted QP's relaxed contacts).
"""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from vaeloco.services.wbc.config import WbcConfig
from vaeloco.services.wbc.qp import QpResult, TaskTargets, WholeBodyQp
from vaeloco.services.wbc.qp_blocks import NJ

CASES = np.load(Path(__file__).parent / "recorded" / "qp_cases.npz")
MODEL_FIELDS = ("mass_matrix", "nonlinear", "v_pin", "foot_jacobian_world", "foot_bias_acc_world")
# The solver's own run-to-run spread on identical input is up to ~3e-8 here (the ill-conditioned
# relaxed ticks; 1e-13 elsewhere): the bound sits above it, far below any physical effect.
TOLERANCE = 1e-6


def case_inputs(i: int) -> tuple[SimpleNamespace, np.ndarray, TaskTargets]:
    model = SimpleNamespace(**{f: CASES[f][i] for f in MODEL_FIELDS})
    stance = CASES["stance"][i]
    nc = int(stance.sum())
    targets = TaskTargets(
        base_acc=CASES["base_acc"][i],
        swing_acc={leg: CASES["swing_acc"][i][leg] for leg in range(4) if not stance[leg]},
        posture_acc=CASES["posture_acc"][i], force_ref_world=CASES["force_ref_world"][i][:3 * nc],
        max_normal_force_n=CASES["max_normal_force_n"][i][:nc])
    return model, stance, targets


def replay() -> list[tuple[int, QpResult, WholeBodyQp]]:
    """Every recorded tick solved again, each sequence with a fresh QP, in the recorded order."""
    qps: dict[tuple[str, str], WholeBodyQp] = {}
    out = []
    for i in range(len(CASES["tag"])):
        key = (str(CASES["tag"][i]), str(CASES["formulation"][i]))
        if key not in qps:
            robot = "anymal_c" if key[0] == "three_legs" else "anymal_b"
            qps[key] = WholeBodyQp(WbcConfig(robot=robot, formulation=key[1]),
                                   float(CASES["torque_limit_nm"][i]))
        out.append((i, qps[key].solve(*case_inputs(i)), qps[key]))
    return out


@pytest.fixture(scope="module")
def replayed() -> list[tuple[int, QpResult, WholeBodyQp]]:
    return replay()


def test_the_recorded_cases_cover_every_block():
    stance_counts = set(CASES["stance"].sum(axis=1).tolist())
    assert stance_counts == {2, 3, 4}
    assert set(CASES["formulation"].tolist()) == {"weighted", "hierarchy"}
    assert CASES["relaxed"].sum() >= 1 and CASES["ok"].all()


def test_the_solutions_equal_those_of_the_former_qp(replayed):
    for i, result, _ in replayed:
        assert result.ok == CASES["ok"][i] and result.contacts_relaxed == CASES["relaxed"][i], i
        for name in ("qdd", "forces_world", "tau_pin_nm"):
            np.testing.assert_allclose(getattr(result, name), CASES[name][i], rtol=0,
                                       atol=TOLERANCE, err_msg=f"case {i} {name}")


def test_each_block_holds_at_the_solution(replayed):
    """The dynamics, torque limits, friction pyramid and stance feet, read from the named
    blocks of the assembled problem, hold at every solution."""
    for i, result, qp in replayed:
        model, stance, targets = case_inputs(i)
        prob = qp.assemble(model, stance, targets)
        y = np.concatenate([result.qdd[6:], result.forces_world[prob.stance_index].ravel()])
        M, h = model.mass_matrix, model.nonlinear
        Jc = prob.stance_jacobian(model)
        # dynamics: the unactuated rows hold exactly, the actuated ones give the torques
        np.testing.assert_allclose(M[0:6] @ result.qdd + h[0:6], Jc[:, 0:6].T @ y[NJ:],
                                   atol=1e-8)
        np.testing.assert_allclose(prob.T @ y + prob.t0, result.tau_pin_nm, atol=1e-8)
        for block in prob.inequalities:  # torque limits, friction pyramid
            value = block.C @ y
            assert np.all(value >= block.lo - 1e-5) and np.all(value <= block.up + 1e-5), \
                (i, block.name)
        if not result.contacts_relaxed:
            eq = prob.stance_feet
            np.testing.assert_allclose(eq.A @ y, eq.b, atol=1e-5, err_msg=f"case {i}")


def test_the_hierarchy_tracks_its_tasks_at_least_as_well_as_the_weighted_qp():
    """Both formulations stack the same task blocks; the hierarchy's first level minimises
    their residual alone, so on the same tick it is never worse than the weighted QP's."""
    for tag in ("sway", "three_legs", "trot"):
        rows = [i for i in range(len(CASES["tag"])) if CASES["tag"][i] == tag]
        weighted = [i for i in rows if CASES["formulation"][i] == "weighted"]
        robot = "anymal_c" if tag == "three_legs" else "anymal_b"
        limit_nm = float(CASES["torque_limit_nm"][rows[0]])
        qps = {f: WholeBodyQp(WbcConfig(robot=robot, formulation=f), limit_nm)
               for f in ("weighted", "hierarchy")}
        for i in weighted:
            residual = {}
            for formulation, qp in qps.items():
                result = qp.solve(*case_inputs(i))
                prob = qp.problem(CASES["stance"][i])
                y = np.concatenate([result.qdd[6:],
                                    result.forces_world[prob.stance_index].ravel()])
                residual[formulation] = float(np.linalg.norm(prob.A_task @ y - prob.b_task))
            assert residual["hierarchy"] <= residual["weighted"] + 1e-4, (tag, i, residual)
