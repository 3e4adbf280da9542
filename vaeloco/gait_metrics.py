"""Gait measurements from a recorded RobotState stream (arrays as in ``vaeloco.shared.episodes``).

All from what the sim measured: contact flags (foot normal force above the sim's threshold), foot
positions and the base twist; nothing from the planner's beliefs.
"""

from __future__ import annotations

import numpy as np


def _runs(flags: np.ndarray) -> list[tuple[int, int]]:
    """[start, end) index ranges of the True runs that start and end inside the array."""
    padded = np.concatenate([[False], flags.astype(bool), [False]])
    edges = np.flatnonzero(np.diff(padded.astype(int)))
    runs = list(zip(edges[0::2], edges[1::2], strict=True))
    return [(a, b) for a, b in runs if a > 0 and b < len(flags)]


def swing_runs(contact: np.ndarray) -> list[tuple[int, int, int]]:
    """(leg, start, end) of every complete swing (no contact) of each leg, index ranges."""
    out = []
    for leg in range(contact.shape[1]):
        out.extend((leg, a, b) for a, b in _runs(contact[:, leg] < 0.5))
    return out


MIN_SWING_S = 0.05  # a foot off the ground for less than this flickered: no swing


def swing_durations_s(contact: np.ndarray, dt_s: float,
                      min_duration_s: float = MIN_SWING_S) -> np.ndarray:
    """Durations [s] of the complete swings of all legs (shorter flickers are not swings)."""
    durations = np.array([(b - a) * dt_s for _, a, b in swing_runs(contact)])
    return durations[durations >= min_duration_s] if durations.size else durations


def full_stance_runs(contact: np.ndarray) -> list[tuple[int, int]]:
    """(start, end) index ranges of the complete four-foot stances between swings."""
    return _runs((contact > 0.5).all(axis=1))


def full_stance_durations_s(contact: np.ndarray, dt_s: float) -> np.ndarray:
    """Durations [s] of the complete four-foot stances between swings."""
    return np.array([(b - a) * dt_s for a, b in full_stance_runs(contact)])


def apex_clearances_m(foot_z_world: np.ndarray, contact: np.ndarray, foot_radius_m: float,
                      dt_s: float, min_duration_s: float = 0.05) -> np.ndarray:
    """Highest foot-sphere bottom above the ground [m] in each complete swing."""
    out = []
    for leg, a, b in swing_runs(contact):
        if (b - a) * dt_s >= min_duration_s:
            out.append(foot_z_world[a:b, leg].max() - foot_radius_m)
    return np.array(out)


def twist_tracking_errors(t_s: np.ndarray, twist_base: np.ndarray, command: np.ndarray,
                          settle_s: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Per command window (constant ``command`` rows), from ``settle_s`` after it started: the
    norm of the mean linear velocity error [m/s] (vx, vy) and the mean yaw-rate error [rad/s].

    Args:
        t_s: (T,) times; twist_base: (T, 6) measured base twist; command: (T, 3) vx, vy, wz.
    """
    changes = np.flatnonzero(np.any(np.diff(command, axis=0) != 0.0, axis=1)) + 1
    starts = np.concatenate([[0], changes])
    ends = np.concatenate([changes, [len(t_s)]])
    lin, ang = [], []
    for a, b in zip(starts, ends, strict=True):
        window = (t_s[a:b] >= t_s[a] + settle_s)
        if window.sum() < 10:
            continue
        error = twist_base[a:b][window][:, [0, 1, 5]] - command[a:b][window]
        mean = error.mean(axis=0)
        lin.append(float(np.hypot(mean[0], mean[1])))
        ang.append(float(abs(mean[2])))
    return np.array(lin), np.array(ang)
