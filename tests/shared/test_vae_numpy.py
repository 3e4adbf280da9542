"""The run-time numpy forward path (``shared.vae_model.NumpyVae``) against torch eager: the same
float32 numbers (max abs difference < 1e-5) on the shipped checkpoints and on a random net."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import torch

from vaeloco.shared.features import AnchorConfig, FeatureStats
from vaeloco.shared.model_paths import MODELS_DIR
from vaeloco.shared.vae import VaeConfig, VaeNet
from vaeloco.shared.vae_model import SlidingLayer, VaeModel, load_model

SHIPPED = ("anymal_b_l125_w256", "anymal_b_l6_w128")
TOLERANCE = 1e-5  # float32 rounding of sums in another order


def both(net: VaeNet, stats: FeatureStats | None = None) -> tuple[VaeModel, VaeModel]:
    cfg = net.config
    stats = stats or FeatureStats(np.zeros(cfg.state_dim), np.ones(cfg.state_dim))
    return (VaeModel(net, stats, AnchorConfig(), None, {}, backend="numpy"),
            VaeModel(net, stats, AnchorConfig(), None, {}, backend="torch"))


def max_diff(fast: VaeModel, ref: VaeModel, window: np.ndarray, action: np.ndarray,
             z: np.ndarray) -> float:
    """Largest |numpy - torch| over every output the planner and the monitor use."""
    pairs = []
    for got, want in ((fast.encode(window), ref.encode(window)),
                      (fast.encode_raw(fast.unstandardise(window)),
                       ref.encode_raw(ref.unstandardise(window)))):
        pairs += list(zip(got, want, strict=True))
    std = fast.stats.std  # decode_raw in feature units: compared in standardised units
    pairs += [(fast.decode(z, action), ref.decode(z, action)),
              (fast.decode_raw(z, action) / std, ref.decode_raw(z, action) / std),
              (fast.contacts(z), ref.contacts(z))]
    for got, want in pairs:
        assert got.shape == want.shape and got.dtype == want.dtype
    return float(max(np.abs(got - want).max() for got, want in pairs))


def test_random_net_matches_torch() -> None:
    torch.manual_seed(0)
    cfg = VaeConfig(latent=7, width=48, n_states=10)
    rng = np.random.default_rng(1)
    fast, ref = both(VaeNet(cfg).eval(), FeatureStats(rng.normal(size=60),
                                                      rng.uniform(0.5, 2.0, size=60)))
    for _ in range(20):
        window = rng.normal(size=(cfg.n_states, cfg.state_dim))
        z = rng.normal(size=cfg.latent) * 2.0  # both signs through every ELU
        assert max_diff(fast, ref, window, rng.normal(size=3), z) < TOLERANCE


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_models_match_torch(name: str) -> None:
    """Held-out-like inputs: the nominal window with noise, its posterior mean, and latents
    along the drive dim as the planner writes them."""
    path = MODELS_DIR / name / "model.pt"
    if not path.exists():
        pytest.skip(f"{path} missing")
    fast, ref = load_model(path), load_model(path, backend="torch")
    assert fast.fast is not None and ref.fast is None
    rng = np.random.default_rng(2)
    info = fast.latent
    for i in range(10):
        window = fast.nominal_window + 0.3 * rng.normal(size=fast.nominal_window.shape)
        z = np.asarray(info.z_nominal, dtype=np.float64)
        z[info.drive_dim] = info.drive_offset + info.drive_amplitude * np.sin(0.7 * i)
        action = np.array([0.3 * rng.normal(), 0.1 * rng.normal(), 0.2 * rng.normal()])
        assert max_diff(fast, ref, window, action, z) < TOLERANCE
        mu, _ = ref.encode(window)
        assert max_diff(fast, ref, window, action, mu) < TOLERANCE


def test_results_are_fresh_arrays() -> None:
    """A later call must not overwrite what an earlier one returned (the buffers are reused)."""
    torch.manual_seed(0)
    fast, _ = both(VaeNet(VaeConfig(latent=5, width=16, n_states=8)).eval())
    rng = np.random.default_rng(0)
    first = [fast.encode(rng.normal(size=(8, 60)))[0], fast.decode(np.ones(5), np.zeros(3)),
             fast.contacts(np.ones(5))]
    kept = [a.copy() for a in first]
    fast.encode(rng.normal(size=(8, 60)))
    fast.decode(-np.ones(5), np.ones(3))
    fast.contacts(-np.ones(5))
    for a, b in zip(first, kept, strict=True):
        np.testing.assert_array_equal(a, b)


def test_refresh_weights_follows_the_torch_module() -> None:
    torch.manual_seed(0)
    net = VaeNet(VaeConfig(latent=5, width=16, n_states=8)).eval()
    fast, ref = both(net)
    with torch.no_grad():
        net.predictor[-1].bias.add_(1.0)
    z = np.zeros(5)
    assert np.abs(fast.contacts(z) - ref.contacts(z)).max() > 1e-3  # stale copy
    fast.refresh_weights()
    assert np.abs(fast.contacts(z) - ref.contacts(z)).max() < TOLERANCE


def test_saturated_contact_logits_give_0_and_1_without_overflow() -> None:
    torch.manual_seed(0)
    net = VaeNet(VaeConfig(latent=5, width=16, n_states=8)).eval()
    with torch.no_grad():
        net.predictor[-1].bias.copy_(torch.tensor([500.0, -500.0] * 6))
    fast, ref = both(net)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        prob = fast.contacts(np.zeros(5))
    assert np.isfinite(prob).all()
    np.testing.assert_allclose(prob, ref.contacts(np.zeros(5)), atol=TOLERANCE)


def test_unknown_backend_is_rejected() -> None:
    with pytest.raises(ValueError):
        both_net = VaeNet(VaeConfig(latent=5, width=16, n_states=8))
        VaeModel(both_net, FeatureStats(np.zeros(60), np.ones(60)), AnchorConfig(), None, {},
                 backend="onnx")


@pytest.mark.parametrize(("rows", "near"), [(20, 4), (20, 6), (20, 20), (80, 16), (7, 3)])
def test_sliding_layer_is_the_full_layer_on_a_sliding_window(rows: int, near: int) -> None:
    """Every step's W x + b equals the full product (float32 rounding), before the stream is
    warm (computed in full) and after (near blocks + accumulated far blocks), over a long run."""
    rng = np.random.default_rng(rows + near)
    dim, hidden = 5, 32
    weight = rng.normal(size=(hidden, rows * dim)).astype(np.float32)
    bias = rng.normal(size=hidden).astype(np.float32)
    layer = SlidingLayer(weight, bias, rows, dim, near=near)
    stream_rows = rng.normal(size=(rows + 10 * rows, dim)).astype(np.float32)
    stream = layer.new_stream(stream_rows[:rows])
    for n in range(1, 10 * rows):
        window = np.ascontiguousarray(stream_rows[n:n + rows])
        assert stream.follows(window)
        got = stream.step(window, window.reshape(-1)).copy()
        want = weight.astype(np.float64) @ window.reshape(-1) + bias
        assert np.abs(got - want).max() < 1e-4 * max(1.0, np.abs(want).max())
        if n < rows:
            np.testing.assert_array_equal(got, weight @ window.reshape(-1) + bias)


def planner_windows(model: VaeModel, ticks: int, seed: int = 0) -> list[np.ndarray]:
    """The planner's encoder windows, tick by tick: N rows every r ticks of a 400 Hz history
    (a random walk around the nominal window's mean, standardised units), with a jump (as a
    reset makes) a third of the way in and one window repeated."""
    cfg = model.config
    span = cfg.stride * (cfg.n_states - 1) + 1
    rng = np.random.default_rng(seed)
    history = model.nominal_window.mean(axis=0) + np.cumsum(
        rng.normal(size=(ticks + span, cfg.state_dim)) * 0.05, axis=0)
    history[span + ticks // 3:] += 0.5  # the rows change from here on: every stream restarts
    windows = [history[k - span + 1:k + 1:cfg.stride] for k in range(span - 1, ticks + span)]
    windows.insert(ticks // 2, windows[ticks // 2])
    return windows


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_models_stream_like_the_planner_and_match_torch(name: str) -> None:
    """Encoding the planner's sliding windows (one stream per tick parity) gives torch's
    posterior at every tick, and most ticks go through the sliding first layer."""
    path = MODELS_DIR / name / "model.pt"
    if not path.exists():
        pytest.skip(f"{path} missing")
    fast, ref = load_model(path), load_model(path, backend="torch")
    cfg = fast.config
    worst, streamed = 0.0, 0
    windows = planner_windows(fast, 700)
    for window in windows:
        raw = fast.unstandardise(window)
        for got, want in zip(fast.encode_raw(raw), ref.encode_raw(raw), strict=True):
            worst = max(worst, float(np.abs(got - want).max()))
        streamed += fast.fast.streams[-1].steps >= cfg.n_states
    assert worst < TOLERANCE
    # warm-up (N steps per parity) at the start and after the jump
    assert streamed >= len(windows) - 2 * cfg.stride * cfg.n_states - 5, streamed


def test_windows_that_do_not_slide_by_one_row_are_computed_in_full() -> None:
    """A caller skipping ticks (the window jumps by several rows), alternating callers and
    repeats: every result still equals torch's."""
    torch.manual_seed(0)
    cfg = VaeConfig(latent=6, width=32, n_states=40, stride=2)  # 16 near, 24 far row blocks
    fast, ref = both(VaeNet(cfg).eval())
    rows = np.random.default_rng(3).normal(size=(600, cfg.state_dim))
    starts = list(range(0, 60, 3)) + list(range(60, 200)) + [199, 199, 5] + list(range(200, 300))
    streamed = 0
    for start in starts:
        streamed += bool(fast.fast.streams) and fast.fast.streams[-1].steps >= cfg.n_states
        window = rows[start:start + cfg.n_states]
        for got, want in zip(fast.encode(window), ref.encode(window), strict=True):
            assert np.abs(got - want).max() < TOLERANCE
    assert streamed > 100  # the sliding stretches did go through the far blocks
