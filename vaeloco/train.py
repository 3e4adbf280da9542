"""Training the VAE on the expert dataset (paper §III, §IV-B): ``train(data=..., out=...)``.

Data: every ``episode_*.npz`` in ``data`` (episodes whose meta says ``fell`` are skipped). The
features of each episode are computed once (:func:`vaeloco.shared.features.episode_features`),
standardised with the training episodes' statistics and concatenated; a training sample is an
(episode, k) pair drawn uniformly over all valid k (full N-row history behind k, 20 rows ahead):
window = X_k, action = the commanded twist at k, targets = rows k..k+19, contacts = the feet in
contact at k, k+1, k+2 as the robot *measured* them (``contact``; paper §III: the recorded
contact states), or with ``contact_target="planned"`` the expert's planned schedule
(``planned_contact``, what the controller was asked to do; our earlier choice, kept to compare).

Held out: every 10th episode in sorted order (positions 9, 19, ...; at least one), so the split
stays put when the dataset grows (a resumed run keeps its split and assigns episodes added since
by the same rule). Statistics, split and RNG live in the training state, so a
resumed run continues exactly (step count, optimiser, both generators, wall time).

Files, all in ``out`` so that a run's folder is the whole run: ``model.pt`` (the checkpoint,
rewritten at every checkpoint), ``card.json`` and ``card.md`` (model card), ``metrics.jsonl`` (one
line per evaluation), ``state.pt.xz`` (the resumable training state with the optimiser, lzma,
replaced atomically at every checkpoint: an interruption loses at most one checkpoint interval) and
``milestones/step_<N>/`` (checkpoint and card kept at the paper-budget milestones
:data:`MILESTONES`). The state is small (18.5 MiB for 125/256, 8.3 MiB for 6/128), so it can be
kept with the run.
"""

from __future__ import annotations

import io
import json
import lzma
import math
import shutil
import sys
import time
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from vaeloco.shared.clock import CONTROL_RATE_HZ
from vaeloco.shared.episodes import Episode
from vaeloco.shared.features import (
    FEATURE_SLICES,
    AnchorConfig,
    FeatureStats,
    encoder_windows,
    episode_features,
    torque_limit_nm,
    window_offsets,
)
from vaeloco.shared.vae import VaeConfig, VaeNet, vae_loss
from vaeloco.shared.vae_latent import calibrate_drive, centre_offset, find_latent_dims, posterior
from vaeloco.shared.vae_model import LatentInfo, save_checkpoint

VAL_EVERY = 10  # every 10th episode is held out (10 %)
VAL_WINDOWS = 4096  # fixed held-out sample for the metrics
PAPER_STEPS = 1_000_000  # paper §IV-B: 1e6 training steps
MILESTONES = (20_000, 100_000, 300_000, 1_000_000)  # checkpoints kept on the way to the budget
STATE_NAME = "state.pt.xz"  # lzma: 21.4 -> 18.5 MiB for 125/256 (float32 weights and moments)


def save_state(state: dict[str, Any], path: Path) -> None:
    """The resumable state, lzma-compressed, replaced atomically (a crash keeps the old one)."""
    buffer = io.BytesIO()
    torch.save(state, buffer)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_bytes(lzma.compress(buffer.getvalue(), preset=6))
    tmp.replace(path)


def load_state(path: Path) -> dict[str, Any]:
    """A state written by :func:`save_state`."""
    return torch.load(io.BytesIO(lzma.decompress(Path(path).read_bytes())), map_location="cpu",
                      weights_only=False)


@dataclass
class EpisodeArrays:
    """One episode's training arrays (raw features)."""

    name: str
    features: np.ndarray  # (T, 60) feature units
    action: np.ndarray  # (T, 3) commanded vx, vy, wz
    contact: np.ndarray  # (T, 4) contact target


def episode_paths(data: Path) -> list[Path]:
    paths = sorted(Path(data).glob("episode_*.npz"), key=lambda p: (len(p.stem), p.stem))
    if not paths:
        raise FileNotFoundError(f"no episode_*.npz in {data}")
    return paths


