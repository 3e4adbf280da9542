"""The whole-body QP's named blocks, over y = [qdd_j (12, pinocchio joint order), lambda (3 per
stance foot, world)], each filled in place every tick for one contact set.

    dynamics            qdd = Z y + z0: the 6 unactuated rows of M qdd + h = S^T tau + J_c^T
                        lambda solved exactly for qdd_b; tau = T y + t0 (the 12 actuated rows)
    stance feet         J_c qdd + Jdot_c v = -kd v_c                  (equality)
    torque limits       |T y + t0| <= tau_max - margin                 (inequality)
    friction pyramid    |f_x|, |f_y| <= mu f_z, f_min <= f_z <= f_max  (inequality, world axes)
    base                qdd[0:6] = base_acc                            (task, weighted rows)
    swing feet          J_f qdd = swing_acc                            (task, weighted rows)
    regularisation      posture: qdd_j -> posture_acc; forces: lambda -> force_ref

The tasks are least-squares rows sqrt(w) (A y - b), stacked in one matrix (base first, then the
swing feet in leg order) and weighted there in one pass; the inequalities are stacked the same
way (torque limits, then the friction pyramid). The formulations (``qp``) stack these same
blocks into their QPs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vaeloco.services.wbc.config import WbcConfig
from vaeloco.services.wbc.model import NV, WholeBodyModel
from vaeloco.shared.robots import NUM_LEGS

NJ = 12  # actuated joints


@dataclass
class Equality:
    """Rows A y = b."""

    name: str
    A: np.ndarray
    b: np.ndarray


@dataclass
class Inequality:
    """Rows lo <= C y <= up: views of the problem's stacked C, lo, up."""

    name: str
    C: np.ndarray
    lo: np.ndarray
    up: np.ndarray


@dataclass
class Task:
    """Least-squares rows A y - b, weighted by w: views of the problem's stacked task rows
    (:func:`weigh_tasks` scales them by sqrt(w))."""

    name: str
    A: np.ndarray
    b: np.ndarray
    weight: np.ndarray  # (rows,)


@dataclass
class Regularisation:
    """The cost 1/2 y^T H y + g^T y."""

    name: str
    H: np.ndarray
    g: np.ndarray


def _friction_rows(n_stance: int, mu: float) -> np.ndarray:
    """(5 n_c, 3 n_c) rows per foot: f_x - mu f_z, f_x + mu f_z, f_y - mu f_z, f_y + mu f_z, f_z."""
    block = np.array([[1.0, 0.0, -mu], [1.0, 0.0, mu], [0.0, 1.0, -mu], [0.0, 1.0, mu],
                      [0.0, 0.0, 1.0]])
    out = np.zeros((5 * n_stance, 3 * n_stance))
    for i in range(n_stance):
        out[5 * i:5 * i + 5, 3 * i:3 * i + 3] = block
    return out


class ContactSetProblem:
    """The preallocated blocks of one contact set (which legs are in stance)."""

    def __init__(self, stance_legs: tuple[int, ...], config: WbcConfig) -> None:
        self.stance_legs = stance_legs
        self.swing_legs = tuple(leg for leg in range(NUM_LEGS) if leg not in stance_legs)
        self.stance_index = np.array(stance_legs, dtype=int)
        nc = len(stance_legs)
        self.nc = nc
        self.n = NJ + 3 * nc
        self.n_in = NJ + 5 * nc
        # dynamics: qdd = Z y + z0; the joint rows of Z are the identity on qdd_j = y[0:12]
        self.Z = np.zeros((NV, self.n))
        self.Z[6:, 0:NJ] = np.eye(NJ)
        self.z0 = np.zeros(NV)
        self.rhs_base = np.zeros((6, self.n + 1))  # [-M_bj | J_cb^T | -h_b]
        self.T = np.zeros((NJ, self.n))  # tau = T y + t0
        self.t0 = np.zeros(NJ)
        # inequalities, stacked: torque limits (12 rows), friction pyramid (5 per stance foot)
        self.C = np.zeros((self.n_in, self.n))
        self.lo = np.zeros(self.n_in)
        self.up = np.zeros(self.n_in)
        self.torque_limits = Inequality("torque limits", self.C[0:NJ], self.lo[0:NJ],
                                        self.up[0:NJ])
        self.friction = Inequality("friction pyramid", self.C[NJ:], self.lo[NJ:], self.up[NJ:])
        self.friction.C[:, NJ:] = _friction_rows(nc, config.friction_mu)
        for i in range(nc):
            rows = slice(5 * i, 5 * i + 4)
            self.friction.lo[rows] = [-np.inf, 0.0, -np.inf, 0.0]
            self.friction.up[rows] = [0.0, np.inf, 0.0, np.inf]
            self.friction.lo[5 * i + 4] = config.min_normal_force_n
        self.inequalities = (self.torque_limits, self.friction)
        # equality: the stance feet (recomputed every tick)
        self.stance_feet = Equality("stance feet do not accelerate", np.zeros((3 * nc, self.n)),
                                    np.zeros(3 * nc))
        # tasks, stacked: base (6 rows), swing feet (3 per swing foot)
        w = config.weights
        n_task = 6 + 3 * len(self.swing_legs)
        self.A_task = np.zeros((n_task, self.n))
        self.b_task = np.zeros(n_task)
        self.base = Task("base", self.A_task[0:6], self.b_task[0:6], np.concatenate(
            [np.full(3, w.base_linear), np.full(3, w.base_angular)]))
        self.swing_feet = Task("swing feet", self.A_task[6:], self.b_task[6:],
                               np.full(3 * len(self.swing_legs), w.swing_foot))
        self.tasks = (self.base, self.swing_feet)
        self.sqrt_w_task = np.sqrt(np.concatenate([task.weight for task in self.tasks]))
        # regularisation: a constant Hessian, posture on y[0:12], forces on y[12:]
        H_reg = np.zeros((self.n, self.n))
        H_reg[np.arange(NJ), np.arange(NJ)] = w.posture
        H_reg[np.arange(NJ, self.n), np.arange(NJ, self.n)] = w.force
        self.regularisation = Regularisation("posture and forces", H_reg, np.zeros(self.n))

    def stance_jacobian(self, model: WholeBodyModel) -> np.ndarray:
        """J_c (3 n_c, 18): the stance feet's stacked linear Jacobians (world)."""
        return model.foot_jacobian_world[self.stance_index].reshape(3 * self.nc, NV)


