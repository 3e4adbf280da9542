"""The whole-body QP: joint accelerations and stance-foot forces, solved with proxsuite (dense).

The problem is assembled from the named blocks of ``qp_blocks`` (dynamics, stance feet, torque
limits, friction pyramid, base and swing-foot tasks, regularisation). The 6 unactuated rows of
the floating-base dynamics are eliminated exactly (qdd = Z y + z0), so the equations of motion
hold to machine precision instead of to the solver tolerance. Swing feet have no force
variables (zero force).

Formulations (``WbcConfig.formulation``), the same blocks stacked two ways:
    weighted    one QP: cost = the tasks + regularisation; equalities = stance feet;
                inequalities = torque limits + friction pyramid.
    hierarchy   level 1: cost = the tasks (+ a 1e-6 share of the regularisation), the same
                constraints; level 2: cost = regularisation, the level-1 task values fixed as
                equalities below the stance feet (strict priority).

Where the torque limits make the hard problem infeasible (a two-foot stance in a posture whose
knees cannot carry the weight within 40 N m, say), the weighted formulation solves it once more
with the stance-feet rows moved into the cost at weight ``contact_relaxed`` instead: that
problem is always feasible (any joint torque is reachable through qdd_j), the dynamics still
hold exactly, and the stance feet accelerate only as much as the limits force them to. The
result says so (``QpResult.contacts_relaxed``), and ``WholeBodyQp.relaxed_solves`` counts them.
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass

import numpy as np

from vaeloco.services.wbc import qp_blocks
from vaeloco.services.wbc.config import WbcConfig
from vaeloco.services.wbc.model import NV, WholeBodyModel
from vaeloco.services.wbc.qp_blocks import NJ, ContactSetProblem
from vaeloco.shared.proxqp import proxqp
from vaeloco.shared.robots import NUM_LEGS

InitialGuess = proxqp.InitialGuess
_SOLVED_NAME = proxqp.QPSolverOutput.PROXQP_SOLVED.name
_LEVEL1_REGULARISATION = 1e-6  # makes level 1 strictly convex; relative to task weights ~1e2


@dataclass(frozen=True)
class TaskTargets:
    """What the tasks ask of qdd this tick (pinocchio convention, see ``tasks``)."""

    base_acc: np.ndarray  # (6,) target of qdd[0:6]
    swing_acc: dict[int, np.ndarray]  # leg -> (3,) target of J_f qdd (world, Jdot v removed)
    posture_acc: np.ndarray  # (12,) target of qdd[6:18], pinocchio joint order
    force_ref_world: np.ndarray  # (3 * n_stance,) regularisation target of lambda [N]
    max_normal_force_n: np.ndarray  # (n_stance,) upper bound of each stance foot's f_z [N]


@dataclass(frozen=True)
class QpResult:
    """Solution (or failure) of one tick's QP."""

    ok: bool
    status: str  # proxsuite status name, or why the solution was rejected
    qdd: np.ndarray  # (18,) pinocchio convention
    forces_world: np.ndarray  # (4, 3) N; zero rows for swing feet
    tau_pin_nm: np.ndarray  # (12,) joint torques, pinocchio joint order
    iterations: int
    solver_time_s: float = 0.0  # proxsuite update + solve (all levels, retries included)
    contacts_relaxed: bool = False  # stance no-acceleration was a cost, not a constraint


