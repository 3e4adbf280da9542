"""``model_info(path)``: what a checkpoint is, its drive / trot dims and its model card."""

from __future__ import annotations

import json
from pathlib import Path

from shared.vae_model import load_model


def model_info(path: Path) -> str:
    """A printable summary of a checkpoint (``models/<name>/model.pt`` or its folder)."""
    path = Path(path)
    if path.is_dir():
        path = path / "model.pt"
    model = load_model(path, num_threads=None)
    cfg = model.config
    params = sum(p.numel() for p in model.net.parameters())
    lines = [f"{path} ({path.stat().st_size / 1e6:.1f} MB, {params} parameters)",
             f"config: latent {cfg.latent}, width {cfg.width}, N {cfg.n_states}, r {cfg.stride}, "
             f"horizon {cfg.horizon}, J {cfg.contact_ticks}, beta {cfg.beta}, gamma {cfg.gamma}, "
             f"detach_bce {cfg.detach_bce}"]
    info = model.latent
    if info is None:
        lines.append("drive / trot dims: not found (no held-out trot when it was saved)")
    else:
        lines += [f"drive dim: {info.drive_dim} (sign {info.drive_sign:+.0f}, offset "
                  f"{info.drive_offset:.3f}, dataset amplitude {info.drive_amplitude:.3f}, "
                  f"posterior variance {info.posterior_var[info.drive_dim]:.4f})",
                  f"trot dim: {info.trot_dim} (phase {info.trot_phase_rad:+.3f} rad relative "
                  f"to the drive, amplitude {info.trot_amplitude:.3f})",
                  f"gait frequency: {info.gait_frequency_hz:.3f} Hz; method: {info.method}",
                  f"active dims (posterior variance < 0.5): {info.extra.get('active_dims')}; "
                  f"smallest posterior variance (the paper's rule): dim "
                  f"{info.extra.get('smallest_variance_dim')}"]
    lines += ["card:", json.dumps(model.card, indent=2)]
    return "\n".join(lines)
