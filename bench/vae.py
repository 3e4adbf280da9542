"""VAE timing (``python -m bench.vae``): batch-1 encode + decode + contacts (p50 / p99) per shipped
model, for the run-time numpy path (:class:`shared.vae_model.NumpyVae`) and torch eager, and a
training step at batch 256 (steps/s). One thread, as at run time (paper §IV-C: the VAE must infer
in <= 1 ms; issue target: p99 <= 0.25 ms for the full model).

Two inputs: the same window every call (the checkpoint's nominal window, a real held-out state
history: the numpy path computes the encoder's first layer in full) and the planner's stream
(a new 400 Hz row every call, the window sliding as the planner's does: the numpy path's sliding
first layer). The two backends are timed in alternating blocks on the same inputs, so a busy
machine slows both alike; the load average before and after is saved with the numbers.
``--realtime`` times inference under SCHED_FIFO, the planner's scheduling class (needs
CAP_SYS_NICE), so other processes at normal priority cannot preempt it.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
import torch

from bench.common import percentiles_ms, save
from vaeloco.shared.blas import set_blas_threads
from vaeloco.shared.features import AnchorConfig, FeatureStats
from vaeloco.shared.model_paths import MODELS_DIR
from vaeloco.shared.runtime import set_scheduling
from vaeloco.shared.vae import VaeConfig, VaeNet, vae_loss
from vaeloco.shared.vae_model import NumpyVae, VaeModel, load_model

SHIPPED = ("anymal_b_l125_w256", "anymal_b_l6_w128")
PAPER_SIZES = {"anymal_b_l125_w256": (125, 256), "anymal_b_l6_w128": (6, 128)}
BACKENDS = ("numpy", "torch")


def one_tick(model: VaeModel, window: np.ndarray, action: np.ndarray) -> float:
    """Seconds for encode -> decode -> contacts of one window, as the planner does each tick."""
    start = time.perf_counter()
    mu, _ = model.encode(window)
    model.decode(mu, action)
    model.contacts(mu)
    return time.perf_counter() - start


def inference_times(models: dict[str, VaeModel], windows: list[np.ndarray], repeats: int,
                    block: int = 250, warmup: int = 200) -> dict[str, dict[str, float]]:
    """p50 / p99 per backend, the backends alternating every ``block`` calls; each backend
    walks the same ``windows`` in order (cycling), so a sliding sequence stays one stream."""
    action = np.array([0.3, 0.0, 0.1], dtype=np.float32)
    times: dict[str, list[float]] = {name: [] for name in models}
    position = dict.fromkeys(models, 0)

    def run(name: str, calls: int) -> list[float]:
        out = []
        for _ in range(calls):
            out.append(one_tick(models[name], windows[position[name] % len(windows)], action))
            position[name] += 1
        return out

    for name in models:
        run(name, warmup)
    while min(len(t) for t in times.values()) < repeats:
        for name in models:
            times[name] += run(name, block)
    return {name: percentiles_ms(t[:repeats]) for name, t in times.items()}


def planner_windows(model: VaeModel, ticks: int, seed: int = 0) -> list[np.ndarray]:
    """The planner's encoder windows tick by tick: N rows every r ticks of a 400 Hz history (a
    random walk around the nominal window's mean, standardised units), each a fresh array."""
    cfg = model.config
    span = cfg.stride * (cfg.n_states - 1) + 1
    start = np.zeros(cfg.state_dim) if model.nominal_window is None else \
        model.nominal_window.mean(axis=0)
    history = (start + np.cumsum(np.random.default_rng(seed).normal(
        size=(ticks + span, cfg.state_dim)) * 0.05, axis=0)).astype(np.float32)
    return [np.array(history[k - span + 1:k + 1:cfg.stride]) for k in range(span - 1,
                                                                          ticks + span)]


def first_layer_times(model: VaeModel, window: np.ndarray, repeats: int) -> dict[str, float]:
    """The encoder's first layer alone (one sgemv over its (width, N dim) float32 weights): the
    part of the numpy path that streams the most memory, a floor for the whole call."""
    layer = model.fast.encoder if model.fast is not None else NumpyVae(model.net).encoder
    weights, out = layer.weights[0], np.empty(layer.weights[0].shape[0], dtype=np.float32)
    x = np.ascontiguousarray(np.reshape(window, -1), dtype=np.float32)
    times = []
    for i in range(repeats + 200):
        start = time.perf_counter()
        np.dot(weights, x, out=out)
        if i >= 200:
            times.append(time.perf_counter() - start)
    return percentiles_ms(times) | {"weights_mb": weights.nbytes / 1e6}


