"""MonitorCore on a real model and a real expert walk (sim + expert + WBC, lockstep): which
prediction is compared with which realised states, the sample rate, the events and the override.

The walk is recorded once; each test replays the recorded state stream into a fresh core, so the
ELBO values are those of a real walking robot. The expert walks here (the monitor does not know
who planned; the VAE planner's detection is in test_detection).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from vaeloco.closed_loop import ClosedLoop
from vaeloco.loops import WalkConfig, walk_loop
from vaeloco.services.monitor.core import MonitorConfig, MonitorCore
from vaeloco.shared.features import STATE_FIELDS, encoder_windows, episode_features
from vaeloco.shared.messages import GaitParams, RobotState
from vaeloco.shared.robots import ROBOT_SPECS
from vaeloco.shared.vae import kl_to_unit_normal

WALK_S = 3.0
NEVER = 1e12


@pytest.fixture(scope="module")
def walk() -> tuple[list[RobotState], list[GaitParams], ClosedLoop]:
    loop = walk_loop(WalkConfig(planner="expert",
                               monitor=MonitorConfig(threshold=NEVER, respond=False)))
    loop.set_twist(0.3, 0.0, 0.0)
    states, gaits = [], []
    for _ in range(round(WALK_S * 400)):
        record = loop.step()
        assert record.fell is None
        states.append(record.state)
        gaits.append(record.gait)
    return states, gaits, loop


def replay(states, gaits, core: MonitorCore, gait: GaitParams | None = None) -> list:
    return [core.step(s, gait or g) for s, g in zip(states, gaits, strict=True)]


def core_like(loop: ClosedLoop, **changes) -> MonitorCore:
    config = dataclasses.replace(loop.monitor.config, **changes)
    return MonitorCore(config, "anymal_b", model=loop.monitor.model)


def test_elbo_k_compares_the_window_ending_at_k_minus_19_with_the_realised_rows(walk):
    states, gaits, loop = walk
    model = loop.monitor.model
    core = core_like(loop)
    samples = {out.sample.k: out.sample for out in replay(states, gaits, core) if out.sample}
    # The offline (training) path: the same rows from the episode arrays, vectorised.
    arrays = {name: np.stack([getattr(s, name) for s in states]) for name in STATE_FIELDS}
    features = episode_features(arrays, ROBOT_SPECS["anymal_b"].torque_limit_nm, model.anchor)
    for k in (600, 601 + 200, 1100):
        sample = samples.get(k) or samples[k + 1]
        window_k = sample.window_k
        assert sample.k == window_k + 19
        window = model.standardise(encoder_windows(features, np.array([window_k]))[0])
        mu, logvar = model.encode(window)
        action = np.array([gaits[window_k].vx, gaits[window_k].vy, gaits[window_k].wz])
        prediction = model.decode(mu, action).astype(float)

        def recon(first_row: int, prediction: np.ndarray = prediction) -> float:
            realised = model.standardise(features[first_row:first_row + 20])
            return float(np.square(prediction - realised).sum() / 20)

        kl = float(kl_to_unit_normal(torch.from_numpy(mu)[None], torch.from_numpy(logvar)[None]))
        assert sample.recon == pytest.approx(recon(window_k), rel=1e-5, abs=1e-6)
        assert sample.kl == pytest.approx(kl, rel=1e-5, abs=1e-6)
        assert sample.elbo == pytest.approx(sample.recon + sample.kl, rel=1e-9)
        # One tick off either way is measurably another comparison (the test can fail).
        assert abs(recon(window_k + 1) - sample.recon) > 1e-3
        assert abs(recon(window_k - 1) - sample.recon) > 1e-3


def test_a_sample_every_two_ticks_known_19_ticks_after_its_window(walk):
    states, gaits, loop = walk
    outs = replay(states, gaits, core_like(loop))
    ks = [o.sample.k for o in outs if o.sample]
    window_ks = [o.sample.window_k for o in outs if o.sample]
    capacity = loop.monitor.features.capacity  # 159 rows: the first window ends at tick 158
    assert window_ks[0] == capacity - 1 and ks[0] == capacity - 1 + 19
    assert set(np.diff(ks)) == {2}
    assert all(o.elbo.k == o.sample.k for o in outs if o.sample)
    assert all(o.elbo.threshold == NEVER for o in outs if o.elbo)
    # Nominal walking is in the model's range (held-out ELBO of the card ~ 8.7).
    elbo = np.array([o.sample.elbo for o in outs if o.sample and o.sample.armed])
    assert 3.0 < np.median(elbo) < 20.0


def test_crossings_make_start_and_end_events_and_one_override_per_response(walk):
    states, gaits, loop = walk
    outs = replay(states, gaits, core_like(loop))
    armed = np.array([o.sample.elbo for o in outs if o.sample and o.sample.armed])
    threshold = float(np.percentile(armed, 90))  # crossed now and then by nominal walking
    core = core_like(loop, threshold=threshold, respond=True)
    outs = replay(states, gaits, core)
    events = [o.event for o in outs if o.event]
    overrides = [(o.sample.k, o.override) for o in outs if o.override]
    kinds = [e.kind for e in events]
    assert kinds[0] == "start" and len(kinds) >= 2
    assert all(a != b for a, b in zip(kinds, kinds[1:], strict=False))  # alternate
    assert [e.seq for e in events] == list(range(1, len(events) + 1))
    first_start = next(o for o in outs if o.event)
    assert first_start.sample.disturbed and first_start.sample.elbo > threshold
    assert first_start.override is not None
    assert first_start.override.swing_s == pytest.approx(0.5 * gaits[0].swing_s)
    assert first_start.override.expiry_s == 1.5
    # A start while the 1.5 s response runs does not extend it.
    gaps_s = np.diff([k for k, _ in overrides]) / 400
    assert np.all(gaps_s >= 1.5)
    starts = kinds.count("start")
    assert len(overrides) <= starts


def test_detect_only_sends_no_override(walk):
    states, gaits, loop = walk
    outs = replay(states, gaits, core_like(loop, threshold=0.0, respond=False))
    assert any(o.event for o in outs)
    assert not any(o.override for o in outs)


def test_standing_gait_disarms_the_monitor(walk):
    states, gaits, loop = walk
    standing = dataclasses.replace(gaits[0], amplitude=0.0)
    outs = replay(states, gaits, core_like(loop, threshold=0.0), gait=standing)
    assert any(o.sample for o in outs)
    assert not any(o.event or o.override for o in outs)
    assert not any(o.sample.armed for o in outs if o.sample)


def test_out_of_order_state_is_refused_and_a_gap_drops_the_history(walk):
    states, gaits, loop = walk
    core = core_like(loop)
    for s, g in zip(states[:400], gaits[:400], strict=True):
        core.step(s, g)
    with pytest.raises(ValueError, match="after tick"):
        core.step(states[300], gaits[300])
    outs = [core.step(s, g) for s, g in zip(states[410:800], gaits[410:800], strict=True)]
    assert core.gaps == 1
    first = next(i for i, o in enumerate(outs) if o.sample)
    assert outs[first].sample.window_k == states[410].k + 158  # a fresh window after the gap