class _Slot:
    """One proxsuite QP object of fixed dimensions, reused and warm-started."""

    def __init__(self, n: int, n_eq: int, n_in: int, config: WbcConfig) -> None:
        self.qp = proxqp.dense.QP(n, n_eq, n_in)
        settings = self.qp.settings
        settings.eps_abs = config.eps_abs
        settings.eps_rel = 0.0
        settings.max_iter = config.max_iter
        settings.verbose = False
        settings.compute_timings = False
        self.initialised = False

    def solve(self, H: np.ndarray, g: np.ndarray, A: np.ndarray, b: np.ndarray, C: np.ndarray,
              lo: np.ndarray, up: np.ndarray) -> tuple[np.ndarray, str, int]:
        """Warm-started solve; on failure one cold retry (fresh preconditioner) before giving up.

        The warm path keeps the preconditioner of the last cold start (recomputing it costs
        ~120 us of a ~160 us solve); a slot serves one contact set, whose problems vary slowly.
        """
        iters_warm = 0
        if self.initialised:
            self.qp.update(H, g, A, b, C, lo, up, update_preconditioner=False)
            x, status, iters_warm = self._run()
            if status == _SOLVED_NAME:
                return x, status, iters_warm
        self.qp.settings.initial_guess = InitialGuess.EQUALITY_CONSTRAINED_INITIAL_GUESS
        self.qp.init(H, g, A, b, C, lo, up)
        x, status, iters = self._run()
        self.initialised = status == _SOLVED_NAME  # a failed solve is no warm start
        return x, status, iters_warm + iters

    def _run(self) -> tuple[np.ndarray, str, int]:
        qp = self.qp
        qp.solve()
        qp.settings.initial_guess = InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
        info = qp.results.info
        x = qp.results.x
        status = info.status.name if bool(np.isfinite(x).all()) else "non-finite solution"
        return x.copy(), status, int(info.iter)


class _Slots:
    """The solver objects of one contact set, one per QP shape the formulations solve."""

    def __init__(self, prob: ContactSetProblem, config: WbcConfig) -> None:
        n, n_eq, n_in, n_task = prob.n, 3 * prob.nc, prob.n_in, len(prob.b_task)
        self.weighted = _Slot(n, n_eq, n_in, config)
        self.relaxed = _Slot(n, 0, n_in, config)
        self.level1 = _Slot(n, n_eq, n_in, config)
        self.level2 = _Slot(n, n_eq + n_task, n_in, config)
        self.no_eq_A = np.zeros((0, n))
        self.no_eq_b = np.zeros(0)


@dataclass
class _Solve:
    y: np.ndarray
    status: str
    iterations: int
    relaxed: bool = False
    level2_failed: bool = False


def _weighted(prob: ContactSetProblem, slots: _Slots, H_task: np.ndarray, g_task: np.ndarray,
              contact_relaxed_weight: float) -> _Solve:
    """One QP of the tasks and the regularisation; contacts relaxed into the cost if need be."""
    reg, eq = prob.regularisation, prob.stance_feet
    H, g = H_task + reg.H, g_task + reg.g
    y, status, iters = slots.weighted.solve(H, g, eq.A, eq.b, prob.C, prob.lo, prob.up)
    if status == _SOLVED_NAME or prob.nc == 0:
        return _Solve(y, status, iters)
    w_c = contact_relaxed_weight
    y, status, iters_relaxed = slots.relaxed.solve(
        H + w_c * eq.A.T @ eq.A, g - w_c * eq.A.T @ eq.b, slots.no_eq_A, slots.no_eq_b,
        prob.C, prob.lo, prob.up)
    return _Solve(y, status, iters + iters_relaxed, relaxed=status == _SOLVED_NAME)


def _hierarchical(prob: ContactSetProblem, slots: _Slots, H_task: np.ndarray,
                  g_task: np.ndarray) -> _Solve:
    """Level 1: the tasks; level 2: the regularisation with the level-1 task values fixed."""
    reg, eq, eps = prob.regularisation, prob.stance_feet, _LEVEL1_REGULARISATION
    y1, status, iters = slots.level1.solve(H_task + eps * reg.H, g_task + eps * reg.g,
                                           eq.A, eq.b, prob.C, prob.lo, prob.up)
    if status != _SOLVED_NAME:
        return _Solve(y1, status, iters)
    # Level 2 may fail where level 1's optimum lies on an active inequality (the fixed task
    # values leave no interior); level 1 alone is then still a valid solution.
    A_eq2 = np.vstack([eq.A, prob.A_task])
    b_eq2 = np.concatenate([eq.b, prob.A_task @ y1])
    y2, status2, iters2 = slots.level2.solve(reg.H, reg.g, A_eq2, b_eq2, prob.C, prob.lo,
                                             prob.up)
    if status2 == _SOLVED_NAME:
        return _Solve(y2, status, iters + iters2)
    return _Solve(y1, status, iters + iters2, level2_failed=True)


