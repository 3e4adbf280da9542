"""Receptive field of the encoder's gait dimensions (paper §V-C): which inputs, how far back.

For encoder windows X_k of expert walking, the saliency of input (row t, feature f) for latent
dim d is |x_tf * d mu_d / d x_tf| (gradient times input, in standardised units), averaged over
the windows and normalised to sum to 1 per dim. It is reported as a heat map over features x
window rows and summed per feature group (q, ee, tau, lambda, cdot, dc) and per window quarter.
The paper finds the gait dims driven by contact forces, recent torques and base velocity.

A check that the map means something (occlusion): replacing the most salient feature group by
its training mean moves mu_d more than replacing the least salient one.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402

from vaeloco.paper.results import write_results  # noqa: E402
from vaeloco.shared.clock import TICK_S  # noqa: E402
from vaeloco.shared.episodes import Episode  # noqa: E402
from vaeloco.shared.features import (  # noqa: E402
    FEATURE_NAMES,
    FEATURE_SLICES,
    N_STATES,
    STRIDE_TICKS,
    encoder_windows,
    episode_features,
    torque_limit_nm,
)
from vaeloco.shared.vae_model import VaeModel  # noqa: E402

PAPER = "contact forces, recent torques and base velocity drive the gait dims (§V-C)"


def standardised_windows(model: VaeModel, episodes: list[Episode], robot: str,
                         per_episode: int, seed: int = 0) -> np.ndarray:
    """Up to ``per_episode`` encoder windows (standardised, (B, N, 60)) of each episode."""
    rng = np.random.default_rng(seed)
    first = (N_STATES - 1) * STRIDE_TICKS
    out = []
    for episode in episodes:
        rows = episode_features(episode.arrays, torque_limit_nm(robot), model.anchor)
        ks = np.arange(first, rows.shape[0])
        ks = rng.choice(ks, size=min(per_episode, ks.size), replace=False)
        out.append(model.standardise(encoder_windows(rows, np.sort(ks))))
    return np.concatenate(out).astype(np.float32)


def saliency(model: VaeModel, windows: np.ndarray, dims: list[int]) -> np.ndarray:
    """|x * d mu / d x| per dim, averaged over windows: (len(dims), N, 60), each summing to 1."""
    x = torch.from_numpy(windows).requires_grad_(True)
    mu, _ = model.net.encode(x)
    maps = []
    for d in dims:
        (grad,) = torch.autograd.grad(mu[:, d].sum(), x, retain_graph=True)
        value = (grad * x).abs().mean(dim=0).detach().numpy()
        maps.append(value / value.sum())
    return np.stack(maps)


def occlusion_shift(model: VaeModel, windows: np.ndarray, dim: int, group: str) -> float:
    """Mean |change of mu_dim| when ``group``'s features are set to the training mean (0)."""
    with torch.inference_mode():
        x = torch.from_numpy(windows)
        masked = x.clone()
        masked[:, :, FEATURE_SLICES[group]] = 0.0
        mu, _ = model.net.encode(x)
        mu_masked, _ = model.net.encode(masked)
    return float((mu_masked[:, dim] - mu[:, dim]).abs().mean())


def receptive_field(model: VaeModel, episodes: list[Episode], robot: str,
                    windows_per_episode: int = 256) -> dict[str, Any]:
    """The numbers behind the figure (see the module docstring)."""
    if model.latent is None:
        raise ValueError("the checkpoint has no drive / trot dimension")
    dims = {"drive": model.latent.drive_dim, "trot": model.latent.trot_dim}
    dims = {name: d for name, d in dims.items() if d >= 0}
    windows = standardised_windows(model, episodes, robot, windows_per_episode)
    maps = saliency(model, windows, list(dims.values()))
    result: dict[str, Any] = {"windows": int(windows.shape[0]), "paper": PAPER, "dims": {}}
    quarter = N_STATES // 4
    for (name, d), heat in zip(dims.items(), maps, strict=True):
        groups = {g: float(heat[:, s].sum()) for g, s in FEATURE_SLICES.items()}
        ranked = sorted(groups, key=groups.get, reverse=True)
        per_feature = heat.sum(axis=0)
        top = np.argsort(per_feature)[::-1][:6]
        result["dims"][name] = {
            "dim": d, "group_share": groups, "groups_ranked": ranked,
            # Row 0 is the oldest state of the window (k - r(N-1)), the last row is x_k.
            "window_quarter_share_oldest_to_newest": [
                float(heat[i * quarter:(i + 1) * quarter].sum()) for i in range(4)],
            "top_features": [(FEATURE_NAMES[i], float(per_feature[i])) for i in top],
            "occlusion_shift": {g: occlusion_shift(model, windows, d, g)
                                for g in (ranked[0], ranked[-1])},
        }
    result["maps"] = {name: heat.tolist() for name, heat in zip(dims, maps, strict=True)}
    return result


def plot(result: dict[str, Any], path: Path) -> None:
    names = list(result["maps"])
    fig, axes = plt.subplots(len(names), 1, figsize=(11, 3.6 * len(names)), squeeze=False,
                             constrained_layout=True)
    offsets = [(s.start, g) for g, s in FEATURE_SLICES.items()]
    for ax, name in zip(axes[:, 0], names, strict=True):
        heat = np.asarray(result["maps"][name])  # (N, 60)
        age_s = (N_STATES - 1 - np.arange(N_STATES)) * STRIDE_TICKS * TICK_S
        image = ax.imshow(heat.T, aspect="auto", cmap="magma", origin="lower",
                          extent=(age_s[0], age_s[-1], -0.5, heat.shape[1] - 0.5))
        ax.set_yticks([o + (FEATURE_SLICES[g].stop - o) / 2 - 0.5 for o, g in offsets],
                      [g for _, g in offsets])
        for o, _ in offsets[1:]:
            ax.axhline(o - 0.5, color="white", linewidth=0.5)
        ax.set_xlabel("age of the state in the window [s] (0 = x_k)")
        ax.set_title(f"saliency of z[{result['dims'][name]['dim']}] ({name} dim), "
                     f"{result['windows']} windows")
        fig.colorbar(image, ax=ax, label="share")
    fig.savefig(path, dpi=120)
    plt.close(fig)


def write(result: dict[str, Any], out_dir: Path) -> Path:
    return write_results(out_dir, "receptive_field", result, plot)
