"""Training curves of one or more ``vaeloco train`` runs from their ``metrics.jsonl``: held-out
reconstruction error per element, KL, contact accuracy against steps (``vaeloco model curve``)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any


def read_metrics(run_dir: Path) -> list[dict[str, Any]]:
    path = Path(run_dir) / "metrics.jsonl"
    if not path.exists():
        raise FileNotFoundError(f"{path}: no metrics (not a training run folder?)")
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def plot_curves(run_dirs: list[Path], out: Path) -> Path:
    """One figure, three panels, one line per run; returns ``out``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8))
    for run_dir in run_dirs:
        rows = read_metrics(run_dir)
        steps = [r["step"] for r in rows]
        label = Path(run_dir).name
        axes[0].plot(steps, [r["val_mse_per_element"] for r in rows], label=label)
        axes[1].plot(steps, [r["val_kl"] for r in rows], label=label)
        axes[2].plot(steps, [100 * r["val_contact_accuracy"] for r in rows], label=label)
    titles = ("held-out MSE per element (standardised)", "held-out KL [nats]",
              "held-out contact accuracy [%]")
    for ax, title in zip(axes, titles, strict=True):
        ax.set_xlabel("training step")
        ax.set_title(title, fontsize=10)
        ax.grid(alpha=0.3)
    axes[0].set_yscale("log")
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