class WholeBodyQp:
    """Builds and solves the tick's QP for the stance set the plan asks for."""

    def __init__(self, config: WbcConfig, torque_limit_nm: float) -> None:
        self.config = config
        self.torque_limit_nm = torque_limit_nm
        self.level2_failures = 0  # hierarchy: ticks that fell back to the level-1 solution
        self.relaxed_solves = 0  # weighted: ticks solved with the stance rows in the cost
        # Every contact set up front (16 of them): no allocation in the control loop.
        legs_sets = [legs for n in range(NUM_LEGS + 1)
                     for legs in itertools.combinations(range(NUM_LEGS), n)]
        self._problems = {legs: ContactSetProblem(legs, config) for legs in legs_sets}
        self._slots = {legs: _Slots(self._problems[legs], config) for legs in legs_sets}

    def problem(self, stance: np.ndarray) -> ContactSetProblem:
        return self._problems[tuple(int(leg) for leg in np.flatnonzero(stance))]

    def assemble(self, model: WholeBodyModel, stance: np.ndarray,
                 targets: TaskTargets) -> ContactSetProblem:
        """Fill every block of the stance set's problem for this tick."""
        cfg = self.config
        prob = self.problem(stance)
        Jc = prob.stance_jacobian(model)
        qp_blocks.dynamics(prob, model, Jc)
        qp_blocks.torque_limits(prob, max(self.torque_limit_nm - cfg.torque_margin_nm, 0.0))
        qp_blocks.friction_pyramid(prob, targets.max_normal_force_n, cfg.min_normal_force_n)
        qp_blocks.stance_feet(prob, model, Jc, cfg.gains.contact_drift_kd)
        qp_blocks.base_task(prob, targets.base_acc)
        qp_blocks.swing_feet_task(prob, model, targets.swing_acc)
        qp_blocks.weigh_tasks(prob)
        qp_blocks.regularisation(prob, targets.posture_acc, targets.force_ref_world,
                                 cfg.weights.posture, cfg.weights.force)
        return prob

    def solve(self, model: WholeBodyModel, stance: np.ndarray, targets: TaskTargets) -> QpResult:
        prob = self.assemble(model, stance, targets)
        eq, reg = prob.stance_feet, prob.regularisation
        H_task = prob.A_task.T @ prob.A_task  # the stacked tasks (base, swing feet)
        g_task = -prob.A_task.T @ prob.b_task
        checksum = (H_task.sum() + g_task.sum() + reg.g.sum() + eq.A.sum() + eq.b.sum()
                    + prob.C.sum())
        if not (np.isfinite(checksum) and not np.isnan(prob.lo).any()
                and not np.isnan(prob.up).any()):
            # NaN would cost the solver its full iteration budget (~1 s) and give NaN anyway.
            return QpResult(ok=False, status="non-finite QP data (state or plan)",
                            qdd=np.zeros(NV), forces_world=np.zeros((NUM_LEGS, 3)),
                            tau_pin_nm=np.zeros(NJ), iterations=0)
        slots = self._slots[prob.stance_legs]
        start = time.perf_counter()
        if self.config.formulation == "weighted":
            result = _weighted(prob, slots, H_task, g_task, self.config.weights.contact_relaxed)
            self.relaxed_solves += result.relaxed
        else:
            result = _hierarchical(prob, slots, H_task, g_task)
            self.level2_failures += result.level2_failed
        solver_time_s = time.perf_counter() - start
        y = result.y
        ok = result.status == _SOLVED_NAME and bool(np.isfinite(y).all())
        forces = np.zeros((NUM_LEGS, 3))
        forces[prob.stance_index] = y[NJ:].reshape(prob.nc, 3)
        return QpResult(ok=ok, status=result.status, qdd=prob.Z @ y + prob.z0,
                        forces_world=forces, tau_pin_nm=prob.T @ y + prob.t0,
                        iterations=result.iterations, solver_time_s=solver_time_s,
                        contacts_relaxed=result.relaxed)
