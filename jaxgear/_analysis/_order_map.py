"""Short-time spectra of run-ups (docs/runup.md): the order map of a signal sampled
uniformly in shaft angle, the exact amplitude of chosen orders per window, and the
time-frequency spectrogram of a signal sampled uniformly in time.

Each window is `n` samples, its mean removed, weighted by the periodic Hann window
(`hann_window`) and given the amplitude correction of `order_spectrum` (a sinusoid on a
bin shows its amplitude). Windows overlap by `overlap` (a fraction of `n`). Pure
functions; signals run along the last axis, leading axes are batch axes."""

import math

import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from ._diagnostics import _count, _signal, hann_window, order_spectrum


def window_starts(n_samples: int, window: int, overlap: float) -> np.ndarray:
    """First sample of each window of `window` samples, the hop `round(window (1 -
    overlap))`, over `n_samples` (static).

    **Raises:** `ValueError` for an overlap outside `[0, 1)` or a signal shorter than one
    window."""
    window = _count(window, "window", 2)
    if not 0 <= overlap < 1:
        raise ValueError(f"overlap must be in [0, 1), got {overlap}")
    if n_samples < window:
        raise ValueError(
            f"the signal ({n_samples} samples) is shorter than one window ({window} samples)"
        )
    hop = max(1, round(window * (1 - overlap)))
    return np.arange(0, n_samples - window + 1, hop)


def _frames(x: Array, starts: np.ndarray, window: int) -> Array:
    index = starts[:, None] + np.arange(window)[None, :]
    frames = x[..., index]
    return frames - jnp.mean(frames, axis=-1, keepdims=True)


def short_time_order_spectrum(
    signal: Float[ArrayLike, "*batch sample"],
    samples_per_revolution: int,
    *,
    window_revolutions: int = 8,
    overlap: float = 0.5,
) -> tuple[Float[Array, " order"], np.ndarray, Float[Array, "*batch window order"]]:
    """The order map: amplitude spectra in shaft orders of overlapping windows of a
    signal sampled uniformly in angle.

    **Arguments:**

    - `signal`: `N` samples per revolution from the reference angle, `(..., sample)`.
    - `samples_per_revolution`: `N` (static).
    - `window_revolutions`: `R`, revolutions per window (static): bins every `1 / R`
      shaft orders.
    - `overlap`: fraction of a window shared with the next, in `[0, 1)`.

    **Returns:** `(orders, starts, amplitude)`: the bins (shaft orders, `(R N / 2 + 1,)`),
    the first sample of each window (host integers) and the amplitudes
    `(..., window, order)` in the signal's unit.
    """
    x = _signal(signal, "signal")
    n = _count(samples_per_revolution, "samples_per_revolution", 2)
    window = _count(window_revolutions, "window_revolutions", 1) * n
    starts = window_starts(x.shape[-1], window, overlap)
    frames = _frames(x, starts, window)
    orders, amplitude = order_spectrum(frames, n, window=hann_window(window, dtype=x.dtype))
    return orders, starts, amplitude


def tracked_orders(
    signal: Float[ArrayLike, "*batch sample"],
    samples_per_revolution: int,
    orders: Float[ArrayLike, " track"],
    *,
    window_revolutions: int = 8,
    overlap: float = 0.5,
) -> tuple[np.ndarray, Float[Array, "*batch window track"]]:
    """The amplitude of each of `orders` (shaft orders, need not fall on a bin) in the
    windows of `short_time_order_spectrum`: the Hann-weighted Fourier sum at exactly that
    order, `2 |sum_i w_i x_i exp(-2 pi i o i / N)| / sum_i w_i` (equal to the bin where
    the order is one).

    **Returns:** `(starts, amplitude)`, the windows' first samples and `(..., window,
    track)`.
    """
    x = _signal(signal, "signal")
    n = _count(samples_per_revolution, "samples_per_revolution", 2)
    window = _count(window_revolutions, "window_revolutions", 1) * n
    starts = window_starts(x.shape[-1], window, overlap)
    frames = _frames(x, starts, window)
    w = hann_window(window, dtype=x.dtype)
    o = jnp.reshape(jnp.asarray(orders, x.dtype), (-1,))
    angle = 2 * math.pi * jnp.arange(window, dtype=x.dtype)[:, None] * o[None, :] / n
    weighted = frames * w.reshape((1,) * (frames.ndim - 1) + (window,))
    re = weighted @ jnp.cos(angle)
    im = weighted @ jnp.sin(angle)
    return starts, 2 * jnp.hypot(re, im) / jnp.sum(w)


def spectrogram(
    signal: Float[ArrayLike, "*batch sample"],
    sample_rate: float,
    *,
    window: int = 4096,
    overlap: float = 0.5,
) -> tuple[Float[Array, " frequency"], np.ndarray, Float[Array, "*batch frame frequency"]]:
    """The time-frequency spectrogram of a signal sampled uniformly in time: amplitude
    spectra (Hz) of overlapping Hann windows of `window` samples.

    **Returns:** `(frequencies, starts, amplitude)`: Hz `(window / 2 + 1,)`, the first
    sample of each frame, and `(..., frame, frequency)` in the signal's unit.
    """
    x = _signal(signal, "signal")
    window = _count(window, "window", 2)
    starts = window_starts(x.shape[-1], window, overlap)
    frames = _frames(x, starts, window)
    freqs, amplitude = order_spectrum(
        frames, float(sample_rate), window=hann_window(window, dtype=x.dtype)
    )
    return freqs, starts, amplitude
