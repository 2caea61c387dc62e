"""Gear fault-diagnosis signals (docs/diagnostics.md): the time-synchronous average (TSA),
resampling from time to shaft angle, order spectra, the regular, residual and difference
signals, and the condition indicators RMS, kurtosis, crest factor, FM0, FM4, NA4 and the
sideband level factor.

Every function is pure and works under `jit` and `vmap`; signals run along the last axis and
leading axes are batch axes. Sample counts, orders and harmonic counts are structural (Python
integers, checked before tracing)."""

import math
import operator

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from .._custom_types import Scalar


def _count(value: object, name: str, minimum: int) -> int:
    """A structural integer `>= minimum`, or `ValueError` naming it."""
    if isinstance(value, bool):
        raise ValueError(f"{name} must be an integer, got {value!r}")
    try:
        value = operator.index(value)  # pyright: ignore[reportArgumentType]
    except TypeError:
        raise ValueError(f"{name} must be a (static) integer, got {value!r}") from None
    if value < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {value}")
    return value


def _signal(x: ArrayLike, name: str, min_ndim: int = 1) -> Array:
    x = jnp.asarray(x)
    if x.ndim < min_ndim:
        raise ValueError(f"{name} must have at least {min_ndim} axes, got shape {x.shape}")
    if not jnp.issubdtype(x.dtype, jnp.floating):
        raise ValueError(f"{name} must be a real floating-point array, got {x.dtype}")
    if x.shape[-1] < 1:
        raise ValueError(f"{name} is empty along its last axis (shape {x.shape})")
    return x


def _along_last(values: np.ndarray | Array, ndim: int, dtype=None) -> Array:
    """A 1-D array shaped to broadcast along the last axis of an `ndim`-axis array (the
    tests run with rank promotion off)."""
    values = jnp.asarray(values, dtype)
    return values.reshape((1,) * (ndim - 1) + values.shape)


# ----------------------------------------------------------------------------------------
# Averaging and resampling