def max_abs_diff(models: dict[str, VaeModel], window: np.ndarray) -> float:
    """Largest difference between the backends' outputs (mu, logvar, decoded rows, contacts)."""
    action = np.array([0.3, 0.0, 0.1], dtype=np.float32)
    outs = []
    for model in models.values():
        mu, logvar = model.encode(window)
        outs.append([mu, logvar, model.decode(mu, action), model.contacts(mu)])
    return float(max(np.abs(a - b).max() for a, b in zip(*outs, strict=True)))


def train_step_times(config: VaeConfig, batch: int, repeats: int) -> dict[str, float]:
    torch.manual_seed(0)
    net = VaeNet(config)
    opt = torch.optim.Adam(net.parameters(), lr=1e-3)
    g = torch.Generator().manual_seed(0)
    windows = torch.randn(batch, config.n_states, config.state_dim, generator=g)
    action = torch.randn(batch, 3, generator=g)
    targets = torch.randn(batch, config.horizon, config.state_dim, generator=g)
    contacts = (torch.rand(batch, config.contact_ticks, 4, generator=g) > 0.5).float()
    times = []
    for i in range(repeats + 5):
        start = time.perf_counter()
        terms = vae_loss(net, windows, action, targets, contacts, generator=g)
        opt.zero_grad()
        terms.total.backward()
        opt.step()
        if i >= 5:
            times.append(time.perf_counter() - start)
    return percentiles_ms(times)


def build(name: str) -> tuple[dict[str, VaeModel], np.ndarray, str]:
    """Both backends of a shipped model (untrained if it is missing: same cost) and a window."""
    path = MODELS_DIR / name / "model.pt"
    if path.exists():
        models = {b: load_model(path, backend=b) for b in BACKENDS}
        source = str(path.relative_to(MODELS_DIR.parent))
    else:
        latent, width = PAPER_SIZES[name]
        net = VaeNet(VaeConfig(latent=latent, width=width)).eval()
        stats = FeatureStats(np.zeros(net.config.state_dim), np.ones(net.config.state_dim))
        models = {b: VaeModel(net, stats, AnchorConfig(), None, {}, backend=b) for b in BACKENDS}
        source = "untrained"
    model = models["numpy"]
    window = model.nominal_window
    if window is None:
        cfg = model.config
        window = np.random.default_rng(0).normal(size=(cfg.n_states, cfg.state_dim))
    return models, np.asarray(window, dtype=np.float32), source


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=3000)
    parser.add_argument("--train-repeats", type=int, default=30)
    parser.add_argument("--realtime", action="store_true",
                        help="time inference under SCHED_FIFO (the planner's scheduling)")
    args = parser.parse_args()
    torch.set_num_threads(1)
    results: dict[str, object] = {"load_average_before": list(os.getloadavg()),
                                  "numpy_blas_one_thread": set_blas_threads(1)}
    for name in SHIPPED:
        models, window, source = build(name)
        cfg = models["numpy"].config
        scheduling = set_scheduling("realtime") if args.realtime else "normal"
        try:
            infer = inference_times(models, [window], args.repeats)
            stream = inference_times(models, planner_windows(models["numpy"], 4000),
                                     args.repeats)
            first_layer = first_layer_times(models["numpy"], window, args.repeats)
        finally:
            if scheduling == "realtime":
                os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
        step = train_step_times(cfg, 256, args.train_repeats)
        entry = {"source": source, "latent": cfg.latent, "width": cfg.width,
                 "params": sum(p.numel() for p in models["numpy"].net.parameters()),
                 "scheduling": scheduling,
                 "infer_encode_decode_contacts": infer,
                 "infer_planner_stream": stream,
                 "numpy_first_encoder_layer_only": first_layer,
                 "numpy_vs_torch_max_abs_diff": max_abs_diff(models, window),
                 "train_step_batch256": step, "train_steps_per_s": 1e3 / step["p50_ms"]}
        results[name] = entry
        line = ", ".join(f"{b} p50 {infer[b]['p50_ms']:.3f} / p99 {infer[b]['p99_ms']:.3f} ms"
                         for b in BACKENDS) + "; planner stream " + ", ".join(
            f"{b} p50 {stream[b]['p50_ms']:.3f} / p99 {stream[b]['p99_ms']:.3f} ms"
            for b in BACKENDS)
        print(f"{name:22s} ({source}, {scheduling}): infer {line}; max |numpy - torch| "
              f"{entry['numpy_vs_torch_max_abs_diff']:.2g}; first encoder layer alone "
              f"({first_layer['weights_mb']:.1f} MB) p50 {first_layer['p50_ms']:.3f} ms; "
              f"train step (batch 256) p50 "
              f"{step['p50_ms']:.1f} ms = {entry['train_steps_per_s']:.1f} steps/s")
    results["threads"] = torch.get_num_threads()
    results["load_average_after"] = list(os.getloadavg())
    print(f"load average before {results['load_average_before']}, after "
          f"{results['load_average_after']}")
    save("vae", results)


if __name__ == "__main__":
    main()