def load_episode(path: Path, anchor: AnchorConfig, contact_target: str) -> EpisodeArrays | None:
    """Features of one episode, or None if it should not be trained on (fell)."""
    episode = Episode.load(path)
    if episode.meta.get("fell"):
        return None
    robot = episode.meta.get("robot", "anymal_b")
    features = episode_features(episode.arrays, torque_limit_nm(robot), anchor)
    ticks = episode.ticks
    action = episode.arrays.get("command_twist", np.zeros((ticks, 3)))
    if contact_target == "planned" and "planned_contact" in episode.arrays:
        contact = episode.arrays["planned_contact"]
    elif contact_target in ("planned", "measured"):
        contact = episode.arrays["contact"]
    else:
        raise ValueError(f"contact_target must be 'planned' or 'measured', not {contact_target}")
    return EpisodeArrays(path.stem, features, np.asarray(action, float),
                         (np.asarray(contact) > 0.5).astype(np.float64))


def split_names(names: list[str]) -> tuple[list[str], list[str]]:
    """(train, val): every VAL_EVERY-th name in order is held out, at least one if > 1."""
    val = [n for i, n in enumerate(names) if i % VAL_EVERY == VAL_EVERY - 1]
    if not val and len(names) > 1:
        val = [names[-1]]
    return [n for n in names if n not in val], val


class WindowSampler:
    """Concatenated standardised episodes with the valid k of each; builds batches by indexing."""

    def __init__(self, episodes: list[EpisodeArrays], stats: FeatureStats, config: VaeConfig,
                 device: torch.device) -> None:
        history = (config.n_states - 1) * config.stride
        ahead = max(config.horizon, config.contact_ticks) - 1
        feats, actions, contacts, valid = [], [], [], []
        offset = 0
        for ep in episodes:
            ticks = ep.features.shape[0]
            if ticks > history + ahead:
                feats.append(stats.standardise(ep.features))
                actions.append(ep.action)
                contacts.append(ep.contact)
                valid.append(offset + np.arange(history, ticks - ahead))
                offset += ticks
        if not valid:
            raise ValueError("no episode is long enough for one training window")
        self.features = torch.as_tensor(np.concatenate(feats), dtype=torch.float32, device=device)
        self.action = torch.as_tensor(np.concatenate(actions), dtype=torch.float32, device=device)
        self.contact = torch.as_tensor(np.concatenate(contacts), dtype=torch.float32,
                                       device=device)
        self.valid = torch.as_tensor(np.concatenate(valid), device=device)
        self.window_offsets = torch.as_tensor(window_offsets(config.n_states, config.stride),
                                              device=device)
        self.horizon_offsets = torch.arange(config.horizon, device=device)
        self.contact_offsets = torch.arange(config.contact_ticks, device=device)

    def __len__(self) -> int:
        return int(self.valid.numel())

    def batch(self, rows: torch.Tensor) -> tuple[torch.Tensor, ...]:
        """(windows, action, targets, contacts) at global rows ``rows``."""
        return (self.features[rows[:, None] + self.window_offsets],
                self.action[rows],
                self.features[rows[:, None] + self.horizon_offsets],
                self.contact[rows[:, None] + self.contact_offsets])

    def sample(self, batch: int, generator: torch.Generator) -> tuple[torch.Tensor, ...]:
        pick = torch.randint(len(self), (batch,), generator=generator)
        return self.batch(self.valid[pick.to(self.valid.device)])


def pick_device(device: str) -> torch.device:
    if device == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    return torch.device(device)


