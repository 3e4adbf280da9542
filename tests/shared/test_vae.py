"""The VAE: shapes, loss terms, the BCE detach option, checkpoint round trip, latent discovery."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from torch.nn import functional

from vaeloco.shared.features import AnchorConfig, FeatureStats
from vaeloco.shared.vae import VaeConfig, VaeNet, kl_to_unit_normal, vae_loss
from vaeloco.shared.vae_latent import find_latent_dims
from vaeloco.shared.vae_model import LatentInfo, load_model, save_checkpoint

SMALL = VaeConfig(latent=5, width=16, n_states=8, stride=2)


def batch(config: VaeConfig, size: int = 6, seed: int = 0) -> tuple[torch.Tensor, ...]:
    g = torch.Generator().manual_seed(seed)
    return (torch.randn(size, config.n_states, config.state_dim, generator=g),
            torch.randn(size, 3, generator=g),
            torch.randn(size, config.horizon, config.state_dim, generator=g),
            (torch.rand(size, config.contact_ticks, 4, generator=g) > 0.5).float())


def test_paper_shapes() -> None:
    config = VaeConfig()  # §IV-B: 80 x 60 in, latent 125, 20 x 60 out, 3 x 4 contacts
    net = VaeNet(config)
    assert net.encoder[0].in_features == 4800 and net.encoder[-1].out_features == 250
    assert net.decoder[0].in_features == 128 and net.decoder[-1].out_features == 1200
    assert net.predictor[-1].out_features == 12
    assert all(layer.out_features == 256 for layer in (net.encoder[0], net.encoder[2]))
    windows, action, _, _ = batch(config, 2)
    mu, logvar = net.encode(windows)
    assert mu.shape == logvar.shape == (2, 125)
    assert net.decode(mu, action).shape == (2, 20, 60)
    assert net.contact_logits(mu).shape == (2, 3, 4)


def test_loss_terms_match_their_definitions() -> None:
    torch.manual_seed(0)
    net = VaeNet(SMALL)
    windows, action, targets, contacts = batch(SMALL)
    terms = vae_loss(net, windows, action, targets, contacts, sample=False)
    mu, logvar = net.encode(windows)
    recon = net.decode(mu, action)
    mse = ((recon - targets) ** 2).sum(dim=2).mean()  # "row": sum over features, mean over rows
    kl = (0.5 * (mu ** 2 + logvar.exp() - 1 - logvar)).sum(-1).mean()
    bce = functional.binary_cross_entropy_with_logits(net.contact_logits(mu), contacts,
                                             reduction="sum") / windows.shape[0]
    torch.testing.assert_close(terms.mse, mse)
    torch.testing.assert_close(terms.kl, kl)
    torch.testing.assert_close(terms.bce, bce)
    torch.testing.assert_close(terms.total, mse + 1.0 * kl + 0.5 * bce)  # beta 1, gamma 0.5
    assert 0.0 <= float(terms.contact_accuracy) <= 1.0
    assert float(kl_to_unit_normal(torch.zeros(1, 3), torch.zeros(1, 3))) == 0.0
    for reduction, scale in (("sum", SMALL.horizon), ("mean", 1 / SMALL.state_dim)):
        other = VaeNet(VaeConfig(latent=5, width=16, n_states=8, stride=2,
                                 mse_reduction=reduction))
        other.load_state_dict(net.state_dict())
        terms_other = vae_loss(other, windows, action, targets, contacts, sample=False)
        torch.testing.assert_close(terms_other.mse, mse * scale)


def encoder_grad_norm(detach: bool, term: str) -> float:
    torch.manual_seed(0)
    net = VaeNet(VaeConfig(latent=5, width=16, n_states=8, stride=2, detach_bce=detach))
    terms = vae_loss(net, *batch(net.config), sample=True)
    net.zero_grad()
    getattr(terms, term).backward()
    return sum(float(p.grad.abs().sum()) for p in net.encoder.parameters()
               if p.grad is not None)


def test_detach_bce_stops_the_gradient_at_z() -> None:
    assert encoder_grad_norm(detach=False, term="bce") > 0.0
    assert encoder_grad_norm(detach=True, term="bce") == 0.0
    assert encoder_grad_norm(detach=True, term="mse") > 0.0  # the ELBO still trains it
    torch.manual_seed(0)
    net = VaeNet(VaeConfig(latent=5, width=16, n_states=8, stride=2, detach_bce=True))
    terms = vae_loss(net, *batch(net.config))
    terms.bce.backward()
    assert all(float(p.grad.abs().sum()) > 0 for p in net.predictor.parameters())


def test_checkpoint_roundtrip_bit_exact(tmp_path) -> None:
    torch.manual_seed(1)
    net = VaeNet(SMALL).eval()
    rng = np.random.default_rng(0)
    stats = FeatureStats(rng.normal(size=60), rng.uniform(0.5, 2.0, size=60))
    info = LatentInfo(drive_dim=2, trot_dim=4, drive_sign=-1.0, drive_offset=0.1,
                      drive_amplitude=1.5, trot_amplitude=0.7, trot_phase_rad=1.6,
                      gait_frequency_hz=0.87, z_nominal=[0.0] * 5, posterior_var=[1.0] * 5,
                      mean_var=[0.0] * 5)
    path = save_checkpoint(tmp_path / "m" / "model.pt", net, stats, AnchorConfig(), info,
                           {"name": "tiny", "steps": 3})
    model = load_model(path, backend="torch")  # bit-exact torch; the numpy path: test_vae_numpy
    assert model.config == SMALL and model.latent == info and model.card["steps"] == 3
    window = rng.normal(size=(8, 60))
    mu, logvar = model.encode(window)
    with torch.no_grad():
        x = torch.as_tensor(window, dtype=torch.float32)[None]
        mu_ref, logvar_ref = net.encode(x)
        rows_ref = net.decode(mu_ref, torch.tensor([[0.3, 0.0, 0.1]]))[0].numpy()
        prob_ref = torch.sigmoid(net.contact_logits(mu_ref))[0].numpy()
    np.testing.assert_array_equal(mu, mu_ref[0].numpy())
    np.testing.assert_array_equal(logvar, logvar_ref[0].numpy())
    np.testing.assert_array_equal(model.decode(mu, np.array([0.3, 0.0, 0.1])), rows_ref)
    np.testing.assert_array_equal(model.contacts(mu), prob_ref)
    assert model.contacts(mu).shape == (3, 4)
    # feature-unit conveniences agree with standardise / unstandardise
    raw = model.unstandardise(window)
    np.testing.assert_allclose(model.encode_raw(raw)[0], mu, atol=1e-5)
    np.testing.assert_allclose(model.decode_raw(mu, np.zeros(3)),
                               model.unstandardise(model.decode(mu, np.zeros(3))), atol=1e-12)
    np.testing.assert_array_equal(model.feature(raw, "q"), raw[:, :12])


def test_load_rejects_other_files(tmp_path) -> None:
    path = tmp_path / "x.pt"
    torch.save({"format": "something else"}, path)
    with pytest.raises(ValueError):
        load_model(path)


def test_find_latent_dims_on_a_synthetic_posterior() -> None:
    """dim 3: sharp, oscillates with the gait (drive); dim 1: pi/2 later (trot); others noise."""
    rate, ticks = 400.0, 4000
    t = np.arange(ticks) / rate
    freq = 1.0 / 1.15  # swing 0.5 s + stance 75 ms, twice
    phase = 2 * np.pi * freq * t
    contact = np.ones((ticks, 4))
    swing_a = np.sin(phase) > 0.25
    swing_b = np.sin(phase) < -0.25
    contact[np.ix_(swing_a, [0, 3])] = 0.0
    contact[np.ix_(swing_b, [1, 2])] = 0.0
    rng = np.random.default_rng(0)
    mu = rng.normal(0, 0.05, (ticks, 6))
    mu[:, 3] += -1.8 * np.sin(phase) ** 3  # negative while LF+RH swing -> sign -1
    mu[:, 1] += 0.9 * np.cos(phase)
    mu[:, 5] += 0.9 * np.sin(phase + 0.2)
    logvar = np.log(np.full((ticks, 6), 0.5))
    logvar[:, 3] = np.log(0.01)
    logvar[:, 1] = np.log(0.05)
    info = find_latent_dims(mu, logvar, contact)
    assert info.drive_dim == 3 and info.trot_dim == 1 and info.drive_sign == -1.0
    assert info.gait_frequency_hz == pytest.approx(freq, rel=0.01)
    assert abs(abs(info.trot_phase_rad) - math.pi / 2) < 0.1
    assert info.drive_amplitude == pytest.approx(1.8, rel=0.1)
    assert abs(info.drive_offset) < 0.1


def test_latent_low_pass_is_a_10hz_butterworth() -> None:
    from vaeloco.shared.vae_filter import LatentLowPass

    rate = 400.0
    t = np.arange(2000) / rate
    for freq, gain in ((1.0, 1.0), (10.0, 1 / math.sqrt(2)), (50.0, 0.04)):
        lp = LatentLowPass(1)
        lp.reset(np.zeros(1))
        out = np.array([lp.step(np.array([math.sin(2 * math.pi * freq * s)]))[0] for s in t])
        assert np.abs(out[1000:]).max() == pytest.approx(gain, rel=0.05, abs=0.01)
    lp = LatentLowPass(3)
    z = np.array([1.0, -2.0, 0.5])
    np.testing.assert_allclose(lp.step(z), z)  # starts at rest on its first input
    np.testing.assert_allclose(lp.step(z), z)


@pytest.mark.parametrize(("cutoff_hz", "rate_hz"), [(10.0, 400.0), (3.0, 200.0), (90.0, 200.0)])
def test_the_closed_form_butterworth_is_scipys(cutoff_hz: float, rate_hz: float) -> None:
    from scipy import signal

    from vaeloco.shared.vae_filter import LatentLowPass, butterworth2

    b, a = butterworth2(cutoff_hz, rate_hz)
    b_ref, a_ref = signal.butter(2, cutoff_hz, fs=rate_hz)
    np.testing.assert_allclose(b, b_ref, rtol=1e-12)
    np.testing.assert_allclose(a, a_ref, rtol=1e-12, atol=1e-15)
    x = np.random.default_rng(0).standard_normal(500) + 2.0
    lp = LatentLowPass(1, cutoff_hz, rate_hz)
    ours = np.array([lp.step(np.array([v]))[0] for v in x])
    zi = signal.lfilter_zi(b_ref, a_ref) * x[0]  # scipy started at rest on the first input
    np.testing.assert_allclose(ours, signal.lfilter(b_ref, a_ref, x, zi=zi)[0], rtol=1e-10)


def test_a_cutoff_at_or_above_nyquist_is_refused() -> None:
    from vaeloco.shared.vae_filter import butterworth2

    with pytest.raises(ValueError, match="cut-off"):
        butterworth2(200.0, 400.0)
