"""Measure a gait envelope: ``vaeloco envelope [--model M] [--recipe R] [deviations]``.

Each corner of a candidate :class:`~vaeloco.services.operator.envelope.GaitEnvelope` (every
combination of its limits) is walked in one process, lockstep, with the whole walking system as
``vaeloco up`` runs it (sim, VAE planner, WBC, operator with its rate limits, ELBO monitor:
:func:`vaeloco.loops.walk_loop`): stand for ``stand_s``, trot at the nominal gait for
``nominal_s``, then one request with the corner's every parameter, the operator's ramps to it, and
``hold_s`` at the corner. A corner walks if nothing but the feet touched the ground and the base
never went below the fall height. Everything is measured from the sim's state.
"""

from __future__ import annotations

import dataclasses
import multiprocessing as mp
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from vaeloco.loops import WalkConfig, default_gait, walk_loop
from vaeloco.services.monitor.core import MonitorConfig
from vaeloco.services.operator.core import RateLimits
from vaeloco.services.operator.envelope import GaitEnvelope
from vaeloco.services.planner.recipe import NO_DEVIATIONS, Deviations
from vaeloco.shared.messages import DEFAULT_RECIPE, GaitParams


@dataclass(frozen=True)
class CornerRunConfig:
    robot: str = "anymal_b"
    model_path: Path | None = None  # None: the monitor's default model
    recipe: str = DEFAULT_RECIPE
    deviations: Deviations = NO_DEVIATIONS  # the VAE planner's departures from the paper (ours)
    stand_s: float = 0.5  # standing before the first request
    nominal_s: float = 1.5  # trotting at the nominal gait before the corner's request
    hold_s: float = 3.0  # at the corner, after the operator's ramps have reached it
    seed: int = 0
    # The trot before the corner: the paper's operating cadence (swing 0.25 s, §V) for the
    # quadrature recipe; the dataset's (0.5 s, §IV-A) for the paper's, which walks only there.
    nominal_swing_s: float | None = None

    def nominal(self, amplitude: float) -> GaitParams:
        swing_s = self.nominal_swing_s or (0.5 if self.recipe == "paper" else 0.25)
        return dataclasses.replace(default_gait("vae", amplitude), swing_s=swing_s)


@dataclass
class CornerResult:
    gait: dict  # the corner's GaitParams fields
    walked: bool
    fell: str | None  # why it counts as fallen, or None
    fell_at_s: float | None
    lowest_base_m: float
    vx_mps: float  # mean measured base-frame twist over the hold (nan if fell)
    vy_mps: float
    wz_radps: float


def ramp_s(start: GaitParams, goal: GaitParams, limits: RateLimits) -> float:
    """How long the operator's rate limits take from ``start`` to ``goal`` [s]."""
    return max(abs(getattr(goal, n) - getattr(start, n)) / getattr(limits, n)
               for n in GaitParams.field_specs())


def walk_corner(config: CornerRunConfig, corner: GaitParams) -> CornerResult:
    """Walk one corner (see the module docstring)."""
    walk = WalkConfig(robot=config.robot, planner="vae", seed=config.seed,
                      model_path=config.model_path, recipe=config.recipe,
                      deviations=config.deviations,
                      monitor=MonitorConfig(respond=False))  # as vaeloco up
    loop = walk_loop(dataclasses.replace(walk, gait=GaitParams(amplitude=0.0)))
    nominal = config.nominal(loop.planner.latent.drive_amplitude)
    lowest = float(loop.state.base_pos_world[2])
    twists: list[np.ndarray] = []
    t_request = config.stand_s + config.nominal_s
    t_end = t_request + ramp_s(nominal, corner, loop.operator.limits) + config.hold_s
    loop_fell, fell_at = None, None
    requested_nominal = requested_corner = False
    while loop.t_s < t_end:
        if not requested_nominal and loop.t_s >= config.stand_s:
            loop.request(**_fields(nominal))
            requested_nominal = True
        if not requested_corner and loop.t_s >= t_request:
            loop.request(**_fields(corner))
            requested_corner = True
        tick = loop.step()
        lowest = min(lowest, float(tick.next_state.base_pos_world[2]))
        if loop.t_s >= t_end - config.hold_s:
            twists.append(np.asarray(tick.next_state.base_twist_base, dtype=float))
        if tick.fell is not None:
            loop_fell, fell_at = tick.fell, loop.t_s
            break
    mean = np.mean(twists, axis=0) if twists and loop_fell is None else np.full(6, np.nan)
    return CornerResult(gait=_fields(corner), walked=loop_fell is None, fell=loop_fell,
                        fell_at_s=fell_at, lowest_base_m=lowest, vx_mps=float(mean[0]),
                        vy_mps=float(mean[1]), wz_radps=float(mean[5]))


def _fields(gait: GaitParams) -> dict[str, float]:
    return {name: float(getattr(gait, name)) for name in GaitParams.field_specs()}


def _walk_corner_job(args: tuple[CornerRunConfig, dict]) -> CornerResult:
    config, fields = args
    return walk_corner(config, GaitParams(**fields))


def measure(envelope: GaitEnvelope, config: CornerRunConfig, workers: int = 1,
            progress: bool = True) -> list[CornerResult]:
    """Walk every corner of ``envelope``; results in the order of :meth:`GaitEnvelope.corners`."""
    jobs = [(config, _fields(corner)) for corner in envelope.corners(config.nominal(0.0))]
    bar = tqdm(total=len(jobs), unit="corner", desc="envelope", disable=not progress,
               dynamic_ncols=True)
    results: list[CornerResult] = []
    if workers <= 1:
        for job in jobs:
            results.append(_walk_corner_job(job))
            bar.update(1)
    else:
        with mp.get_context("spawn").Pool(min(workers, len(jobs))) as pool:
            for result in pool.imap(_walk_corner_job, jobs):
                results.append(result)
                bar.update(1)
    bar.close()
    return results


def markdown_table(results: list[CornerResult]) -> str:
    rows = ["| swing [s] | stance [s] | amplitude | vx / vy / wz | walked | lowest base [m] | "
            "measured vx / vy / wz |", "|---|---|---|---|---|---|---|"]
    for r in results:
        g = r.gait
        outcome = "yes" if r.walked else f"fell at {r.fell_at_s:.2f} s ({r.fell})"
        rows.append(f"| {g['swing_s']:g} | {g['stance_s']:g} | {g['amplitude']:g} | "
                    f"{g['vx']:+g} / {g['vy']:+g} / {g['wz']:+g} | {outcome} | "
                    f"{r.lowest_base_m:.3f} | {r.vx_mps:+.2f} / {r.vy_mps:+.2f} / "
                    f"{r.wz_radps:+.2f} |")
    return "\n".join(rows)


def summary(results: list[CornerResult]) -> dict:
    return {"corners": len(results), "walked": sum(r.walked for r in results),
            "lowest_base_m": min(r.lowest_base_m for r in results),
            "results": [asdict(r) for r in results]}