@torch.no_grad()
def evaluate(net: VaeNet, sampler: WindowSampler, rows: torch.Tensor,
             chunk: int = 1024) -> dict[str, float]:
    """Held-out loss terms at z = posterior mean, plus the per-element MSE (standardised)."""
    net.eval()
    sums: dict[str, float] = {}
    for start in range(0, rows.numel(), chunk):
        part = rows[start:start + chunk]
        terms = vae_loss(net, *sampler.batch(part), sample=False).scalars()
        for name, value in terms.items():
            sums[name] = sums.get(name, 0.0) + value * part.numel()
    net.train()
    out = {f"val_{k}": v / rows.numel() for k, v in sums.items()}
    cfg = net.config
    per_sample = {"sum": cfg.horizon * cfg.state_dim, "row": cfg.state_dim, "mean": 1}
    out["val_mse_per_element"] = out["val_mse"] / per_sample[cfg.mse_reduction]
    return out


def discover_latent(net: VaeNet, episode: EpisodeArrays, stats: FeatureStats,
                    max_ticks: int = 8000) -> tuple[LatentInfo | None, np.ndarray | None]:
    """Drive / trot dims from consecutive windows of one held-out episode (shared.vae_latent),
    and the nominal (full-support) window."""
    cfg = net.config
    history = (cfg.n_states - 1) * cfg.stride
    ticks = min(episode.features.shape[0], history + max_ticks)
    if ticks - history < 200:
        return None, None
    feats = stats.standardise(episode.features[:ticks])
    ks = np.arange(history, ticks)
    windows = encoder_windows(feats, ks, cfg.n_states, cfg.stride)
    mu, logvar = posterior(net, windows)
    try:
        info = find_latent_dims(mu, logvar, episode.contact[ks])
    except ValueError:
        return None, None
    info = calibrate_drive(net, centre_offset(net, info))
    return info, windows[info.extra["nominal_index"]]


def q_jerk_stats(episodes: list[EpisodeArrays]) -> dict[str, float]:
    """Finite-difference jerk [rad/s^3] of the measured joint angles (the smoothness the expert's
    data has, a reference for decoded trajectories): percentiles over all joints and ticks."""
    jerk = np.concatenate([np.abs(np.diff(ep.features[:, :12], n=3, axis=0)).ravel()
                           for ep in episodes]) * CONTROL_RATE_HZ ** 3
    return {"p99": float(np.percentile(jerk, 99)), "p999": float(np.percentile(jerk, 99.9)),
            "max": float(jerk.max())}


