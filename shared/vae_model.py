"""A trained VAE as one file: weights, config, feature statistics, drive/trot dims, model card.

``save_checkpoint(path, net, stats, ...)`` writes it, ``load_model(path)`` gives a
:class:`VaeModel` for batch-1 inference in the model's space, the *standardised* features
(``standardise`` / ``unstandardise`` convert from / to feature units, ``encode_raw`` /
``decode_raw`` do it for you). Checkpoints load with ``torch.load(weights_only=True)``.

Run-time inference (``VaeModel.encode`` / ``decode`` / ``contacts``, batch 1) goes through
:class:`NumpyVae` by default: the torch module's weights extracted once into float32 numpy arrays,
each layer a BLAS sgemv into a preallocated buffer, bias and ELU in place; the same float32
arithmetic as torch eager (outputs equal to float32 rounding, checked by the tests) at a fraction
of its per-op overhead (the planner and the monitor call it every 2.5 ms). When successive calls
see the planner's sliding window, the encoder's first layer (two thirds of the weights) is
computed incrementally (:class:`SlidingLayer`: a quarter of its weights read per call, same
numbers). ``backend="torch"`` keeps torch eager. The numpy copy is taken when the model is
built: call :meth:`VaeModel.refresh_weights` after changing ``net``'s parameters. A model's
buffers and streams are its own: one :class:`VaeModel` per thread.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from vaeloco.shared.blas import set_blas_threads
from vaeloco.shared.drive_signal import DriveCalibration
from vaeloco.shared.features import FEATURE_NAMES, FEATURE_SLICES, AnchorConfig, FeatureStats
from vaeloco.shared.vae import ACTION_DIM, FEET, LOGVAR_MAX, LOGVAR_MIN, VaeConfig, VaeNet

CHECKPOINT_FORMAT = "vaeloco.vae/1"
SIGMOID_CLIP = 80.0  # |logit| beyond which float32 sigmoid is 0 / 1 to rounding (no overflow)


@dataclass
class LatentInfo:
    """Where the gait lives in z (found by :mod:`shared.vae_latent`, stored with the weights).

    The drive signal is written as z[drive_dim] = drive_offset + drive_sign * value, value =
    A sin^3(phi): a positive value swings LF+RH (pair A). ``drive_amplitude`` is the amplitude of
    z[drive_dim] in the dataset's trot (the step height the data had); ``z_nominal`` the centre of
    that trot's latent orbit with z[drive_dim] = drive_offset (the latent during open-loop
    decoding, the drive dim apart). ``swing_threshold_a`` / ``_b``: the drive values (same units)
    beyond which the predictor calls pair A / pair B in swing with the other dims at z_nominal,
    ``support_edge_a`` / ``_b`` where its full-support band around 0 ends (one foot lifts): the
    calibration of the drive mapping (:class:`shared.drive_signal.DriveCalibration`, found by
    :func:`shared.vae_latent.calibrate_drive`); None in checkpoints written before it existed.
    """

    drive_dim: int
    trot_dim: int
    drive_sign: float
    drive_offset: float
    drive_amplitude: float
    trot_amplitude: float
    trot_phase_rad: float  # phase of the trot dim's oscillation minus the drive dim's, gait freq.
    gait_frequency_hz: float
    z_nominal: list[float]
    posterior_var: list[float]  # mean posterior variance per dim on the held-out trot
    mean_var: list[float]  # variance over time of the posterior mean per dim
    method: str = ""
    extra: dict[str, Any] = field(default_factory=dict)
    swing_threshold_a: float | None = None
    swing_threshold_b: float | None = None
    support_edge_a: float | None = None
    support_edge_b: float | None = None

    def drive_calibration(self) -> DriveCalibration | None:
        """The calibration of the drive mapping, or None if the checkpoint has none."""
        if self.swing_threshold_a is None or self.swing_threshold_b is None:
            return None
        a, b = float(self.swing_threshold_a), float(self.swing_threshold_b)
        edge_a = a if self.support_edge_a is None else min(a, float(self.support_edge_a))
        edge_b = b if self.support_edge_b is None else min(b, float(self.support_edge_b))
        return DriveCalibration(a, b, edge_a, edge_b)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> LatentInfo:
        return cls(**{k: v for k, v in values.items() if k in cls.__dataclass_fields__})


class NumpyMlp:
    """A ``shared.vae.mlp`` (Linear, ELU, Linear, ELU, Linear) for one float32 sample at a time:
    weights (out, in) C-contiguous, every intermediate in a buffer allocated once."""

    def __init__(self, sequential: torch.nn.Sequential) -> None:
        linears = [m for m in sequential if isinstance(m, torch.nn.Linear)]
        self.weights = [np.array(m.weight.detach().cpu().numpy(), dtype=np.float32, order="C")
                        for m in linears]  # copies: a snapshot of the module
        self.biases = [np.array(m.bias.detach().cpu().numpy(), dtype=np.float32)
                       for m in linears]
        self.outputs = [np.empty(w.shape[0], dtype=np.float32) for w in self.weights]
        self.scratch = [np.empty(w.shape[0], dtype=np.float32) for w in self.weights[:-1]]

    def __call__(self, x: np.ndarray, first: np.ndarray | None = None) -> np.ndarray:
        """x (in,) float32, C-contiguous -> the output buffer (out,) (overwritten next call);
        ``first``: the first layer's W x + b already computed (x is then not read)."""
        last = len(self.weights) - 1
        h = x
        for i, (w, b, out) in enumerate(zip(self.weights, self.biases, self.outputs,
                                            strict=True)):
            if i == 0 and first is not None:
                np.copyto(out, first)
            else:
                np.dot(w, h, out=out)
                out += b
            if i < last:  # ELU(x) = x for x > 0, expm1(x) otherwise = max(x, expm1(min(x, 0)))
                neg = self.scratch[i]  # (expm1(x) >= x everywhere, expm1(0) = 0)
                np.minimum(out, 0.0, out=neg)
                np.expm1(neg, out=neg)
                np.maximum(out, neg, out=out)
            h = out
        return h


