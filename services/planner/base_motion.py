"""Base (centre-of-mass) motion and foothold corrections over the coming gait segments, with the
ZMP on the support line.

Model: the linear inverted pendulum c'' = w^2 (c - p) in the horizontal plane (w^2 = g / h), with
c the CoM and p the ZMP, both xy world [m] (paper §IV-A: a centroidal model constrained by a ZMP
criterion and the footholds, as Dynamic Gaits). The ZMP is piecewise linear in time over a grid
of intervals that subdivide the segments (swing segments into ``swing_intervals``, full stances
into ``stance_intervals``). Its knots are parameterised so that the constraints hold by
construction:

    two-foot stance (one diagonal pair)  p = midpoint + shift + s * line direction   (s unknown)
    full stance                          p = centroid + (u, v)                        (u, v unknown)

``shift`` (2 unknowns per support) moves both feet of a support whose footholds are not fixed yet
(a pair still to land) away from their nominal (neutral) footholds: the planner chooses where the
next diagonal pair lands together with the CoM motion that uses it. The ZMP may jump at a
touch-down (a new support starts) but is continuous at a lift-off: the last knot of a full stance
already lies on the next support line, so the lifting feet are unloaded smoothly.

With p linear on an interval the pendulum has a closed-form solution, so the CoM state at every
knot is affine in the unknowns and the motion is one small linear least-squares problem: track
the reference velocity at every knot and at the end, keep the ZMP near the middle of the line /
polygon, change it slowly and move footholds little. Should that solution leave a support (the
ZMP past a foot or out of the polygon, less a margin) or move a foothold out of reach, the same
problem is solved with those bounds (a small QP, proxsuite). Started from the measured CoM state
and re-solved every tick, it is a preview controller: the unstable pendulum mode is steered by the
footholds and by where the ZMP goes in the full stances and along the lines ahead.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from vaeloco.shared.proxqp import proxqp

GRAVITY_MPS2 = 9.81
_EYE2 = np.eye(2)


@dataclass(frozen=True)
class BaseMotionConfig:
    """Grid and weights of the least-squares base planner (ours)."""

    swing_intervals: int = 6
    stance_intervals: int = 2
    weight_velocity: float = 1.0  # per (m/s)^2 s: CoM velocity vs reference, at each knot
    weight_terminal_velocity: float = 1.0  # per (m/s)^2 at the end of the horizon
    weight_centre: float = 0.02  # per m^2: ZMP away from the line midpoint / polygon centroid
    weight_zmp_rate: float = 1e-3  # per (m/s)^2 s: ZMP speed
    weight_shift: float = 0.1  # per m^2: foothold correction of a support still to land
    zmp_margin_m: float = 0.03  # the ZMP keeps this far inside its line / polygon


@dataclass(frozen=True)
class SupportPhase:
    """One coming phase: its duration, the xy [m] of the feet in stance (2: a line, >= 3: full
    stance) and, for a line whose feet may still move, the index of its shift unknown."""

    duration_s: float
    feet_xy_world: np.ndarray  # (n, 2)
    shift: int | None = None


@dataclass(frozen=True)
class BaseMotion:
    """The planned ZMP (piecewise linear), the CoM trajectory it gives from the start state and
    the foothold shifts of the supports still to land."""

    omega_hz: float  # sqrt(g / h) [1/s]
    times_s: np.ndarray  # (K + 1,) interval boundaries from now
    zmp_start_xy: np.ndarray  # (K, 2) ZMP at the start of each interval
    zmp_end_xy: np.ndarray  # (K, 2) ZMP at its end
    com_xy: np.ndarray  # (K + 1, 2) CoM at the boundaries
    com_vel_xy: np.ndarray  # (K + 1, 2)
    shifts_xy: np.ndarray  # (n_shifts, 2) [m]

    def zmp_at(self, t_s: np.ndarray) -> np.ndarray:
        """Planned ZMP (N, 2) at times from now (clamped to the horizon)."""
        i, frac = self._locate(t_s)
        return self.zmp_start_xy[i] + frac[:, None] * (self.zmp_end_xy[i] - self.zmp_start_xy[i])

    def com_at(self, t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """CoM position, velocity and acceleration (N, 2) at times from now (t >= 0; past the
        horizon the last interval is extrapolated)."""
        t = np.asarray(t_s, dtype=float)
        i, _ = self._locate(t)
        dt = t - self.times_s[i]
        tau = (self.times_s[i + 1] - self.times_s[i])[:, None]
        pa, pb = self.zmp_start_xy[i], self.zmp_end_xy[i]
        p_rate = (pb - pa) / tau
        p = pa + p_rate * dt[:, None]
        w = self.omega_hz
        ch, sh = np.cosh(w * dt)[:, None], np.sinh(w * dt)[:, None]
        c0, v0 = self.com_xy[i], self.com_vel_xy[i]
        pos = p + (c0 - pa) * ch + (v0 - p_rate) * sh / w
        vel = p_rate + (c0 - pa) * w * sh + (v0 - p_rate) * ch
        return pos, vel, w * w * (pos - p)

    def _locate(self, t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        t = np.asarray(t_s, dtype=float)
        i = np.clip(np.searchsorted(self.times_s, t, side="right") - 1, 0, len(self.times_s) - 2)
        tau = self.times_s[i + 1] - self.times_s[i]
        return i, np.clip((t - self.times_s[i]) / tau, 0.0, 1.0)


@dataclass(frozen=True)
class _KnotKind:
    """How a knot's ZMP depends on its unknowns, and where it must stay: ``normals @ offset >=
    bounds`` for the offset (the knot's own unknowns, along the line or in the plane)."""

    anchor: np.ndarray  # (2,) ZMP with all unknowns 0
    directions: np.ndarray  # (m, 2): ZMP change per unit of the knot's own unknowns
    shift: int | None  # shift unknown that moves this knot
    normals: np.ndarray  # (e, m)
    bounds: np.ndarray  # (e,)


_LINE_NORMALS = np.array([[1.0], [-1.0]])


def _knot_kind(phase: SupportPhase, margin_m: float) -> _KnotKind:
    feet = np.asarray(phase.feet_xy_world, dtype=float)
    if len(feet) == 2:
        (ax, ay), (bx, by) = feet
        length = max(math.hypot(bx - ax, by - ay), 1e-9)
        half = max(0.5 * length - margin_m, 0.0)
        return _KnotKind(np.array([0.5 * (ax + bx), 0.5 * (ay + by)]),
                         np.array([[(bx - ax) / length, (by - ay) / length]]), phase.shift,
                         _LINE_NORMALS, np.array([-half, -half]))
    cx, cy = feet.mean(axis=0)
    ring = sorted(feet.tolist(), key=lambda p: math.atan2(p[1] - cy, p[0] - cx))
    normals, bounds = [], []
    for (px, py), (qx, qy) in zip(ring, ring[1:] + ring[:1], strict=True):
        nx, ny = py - qy, qx - px  # inwards normal of a counter-clockwise ring
        norm = max(math.hypot(nx, ny), 1e-9)
        nx, ny = nx / norm, ny / norm
        normals.append((nx, ny))
        bounds.append(margin_m - (nx * (cx - px) + ny * (cy - py)))  # n.(c + o - p) >= margin
    return _KnotKind(np.array([cx, cy]), _EYE2, None, np.array(normals), np.array(bounds))


class BaseMotionPlanner:
    """Plans the CoM motion; keeps the solver of the constrained problem between calls."""

    def __init__(self, config: BaseMotionConfig) -> None:
        self.config = config
        self._qps: dict[tuple[int, int], proxqp.dense.QP] = {}
        self.constrained_solves = 0  # how often the bounds were active (the QP was needed)

    def plan(self, com_xy: np.ndarray, com_vel_xy: np.ndarray, phases: list[SupportPhase],
             v_ref_world: np.ndarray, com_height_m: float, heading_rad: float = 0.0,
             max_shift_m: tuple[float, float] = (np.inf, np.inf)) -> BaseMotion:
        """CoM motion and foothold shifts over ``phases`` from the CoM state now.

        Args:
            com_xy, com_vel_xy: CoM position [m] and velocity [m/s] now, world xy.
            phases: coming support phases (the first is the rest of the current one).
            v_ref_world: (len(phases), 2) reference CoM velocity in each phase [m/s], world xy.
            com_height_m: pendulum height h [m].
            heading_rad, max_shift_m: each shift stays within this box in the heading frame.
        """
        return plan_base_motion(com_xy, com_vel_xy, phases, v_ref_world, com_height_m,
                                self.config, heading_rad, max_shift_m, self)

    def solve_bounded(self, a: np.ndarray, b: np.ndarray, c: np.ndarray,
                      lower: np.ndarray) -> np.ndarray:
        """min |a z - b|^2 subject to c z >= lower (proxsuite, dense)."""
        n, m = a.shape[1], c.shape[0]
        qp = self._qps.get((n, m))
        if qp is None:
            qp = proxqp.dense.QP(n, 0, m)
            qp.settings.eps_abs = 1e-7
            qp.settings.max_iter = 500
            qp.settings.verbose = False
            self._qps[(n, m)] = qp
        qp.init(a.T @ a, -a.T @ b, None, None, c, lower, np.full(m, 1e20))
        qp.solve()
        self.constrained_solves += 1
        return np.array(qp.results.x)


def plan_base_motion(com_xy: np.ndarray, com_vel_xy: np.ndarray, phases: list[SupportPhase],
                     v_ref_world: np.ndarray, com_height_m: float, config: BaseMotionConfig,
                     heading_rad: float = 0.0,
                     max_shift_m: tuple[float, float] = (np.inf, np.inf),
                     solver: BaseMotionPlanner | None = None) -> BaseMotion:
    """CoM motion and foothold shifts over ``phases`` from the CoM state now (see the module
    docstring): the least-squares solution, or, if it leaves a support or a shift's box, the
    solution with those bounds (needs ``solver``; without one the bounds are not enforced)."""
    omega = math.sqrt(GRAVITY_MPS2 / com_height_m)
    active = [(m, ph) for m, ph in enumerate(phases) if ph.duration_s > 1e-6]
    kinds = [_knot_kind(ph, config.zmp_margin_m) for _, ph in active]
    n_shifts = 1 + max((ph.shift for _, ph in active if ph.shift is not None), default=-1)

    # --- knots (kind, first column of their own unknowns) and intervals (tau, a, b, phase)
    knots: list[tuple[_KnotKind, int]] = []
    n_unknowns = 2 * n_shifts

    def new_knot(kind: _KnotKind) -> int:
        nonlocal n_unknowns
        knots.append((kind, n_unknowns))
        n_unknowns += len(kind.directions)
        return len(knots) - 1

    intervals: list[tuple[float, int, int, int]] = []
    previous_end = -1
    for pos, ((m, phase), kind) in enumerate(zip(active, kinds, strict=True)):
        is_line = len(phase.feet_xy_world) == 2
        follows_polygon = pos > 0 and len(active[pos - 1][1].feet_xy_world) != 2
        next_is_line = pos + 1 < len(active) and len(active[pos + 1][1].feet_xy_world) == 2
        n = max(1, config.swing_intervals if is_line else config.stance_intervals)
        tau = phase.duration_s / n
        knot_a = previous_end if (is_line and follows_polygon) else new_knot(kind)
        for j in range(n):
            lift_off = j == n - 1 and not is_line and next_is_line
            knot_b = new_knot(kinds[pos + 1] if lift_off else kind)
            intervals.append((tau, knot_a, knot_b, m))
            knot_a = knot_b
        previous_end = knot_a

    # --- ZMP of every knot, affine in the unknowns: P = P0 + D z, (n_knots, 2) and (.., 2, nz)
    n_knots, nz = len(knots), n_unknowns
    zmp0 = np.array([kind.anchor for kind, _ in knots])
    zmp_d = np.zeros((n_knots, 2, nz))
    for j, (kind, col) in enumerate(knots):
        if len(kind.directions) == 1:
            zmp_d[j, :, col] = kind.directions[0]
        else:
            zmp_d[j, 0, col] = zmp_d[j, 1, col + 1] = 1.0
        if kind.shift is not None:
            zmp_d[j, 0, 2 * kind.shift] = zmp_d[j, 1, 2 * kind.shift + 1] = 1.0

    # --- pendulum: CoM position / velocity at the boundaries, linear in the knots' ZMP with
    # scalar coefficients shared by x and y: c_i = sc_i c0 + sv_i v0 + Tc_i . P, likewise v_i.
    # The contribution of interval k to boundary i >= k + 1 is the pendulum's transition over
    # t_i - t_(k+1) applied to that interval's response to its two knots.
    taus = np.array([iv[0] for iv in intervals])
    ka = np.array([iv[1] for iv in intervals])
    kb = np.array([iv[2] for iv in intervals])
    t_end = np.cumsum(taus)
    times = np.concatenate([[0.0], t_end])
    lag = np.maximum(times[:, None] - t_end[None, :], 0.0)
    after = times[:, None] >= t_end[None, :] - 1e-12
    ch_lag, sh_lag = np.cosh(omega * lag) * after, np.sinh(omega * lag) * after
    ch, sh = np.cosh(omega * taus), np.sinh(omega * taus)
    alpha_a, alpha_b = -ch + sh / (omega * taus), 1.0 - sh / (omega * taus)
    beta_a, beta_b = -omega * sh + (ch - 1.0) / taus, (1.0 - ch) / taus
    n_int = len(intervals)
    to_a, to_b = np.zeros((n_int, n_knots)), np.zeros((n_int, n_knots))
    to_a[np.arange(n_int), ka] = 1.0
    to_b[np.arange(n_int), kb] = 1.0
    tc = ((ch_lag * alpha_a + sh_lag * beta_a / omega) @ to_a
          + (ch_lag * alpha_b + sh_lag * beta_b / omega) @ to_b)
    tv = ((omega * sh_lag * alpha_a + ch_lag * beta_a) @ to_a
          + (omega * sh_lag * alpha_b + ch_lag * beta_b) @ to_b)
    ch_t, sh_t = np.cosh(omega * times), np.sinh(omega * times)
    s_c = np.column_stack([ch_t, sh_t / omega])  # (from c0, from v0)
    s_v = np.column_stack([omega * sh_t, ch_t])
    c0, v0 = np.asarray(com_xy, dtype=float), np.asarray(com_vel_xy, dtype=float)
    vel_off = s_v[:, 0:1] * c0 + s_v[:, 1:2] * v0 + tv @ zmp0  # (n_int + 1, 2)
    vel_mat = np.einsum("ij,jaz->iaz", tv, zmp_d)  # (n_int + 1, 2, nz)

    # --- weighted least squares
    phase_of = np.array([iv[3] for iv in intervals])
    v_ref = np.asarray(v_ref_world, dtype=float)[phase_of]  # (n_int, 2) at interval ends
    w_vel = np.sqrt(config.weight_velocity * taus)[:, None, None]
    rows = [(w_vel * vel_mat[1:]).reshape(-1, nz)]
    rhs = [(w_vel[:, :, 0] * (v_ref - vel_off[1:])).reshape(-1)]
    w_end = math.sqrt(config.weight_terminal_velocity)
    rows.append(w_end * vel_mat[-1])
    rhs.append(w_end * (v_ref[-1] - vel_off[-1]))
    w_rate = np.sqrt(config.weight_zmp_rate / taus)[:, None, None]
    rows.append((w_rate * (zmp_d[kb] - zmp_d[ka])).reshape(-1, nz))
    rhs.append((-w_rate[:, :, 0] * (zmp0[kb] - zmp0[ka])).reshape(-1))
    # Regularisation of the unknowns themselves: shifts, then offsets along lines / in polygons.
    weights = np.full(nz, config.weight_centre)
    weights[:2 * n_shifts] = config.weight_shift
    rows.append(np.diag(np.sqrt(weights)))
    rhs.append(np.zeros(nz))
    a = np.vstack(rows)
    b = np.concatenate(rhs)
    z = np.linalg.solve(a.T @ a, a.T @ b)
    if solver is not None and _violates(z, knots, n_shifts, heading_rad, max_shift_m):
        c, lower = _bounds(knots, nz, n_shifts, heading_rad, max_shift_m)
        z = solver.solve_bounded(a, b, c, lower)

    zmp = zmp0 + zmp_d @ z
    com = s_c[:, 0:1] * c0 + s_c[:, 1:2] * v0 + tc @ zmp
    com_vel = vel_off + vel_mat @ z
    return BaseMotion(omega_hz=omega, times_s=times, zmp_start_xy=zmp[ka], zmp_end_xy=zmp[kb],
                      com_xy=com, com_vel_xy=com_vel, shifts_xy=z[:2 * n_shifts].reshape(-1, 2))


def _shift_axes(heading_rad: float) -> np.ndarray:
    """Rows: the heading frame's x and y axes in world."""
    cos, sin = math.cos(heading_rad), math.sin(heading_rad)
    return np.array([[cos, sin], [-sin, cos]])


def _violates(z: np.ndarray, knots: list[tuple[_KnotKind, int]], n_shifts: int,
              heading_rad: float, max_shift_m: tuple[float, float]) -> bool:
    """Whether the unconstrained solution leaves a support or a shift box."""
    for kind, col in knots:
        if len(kind.directions) == 1:
            if abs(z[col]) > -kind.bounds[0] + 1e-9:
                return True
        elif (kind.normals @ z[col:col + 2] < kind.bounds - 1e-9).any():
            return True
    if n_shifts:
        shifts = z[:2 * n_shifts].reshape(-1, 2) @ _shift_axes(heading_rad).T
        return bool((np.abs(shifts) > np.asarray(max_shift_m) + 1e-9).any())
    return False


def _bounds(knots: list[tuple[_KnotKind, int]], nz: int, n_shifts: int, heading_rad: float,
            max_shift_m: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
    """Rows c and lower bounds of c z >= lower: every knot inside its support, every shift in
    its box (heading frame)."""
    rows, lower = [], []
    for kind, col in knots:
        block = np.zeros((len(kind.bounds), nz))
        block[:, col:col + kind.normals.shape[1]] = kind.normals
        rows.append(block)
        lower.append(kind.bounds)
    axes = _shift_axes(heading_rad)
    limits = np.minimum(np.asarray(max_shift_m, dtype=float), 1e3)
    for i in range(n_shifts):
        block = np.zeros((4, nz))
        block[0:2, 2 * i:2 * i + 2] = axes
        block[2:4, 2 * i:2 * i + 2] = -axes
        rows.append(block)
        lower.append(-np.concatenate([limits, limits]))
    return np.vstack(rows), np.concatenate(lower)