def write_card(out: Path, card: dict[str, Any]) -> None:
    """card.json plus a short human-readable card.md."""
    (out / "card.json").write_text(json.dumps(card, indent=2) + "\n")
    val = card.get("val", {})
    latent = card.get("latent") or {}
    lines = [
        f"# {card['name']}", "",
        f"VAE-Loco planner VAE (paper §III, §IV-B), latent {card['config']['latent']}, "
        f"width {card['config']['width']}, N {card['config']['n_states']}, "
        f"r {card['config']['stride']}, detach_bce {card['config']['detach_bce']}.", "",
        f"- data: `{card['data']['path']}`: {card['data']['train_episodes']} train / "
        f"{card['data']['val_episodes']} held-out episodes, {card['data']['train_hours']:.2f} h "
        f"of training data; contact target `{card['data']['contact_target']}`; feature std "
        f"floors {'on' if card['data'].get('std_floors', True) else 'off (paper)'}"
        + (f"; foot-force noise {card['data']['force_noise_std']:g} (encoder input, training)"
           if card['data'].get('force_noise_std') else ""),
        f"- training: {card['steps']} steps at batch {card['batch']} (paper: 1e6), "
        f"{card['wall_s'] / 3600:.2f} h wall on {card['device']}, "
        f"{card['step_time_ms']:.1f} ms/step, seed {card['seed']}",
        f"- train loss (last {card['train']['steps_averaged']} steps): total "
        f"{card['train']['total']:.2f}, MSE {card['train']['mse']:.2f}, KL "
        f"{card['train']['kl']:.2f}, BCE {card['train']['bce']:.3f}",
        f"- held-out (z = posterior mean, {card['val_windows']} windows): MSE "
        f"{val.get('val_mse', float('nan')):.2f} (loss term, mse_reduction "
        f"'{card['config'].get('mse_reduction', 'sum')}'), "
        f"{val.get('val_mse_per_element', float('nan')):.4f} per element (standardised units), "
        f"KL {val.get('val_kl', float('nan')):.2f}, BCE {val.get('val_bce', float('nan')):.3f}, "
        f"contact accuracy {100 * val.get('val_contact_accuracy', float('nan')):.2f} %",
    ]
    if latent:
        lines.append(
            f"- latent: drive dim {latent['drive_dim']} (sign {latent['drive_sign']:+.0f}, "
            f"offset {latent['drive_offset']:.3f}, amplitude {latent['drive_amplitude']:.3f}), "
            f"trot dim {latent['trot_dim']} (phase {latent['trot_phase_rad']:+.2f} rad rel. "
            f"drive), gait frequency {latent['gait_frequency_hz']:.3f} Hz")
        if latent.get("swing_threshold_a") is not None:
            lines.append(
                f"- drive calibration: the predictor calls pair A (LF+RH) in swing above a drive "
                f"value of {latent['swing_threshold_a']:.4f}, pair B below "
                f"-{latent['swing_threshold_b']:.4f} (other dims at z_nominal); a sin^3 drive "
                f"of the dataset amplitude is outside that band for "
                f"{latent.get('swing_fraction_a', float('nan')):.3f} / "
                f"{latent.get('swing_fraction_b', float('nan')):.3f} of each half-cycle, which "
                f"the calibrated drive mapping (vaeloco.shared.drive_signal) compensates")
    lines += ["", f"Written {card['updated']}. Metrics per evaluation: `metrics.jsonl`.", ""]
    (out / "card.md").write_text("\n".join(lines))


@dataclass(frozen=True)
class TrainConfig:
    """How a run trains; the network's shape and loss weights are its :class:`VaeConfig`."""

    model: VaeConfig = VaeConfig()  # §IV-B: latent 125, width 256, beta 1, gamma 0.5
    steps: int = PAPER_STEPS  # the total: a resumed run continues from its saved step up to it
    batch: int = 256
    lr: float = 1e-3
    seed: int = 0
    contact_target: str = "measured"  # the BCE target: measured contacts (§III) or "planned"
    std_floors: bool = True  # ours: floor each feature's std (features.STD_FLOOR); False: paper
    # ours: Gaussian noise [standardised units] on the encoder window's foot forces (lambda) in
    # training only, so that the encoder cannot lean on them (BENCHMARKS.md, "Where the closed
    # loop leaves the data"); 0: off, as the paper
    force_noise_std: float = 0.0
    # Gradient-norm clipping (ours, a guard against rare spikes; None = off).
    grad_clip: float | None = 100.0
    eval_every: int = 1000  # steps between held-out evaluations (metrics.jsonl)
    checkpoint_every: int = 5000  # steps between checkpoints of the model and the state
    milestones: tuple[int, ...] = MILESTONES  # checkpoints also kept in out/milestones/step_N
    device: str = "auto"  # auto, cpu or cuda
    threads: int | None = 1  # torch CPU threads (1: one core, so training runs beside the robot)