class SlidingLayer:
    """W x + b of a Linear layer whose input x is a window of N rows (oldest first) that slides
    by one row per step, e.g. the encoder's first layer on the 200 Hz rows of one tick parity.

    Exact arithmetic (float32 rounding aside): W x = sum over ages a of W_a r_(n-a), W_a the
    (H, D) block of the row of age a. The G youngest ages are applied to the window as one
    sgemv (``near``); every older block is applied to each row once: the G rows of a completed
    group are multiplied by K = ceil((N - G) / G) more age blocks on each of the next G steps
    (one (G, D) x (D, K H) sgemm), the products added to a ring of accumulators of the steps
    that will need them, each before its step (age a of the group's first row is due at step
    first + a, and is applied at step first + G + (a - G) // K). Per step that reads G + K of
    the N blocks instead of all N (G = 16: 20 of 80, 1.2 of 4.9 MB for the full model). A stream
    is exact only once every row of its window was pushed (after N steps); before,
    :meth:`SlidingStream.step` computes the full W x.
    """

    def __init__(self, weight: np.ndarray, bias: np.ndarray, n_rows: int, row_dim: int,
                 near: int = 16) -> None:
        hidden = weight.shape[0]
        self.n_rows, self.row_dim, self.hidden = n_rows, row_dim, hidden
        self.near_ages = near = max(1, min(near, n_rows))
        self.weight, self.bias = weight, bias
        blocks = weight.reshape(hidden, n_rows, row_dim)  # position p = age n_rows - 1 - p
        self.near = np.ascontiguousarray(blocks[:, n_rows - near:, :].reshape(hidden, -1))
        far_ages = n_rows - near
        self.per_step = -(-far_ages // near) if far_ages else 0  # K
        self.chunks: list[tuple[int, np.ndarray]] = []  # (first age, (D, k H)) per step
        for t in range(near):
            first = near + t * self.per_step
            ages = range(first, min(n_rows, first + self.per_step))
            if len(ages):
                self.chunks.append((first, np.ascontiguousarray(np.concatenate(
                    [blocks[:, n_rows - 1 - a, :].T for a in ages], axis=1))))
        self.ring = n_rows + 2 * near  # accumulator slots: step n -> n % ring
        self.products = [np.empty((near, chunk.shape[1]), dtype=np.float32)
                         for _, chunk in self.chunks]
        self.out = np.empty(hidden, dtype=np.float32)

    def new_stream(self, window: np.ndarray) -> SlidingStream:
        return SlidingStream(self, window)


class SlidingStream:
    """One sliding window's state for :class:`SlidingLayer` (its accumulators, its groups)."""

    def __init__(self, layer: SlidingLayer, window: np.ndarray) -> None:
        self.layer = layer
        self.last = np.array(window, dtype=np.float32)  # (N, D): the window of the last step
        self.acc = np.zeros((layer.ring, layer.hidden), dtype=np.float32)
        self.group = np.empty((layer.near_ages, layer.row_dim), dtype=np.float32)
        self.spare = np.empty_like(self.group)
        self._same = np.empty((layer.n_rows - 1, layer.row_dim), dtype=bool)
        self.restart(window)

    def restart(self, window: np.ndarray) -> None:
        """Start over from ``window`` (its rows are never pushed: exact again after N steps)."""
        np.copyto(self.last, window)
        self.fresh = True  # the accumulators are zeroed on the first step (restarts are cheap)
        self.steps = 0  # rows pushed since the stream started
        self.pending: np.ndarray | None = None  # a completed group still being applied
        self.pending_first_step = 0  # step of the pending group's first row
        self.pending_chunk = 0

    def follows(self, window: np.ndarray) -> bool:
        """``window`` is this stream's last window slid by one row."""
        return bool(window[0, 0] == self.last[1, 0]
                    and np.equal(window[:-1], self.last[1:], out=self._same).all())

    def repeats(self, window: np.ndarray) -> bool:
        """``window`` is this stream's last window."""
        return bool(window[0, 0] == self.last[0, 0]
                    and np.equal(window[1:], self.last[1:], out=self._same).all()
                    and np.equal(window[0], self.last[0]).all())

    def _add(self, step: int, values: np.ndarray) -> None:
        """acc[step + i] += values[i] on the ring."""
        ring = self.layer.ring
        start = step % ring
        end = start + values.shape[0]
        if end <= ring:
            self.acc[start:end] += values
        else:
            split = ring - start
            self.acc[start:] += values[:split]
            self.acc[:end - ring] += values[split:]

    def step(self, window: np.ndarray, flat: np.ndarray) -> np.ndarray:
        """Push the window's newest row and return W x + b for ``window`` (N, D) float32,
        ``flat`` the same window as a contiguous (N D,) array (the layer's output buffer)."""
        layer = self.layer
        if self.fresh:
            self.acc.fill(0.0)
            self.fresh = False
        self.steps += 1
        n = self.steps  # this step's row is row n (row 0: the last row of the first window)
        if self.pending is not None:  # the next K age blocks of the completed group
            first_age, chunk = layer.chunks[self.pending_chunk]
            product = layer.products[self.pending_chunk]
            np.dot(self.pending, chunk, out=product)
            by_age = product.reshape(layer.near_ages, -1, layer.hidden)  # (row, age, H)
            for j in range(by_age.shape[1]):  # age first_age + j: steps of rows 0..G-1 in a row
                self._add(self.pending_first_step + first_age + j, by_age[:, j])
            self.pending_chunk += 1
            if self.pending_chunk == len(layer.chunks):
                self.pending = None
        out = layer.out
        slot = n % layer.ring
        if n >= layer.n_rows:  # every row of the window went through the ring
            np.dot(layer.near, flat[(layer.n_rows - layer.near_ages) * layer.row_dim:], out=out)
            out += self.acc[slot]
        else:
            np.dot(layer.weight, flat, out=out)
        out += layer.bias
        self.acc[slot] = 0.0
        index = (n - 1) % layer.near_ages  # groups of rows 1..G, G+1..2G, ...
        self.group[index] = window[-1]
        if index == layer.near_ages - 1 and layer.chunks:  # the last pending one is done
            self.pending, self.group, self.spare = self.group, self.spare, self.group
            self.pending_first_step, self.pending_chunk = n - index, 0
        np.copyto(self.last, window)
        return out


class NumpyVae:
    """Batch-1 float32 forward passes of a :class:`VaeNet` (encoder, decoder, predictor) in numpy
    with preallocated buffers; the results are fresh arrays.

    ``streaming``: a window that is an earlier window slid by one row (the planner's window at
    tick k is the one of tick k - r slid by one 200 Hz row, one stream per tick parity r) goes
    through :class:`SlidingLayer` for the encoder's first layer; any other window through the
    full layer: a repeat of a stream's last window keeps the streams, anything else (a jump, a
    reset) restarts the least recently used one."""

    def __init__(self, net: VaeNet, streaming: bool = True) -> None:
        cfg = net.config
        self.latent = cfg.latent
        self.decoded_shape = (cfg.horizon, cfg.state_dim)
        self.contact_shape = (cfg.contact_ticks, FEET)
        self.encoder = NumpyMlp(net.encoder)
        self.decoder = NumpyMlp(net.decoder)
        self.predictor = NumpyMlp(net.predictor)
        self._window = np.empty(cfg.n_states * cfg.state_dim, dtype=np.float32)
        self._window_rows = self._window.reshape(cfg.n_states, cfg.state_dim)
        self._z_action = np.empty(cfg.latent + ACTION_DIM, dtype=np.float32)
        self._z = np.empty(cfg.latent, dtype=np.float32)
        self.sliding = SlidingLayer(self.encoder.weights[0], self.encoder.biases[0],
                                    cfg.n_states, cfg.state_dim) if streaming else None
        self.max_streams = max(1, cfg.stride)
        self.streams: list[SlidingStream] = []  # least recently used first

    def _encode_window(self) -> tuple[np.ndarray, np.ndarray]:
        """Encoder on the standardised window in ``self._window``."""
        first = None
        if self.sliding is not None:
            rows = self._window_rows
            stream = next((s for s in self.streams if s.follows(rows)), None)
            if stream is not None:
                first = stream.step(rows, self._window)
            elif any(s.repeats(rows) for s in self.streams):
                stream = None  # the same window again: computed in full, the streams kept
            elif len(self.streams) < self.max_streams:
                stream = self.sliding.new_stream(rows)
            else:
                stream = self.streams[0]
                stream.restart(rows)
            if stream is not None:
                if stream in self.streams:
                    self.streams.remove(stream)
                self.streams.append(stream)
        out = self.encoder(self._window, first)
        return out[:self.latent].copy(), np.clip(out[self.latent:], LOGVAR_MIN, LOGVAR_MAX)

    def encode(self, window: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Standardised window (N, dim) -> posterior mean, clamped log-variance (latent,)."""
        np.copyto(self._window, np.reshape(window, -1), casting="unsafe")
        return self._encode_window()

    def encode_raw(self, window_raw: np.ndarray, mean: np.ndarray,
                   std: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """As :meth:`encode` for a window in feature units: (float32(x) - mean) / std in float32,
        ``mean`` and ``std`` float32 (dim,)."""
        window = self._window_rows
        np.copyto(window, window_raw, casting="unsafe")
        window -= mean
        window /= std
        return self._encode_window()

    def decode(self, z: np.ndarray, action: np.ndarray) -> np.ndarray:
        """z (latent,), action (3,) -> standardised rows (horizon, dim)."""
        np.copyto(self._z_action[:self.latent], np.reshape(z, -1), casting="unsafe")
        np.copyto(self._z_action[self.latent:], np.reshape(action, -1), casting="unsafe")
        return self.decoder(self._z_action).reshape(self.decoded_shape).copy()

    def contacts(self, z: np.ndarray) -> np.ndarray:
        """z (latent,) -> feet-in-contact probabilities (J, 4), sigmoid of the logits."""
        np.copyto(self._z, np.reshape(z, -1), casting="unsafe")
        logits = self.predictor(self._z)
        prob = np.clip(logits, -SIGMOID_CLIP, SIGMOID_CLIP)  # exp stays finite, same float32
        np.negative(prob, out=prob)
        np.exp(prob, out=prob)
        prob += 1.0
        np.reciprocal(prob, out=prob)
        return prob.reshape(self.contact_shape)


def save_checkpoint(path: Path, net: VaeNet, stats: FeatureStats, anchor: AnchorConfig,
                    latent: LatentInfo | None = None, card: dict[str, Any] | None = None,
                    nominal_window: np.ndarray | None = None) -> Path:
    """Write a self-contained checkpoint (float32 weights, no optimiser state);
    ``nominal_window``: a standardised held-out window (N, dim) of the trot (full support)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    payload = {
        "format": CHECKPOINT_FORMAT,
        "config": net.config.to_dict(),
        "state_dict": {k: v.detach().to("cpu", torch.float32).clone()
                       for k, v in net.state_dict().items()},
        "feature_mean": torch.as_tensor(stats.mean, dtype=torch.float64),
        "feature_std": torch.as_tensor(stats.std, dtype=torch.float64),
        "feature_names": list(FEATURE_NAMES),
        "anchor": asdict(anchor),
        "latent": latent.to_dict() if latent is not None else None,
        "card": card or {},
        "nominal_window": None if nominal_window is None else
        torch.as_tensor(nominal_window, dtype=torch.float32),
    }
    tmp = path.with_suffix(path.suffix + ".tmp")
    torch.save(payload, tmp)
    tmp.replace(path)
    return path


class VaeModel:
    """Inference wrapper; all arrays numpy, batch 1, standardised feature space."""

    def __init__(self, net: VaeNet, stats: FeatureStats, anchor: AnchorConfig,
                 latent: LatentInfo | None, card: dict[str, Any],
                 nominal_window: np.ndarray | None = None, backend: str = "numpy") -> None:
        if backend not in ("numpy", "torch"):
            raise ValueError(f"backend must be 'numpy' or 'torch', not {backend!r}")
        self.net = net.eval()
        self.backend = backend
        self.fast: NumpyVae | None = NumpyVae(net) if backend == "numpy" else None
        self.nominal_window = nominal_window  # standardised (N, dim) or None
        self.config: VaeConfig = net.config
        self.stats = stats
        self.anchor = anchor
        self.latent = latent
        self.card = card
        self._mean32 = stats.mean.astype(np.float32)
        self._std32 = stats.std.astype(np.float32)

    # feature space --------------------------------------------------------------------------
    def standardise(self, rows: np.ndarray) -> np.ndarray:
        return self.stats.standardise(rows)

    def unstandardise(self, rows: np.ndarray) -> np.ndarray:
        return self.stats.unstandardise(rows)

    @staticmethod
    def feature(rows: np.ndarray, name: str) -> np.ndarray:
        """One block of x (``q``, ``ee``, ``tau``, ``lambda``, ``cdot``, ``dc``), last axis."""
        return rows[..., FEATURE_SLICES[name]]

    def refresh_weights(self) -> None:
        """Re-extract the numpy copy of the weights (after ``net``'s parameters changed)."""
        if self.backend == "numpy":
            self.fast = NumpyVae(self.net)

    # the three networks ---------------------------------------------------------------------
    def encode(self, window: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Standardised X_k (N, dim) -> posterior mean and log-variance (latent,), float32."""
        if self.fast is not None:
            return self.fast.encode(window)
        return self._encode_torch(window)

    def decode(self, z: np.ndarray, action: np.ndarray) -> np.ndarray:
        """z (latent,), action (3,) = (vx, vy, wz) -> standardised rows x_k..x_{k+M} (20, dim)."""
        if self.fast is not None:
            return self.fast.decode(z, action)
        return self._decode_torch(z, action)

    def contacts(self, z: np.ndarray) -> np.ndarray:
        """z (latent,) -> feet-in-contact probabilities (J = 3 ticks, 4 feet)."""
        if self.fast is not None:
            return self.fast.contacts(z)
        return self._contacts_torch(z)

    @torch.inference_mode()
    def _encode_torch(self, window: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        x = torch.from_numpy(np.asarray(window, dtype=np.float32).reshape(1, -1))
        mu, logvar = self.net.encode(x)
        return mu[0].numpy(), logvar[0].numpy()

    @torch.inference_mode()
    def _decode_torch(self, z: np.ndarray, action: np.ndarray) -> np.ndarray:
        zt = torch.from_numpy(np.asarray(z, dtype=np.float32).reshape(1, -1))
        at = torch.from_numpy(np.asarray(action, dtype=np.float32).reshape(1, -1))
        return self.net.decode(zt, at)[0].numpy()

    @torch.inference_mode()
    def _contacts_torch(self, z: np.ndarray) -> np.ndarray:
        zt = torch.from_numpy(np.asarray(z, dtype=np.float32).reshape(1, -1))
        return torch.sigmoid(self.net.contact_logits(zt))[0].numpy()

    # conveniences in feature units -------------------------------------------------------------
    def encode_raw(self, window_raw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """X_k in feature units (what :class:`vaeloco.shared.features.FeatureBuffer` gives)."""
        if self.fast is not None:
            return self.fast.encode_raw(window_raw, self._mean32, self._std32)
        return self.encode((np.asarray(window_raw, dtype=np.float32) - self._mean32)
                           / self._std32)

    def decode_raw(self, z: np.ndarray, action: np.ndarray) -> np.ndarray:
        """Decoded rows (20, dim) in feature units."""
        return self.unstandardise(self.decode(z, action).astype(np.float64))


def load_model(path: Path | str, num_threads: int | None = 1,
               device: str = "cpu", backend: str = "numpy") -> VaeModel:
    """Load a checkpoint written by :func:`save_checkpoint`; ``num_threads`` sets torch's
    intra-op threads and numpy's OpenBLAS threads (1: batch-1 inference on one core, as the
    planner runs; None leaves them);
    ``backend`` of the batch-1 calls: "numpy" (default, :class:`NumpyVae`) or "torch" eager."""
    if num_threads is not None:
        torch.set_num_threads(num_threads)
        set_blas_threads(num_threads)
    payload = torch.load(Path(path), map_location=device, weights_only=True)
    if payload.get("format") != CHECKPOINT_FORMAT:
        raise ValueError(f"{path}: not a {CHECKPOINT_FORMAT} checkpoint")
    net = VaeNet(VaeConfig.from_dict(payload["config"]))
    net.load_state_dict(payload["state_dict"])
    stats = FeatureStats(payload["feature_mean"].numpy(), payload["feature_std"].numpy())
    latent = LatentInfo.from_dict(payload["latent"]) if payload.get("latent") else None
    window = payload.get("nominal_window")
    return VaeModel(net, stats, AnchorConfig(**payload["anchor"]), latent, payload["card"],
                    None if window is None else window.numpy(), backend=backend)