def dynamics(prob: ContactSetProblem, model: WholeBodyModel, Jc: np.ndarray) -> None:
    """qdd = Z y + z0 (one solve with M_bb for all three parts) and tau = T y + t0."""
    M, h, n = model.mass_matrix, model.nonlinear, prob.n
    rhs_b = prob.rhs_base
    rhs_b[:, 0:NJ] = -M[0:6, 6:]
    rhs_b[:, NJ:n] = Jc[:, 0:6].T
    rhs_b[:, n] = -h[0:6]
    sol_b = np.linalg.solve(M[0:6, 0:6], rhs_b)
    prob.Z[0:6] = sol_b[:, 0:n]
    prob.z0[0:6] = sol_b[:, n]
    T = M[6:, :] @ prob.Z
    T[:, NJ:] -= Jc[:, 6:].T
    prob.T = T
    prob.t0 = M[6:, 0:6] @ prob.z0[0:6] + h[6:]


def torque_limits(prob: ContactSetProblem, limit_nm: float) -> None:
    """|tau| <= limit_nm on every joint, through tau = T y + t0."""
    block = prob.torque_limits
    block.C[:] = prob.T
    block.lo[:] = -limit_nm - prob.t0
    block.up[:] = limit_nm - prob.t0


def friction_pyramid(prob: ContactSetProblem, max_normal_force_n: np.ndarray,
                     min_normal_force_n: float) -> None:
    """The tick's upper bounds of the normal forces (the pyramid rows themselves are fixed)."""
    prob.up[NJ + 4::5] = np.maximum(max_normal_force_n, min_normal_force_n)


def stance_feet(prob: ContactSetProblem, model: WholeBodyModel, Jc: np.ndarray,
                drift_kd: float) -> None:
    """The stance feet do not accelerate, with drift damping: J_c qdd + Jdot_c v = -kd v_c."""
    z0 = prob.z0
    bias_c = model.foot_bias_acc_world[prob.stance_index].reshape(3 * prob.nc)
    prob.stance_feet.A = Jc @ prob.Z
    prob.stance_feet.b = -bias_c - drift_kd * (Jc @ model.v_pin) - Jc[:, 0:6] @ z0[0:6]


def base_task(prob: ContactSetProblem, base_acc: np.ndarray) -> None:
    """qdd[0:6] = base_acc."""
    task = prob.base
    task.A[:] = prob.Z[0:6]
    task.b[:] = base_acc - prob.z0[0:6]


def swing_feet_task(prob: ContactSetProblem, model: WholeBodyModel,
                    swing_acc: dict[int, np.ndarray]) -> None:
    """J_f qdd = swing_acc[leg] for every swing foot (Jdot_f v already in the target)."""
    task, Z, z0 = prob.swing_feet, prob.Z, prob.z0
    for i, leg in enumerate(prob.swing_legs):
        J_f = model.foot_jacobian_world[leg]
        rows = slice(3 * i, 3 * i + 3)
        task.A[rows] = J_f @ Z
        task.b[rows] = swing_acc[leg] - J_f[:, 0:6] @ z0[0:6]


def weigh_tasks(prob: ContactSetProblem) -> None:
    """Every task's rows scaled by sqrt(w), in one pass over the stacked rows."""
    prob.A_task *= prob.sqrt_w_task[:, None]
    prob.b_task *= prob.sqrt_w_task


def regularisation(prob: ContactSetProblem, posture_acc: np.ndarray,
                   force_ref_world: np.ndarray, posture_weight: float,
                   force_weight: float) -> None:
    """Posture (qdd_j towards posture_acc) and forces (lambda towards force_ref_world)."""
    g = np.empty(prob.n)
    g[0:NJ] = -posture_weight * posture_acc
    g[NJ:] = -force_weight * force_ref_world
    prob.regularisation.g = g
