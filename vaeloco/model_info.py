"""``model_info(path)``: what a checkpoint is, its drive / trot dims, its drive calibration and
its model card. ``python -m vaeloco.model_info --calibrate models/<name>`` adds the drive
calibration to a checkpoint (metadata only, no retraining: ``vaeloco.train.calibrate_checkpoint``).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from vaeloco.shared.vae_model import load_model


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
        calibration = info.drive_calibration()
        if calibration is None:
            lines.append("drive calibration: none (uncalibrated drive mapping, eqs. 7-9)")
        else:
            amp = info.drive_amplitude
            f_a, f_b = (calibration.swing_fraction(p, amp) for p in (0, 1))
            crossing_per_swing = calibration.crossing_ticks(1, 0, 1.0, amp, 1.0)
            lines.append(
                f"drive calibration: pair A (LF+RH) predicted in swing above drive value "
                f"{calibration.swing_threshold_a:.5f}, pair B below "
                f"-{calibration.swing_threshold_b:.5f}; at the dataset amplitude {amp:.3f} a "
                f"sin^3 drive is outside the band for {f_a:.3f} / {f_b:.3f} of a half-cycle "
                f"(phase rate x f_p, hold = stance less the crossing; the full support cannot "
                f"be shorter than {crossing_per_swing:.3f} x swing_s)")
    lines += ["card:", json.dumps(model.card, indent=2)]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("paths", nargs="+", type=Path, help="model.pt files or their folders")
    parser.add_argument("--calibrate", action="store_true",
                        help="add the drive calibration to the checkpoints and their cards")
    args = parser.parse_args(argv)
    for path in args.paths:
        path = path / "model.pt" if path.is_dir() else path
        if args.calibrate:
            from vaeloco.train import calibrate_checkpoint

            calibrate_checkpoint(path)
        print(model_info(path))


if __name__ == "__main__":
    main()
