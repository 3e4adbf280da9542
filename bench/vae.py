"""VAE timing: batch-1 encode + decode + contacts (p50 / p99) per shipped model, and a training
step at batch 256 (``python -m bench.vae``). One torch thread, as at run time (paper §IV-C: the
VAE must infer in <= 1 ms)."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import torch

from bench.common import percentiles_ms, save
from shared.vae import VaeConfig, VaeNet, vae_loss
from shared.vae_model import load_model

MODELS = Path(__file__).resolve().parents[1] / "models"
SHIPPED = ("anymal_b_l125_w256", "anymal_b_l6_w128")
PAPER_SIZES = {"anymal_b_l125_w256": (125, 256), "anymal_b_l6_w128": (6, 128)}


def inference_times(net: VaeNet, repeats: int, warmup: int = 200) -> dict[str, float]:
    """encode -> decode -> contacts of one window, as the planner does each tick."""
    from shared.features import AnchorConfig, FeatureStats
    from shared.vae_model import VaeModel

    cfg = net.config
    model = VaeModel(net, FeatureStats(np.zeros(cfg.state_dim), np.ones(cfg.state_dim)),
                     AnchorConfig(), None, {})
    rng = np.random.default_rng(0)
    window = rng.normal(size=(cfg.n_states, cfg.state_dim)).astype(np.float32)
    action = np.array([0.3, 0.0, 0.1], dtype=np.float32)
    times = []
    for i in range(warmup + repeats):
        start = time.perf_counter()
        mu, _ = model.encode(window)
        model.decode(mu, action)
        model.contacts(mu)
        if i >= warmup:
            times.append(time.perf_counter() - start)
    return percentiles_ms(times)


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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=2000)
    parser.add_argument("--train-repeats", type=int, default=30)
    args = parser.parse_args()
    torch.set_num_threads(1)
    results: dict[str, dict] = {}
    for name in SHIPPED:
        path = MODELS / name / "model.pt"
        if path.exists():
            net, source = load_model(path).net, str(path.relative_to(MODELS.parent))
        else:  # same architecture, untrained: the timing does not depend on the weights
            latent, width = PAPER_SIZES[name]
            net, source = VaeNet(VaeConfig(latent=latent, width=width)).eval(), "untrained"
        cfg = net.config
        entry = {"source": source, "latent": cfg.latent, "width": cfg.width,
                 "params": sum(p.numel() for p in net.parameters()),
                 "infer_encode_decode_contacts": inference_times(net, args.repeats),
                 "train_step_batch256": train_step_times(cfg, 256, args.train_repeats)}
        results[name] = entry
        inf, step = entry["infer_encode_decode_contacts"], entry["train_step_batch256"]
        print(f"{name:22s} ({source}): infer p50 {inf['p50_ms']:.3f} ms, p99 "
              f"{inf['p99_ms']:.3f} ms; train step (batch 256) p50 {step['p50_ms']:.1f} ms")
    results["threads"] = torch.get_num_threads()
    save("vae", results)


if __name__ == "__main__":
    main()
