"""The paper's VAE (§III, §IV-B): encoder, decoder, feet-in-contact performance predictor, loss.

Shapes (defaults, paper §IV-B): the encoder sees X_k, N = 80 standardised state rows of 60
(4800 inputs) -> mean and log-variance of z (latent 125); the decoder sees z + the action
a = (vx, vy, wz) -> the current and M = 19 next rows at 400 Hz (20 x 60); the predictor sees z ->
contact logits of the 4 feet for the current and J - 1 = 2 next ticks (3 x 4). Every MLP has two
hidden layers of ``width`` (256) with ELU.

Loss (eqs. 5, 6) per sample, averaged over the batch:

    L = MSE(X+, X+^) + beta KL[q(z|X) || N(0, I)] + gamma BCE(S, S^),   beta = 1, gamma = 0.5

KL summed over the latent dims, BCE summed over the 3 x 4 predictions, and (ours) MSE = squared
error of the standardised rows summed over the 60 features and averaged over the 20 rows. The
scale of the MSE sets the effective beta; measured on expert trot data (latent 6, width 128, 5k
steps): the per-element mean (``mse_reduction="mean"``) collapses the posterior (contact
accuracy 0.57); the sum over all 1200 outputs (``"sum"``) keeps every dim active and entangles
the gait phase over them (no single dim drives the gait); the per-row sum (``"row"``) leaves 3
of 6 dims active, the one with the smallest posterior variance correlates 0.9 with the swinging
pair and a second one oscillates pi/2 out of phase with it (the paper's drive and trot signals).

``detach_bce`` stops the BCE gradient at z (the ablation of §V-B): the predictor still learns,
the encoder gets no gradient from it.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import torch
from torch import nn
from torch.nn import functional

from vaeloco.shared.clock import HORIZON_ROWS
from vaeloco.shared.features import CONTACT_TICKS, N_STATES, STATE_DIM, STRIDE_TICKS

ACTION_DIM = 3  # vx, vy [m/s], wz [rad/s] in the base frame (§III)
FEET = 4
# ours: the log-variance is clamped so that a sampled z cannot explode (a 6-dim model diverged at
# step 59k without it): sigma in [0.0067, 2.7], the prior's 1 inside
LOGVAR_MIN, LOGVAR_MAX = -10.0, 2.0


@dataclass(frozen=True)
class VaeConfig:
    """Architecture and loss weights; stored in every checkpoint."""

    latent: int = 125  # §IV-B (minimal model: 6, §V-C)
    width: int = 256  # §IV-B (minimal model: 128, §V-C)
    n_states: int = N_STATES  # N = 80
    stride: int = STRIDE_TICKS  # r = f_c / f_enc = 2
    state_dim: int = STATE_DIM
    horizon: int = HORIZON_ROWS  # 1 + M, M = 19
    contact_ticks: int = CONTACT_TICKS  # J = 3
    beta: float = 1.0  # §IV-B
    gamma: float = 0.5  # §IV-B
    detach_bce: bool = False  # §V-B ablation
    mse_reduction: str = "row"  # "row": sum over the 60 features, mean over the 20 rows; "sum":
    # sum over all 20 x 60; "mean": mean over them (see the module docstring)
    bce_reduction: str = "sum"  # "sum" over the 3 x 4 predictions, or "mean" over them

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, values: dict) -> VaeConfig:
        return cls(**{k: v for k, v in values.items() if k in cls.__dataclass_fields__})


def mlp(inputs: int, width: int, outputs: int) -> nn.Sequential:
    """Two hidden layers of ``width`` with ELU (§IV-B)."""
    return nn.Sequential(nn.Linear(inputs, width), nn.ELU(), nn.Linear(width, width), nn.ELU(),
                         nn.Linear(width, outputs))


class VaeNet(nn.Module):
    """Encoder, decoder and performance predictor; all inputs standardised."""

    def __init__(self, config: VaeConfig) -> None:
        super().__init__()
        self.config = config
        c = config
        self.encoder = mlp(c.n_states * c.state_dim, c.width, 2 * c.latent)
        self.decoder = mlp(c.latent + ACTION_DIM, c.width, c.horizon * c.state_dim)
        self.predictor = mlp(c.latent, c.width, c.contact_ticks * FEET)

    def encode(self, windows: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(B, N, dim) or (B, N*dim) -> mean, log-variance (B, latent)."""
        mu, logvar = self.encoder(windows.reshape(windows.shape[0], -1)).chunk(2, dim=-1)
        return mu, logvar.clamp(LOGVAR_MIN, LOGVAR_MAX)

    def decode(self, z: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """(B, latent), (B, 3) -> future rows (B, horizon, dim)."""
        out = self.decoder(torch.cat([z, action], dim=-1))
        return out.reshape(z.shape[0], self.config.horizon, self.config.state_dim)

    def contact_logits(self, z: torch.Tensor) -> torch.Tensor:
        """(B, latent) -> (B, J, 4) logits."""
        return self.predictor(z).reshape(z.shape[0], self.config.contact_ticks, FEET)


@dataclass
class LossTerms:
    """Batch means of the per-sample loss terms (tensors, so ``total`` can be backpropagated)."""

    total: torch.Tensor
    mse: torch.Tensor  # sum over horizon x dim
    kl: torch.Tensor  # sum over latent dims
    bce: torch.Tensor  # sum over J x 4
    contact_accuracy: torch.Tensor  # fraction of the J x 4 predictions right at p = 0.5

    def scalars(self) -> dict[str, float]:
        return {name: float(getattr(self, name).detach()) for name in
                ("total", "mse", "kl", "bce", "contact_accuracy")}


def kl_to_unit_normal(mu: torch.Tensor, logvar: torch.Tensor) -> torch.Tensor:
    """KL[N(mu, exp(logvar)) || N(0, I)] per sample (B,), summed over the latent dims."""
    return -0.5 * torch.sum(1.0 + logvar - mu.square() - logvar.exp(), dim=-1)


def vae_loss(net: VaeNet, windows: torch.Tensor, action: torch.Tensor, targets: torch.Tensor,
             contacts: torch.Tensor, sample: bool = True,
             generator: torch.Generator | None = None) -> LossTerms:
    """Loss of eq. 6 on a batch: windows (B, N, dim), action (B, 3), targets (B, horizon, dim),
    contacts (B, J, 4) in {0, 1}. ``sample``: reparameterised z (training) or z = mean."""
    cfg = net.config
    mu, logvar = net.encode(windows)
    if sample:
        noise = torch.randn(mu.shape, generator=generator, device=mu.device, dtype=mu.dtype)
        z = mu + noise * torch.exp(0.5 * logvar)
    else:
        z = mu
    recon = net.decode(z, action)
    mse = (recon - targets).square().sum(dim=(1, 2)).mean()
    if cfg.mse_reduction == "row":
        mse = mse / cfg.horizon
    elif cfg.mse_reduction == "mean":
        mse = mse / (cfg.horizon * cfg.state_dim)
    kl = kl_to_unit_normal(mu, logvar).mean()
    logits = net.contact_logits(z.detach() if cfg.detach_bce else z)
    bce = functional.binary_cross_entropy_with_logits(logits, contacts, reduction="none")
    bce = bce.sum(dim=(1, 2)).mean()
    if cfg.bce_reduction == "mean":
        bce = bce / (cfg.contact_ticks * FEET)
    accuracy = ((logits > 0.0) == (contacts > 0.5)).float().mean()
    total = mse + cfg.beta * kl + cfg.gamma * bce
    return LossTerms(total, mse, kl, bce, accuracy)