def train(data: Path, out: Path, config: TrainConfig = TrainConfig(), *, resume: bool = True,
          work_dir: Path | None = None, name: str | None = None, progress: bool = True) -> Path:
    """Train (or resume) a VAE; returns the path of the shipped checkpoint ``out/model.pt``.

    ``work_dir``: where the resumable state lives (default ``out``). A resumed run keeps the
    network configuration and BCE target it started with. An evaluation whose held-out loss is
    not finite or over 100 x the best one stops the run before it overwrites the last good
    checkpoint.
    """
    steps, batch, lr, seed = config.steps, config.batch, config.lr, config.seed
    contact_target, grad_clip = config.contact_target, config.grad_clip
    eval_every, checkpoint_every = config.eval_every, config.checkpoint_every
    milestones, device, threads = config.milestones, config.device, config.threads
    if threads is not None:
        torch.set_num_threads(threads)
    data, out = Path(data), Path(out)
    name = name or out.name
    work_dir = Path(work_dir) if work_dir is not None else out
    out.mkdir(parents=True, exist_ok=True)
    work_dir.mkdir(parents=True, exist_ok=True)
    state_path = work_dir / STATE_NAME
    dev = pick_device(device)
    net_config = config.model
    anchor = AnchorConfig()
    state = load_state(state_path) if resume and state_path.exists() else None
    if state is not None:
        net_config = VaeConfig.from_dict(state["config"])
        anchor = AnchorConfig(**state["anchor"])
        contact_target = state["contact_target"]
    # a resumed run keeps the statistics it started with, floored or not (older states: floored)
    std_floors = config.std_floors if state is None else bool(state.get("std_floors", True))
    force_noise_std = (config.force_noise_std if state is None
                       else float(state.get("force_noise_std", 0.0)))
    if not (math.isfinite(force_noise_std) and force_noise_std >= 0.0):
        raise ValueError(f"force_noise_std must be finite and >= 0, not {force_noise_std}")

    episodes = {}
    skipped = []
    for path in episode_paths(data):
        ep = load_episode(path, anchor, contact_target)
        if ep is None:
            skipped.append(path.stem)
        else:
            episodes[ep.name] = ep
    if state is not None:  # episodes added since: the same every-10th rule, old ones stay put
        known = set(state["val_names"]) | set(state["train_names"])
        _, rule_val = split_names(list(episodes))
        val_names = [n for n in episodes if n in state["val_names"] or
                     (n not in known and n in rule_val)]
        train_names = [n for n in episodes if n not in val_names]
        stats = FeatureStats(np.asarray(state["stats_mean"]), np.asarray(state["stats_std"]))
    else:
        train_names, val_names = split_names(list(episodes))
        stats = FeatureStats.from_rows(np.concatenate([episodes[n].features for n in
                                                       train_names]), std_floors)
    if not val_names:
        raise ValueError("need at least two usable episodes (one held out)")

    torch.manual_seed(seed)
    net = VaeNet(net_config).to(dev)
    optimizer = torch.optim.Adam(net.parameters(), lr=lr)
    sample_gen = torch.Generator().manual_seed(seed)
    noise_gen = torch.Generator(device=dev).manual_seed(seed + 1)
    step, wall_s = 0, 0.0
    if state is not None:
        net.load_state_dict(state["net"])
        optimizer.load_state_dict(state["optimizer"])
        sample_gen.set_state(state["sample_gen"])
        noise_gen.set_state(state["noise_gen"])
        step, wall_s = int(state["step"]), float(state["wall_s"])

    train_set = WindowSampler([episodes[n] for n in train_names], stats, net_config, dev)
    val_set = WindowSampler([episodes[n] for n in val_names], stats, net_config, dev)
    val_gen = torch.Generator().manual_seed(12345)
    val_pick = torch.randperm(len(val_set), generator=val_gen)[:VAL_WINDOWS]
    val_rows = val_set.valid[val_pick.to(val_set.valid.device)]
    longest_val = max((episodes[n] for n in val_names), key=lambda e: e.features.shape[0])
    train_ticks = sum(episodes[n].features.shape[0] for n in train_names)
    data_info = {"path": str(data), "train_episodes": len(train_names),
                 "val_episodes": len(val_names), "skipped_fell": skipped,
                 "train_hours": train_ticks / CONTROL_RATE_HZ / 3600.0,
                 "train_windows": len(train_set),
                 "contact_target": contact_target, "std_floors": std_floors,
                 "force_noise_std": force_noise_std}
    jerk_ref = q_jerk_stats([episodes[n] for n in val_names])
    metrics_path = out / "metrics.jsonl"
    if state is None and metrics_path.exists():
        metrics_path.unlink()
    elif metrics_path.exists():  # drop evaluations newer than the state we resume from
        kept = [line for line in metrics_path.read_text().splitlines()
                if line and json.loads(line)["step"] <= step]
        metrics_path.write_text("".join(line + "\n" for line in kept))

    def save(final: bool, train_avg: dict[str, float], val: dict[str, float]) -> None:
        save_state({"config": net_config.to_dict(), "anchor": anchor.__dict__,
                    "net": net.state_dict(), "optimizer": optimizer.state_dict(),
                    "sample_gen": sample_gen.get_state(),
                    "noise_gen": noise_gen.get_state(), "step": step, "wall_s": wall_s,
                    "val_names": val_names, "train_names": train_names,
                    "stats_mean": stats.mean.tolist(), "stats_std": stats.std.tolist(),
                    "contact_target": contact_target, "std_floors": std_floors,
                    "force_noise_std": force_noise_std, "seed": seed}, state_path)
        info, nominal_window = discover_latent(net, longest_val, stats)
        card = {"name": name, "config": net_config.to_dict(), "data": data_info, "steps": step,
                "target_steps": steps, "final": final, "batch": batch, "lr": lr, "seed": seed,
                "wall_s": wall_s, "step_time_ms": 1e3 * wall_s / max(step, 1),
                "device": str(dev) if dev.type == "cuda" else f"cpu ({threads} thread)",
                "train": train_avg, "val": val, "val_windows": int(val_rows.numel()),
                "latent": card_latent(info),
                "latent_source": f"held-out episode {longest_val.name}",
                "data_q_jerk_radps3": jerk_ref,
                "torch": str(torch.__version__),
                "updated": datetime.now(UTC).isoformat(timespec="seconds")}
        save_checkpoint(out / "model.pt", net, stats, anchor, info, card, nominal_window)
        write_card(out, card)
        if step in milestones:
            keep = out / "milestones" / f"step_{step:07d}"
            keep.mkdir(parents=True, exist_ok=True)
            for file_name in ("model.pt", "card.json", "card.md"):
                shutil.copy2(out / file_name, keep / file_name)

    net.train()
    best_val = evaluate(net, val_set, val_rows)["val_total"] if state is not None else math.inf
    sums: dict[str, float] = {}
    count = 0
    last_train: dict[str, float] = {}
    last_val: dict[str, float] = {}
    bar = tqdm(total=steps, initial=step, desc=name, dynamic_ncols=True,
               disable=not progress, mininterval=1.0 if sys.stderr.isatty() else 30.0)
    tick = time.perf_counter()
    while step < steps:
        windows, action, targets, contacts = train_set.sample(batch, sample_gen)
        if force_noise_std > 0.0:
            windows = windows.clone()
            forces = windows[..., FEATURE_SLICES["lambda"]]
            forces += force_noise_std * torch.randn(forces.shape, generator=noise_gen,
                                                    device=forces.device)
        terms = vae_loss(net, windows, action, targets, contacts, sample=True,
                         generator=noise_gen)
        optimizer.zero_grad(set_to_none=True)
        terms.total.backward()
        grad_norm = torch.nn.utils.clip_grad_norm_(
            net.parameters(), grad_clip if grad_clip is not None else math.inf)
        optimizer.step()
        step += 1
        scalars = terms.scalars()
        scalars["grad_norm"] = float(grad_norm)
        for key, value in scalars.items():
            sums[key] = sums.get(key, 0.0) + value
        count += 1
        bar.update(1)
        if not math.isfinite(scalars["total"]):
            raise FloatingPointError(f"loss is {scalars['total']} at step {step}")
        if step % eval_every == 0 or step == steps:
            now = time.perf_counter()
            wall_s += now - tick
            tick = now
            last_train = {k: v / count for k, v in sums.items()}
            last_train["steps_averaged"] = count
            last_val = evaluate(net, val_set, val_rows)
            if not math.isfinite(last_val["val_total"]) or last_val["val_total"] > 100 * best_val:
                raise FloatingPointError(
                    f"diverged at step {step}: held-out loss {last_val['val_total']:.3g} (best "
                    f"{best_val:.3g}); the last good checkpoint is kept ({state_path})")
            best_val = min(best_val, last_val["val_total"])
            record = {"step": step, "wall_s": round(wall_s, 2),
                      **{f"train_{k}": v for k, v in last_train.items()}, **last_val}
            with metrics_path.open("a") as f:
                f.write(json.dumps(record) + "\n")
            bar.set_postfix(loss=f"{last_train['total']:.1f}",
                            val_mse=f"{last_val['val_mse_per_element']:.4f}",
                            acc=f"{last_val['val_contact_accuracy']:.3f}")
            sums, count = {}, 0
            if step % checkpoint_every == 0 or step == steps or step in milestones:
                save(step == steps, last_train, last_val)
                tick = time.perf_counter()
    bar.close()
    if not last_val:  # nothing left to do (resumed at the target): refresh the export
        last_val = evaluate(net, val_set, val_rows)
        save(True, {"steps_averaged": 0, "total": math.nan, "mse": math.nan, "kl": math.nan,
                    "bce": math.nan, "contact_accuracy": math.nan}, last_val)
    return out / "model.pt"


