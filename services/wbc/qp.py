"""The whole-body QP: joint accelerations and stance-foot forces, solved with proxsuite (dense).

Decision variables y = [qdd_j (12, pinocchio joint order), lambda (3 per stance foot, world)].
The 6 unactuated rows of the floating-base dynamics, M_b qdd + h_b = J_cb^T lambda, are
eliminated exactly: qdd_b = M_bb^-1 (J_cb^T lambda - h_b - M_bj qdd_j), so qdd = Z y + z0 and the
equations of motion hold to machine precision instead of to the solver tolerance. Joint torques
are the affine expression tau = M_j qdd + h_j - J_cj^T lambda = T y + t0.

Hard constraints:
    stance feet do not accelerate   J_c qdd + Jdot_c v = -kd v_c        (equality)
    torque limits                   |T y + t0| <= tau_max - margin       (inequality)
    friction pyramid                |f_x|, |f_y| <= mu f_z               (inequality, world axes)
    unilateral, bounded normal      f_min <= f_z <= f_max_i              (inequality)
Swing feet have no force variables (zero force).

Where the torque limits make the hard problem infeasible (a two-foot stance in a posture whose
knees cannot carry the weight within 40 N m, say), the weighted formulation solves it once more
with the stance no-acceleration rows moved into the cost at weight ``contact_relaxed`` instead:
that problem is always feasible (any joint torque is reachable through qdd_j), the dynamics still
hold exactly, and the stance feet accelerate only as much as the limits force them to. The result
says so (``QpResult.contacts_relaxed``), and ``WholeBodyQp.relaxed_solves`` counts such ticks.

Formulations (``WbcConfig.formulation``):
    weighted    one QP: sum of weighted task residuals + posture + force regularisation.
    hierarchy   level 1: base + swing-foot tasks; level 2: posture + force regularisation
                with the level-1 task accelerations fixed as equalities (strict priority).
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass

import numpy as np
import proxsuite

from vaeloco.services.wbc.config import WbcConfig
from vaeloco.services.wbc.model import NV, WholeBodyModel
from vaeloco.shared.robots import NUM_LEGS

NJ = 12  # actuated joints
InitialGuess = proxsuite.proxqp.InitialGuess
_SOLVED_NAME = proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED.name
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
        self.qp = proxsuite.proxqp.dense.QP(n, n_eq, n_in)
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
        self._init(H, g, A, b, C, lo, up)
        x, status, iters = self._run()
        self.initialised = status == _SOLVED_NAME  # a failed solve is no warm start
        return x, status, iters_warm + iters

    def _init(self, H: np.ndarray, g: np.ndarray, A: np.ndarray, b: np.ndarray, C: np.ndarray,
              lo: np.ndarray, up: np.ndarray) -> None:
        self.qp.settings.initial_guess = InitialGuess.EQUALITY_CONSTRAINED_INITIAL_GUESS
        self.qp.init(H, g, A, b, C, lo, up)

    def _run(self) -> tuple[np.ndarray, str, int]:
        qp = self.qp
        qp.solve()
        qp.settings.initial_guess = InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
        info = qp.results.info
        x = qp.results.x
        status = info.status.name if bool(np.isfinite(x).all()) else "non-finite solution"
        return x.copy(), status, int(info.iter)


def _friction_block(n_stance: int, mu: float) -> np.ndarray:
    """(5 n_c, 3 n_c) rows per foot: f_x - mu f_z, f_x + mu f_z, f_y - mu f_z, f_y + mu f_z, f_z."""
    block = np.array([[1.0, 0.0, -mu], [1.0, 0.0, mu], [0.0, 1.0, -mu], [0.0, 1.0, mu],
                      [0.0, 0.0, 1.0]])
    out = np.zeros((5 * n_stance, 3 * n_stance))
    for i in range(n_stance):
        out[5 * i:5 * i + 5, 3 * i:3 * i + 3] = block
    return out


class _Problem:
    """Preallocated matrices of one contact set; rebuilt in place every tick."""

    def __init__(self, stance_legs: tuple[int, ...], config: WbcConfig) -> None:
        self.stance_legs = stance_legs
        self.swing_legs = tuple(leg for leg in range(NUM_LEGS) if leg not in stance_legs)
        nc = len(stance_legs)
        self.nc = nc
        self.n = NJ + 3 * nc
        self.n_in = NJ + 5 * nc
        self.Z = np.zeros((NV, self.n))
        self.Z[6:, 0:NJ] = np.eye(NJ)
        self.z0 = np.zeros(NV)
        self.C = np.zeros((self.n_in, self.n))
        self.C[NJ:, NJ:] = _friction_block(nc, config.friction_mu)
        self.lo = np.zeros(self.n_in)
        self.up = np.zeros(self.n_in)
        pyramid_lo = np.array([-np.inf, 0.0, -np.inf, 0.0])
        pyramid_up = np.array([0.0, np.inf, 0.0, np.inf])
        for i in range(nc):
            row = NJ + 5 * i
            self.lo[row:row + 4] = pyramid_lo
            self.up[row:row + 4] = pyramid_up
            self.lo[row + 4] = config.min_normal_force_n
        self.stance_index = np.array(stance_legs, dtype=int)
        # Constant Hessian of the regularisation: posture on qdd_j = y[0:12], force on y[12:].
        self.H_reg = np.zeros((self.n, self.n))
        self.H_reg[np.arange(NJ), np.arange(NJ)] = config.weights.posture
        self.H_reg[np.arange(NJ, self.n), np.arange(NJ, self.n)] = config.weights.force
        self.rhs_base = np.zeros((6, self.n + 1))
        n_task = 6 + 3 * len(self.swing_legs)
        self.A_task = np.zeros((n_task, self.n))  # weighted task rows sqrt(w) A
        self.b_task = np.zeros(n_task)
        w = config.weights
        self.sqrt_w_task = np.sqrt(np.concatenate([
            np.full(3, w.base_linear), np.full(3, w.base_angular),
            np.full(3 * len(self.swing_legs), w.swing_foot)]))
        self.weighted = _Slot(self.n, 3 * nc, self.n_in, config)
        self.level1 = _Slot(self.n, 3 * nc, self.n_in, config)
        self.level2 = _Slot(self.n, 3 * nc + n_task, self.n_in, config)
        self.relaxed = _Slot(self.n, 0, self.n_in, config)
        self.no_eq_A = np.zeros((0, self.n))
        self.no_eq_b = np.zeros(0)


class WholeBodyQp:
    """Builds and solves the tick's QP for the stance set the plan asks for."""

    def __init__(self, config: WbcConfig, torque_limit_nm: float) -> None:
        self.config = config
        self.torque_limit_nm = torque_limit_nm
        self.level2_failures = 0  # hierarchy: ticks that fell back to the level-1 solution
        self.relaxed_solves = 0  # weighted: ticks solved with the stance rows in the cost
        # Every contact set up front (16 of them): no allocation in the control loop.
        self._problems: dict[tuple[int, ...], _Problem] = {
            legs: _Problem(legs, config)
            for n in range(NUM_LEGS + 1) for legs in itertools.combinations(range(NUM_LEGS), n)}

    def problem(self, stance: np.ndarray) -> _Problem:
        return self._problems[tuple(int(leg) for leg in np.flatnonzero(stance))]

    def solve(self, model: WholeBodyModel, stance: np.ndarray, targets: TaskTargets) -> QpResult:
        cfg = self.config
        w = cfg.weights
        prob = self.problem(stance)
        nc, n = prob.nc, prob.n
        M, h, v = model.mass_matrix, model.nonlinear, model.v_pin

        # --- eliminate the floating-base dynamics: qdd = Z y + z0
        Jc = model.foot_jacobian_world[prob.stance_index].reshape(3 * nc, NV)
        Z, z0 = prob.Z, prob.z0
        rhs_b = prob.rhs_base  # [-M_bj | J_cb^T | -h_b]: one solve with M_bb for all three
        rhs_b[:, 0:NJ] = -M[0:6, 6:]
        rhs_b[:, NJ:n] = Jc[:, 0:6].T
        rhs_b[:, n] = -h[0:6]
        sol_b = np.linalg.solve(M[0:6, 0:6], rhs_b)
        Z[0:6] = sol_b[:, 0:n]
        z0[0:6] = sol_b[:, n]

        # --- torques tau = T y + t0 (pinocchio joint order)
        T = M[6:, :] @ Z
        T[:, NJ:] -= Jc[:, 6:].T
        t0 = M[6:, 0:6] @ z0[0:6] + h[6:]
        C, lo, up = prob.C, prob.lo, prob.up
        C[0:NJ] = T
        limit = max(self.torque_limit_nm - cfg.torque_margin_nm, 0.0)
        lo[0:NJ] = -limit - t0
        up[0:NJ] = limit - t0
        up[NJ + 4::5] = np.maximum(targets.max_normal_force_n, cfg.min_normal_force_n)

        # --- stance feet do not accelerate (with drift damping)
        A_eq = Jc @ Z
        v_c = Jc @ v
        bias_c = model.foot_bias_acc_world[prob.stance_index].reshape(3 * nc)
        b_eq = -bias_c - cfg.gains.contact_drift_kd * v_c - Jc[:, 0:6] @ z0[0:6]

        # --- tasks as weighted rows  sqrt(w) (A y - b)
        A_task, b_task, sqrt_w = prob.A_task, prob.b_task, prob.sqrt_w_task
        A_task[0:6] = Z[0:6]
        b_task[0:6] = targets.base_acc - z0[0:6]
        for i, leg in enumerate(prob.swing_legs):
            J_f = model.foot_jacobian_world[leg]
            rows = slice(6 + 3 * i, 9 + 3 * i)
            A_task[rows] = J_f @ Z
            b_task[rows] = targets.swing_acc[leg] - J_f[:, 0:6] @ z0[0:6]
        A_task *= sqrt_w[:, None]
        b_task *= sqrt_w

        # --- regularisation: posture (qdd_j = y[0:12]) and forces (lambda = y[12:])
        H_reg = prob.H_reg
        g_reg = np.empty(n)
        g_reg[0:NJ] = -w.posture * targets.posture_acc
        g_reg[NJ:] = -w.force * targets.force_ref_world

        H_task = A_task.T @ A_task
        g_task = -A_task.T @ b_task
        checksum = H_task.sum() + g_task.sum() + g_reg.sum() + A_eq.sum() + b_eq.sum() + C.sum()
        if not (np.isfinite(checksum) and not np.isnan(lo).any() and not np.isnan(up).any()):
            # NaN would cost the solver its full iteration budget (~1 s) and give NaN anyway.
            return QpResult(ok=False, status="non-finite QP data (state or plan)",
                            qdd=np.zeros(NV), forces_world=np.zeros((NUM_LEGS, 3)),
                            tau_pin_nm=np.zeros(NJ), iterations=0)
        start = time.perf_counter()
        relaxed = False
        if cfg.formulation == "weighted":
            H, g = H_task + H_reg, g_task + g_reg
            y, status, iters = prob.weighted.solve(H, g, A_eq, b_eq, C, lo, up)
            if status != _SOLVED_NAME and nc > 0:
                w_c = w.contact_relaxed
                y, status, iters_relaxed = prob.relaxed.solve(
                    H + w_c * A_eq.T @ A_eq, g - w_c * A_eq.T @ b_eq, prob.no_eq_A,
                    prob.no_eq_b, C, lo, up)
                iters += iters_relaxed
                relaxed = status == _SOLVED_NAME
                self.relaxed_solves += relaxed
        else:
            eps = _LEVEL1_REGULARISATION
            y1, status, iters = prob.level1.solve(H_task + eps * H_reg, g_task + eps * g_reg,
                                                  A_eq, b_eq, C, lo, up)
            y = y1
            if status == _SOLVED_NAME:
                # Level 2 may fail where level 1's optimum lies on an active inequality (the fixed
                # task values leave no interior); level 1 alone is then still a valid solution.
                A_eq2 = np.vstack([A_eq, A_task])
                b_eq2 = np.concatenate([b_eq, A_task @ y1])
                y2, status2, iters2 = prob.level2.solve(H_reg, g_reg, A_eq2, b_eq2, C, lo, up)
                iters += iters2
                self.level2_failures += status2 != _SOLVED_NAME
                if status2 == _SOLVED_NAME:
                    y = y2

        solver_time_s = time.perf_counter() - start
        ok = status == _SOLVED_NAME and bool(np.isfinite(y).all())
        qdd = Z @ y + z0
        tau = T @ y + t0
        forces = np.zeros((NUM_LEGS, 3))
        forces[prob.stance_index] = y[NJ:].reshape(nc, 3)
        return QpResult(ok=ok, status=status, qdd=qdd, forces_world=forces, tau_pin_nm=tau,
                        iterations=iters, solver_time_s=solver_time_s, contacts_relaxed=relaxed)
