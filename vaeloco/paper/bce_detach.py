"""BCE through the encoder vs detached (paper §V-B, Figs. 4-5): the latent map of predicted stance.

Two models that differ only in ``detach_bce`` (same data, seed, budget and BCE target): with
the contact loss flowing into the encoder, or stopped at z so that only the predictor learns it.
For each, the encoder's posterior means mu of held-out expert walking give the cloud the robot
lives in; over a grid of its two gait dims (the card's drive and trot dims, the other dims at the
cloud's mean) the predictor's stance probability of LF (pair A) at tick k is the map. Two
numbers describe its boundary (the points where 0.4 < p < 0.6), in coordinates scaled by the
cloud's spread in each dim:

* **width**: the 10 → 90 % transition across it, ln 9 / (2 |grad p|) (exact for a logistic
  profile), the median over the boundary;
* **angle**: the boundary's angle to the nearest latent axis, 0° (axis-aligned) to 45°, from the
  mean of the doubled gradient angles (a boundary has no direction).

The paper: attached, crisp and axis-aligned stance boundaries; detached, fuzzy and rotated by
about 30°.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402

from vaeloco.paper.receptive_field import standardised_windows  # noqa: E402
from vaeloco.paper.results import write_results  # noqa: E402
from vaeloco.shared.episodes import Episode  # noqa: E402
from vaeloco.shared.vae_model import VaeModel  # noqa: E402

PAPER = ("attached: crisp, axis-aligned stance boundaries; detached: fuzzy, rotated by "
         "about 30 degrees (§V-B, Figs. 4-5)")
LF = 0  # legs LF, RF, LH, RH
GRID = 161  # 0.04 std a cell: the attached boundary is ~0.2 std wide
SPAN_STD = 3.0  # the map covers the cloud's mean +- 3 std in each gait dim


def detached_config(attached_card: dict[str, Any]) -> dict[str, Any]:
    """The attached model's training, with the BCE stopped at z: what the twin is trained with."""
    config = dict(attached_card["config"])
    config["detach_bce"] = True
    return {"config": config, "steps": int(attached_card["steps"]),
            "seed": int(attached_card["seed"]), "batch": int(attached_card["batch"]),
            "lr": float(attached_card["lr"]),
            "contact_target": attached_card["data"]["contact_target"]}


def train_detached_twin(attached: VaeModel, data: Path, out: Path,
                        steps: int | None = None) -> Path:
    """Train the model that differs from ``attached`` only in ``detach_bce`` (resumable)."""
    from vaeloco.shared.vae import VaeConfig
    from vaeloco.train import TrainConfig, train

    twin = detached_config(attached.card)
    config = TrainConfig(model=VaeConfig.from_dict(twin["config"]),
                         steps=steps or twin["steps"], batch=twin["batch"], lr=twin["lr"],
                         seed=twin["seed"], contact_target=twin["contact_target"],
                         milestones=())
    return train(data, out, config, name=f"{attached.card.get('name', 'model')}_detached")


def gait_dims(model: VaeModel, mu: np.ndarray) -> tuple[int, int]:
    """(drive dim, trot dim) from the model's card; a dim the card does not name is the widest
    other dim of the cloud."""
    spread = mu.std(axis=0)
    drive = model.latent.drive_dim if model.latent is not None else int(np.argmax(spread))
    trot = model.latent.trot_dim if model.latent is not None else -1
    if trot is None or trot < 0:
        spread = spread.copy()
        spread[drive] = -1.0
        trot = int(np.argmax(spread))
    return int(drive), int(trot)


QUICK_STEPS = 1500  # the CI budget: at 300 the crisper boundary went either way with the seed;
# at 1500 the attached one was the crisper for 7 of 8 seeds (REPRODUCTION.md)


def train_quick_pair(out: Path, steps: int = QUICK_STEPS, seed: int = 0) -> dict[str, Path]:
    """A 30 s expert dataset made now and both models (latent 6, width 32) trained on it
    for ``steps``: the whole experiment on a CI budget."""
    from vaeloco.paper.walks import quick_dataset
    from vaeloco.shared.vae import VaeConfig
    from vaeloco.train import TrainConfig, train

    data = quick_dataset(out / "data", seed, minutes=0.5)
    paths = {}
    for name, detach in (("attached", False), ("detached", True)):
        config = TrainConfig(model=VaeConfig(latent=6, width=32, detach_bce=detach),
                             steps=steps, batch=128, seed=seed, eval_every=steps,
                             checkpoint_every=steps, milestones=())
        paths[name] = train(data, out / name, config, name=f"quick_{name}", progress=False)
    return paths


@torch.inference_mode()
def encoder_means(model: VaeModel, windows: np.ndarray) -> np.ndarray:
    x = torch.from_numpy(windows.reshape(windows.shape[0], -1))
    mu, _ = model.net.encode(x)
    return mu.numpy()