def card_latent(info: LatentInfo | None) -> dict[str, Any] | None:
    """The card's summary of a checkpoint's latent info (the per-dim lists left out)."""
    if info is None:
        return None
    out = {k: v for k, v in info.to_dict().items()
           if k not in ("z_nominal", "posterior_var", "mean_var", "extra")}
    fractions = info.extra.get("swing_fraction_at_data_amplitude")
    if fractions is not None:
        out["swing_fraction_a"], out["swing_fraction_b"] = fractions
    return out


def calibrate_checkpoint(model_path: Path) -> LatentInfo:
    """Add the drive calibration (:func:`shared.vae_latent.calibrate_drive`) to a checkpoint's
    latent info and card; weights, statistics and nominal window are rewritten unchanged."""
    from vaeloco.shared.vae_model import load_model

    model_path = Path(model_path)
    model = load_model(model_path, num_threads=None)
    if model.latent is None:
        raise ValueError(f"{model_path}: checkpoint has no drive dimension to calibrate")
    info = calibrate_drive(model.net, model.latent)
    card = dict(model.card)
    card["latent"] = card_latent(info)
    card["drive_calibrated"] = datetime.now(UTC).isoformat(timespec="seconds")
    save_checkpoint(model_path, model.net, model.stats, model.anchor, info, card,
                    model.nominal_window)
    write_card(model_path.parent, card)
    return info


def refresh_latent(model_path: Path, data: Path) -> LatentInfo | None:
    """Re-run the drive / trot discovery of a checkpoint on the longest held-out episode of
    ``data`` (same split rule as training) and rewrite the checkpoint and its card."""
    from vaeloco.shared.vae_model import load_model

    model_path = Path(model_path)
    model = load_model(model_path, num_threads=None)
    contact_target = model.card.get("data", {}).get("contact_target", "planned")
    _, val_names = split_names([p.stem for p in episode_paths(data)])
    episodes = [load_episode(Path(data) / f"{n}.npz", model.anchor, contact_target)
                for n in val_names]
    longest = max((e for e in episodes if e is not None), key=lambda e: e.features.shape[0])
    info, nominal_window = discover_latent(model.net, longest, model.stats)
    card = dict(model.card)
    card["latent"] = card_latent(info)
    card["latent_source"] = f"held-out episode {longest.name}"
    card["data_q_jerk_radps3"] = q_jerk_stats([e for e in episodes if e is not None])
    card["latent_refreshed"] = datetime.now(UTC).isoformat(timespec="seconds")
    save_checkpoint(model_path, model.net, model.stats, model.anchor, info, card, nominal_window)
    write_card(model_path.parent, card)
    return info