def time_synchronous_average(
    signal: Float[ArrayLike, "*batch sample"], samples_per_revolution: int
) -> Float[Array, "*batch revolution_sample"]:
    """Time-synchronous average: the mean of the whole revolutions of a signal sampled
    uniformly in shaft angle, `tsa[j] = (1/R) sum_r x[r N + j]` for `j = 0, ..., N - 1`.

    **Arguments:**

    - `signal`: samples uniform in shaft angle, starting at the reference angle, shape
      `(..., R N)` with `R` whole revolutions.
    - `samples_per_revolution`: `N` (static).

    **Returns:** the average revolution, shape `(..., N)`.

    **Raises:** `ValueError` if `samples_per_revolution` is not a positive integer or does not
    divide the signal's length.
    """
    x = _signal(signal, "signal")
    n = _count(samples_per_revolution, "samples_per_revolution", 1)
    length = x.shape[-1]
    if length % n:
        raise ValueError(
            f"samples_per_revolution ({n}) must divide the signal's length ({length}): "
            "the average takes whole revolutions"
        )
    return jnp.mean(x.reshape(*x.shape[:-1], length // n, n), axis=-2)


def angle_resample(
    t: Float[ArrayLike, "*batch time"],
    x: Float[ArrayLike, "*batch time"],
    angle_of_t: Float[ArrayLike, "*batch time"],
    samples_per_revolution: int,
    *,
    n_revolutions: int | None = None,
    start_angle: float | Float[ArrayLike, "*batch"] | None = None,
) -> tuple[Float[Array, "*batch angle"], Float[Array, "*batch angle"]]:
    """Resample a signal from time to shaft angle (order tracking with a known speed):
    `N` samples per revolution at `theta_k = theta_0 + 2 pi k / N`, `k = 0, ..., R N - 1`,
    by linear interpolation of `x` and `t` in the monotone `angle_of_t`.

    **Arguments:**

    - `t`: sample times (s), shape `(..., time)` (the leading axes broadcast with `x`'s).
    - `x`: the signal at `t` (any unit), shape `(..., time)`.
    - `angle_of_t`: the shaft angle at `t` (rad), strictly increasing, shape `(..., time)`.
    - `samples_per_revolution`: `N` (static).
    - `n_revolutions`: `R` (static). By default, as many whole revolutions as the shortest
      record covers; that needs concrete angles, so give it under `jit` or `vmap`.
    - `start_angle`: `theta_0` (rad); by default the first angle of each record. Start at a
      multiple of `2 pi` (the once-per-revolution mark) to average records in phase.

    **Returns:** `(times, samples)`: the times at which the shaft reaches the angles
    `theta_k` (s) and the signal there, both of shape `(..., R N)`; `samples` is ready for
    [`time_synchronous_average`][jaxgear.time_synchronous_average].

    **Raises:** `ValueError` if `samples_per_revolution` or `n_revolutions` is not a positive
    integer, if the shapes differ along the time axis, if the records cover no whole
    revolution, or if `n_revolutions` is left out under a transformation. Under `jit`, an
    `eqx.error_if` error if `angle_of_t` is not strictly increasing or ends before the last
    angle `theta_0 + 2 pi (R - 1/N)`.
    """
    t, x, angle = (_signal(v, name) for v, name in ((t, "t"), (x, "x"), (angle_of_t, "angle_of_t")))
    n = _count(samples_per_revolution, "samples_per_revolution", 1)
    if not t.shape[-1] == x.shape[-1] == angle.shape[-1]:
        raise ValueError(
            f"t, x and angle_of_t must share their last (time) axis, got {t.shape}, {x.shape} "
            f"and {angle.shape}"
        )
    if x.shape[-1] < 2:
        raise ValueError(f"x needs at least 2 samples to interpolate, got shape {x.shape}")
    batch = jnp.broadcast_shapes(t.shape[:-1], x.shape[:-1], angle.shape[:-1])
    t, x, angle = (jnp.broadcast_to(v, (*batch, v.shape[-1])) for v in (t, x, angle))
    if start_angle is None:
        start = angle[..., 0]
    else:
        start = jnp.broadcast_to(jnp.asarray(start_angle, angle.dtype), batch)
    if n_revolutions is None:
        try:
            span = np.min(np.asarray(angle[..., -1] - start))
        except (jax.errors.TracerArrayConversionError, jax.errors.ConcretizationTypeError):
            raise ValueError(
                "n_revolutions must be given when angle_of_t or start_angle is traced "
                "(under jit or vmap)"
            ) from None
        n_samples = math.floor(float(span) * n / (2 * math.pi) * (1 + 1e-12)) + 1
        n_revolutions = n_samples // n
        if n_revolutions < 1:
            raise ValueError(
                f"angle_of_t covers no whole revolution of {n} samples from start_angle "
                f"(span {float(span)} rad)"
            )
    else:
        n_revolutions = _count(n_revolutions, "n_revolutions", 1)
    step = jnp.arange(n_revolutions * n, dtype=angle.dtype) * (2 * math.pi / n)
    theta = start[..., None] + _along_last(step, len(batch) + 1)
    flat = (v.reshape(-1, v.shape[-1]) for v in (theta, angle, t, x))
    theta_f, angle_f, t_f, x_f = flat
    interp = jax.vmap(jnp.interp)
    times = interp(theta_f, angle_f, t_f).reshape(theta.shape)
    samples = interp(theta_f, angle_f, x_f).reshape(theta.shape)
    slack = 1e-9 * (jnp.abs(angle[..., -1]) + 2 * math.pi)
    short = jnp.any(theta[..., -1] > angle[..., -1] + slack)
    not_increasing = jnp.any(jnp.diff(angle, axis=-1) <= 0)
    times, samples = eqx.error_if(
        (times, samples), not_increasing, "angle_of_t must be strictly increasing"
    )
    times, samples = eqx.error_if(
        (times, samples), short, "angle_of_t ends before the last resampled angle"
    )
    return times, samples


# ----------------------------------------------------------------------------------------
# Order spectrum


def hann_window(n: int, *, dtype=jnp.float64) -> Float[Array, " sample"]:
    """Periodic (DFT-even) Hann window `w_i = sin^2(pi i / n)`, `i = 0, ..., n - 1`, for
    [`order_spectrum`][jaxgear.order_spectrum]; its sum is `n / 2`.

    **Raises:** `ValueError` if `n` is not a positive integer.
    """
    n = _count(n, "n", 1)
    return jnp.sin(jnp.pi * jnp.arange(n, dtype=dtype) / n) ** 2


def order_spectrum(
    signal: Float[ArrayLike, "*batch sample"],
    samples_per_revolution: float,
    *,
    window: Float[ArrayLike, " sample"] | None = None,
) -> tuple[Float[Array, " bin"], Float[Array, "*batch bin"]]:
    """Single-sided amplitude spectrum in shaft orders of a signal sampled uniformly in
    angle (a TSA, or several revolutions), or in time with `samples_per_revolution` samples
    per shaft period.

    With `n` samples, window `w` (ones by default) and `X_k = sum_i w_i x_i exp(-2 pi i k
    i / n)`, bin `k = 0, ..., floor(n/2)` lies at order `k N / n` and has amplitude
    `c_k |X_k| / sum_i w_i`, `c_k = 2` except `c_0 = 1` and, for even `n`, `c_{n/2} = 1`:
    a sinusoid `A cos(2 pi q theta + phi)` on a bin shows `A` (and the mean shows itself).
    The division by the window's sum is the amplitude correction (2 for the Hann window).

    **Arguments:**

    - `signal`: shape `(..., n)`, any unit.
    - `samples_per_revolution`: `N`, positive (static; need not divide `n` nor be an
      integer; a TSA has `n = N` and its bins are the integer orders).
    - `window`: weights of shape `(n,)`, for instance [`hann_window`][jaxgear.hann_window]`(n)`;
      by default none (rectangular), exact for orders on bins.

    **Returns:** `(orders, amplitude)`, shapes `(floor(n/2) + 1,)` and `(..., floor(n/2) + 1)`.

    **Raises:** `ValueError` if `samples_per_revolution` is not positive or `window` has the
    wrong shape.
    """
    x = _signal(signal, "signal")
    try:
        per_revolution = float(samples_per_revolution)
    except (TypeError, jax.errors.ConcretizationTypeError):
        raise ValueError(
            f"samples_per_revolution must be a (static) number, got {samples_per_revolution!r}"
        ) from None
    if not per_revolution > 0 or not math.isfinite(per_revolution):
        raise ValueError(f"samples_per_revolution must be positive, got {per_revolution}")
    n = x.shape[-1]
    if window is None:
        total = jnp.asarray(n, x.dtype)
    else:
        w = jnp.asarray(window)
        if w.shape != (n,):
            raise ValueError(f"window must have shape ({n},) like the signal, got {w.shape}")
        x = x * _along_last(w, x.ndim)
        total = jnp.sum(w)
    weights = np.full(n // 2 + 1, 2.0)
    weights[0] = 1.0
    if n % 2 == 0:
        weights[-1] = 1.0
    amplitude = jnp.abs(jnp.fft.rfft(x, axis=-1)) * _along_last(weights, x.ndim, x.dtype) / total
    orders = jnp.arange(n // 2 + 1, dtype=x.dtype) * (per_revolution / n)
    return orders, amplitude


# ----------------------------------------------------------------------------------------
# Regular, residual and difference signals


def _order_mask(
    n: int, mesh_order: object, n_sidebands: object, n_shaft_orders: object, n_harmonics: object
) -> tuple[np.ndarray, int, int]:
    """Which integer orders `0, ..., floor(n/2)` of a one-revolution TSA of `n` samples
    belong to the regular signal; also the checked mesh order and harmonic count."""
    nyquist = n // 2
    mesh = _count(mesh_order, "mesh_order", 1)
    if mesh > nyquist:
        raise ValueError(
            f"mesh_order ({mesh}) must not exceed the Nyquist order {nyquist} of a TSA of "
            f"{n} samples"
        )
    sidebands = _count(n_sidebands, "n_sidebands", 0)
    if sidebands >= mesh:
        raise ValueError(
            f"n_sidebands ({sidebands}) must be below mesh_order ({mesh}): sidebands lie "
            "between the mesh harmonics"
        )
    shaft = _count(n_shaft_orders, "n_shaft_orders", 0)
    if shaft >= mesh:
        raise ValueError(f"n_shaft_orders ({shaft}) must be below mesh_order ({mesh})")
    if n_harmonics is None:
        harmonics = nyquist // mesh
    else:
        harmonics = _count(n_harmonics, "n_harmonics", 1)
        if harmonics * mesh > nyquist:
            raise ValueError(
                f"n_harmonics ({harmonics}) x mesh_order ({mesh}) exceeds the Nyquist order "
                f"{nyquist} of a TSA of {n} samples"
            )
    mask = np.zeros(nyquist + 1, bool)
    mask[: shaft + 1] = True
    for h in range(1, harmonics + 1):
        low, high = h * mesh - sidebands, min(h * mesh + sidebands, nyquist)
        mask[low : high + 1] = True
    return mask, mesh, harmonics


def _split(tsa: Array, mask: np.ndarray, keep: bool) -> Array:
    spectrum = jnp.fft.rfft(tsa, axis=-1)
    selected = _along_last(mask if keep else ~mask, tsa.ndim)
    return jnp.fft.irfft(jnp.where(selected, spectrum, 0), n=tsa.shape[-1], axis=-1)


def regular_signal(
    tsa: Float[ArrayLike, "*batch sample"],
    mesh_order: int,
    *,
    n_sidebands: int = 0,
    n_shaft_orders: int = 2,
    n_harmonics: int | None = None,
) -> Float[Array, "*batch sample"]:
    """The regular signal of a TSA: its components (in the order domain, by the discrete
    Fourier transform of the one revolution) at

    - order 0 (the mean) and the shaft orders `1, ..., n_shaft_orders`;
    - the mesh order `M` and its harmonics `h M`, `h = 1, ..., H`;
    - with `n_sidebands = S > 0`, the sidebands `h M +- s`, `s = 1, ..., S`, of each
      harmonic (`S = 1`: the first-order sidebands).

    Orders above the Nyquist order `floor(n/2)` are left out. This is the part of the signal
    that a healthy mesh produces (Zakrajsek, Townsend and Decker 1993; Lebold et al. 2000).

    **Arguments:**

    - `tsa`: one revolution, shape `(..., n)`; bin `k` is shaft order `k`.
    - `mesh_order`: `M`, the number of teeth of the gear on the averaged shaft (static).
    - `n_sidebands`: `S` (static), below `M`.
    - `n_shaft_orders`: the low shaft orders counted as regular (static), below `M`;
      Lebold et al. name the shaft order and its second harmonic.
    - `n_harmonics`: `H` (static); by default every harmonic up to the Nyquist order.

    **Returns:** the regular signal, shape `(..., n)`.

    **Raises:** `ValueError` naming the argument if `mesh_order` is below 1 or above the
    Nyquist order, `n_sidebands` or `n_shaft_orders` is negative or not below `M`, or
    `H M` exceeds the Nyquist order.
    """
    x = _signal(tsa, "tsa")
    mask, _, _ = _order_mask(x.shape[-1], mesh_order, n_sidebands, n_shaft_orders, n_harmonics)
    return _split(x, mask, keep=True)


def residual_signal(
    tsa: Float[ArrayLike, "*batch sample"],
    mesh_order: int,
    *,
    n_sidebands: int = 0,
    n_shaft_orders: int = 2,
    n_harmonics: int | None = None,
) -> Float[Array, "*batch sample"]:
    """The residual signal: the TSA minus its [regular signal][jaxgear.regular_signal]
    (mean, shaft orders `1, ..., n_shaft_orders`, mesh harmonics `h M` and, with
    `n_sidebands = S > 0`, their sidebands `h M +- s`, `s <= S`). With the default `S = 0`
    it keeps the sidebands: the residual of Zakrajsek, Townsend and Decker's NA4 (1993).

    Arguments, returns and errors as for [`regular_signal`][jaxgear.regular_signal]; the
    removed orders are zero in the result's spectrum to rounding.
    """
    x = _signal(tsa, "tsa")
    mask, _, _ = _order_mask(x.shape[-1], mesh_order, n_sidebands, n_shaft_orders, n_harmonics)
    return _split(x, mask, keep=False)


def difference_signal(
    tsa: Float[ArrayLike, "*batch sample"],
    mesh_order: int,
    n_sidebands: int = 1,
    *,
    n_shaft_orders: int = 2,
    n_harmonics: int | None = None,
) -> Float[Array, "*batch sample"]:
    """The difference signal: the TSA minus the regular meshing components and their
    sidebands, i.e. minus the mean, the shaft orders `1, ..., n_shaft_orders`, the mesh
    harmonics `h M` and the sidebands `h M +- s`, `s = 1, ..., n_sidebands` (first-order
    sidebands by default). What remains is what a healthy mesh does not produce: the signal
    of FM4 (Stewart 1977; Zakrajsek, Townsend and Decker 1993).

    It equals `residual_signal(tsa, mesh_order, n_sidebands=n_sidebands, ...)`; arguments,
    returns and errors as for [`regular_signal`][jaxgear.regular_signal].
    """
    return residual_signal(
        tsa,
        mesh_order,
        n_sidebands=n_sidebands,
        n_shaft_orders=n_shaft_orders,
        n_harmonics=n_harmonics,
    )


# ----------------------------------------------------------------------------------------
# Condition indicators


def rms(x: Float[ArrayLike, "*batch sample"]) -> Float[Array, "*batch"]:
    """Root mean square along the last axis, `sqrt(mean(x^2))` (the signal as given, its
    mean included)."""
    x = _signal(x, "x")
    return jnp.sqrt(jnp.mean(x**2, axis=-1))


def _central_moments(x: Array) -> tuple[Array, Array]:
    d = x - jnp.mean(x, axis=-1, keepdims=True)
    d2 = d**2
    return jnp.mean(d2, axis=-1), jnp.mean(d2**2, axis=-1)


def kurtosis(x: Float[ArrayLike, "*batch sample"]) -> Float[Array, "*batch"]:
    """Normalised fourth central moment along the last axis, `m4 / m2^2` with
    `m_p = mean((x - mean(x))^p)`: 3 for Gaussian samples, 1.5 for a sinusoid over whole
    periods (not the excess kurtosis; NaN for a constant signal)."""
    m2, m4 = _central_moments(_signal(x, "x"))
    return m4 / m2**2


def crest_factor(x: Float[ArrayLike, "*batch sample"]) -> Float[Array, "*batch"]:
    """Peak over RMS along the last axis, `max|x| / rms(x)`: `sqrt(2)` for a sinusoid
    sampled at its peak."""
    x = _signal(x, "x")
    return jnp.max(jnp.abs(x), axis=-1) / rms(x)


def _mesh_amplitudes(x: Array, mesh: int, harmonics: int) -> Array:
    _, amplitude = order_spectrum(x, x.shape[-1])
    return amplitude[..., mesh : harmonics * mesh + 1 : mesh]


def fm0(
    tsa: Float[ArrayLike, "*batch sample"],
    mesh_order: int,
    *,
    n_harmonics: int | None = None,
) -> Float[Array, "*batch"]:
    """FM0: the peak-to-peak value of the TSA over the sum of the amplitudes of the mesh
    order and its harmonics, `(max tsa - min tsa) / sum_{h=1}^{H} P_{h M}`, with `P_q` the
    single-sided amplitude of order `q` ([`order_spectrum`][jaxgear.order_spectrum]);
    2 for a pure mesh tone sampled at its peaks (Stewart 1977; Zakrajsek, Townsend and
    Decker 1993).

    **Arguments:** `tsa` (one revolution, shape `(..., n)`), `mesh_order` `M` and
    `n_harmonics` `H` (static; by default every harmonic up to the Nyquist order).

    **Returns:** FM0, shape `(...)`.

    **Raises:** `ValueError` as for [`regular_signal`][jaxgear.regular_signal].
    """
    x = _signal(tsa, "tsa")
    _, mesh, harmonics = _order_mask(x.shape[-1], mesh_order, 0, 0, n_harmonics)
    peak_to_peak = jnp.max(x, axis=-1) - jnp.min(x, axis=-1)
    return peak_to_peak / jnp.sum(_mesh_amplitudes(x, mesh, harmonics), axis=-1)


def fm4(
    tsa: Float[ArrayLike, "*batch sample"],
    mesh_order: int,
    n_sidebands: int = 1,
    *,
    n_shaft_orders: int = 2,
    n_harmonics: int | None = None,
) -> Float[Array, "*batch"]:
    """FM4: the [kurtosis][jaxgear.kurtosis] of the
    [difference signal][jaxgear.difference_signal], about 3 for a healthy gear (what is
    left is Gaussian noise) and larger for a localised fault such as a cracked or pitted
    tooth (Stewart 1977; Zakrajsek, Townsend and Decker 1993).

    Arguments and errors as for [`difference_signal`][jaxgear.difference_signal].

    **Returns:** FM4, shape `(...)`.
    """
    d = difference_signal(
        tsa, mesh_order, n_sidebands, n_shaft_orders=n_shaft_orders, n_harmonics=n_harmonics
    )
    return kurtosis(d)


def na4(residuals: Float[ArrayLike, "*batch record sample"]) -> Float[Array, "*batch record"]:
    """NA4 of each record of a run ensemble: the fourth central moment of the record's
    residual signal over the square of the average variance of the residuals of the
    records up to and including it (Zakrajsek, Townsend and Decker 1993):

    `NA4_j = m4(r_j) / ((1/j) sum_{i=1}^{j} m2(r_i))^2`, `m_p(r) = mean((r - mean r)^p)`,

    which is Zakrajsek's `N sum (r - rbar)^4 / ((1/M) sum_j sum_i (r_ij - rbar_j)^2)^2`.
    The running average makes NA4 follow the growth of damage: it stays near 3 while the
    residual keeps its variance and grows when the variance grows. The first record's NA4 is
    the kurtosis of its residual.

    **Arguments:**

    - `residuals`: the [residual signals][jaxgear.residual_signal] of successive records
      (TSAs) of one run, in time order, shape `(..., record, n)`.

    **Returns:** NA4 of every record, shape `(..., record)`.

    **Raises:** `ValueError` if `residuals` has fewer than 2 axes.
    """
    r = _signal(residuals, "residuals", min_ndim=2)
    m2, m4 = _central_moments(r)
    count = jnp.arange(1, r.shape[-2] + 1, dtype=r.dtype)
    mean_variance = jnp.cumsum(m2, axis=-1) / _along_last(count, m2.ndim)
    return m4 / mean_variance**2


def sideband_level(
    spectrum: Float[ArrayLike, "*batch bin"],
    orders: Float[ArrayLike, "*batch bin"],
    mesh_order: int,
    n_sidebands: int = 1,
    *,
    tsa_std: Float[ArrayLike, "*batch"],
) -> Float[Array, "*batch"]:
    """Sideband level factor (Lebold et al. 2000): the sum of the amplitudes of the
    sidebands about the fundamental mesh order over the standard deviation of the TSA,
    `sum_{s=1}^{S} (P_{M-s} + P_{M+s}) / std(tsa)`; with the default `S = 1`, the
    first-order sidebands of Lebold et al. Each `P_q` is the spectrum at the bin whose order
    is nearest `q`.

    **Arguments:**

    - `spectrum`, `orders`: a single-sided amplitude spectrum and its orders, as from
      [`order_spectrum`][jaxgear.order_spectrum], shape `(..., bin)` (`orders` may be
      `(bin,)`); they must reach order `M + S`.
    - `mesh_order`: `M` (static). `n_sidebands`: `S` (static), below `M`.
    - `tsa_std`: the standard deviation of the TSA (the spectrum's unit), shape `(...)`.

    **Returns:** the sideband level factor, shape `(...)`.

    **Raises:** `ValueError` if `mesh_order` is below 1, `n_sidebands` is below 1 or not
    below `mesh_order`, or the shapes disagree.
    """
    amplitude = _signal(spectrum, "spectrum")
    orders = _signal(orders, "orders")
    if orders.shape[-1] != amplitude.shape[-1]:
        raise ValueError(
            f"orders and spectrum must have the same number of bins, got {orders.shape} and "
            f"{amplitude.shape}"
        )
    mesh = _count(mesh_order, "mesh_order", 1)
    sidebands = _count(n_sidebands, "n_sidebands", 1)
    if sidebands >= mesh:
        raise ValueError(f"n_sidebands ({sidebands}) must be below mesh_order ({mesh})")
    orders = jnp.broadcast_to(orders, amplitude.shape)
    total = jnp.zeros(amplitude.shape[:-1], amplitude.dtype)
    for target in [mesh + s for s in range(-sidebands, sidebands + 1) if s]:
        nearest = jnp.argmin(jnp.abs(orders - target), axis=-1)
        total = total + jnp.take_along_axis(amplitude, nearest[..., None], axis=-1)[..., 0]
    return total / jnp.asarray(tsa_std, amplitude.dtype)


class Indicators(eqx.Module):
    """The condition indicators of one TSA ([`indicators`][jaxgear.indicators]), each of
    shape `(...)` for a batch of TSAs: `rms`, `kurtosis` and `crest_factor` of the TSA
    about its mean, `fm0`, `fm4`, `na4` (of the one record: the kurtosis of the residual)
    and `sideband_level` (the sideband level factor)."""

    rms: Scalar
    kurtosis: Scalar
    crest_factor: Scalar
    fm0: Scalar
    fm4: Scalar
    na4: Scalar
    sideband_level: Scalar

    def as_dict(self) -> dict[str, Array]:
        """`{name: value}` in field order (for a dataset's columns)."""
        return {
            "rms": self.rms,
            "kurtosis": self.kurtosis,
            "crest_factor": self.crest_factor,
            "fm0": self.fm0,
            "fm4": self.fm4,
            "na4": self.na4,
            "sideband_level": self.sideband_level,
        }


def indicators(
    tsa: Float[ArrayLike, "*batch sample"],
    mesh_order: int,
    *,
    n_sidebands: int = 1,
    n_shaft_orders: int = 2,
    n_harmonics: int | None = None,
) -> Indicators:
    """All the condition indicators of a TSA (docs/diagnostics.md).

    `rms` and `crest_factor` are of the TSA with its mean removed (an accelerometer's TSA has
    none; a transmission-error or displacement TSA carries a static offset); `kurtosis` is
    central anyway. `fm0`, `fm4` ([`fm4`][jaxgear.fm4] with `n_sidebands`), `na4` (NA4 of a
    run of one record, the kurtosis of the [residual][jaxgear.residual_signal]; for a run
    of records call [`na4`][jaxgear.na4] on the stack of residuals) and `sideband_level`
    (the [sideband level factor][jaxgear.sideband_level] with `n_sidebands` sidebands and
    the TSA's standard deviation).

    **Arguments:** `tsa` (one revolution, shape `(..., n)`), `mesh_order`, `n_sidebands`,
    `n_shaft_orders` and `n_harmonics` as for [`regular_signal`][jaxgear.regular_signal]
    (all static; `n_sidebands` at least 1).

    **Returns:** an [`Indicators`][jaxgear.Indicators] of arrays of shape `(...)`.

    **Raises:** `ValueError` as for [`regular_signal`][jaxgear.regular_signal].
    """
    x = _signal(tsa, "tsa")
    _count(n_sidebands, "n_sidebands", 1)
    fluctuation = x - jnp.mean(x, axis=-1, keepdims=True)
    residual = residual_signal(
        x, mesh_order, n_shaft_orders=n_shaft_orders, n_harmonics=n_harmonics
    )
    orders, amplitude = order_spectrum(x, x.shape[-1])
    return Indicators(
        rms=rms(fluctuation),
        kurtosis=kurtosis(x),
        crest_factor=crest_factor(fluctuation),
        fm0=fm0(x, mesh_order, n_harmonics=n_harmonics),
        fm4=fm4(x, mesh_order, n_sidebands, n_shaft_orders=n_shaft_orders, n_harmonics=n_harmonics),
        na4=kurtosis(residual),
        sideband_level=sideband_level(
            amplitude, orders, mesh_order, n_sidebands, tsa_std=jnp.std(x, axis=-1)
        ),
    )
