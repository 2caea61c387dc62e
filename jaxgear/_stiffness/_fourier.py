"""Truncated Fourier series of a periodic function of mesh phase.

The mesh stiffness enters the ODE right-hand side through this representation: a
handful of harmonics, smooth (so adaptive solvers do not chatter) and differentiable in
its coefficients. In the right-hand side the series is summed by Clenshaw's recurrence
(`harmonic_sum`) from one `cos`/`sin` pair of the phase.
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float

from .._custom_types import Scalar


class FourierSeries(eqx.Module):
    """`f(phase) = mean + sum_k [cos_k cos(2 pi k phase) + sin_k sin(2 pi k phase)]`.

    `phase` is in cycles (period 1): for the mesh stiffness, one cycle is one
    transverse base pitch of roll, i.e. one mesh period.

    **Arguments:**

    - `mean`: the constant term (same unit as `f`).
    - `cos`, `sin`: coefficients of harmonics `k = 1..H`, shape `(H,)`.
    - `truncation_error`: the largest absolute difference between the sampled function
      and this series, estimated on the sampling grid (same unit as `f`); `nan` where
      unknown.
    """

    mean: Scalar
    cos: Float[Array, " harmonic"]
    sin: Float[Array, " harmonic"]
    truncation_error: Scalar

    @property
    def n_harmonics(self) -> int:
        return self.cos.shape[-1]

    def _terms(self, phase: ArrayLike):
        """Harmonic numbers, cos and sin coefficients and angles, broadcast against
        `phase` along a trailing harmonic axis."""
        phase = jnp.asarray(phase)
        shape = (1,) * phase.ndim + (self.n_harmonics,)
        k = jnp.arange(1, self.n_harmonics + 1, dtype=self.cos.dtype).reshape(shape)
        angles = 2 * jnp.pi * phase[..., None] * k
        return k, self.cos.reshape(shape), self.sin.reshape(shape), angles

    def __call__(self, phase: ArrayLike) -> Array:
        """Evaluate at `phase` (cycles, any shape); returns the same shape."""
        _, c, s, angles = self._terms(phase)
        return self.mean + jnp.sum(c * jnp.cos(angles) + s * jnp.sin(angles), -1)

    def derivative(self, phase: ArrayLike) -> Array:
        """`df/dphase` (per cycle) at `phase` (cycles, any shape)."""
        k, c, s, angles = self._terms(phase)
        return jnp.sum(2 * jnp.pi * k * (s * jnp.cos(angles) - c * jnp.sin(angles)), -1)


def fourier_fit(samples: Float[Array, "*batch sample"], n_harmonics: int) -> FourierSeries:
    """Fit the first `n_harmonics` of a periodic function sampled at `N` equispaced
    phases `0, 1/N, ..., (N-1)/N` (exact discrete Fourier coefficients).

    **Arguments:**

    - `samples`: shape `(N,)`, with `N > 2 n_harmonics`.
    - `n_harmonics`: number of harmonics kept (static).

    **Returns:** a `FourierSeries` whose `truncation_error` is the largest difference
    from the samples.
    """
    n = samples.shape[-1]
    if n <= 2 * n_harmonics:
        raise ValueError(f"need more than {2 * n_harmonics} samples, got {n}")
    spectrum = jnp.fft.rfft(samples, axis=-1) / n
    mean = spectrum[..., 0].real
    cos = 2 * spectrum[..., 1 : n_harmonics + 1].real
    sin = -2 * spectrum[..., 1 : n_harmonics + 1].imag
    series = FourierSeries(mean, cos, sin, jnp.asarray(jnp.nan, samples.dtype))
    phases = jnp.arange(n, dtype=samples.dtype) / n
    error = jnp.max(jnp.abs(series(phases) - samples), axis=-1)
    return FourierSeries(mean, cos, sin, error)


def harmonic_sum(a: Array, b: Array, x: Array, y: Array) -> Array:
    """`sum_k a_k cos(k theta) + b_k sin(k theta)`, `k = 1..H` (harmonic axis of `a`, `b`
    first; further axes broadcast against `x`), from `x = cos(theta)`, `y = sin(theta)`.

    Clenshaw's recurrence for the Chebyshev sums `sum a_k T_k(x)` and `sum b_k U_{k-1}(x)`
    (`cos(k theta) = T_k(x)`, `sin(k theta) = y U_{k-1}(x)`): two multiply-adds a harmonic
    and no further trigonometric functions."""
    two_x = 2 * x
    u1 = u2 = v1 = v2 = jnp.zeros_like(x)
    for k in range(a.shape[0] - 1, -1, -1):
        u1, u2 = a[k] + two_x * u1 - u2, u1
        v1, v2 = b[k] + two_x * v1 - v2, v1
    return x * u1 - u2 + y * v1