@torch.inference_mode()
def stance_map(model: VaeModel, mu: np.ndarray, dims: tuple[int, int],
               grid: int = GRID) -> dict[str, Any]:
    """P(LF in stance) over the two gait dims, the other dims at the cloud's mean."""
    centre, spread = mu.mean(axis=0), mu.std(axis=0) + 1e-9
    axes = [np.linspace(centre[d] - SPAN_STD * spread[d], centre[d] + SPAN_STD * spread[d], grid)
            for d in dims]
    xx, yy = np.meshgrid(axes[0], axes[1])  # rows: second dim, columns: first dim
    z = np.tile(centre.astype(np.float32), (grid * grid, 1))
    z[:, dims[0]], z[:, dims[1]] = xx.ravel(), yy.ravel()
    logits = model.net.contact_logits(torch.from_numpy(z))
    p = torch.sigmoid(logits[:, 0, LF]).numpy().reshape(grid, grid)
    return {"p": p, "x": axes[0], "y": axes[1], "spread": spread[list(dims)]}


def boundary(stance: dict[str, Any]) -> dict[str, float]:
    """Width of the 10 → 90 % transition (in cloud stds) and its angle to the nearest axis."""
    p = stance["p"]
    xs = stance["x"] / stance["spread"][0]  # cloud-std units, so the two dims compare
    ys = stance["y"] / stance["spread"][1]
    dp_dy, dp_dx = np.gradient(p, ys, xs)
    on_boundary = (p > 0.4) & (p < 0.6)
    if not on_boundary.any():
        return {"width_std": float("nan"), "angle_deg": float("nan"), "boundary_points": 0,
                "stance_fraction": float(np.mean(p > 0.5))}
    gx, gy = dp_dx[on_boundary], dp_dy[on_boundary]
    slope = np.hypot(gx, gy)
    width = np.log(9.0) / (2.0 * np.maximum(slope, 1e-12))
    doubled = np.arctan2(gy, gx) * 2.0
    normal = 0.5 * np.arctan2(np.sin(doubled).mean(), np.cos(doubled).mean())
    off_axis = np.degrees(abs(normal)) % 90.0
    return {"width_std": float(np.median(width)), "angle_deg": float(min(off_axis, 90 - off_axis)),
            "boundary_points": int(on_boundary.sum()), "stance_fraction": float(np.mean(p > 0.5))}


def compare(models: dict[str, VaeModel], episodes: list[Episode], robot: str,
            windows_per_episode: int = 512) -> dict[str, Any]:
    """The map and its boundary numbers for each model (``attached``, ``detached``)."""
    out: dict[str, Any] = {"paper": PAPER, "runs": {}}
    for name, model in models.items():
        windows = standardised_windows(model, episodes, robot, windows_per_episode)
        mu = encoder_means(model, windows)
        dims = gait_dims(model, mu)
        stance = stance_map(model, mu, dims)
        out["runs"][name] = {
            "detach_bce": bool(model.config.detach_bce), "steps": model.card.get("steps"),
            "drive_dim": dims[0], "trot_dim": dims[1], **boundary(stance),
            "map": stance["p"].tolist(), "x": stance["x"].tolist(), "y": stance["y"].tolist(),
            "mu": mu[:: max(1, len(mu) // 600)][:, list(dims)].tolist()}
    return out


def plot(result: dict[str, Any], path: Path) -> None:
    """Figs. 4-5: P(LF stance) over the gait dims, attached beside detached."""
    names = list(result["runs"])
    fig, axes = plt.subplots(1, len(names), figsize=(5.5 * len(names), 4.6), squeeze=False)
    for ax, name in zip(axes[0], names, strict=True):
        m = result["runs"][name]
        x, y, p = np.asarray(m["x"]), np.asarray(m["y"]), np.asarray(m["map"])
        image = ax.imshow(p, origin="lower", extent=(x[0], x[-1], y[0], y[-1]), aspect="auto",
                          cmap="coolwarm", vmin=0.0, vmax=1.0)
        ax.contour(x, y, p, levels=[0.1, 0.5, 0.9], colors="k", linewidths=[0.5, 1.2, 0.5])
        mu = np.asarray(m["mu"])
        ax.scatter(mu[:, 0], mu[:, 1], s=2, c="k", alpha=0.3)
        ax.set(xlabel=f"z[{m['drive_dim']}] (drive)", ylabel=f"z[{m['trot_dim']}] (trot)",
               title=f"{name}: 10-90 % width {m['width_std']:.2f} std, "
                     f"{m['angle_deg']:.0f} deg off axis")
        fig.colorbar(image, ax=ax, label="P(LF in stance)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def write(result: dict[str, Any], out_dir: Path) -> Path:
    return write_results(out_dir, "bce_detach", result, plot,
                         drop_from_runs=("map", "x", "y", "mu"))
