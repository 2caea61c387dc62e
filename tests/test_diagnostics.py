"""Vibration-signal processing and condition indicators (docs/diagnostics.md), each against
an independent NumPy/SciPy reference written here or an analytic value."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.signal
import scipy.stats
from helpers import numpy_indicators

from jaxgear._analysis._diagnostics import (
    Indicators,
    angle_resample,
    crest_factor,
    difference_signal,
    fm0,
    fm4,
    hann_window,
    indicators,
    kurtosis,
    na4,
    order_spectrum,
    regular_signal,
    residual_signal,
    rms,
    sideband_level,
    time_synchronous_average,
)


def angles(n: int, revolutions: int = 1) -> np.ndarray:
    return 2 * np.pi * np.arange(n * revolutions) / n


def healthy_tsa(n: int, mesh: int, rng: np.random.Generator, noise: float) -> np.ndarray:
    """Mesh harmonics 1-3, shaft orders 1-2 and Gaussian noise: nothing but noise is left
    in the difference signal."""
    theta = angles(n)
    x = 0.2 + 0.5 * np.cos(theta + 0.3) + 0.2 * np.sin(2 * theta)
    for h, a in ((1, 1.0), (2, 0.4), (3, 0.1)):
        x = x + a * np.cos(h * mesh * theta + 0.7 * h)
    return x + noise * rng.standard_normal(n)


def reference_keep(x: np.ndarray, orders: set[int]) -> np.ndarray:
    """The components of a one-revolution `x` at the given integer orders (NumPy)."""
    spectrum = np.fft.rfft(x)
    keep = np.array([k in orders for k in range(spectrum.shape[-1])])
    return np.fft.irfft(np.where(keep, spectrum, 0), n=x.shape[-1])


# ----------------------------------------------------------------------------------------
# Averaging and resampling


def test_tsa_against_numpy_and_converges_like_one_over_sqrt_revolutions():
    n, sigma = 512, 1.0
    rng = np.random.default_rng(0)
    theta = angles(n)
    periodic = np.cos(3 * theta) + 0.5 * np.sin(40 * theta + 1.0)
    revolutions = np.array([4, 16, 64, 256])
    errors = []
    for r in revolutions:
        x = np.tile(periodic, r) + sigma * rng.standard_normal(n * r)
        tsa = np.asarray(time_synchronous_average(x, n))
        np.testing.assert_allclose(tsa, x.reshape(r, n).mean(0), rtol=0, atol=1e-13)
        errors.append(np.sqrt(np.mean((tsa - periodic) ** 2)))
    errors = np.array(errors)
    # the error of the mean of r independent revolutions has standard deviation sigma/sqrt(r);
    # its RMS over the n samples estimates that with a relative standard deviation of
    # 1 / sqrt(2 n) (3.1 % for n = 512): each of the four lies within 5 of those
    np.testing.assert_allclose(errors * np.sqrt(revolutions) / sigma, 1.0, atol=5 / np.sqrt(2 * n))
    slope = np.polyfit(np.log(revolutions), np.log(errors), 1)[0]
    assert abs(slope + 0.5) < 0.05, slope
    # batched over leading axes; a noise-free periodic signal averages to itself
    batch = np.stack([np.tile(periodic, 3), np.tile(-periodic, 3)])
    np.testing.assert_allclose(
        time_synchronous_average(batch, n), np.stack([periodic, -periodic]), atol=1e-14
    )


def test_angle_resample_against_numpy_interp():
    """Two records with different speed fluctuations: the resampled signal and times are
    NumPy's linear interpolation at the angles, and the signal is the function of angle to
    the interpolation error."""
    t = np.linspace(0.0, 0.5, 4001)
    speeds = ((20.0, 0.3), (18.0, -0.5))  # rev/s, angle modulation (rad)
    angle = np.stack([2 * np.pi * f * t + a * np.sin(2 * np.pi * 3 * t) for f, a in speeds])

    def shape(theta):
        return np.cos(5 * theta) + 0.3 * np.sin(11 * theta)

    x = shape(angle)
    n = 64
    times, samples = angle_resample(t, x, angle, n)
    # linear interpolation: error below h^2 max|f''| / 8 with h the largest angle step
    h = np.max(np.diff(angle))
    bound = h**2 * (25 + 0.3 * 121) / 8
    revolutions = int(np.floor((angle[:, -1] - angle[:, 0]).min() / (2 * np.pi)))
    assert samples.shape == times.shape == (2, revolutions * n)
    for j in range(2):
        theta = angle[j, 0] + 2 * np.pi * np.arange(revolutions * n) / n
        np.testing.assert_allclose(samples[j], np.interp(theta, angle[j], x[j]), atol=1e-12)
        np.testing.assert_allclose(times[j], np.interp(theta, angle[j], t), atol=1e-12)
        np.testing.assert_allclose(samples[j], shape(theta), atol=bound)
    # under jit (the revolution count given) and from a chosen start angle
    jitted = jax.jit(angle_resample, static_argnums=3, static_argnames="n_revolutions")
    _, at_zero = jitted(t, x, angle, n, n_revolutions=2, start_angle=0.0)
    np.testing.assert_allclose(at_zero[0], np.interp(angles(n, 2), angle[0], x[0]), atol=1e-12)
    tsa = time_synchronous_average(at_zero, n)
    np.testing.assert_allclose(tsa, np.stack([shape(angles(n))] * 2), atol=bound)


def test_angle_resample_errors():
    t = np.linspace(0.0, 1.0, 101)
    angle = 2 * np.pi * 2.5 * t
    with pytest.raises(ValueError, match="n_revolutions"):
        jax.jit(lambda a: angle_resample(t, a, a, 8))(angle)
    with pytest.raises(ValueError, match="angle_of_t"):
        angle_resample(t, angle, angle[:-1], 8)
    with pytest.raises(ValueError, match="samples_per_revolution"):
        angle_resample(t, angle, angle, 0)
    with pytest.raises(ValueError, match="no whole revolution"):
        angle_resample(t, angle, angle * 0.1, 8)
    with pytest.raises(Exception, match="ends before"):
        angle_resample(t, angle, angle, 8, n_revolutions=3)
    with pytest.raises(Exception, match="strictly increasing"):
        angle_resample(t, angle, angle[::-1], 8, n_revolutions=1)


# ----------------------------------------------------------------------------------------
# Order spectrum


def test_order_spectrum_recovers_sinusoids():
    n, revolutions = 64, 4  # bins every 1/4 order, Nyquist order 32
    theta = angles(n, revolutions)
    components = {0.5: (0.3, 0.4), 3.0: (1.0, -1.0), 7.25: (0.2, 2.0), 20.0: (0.05, 0.1)}
    x = 0.4 + 0.7 * np.cos(32 * theta)  # the mean and a Nyquist cosine show themselves
    for q, (a, phi) in components.items():
        x = x + a * np.cos(q * theta + phi)
    orders, amplitude = order_spectrum(x, n)
    np.testing.assert_allclose(orders, np.arange(n * revolutions // 2 + 1) / revolutions)
    expected = np.zeros(orders.shape)
    expected[0], expected[-1] = 0.4, 0.7
    for q, (a, _) in components.items():
        expected[int(q * revolutions)] = a
    np.testing.assert_allclose(amplitude, expected, rtol=0, atol=1e-12)
    # against NumPy's FFT, batched and with an odd length (no Nyquist bin)
    y = np.stack([x[:-1], 2 * x[:-1]])
    reference = 2 * np.abs(np.fft.rfft(y)) / y.shape[-1]
    reference[:, 0] /= 2
    orders, amplitude = order_spectrum(y, n)
    np.testing.assert_allclose(amplitude, reference, atol=1e-13)
    np.testing.assert_allclose(orders, np.fft.rfftfreq(y.shape[-1]) * n, atol=1e-13)


def test_hann_spectrum_is_amplitude_corrected():
    n = 256
    np.testing.assert_allclose(hann_window(n), scipy.signal.get_window("hann", n), atol=1e-15)
    theta = angles(n)
    x = 1.3 * np.cos(10 * theta + 0.2) + 0.4 * np.sin(30 * theta)
    amplitude = np.asarray(order_spectrum(x, n, window=hann_window(n))[1])
    np.testing.assert_allclose(amplitude[[9, 10, 11]], [0.65, 1.3, 0.65], atol=1e-12)
    np.testing.assert_allclose(amplitude[[29, 30, 31]], [0.2, 0.4, 0.2], atol=1e-12)
    assert np.max(np.delete(amplitude, [9, 10, 11, 29, 30, 31])) < 1e-12
    with pytest.raises(ValueError, match="window"):
        order_spectrum(x, n, window=hann_window(n - 1))
    with pytest.raises(ValueError, match="samples_per_revolution"):
        order_spectrum(x, -1.0)


# ----------------------------------------------------------------------------------------
# Regular, residual and difference signals


def test_residual_and_difference_remove_exactly_the_intended_orders():
    n, mesh = 128, 12
    rng = np.random.default_rng(1)
    x = rng.standard_normal((2, n))  # every order present
    harmonics = {12, 24, 36, 48, 60}
    low = {0, 1, 2}
    first = {o + s for o in harmonics for s in (-1, 1)}
    second = first | {o + s for o in harmonics for s in (-2, 2)}
    cases = [
        (regular_signal(x, mesh), low | harmonics, True),
        (residual_signal(x, mesh), low | harmonics, False),
        (residual_signal(x, mesh, n_sidebands=1), low | harmonics | first, False),
        (difference_signal(x, mesh), low | harmonics | first, False),
        (difference_signal(x, mesh, 2, n_shaft_orders=0), {0} | harmonics | second, False),
        (residual_signal(x, mesh, n_harmonics=2, n_shaft_orders=1), {0, 1, 12, 24}, False),
    ]
    for result, orders, kept in cases:
        removed = orders if not kept else set(range(n // 2 + 1)) - orders
        reference = reference_keep(x, orders) if kept else x - reference_keep(x, orders)
        np.testing.assert_allclose(result, reference, atol=1e-13)
        spectrum = np.abs(np.fft.rfft(np.asarray(result)))
        original = np.abs(np.fft.rfft(x))
        mask = np.array([k in removed for k in range(n // 2 + 1)])
        assert np.max(spectrum[:, mask]) < 1e-12
        np.testing.assert_allclose(spectrum[:, ~mask], original[:, ~mask], rtol=1e-12)
    np.testing.assert_allclose(regular_signal(x, mesh) + residual_signal(x, mesh), x, atol=1e-14)


# ----------------------------------------------------------------------------------------
# Condition indicators


def test_moments_and_crest_factor():
    theta = angles(400)
    sine = np.stack([np.sin(3 * theta), 2.5 * np.cos(7 * theta + 0.3)])
    np.testing.assert_allclose(kurtosis(sine), 1.5, rtol=1e-12)
    np.testing.assert_allclose(crest_factor(np.sin(3 * theta)), np.sqrt(2), rtol=1e-12)
    np.testing.assert_allclose(rms(sine), [np.sqrt(0.5), 2.5 * np.sqrt(0.5)], rtol=1e-12)
    gauss = np.random.default_rng(2).standard_normal((2, 100_000))
    k = np.asarray(kurtosis(gauss))
    np.testing.assert_allclose(k, scipy.stats.kurtosis(gauss, axis=-1, fisher=False), rtol=1e-12)
    assert np.all(np.abs(k - 3) < 5 * np.sqrt(24 / gauss.shape[-1])), k  # 5 standard errors
    np.testing.assert_allclose(
        crest_factor(gauss), np.max(np.abs(gauss), -1) / np.sqrt(np.mean(gauss**2, -1))
    )


def test_fm0():
    n, mesh = 256, 16
    theta = angles(n)
    np.testing.assert_allclose(fm0(3.0 * np.cos(mesh * theta), mesh), 2.0, rtol=1e-12)
    x = healthy_tsa(n, mesh, np.random.default_rng(3), 0.05)
    a = 2 * np.abs(np.fft.rfft(x)) / n
    a[-1] /= 2  # the Nyquist order 128 is the eighth harmonic
    np.testing.assert_allclose(fm0(x, mesh), np.ptp(x) / a[16::16].sum(), rtol=1e-12)
    np.testing.assert_allclose(fm0(x, mesh, n_harmonics=2), np.ptp(x) / (a[16] + a[32]), rtol=1e-12)


def test_fm4_healthy_is_gaussian_and_rises_with_a_tooth_impulse():
    n, mesh, noise = 1024, 32, 0.05
    rng = np.random.default_rng(4)
    healthy = np.stack([healthy_tsa(n, mesh, rng, noise) for _ in range(32)])
    values = np.asarray(fm4(healthy, mesh))
    # the difference signal is the noise with 38 of its 513 orders removed: Gaussian
    removed = {0, 1, 2} | {o + s for o in range(32, 513, 32) for s in (-1, 0, 1)}
    expected = [scipy.stats.kurtosis(x - reference_keep(x, removed), fisher=False) for x in healthy]
    np.testing.assert_allclose(values, expected, rtol=1e-10)
    assert abs(values.mean() - 3) < 4 * np.sqrt(24 / n / len(values)), values.mean()
    # a localised fault: a short impulse on one tooth, once per revolution
    impulse = 0.5 * np.exp(-0.5 * ((np.arange(n) - 300) / 1.5) ** 2)
    faulty = np.asarray(fm4(healthy + impulse, mesh))
    assert np.all(faulty > 6), faulty
    # the raw kurtosis of a mesh-dominated TSA hides it; FM4 does not
    assert np.all(np.asarray(kurtosis(healthy + impulse)) < 3)


def test_na4_against_a_loop():
    n, records = 256, 6
    rng = np.random.default_rng(5)
    growth = np.array([1.0, 1.0, 1.0, 1.5, 2.0, 3.0])
    residuals = growth[:, None] * rng.standard_normal((records, n))
    batch = np.stack([residuals, residuals[:, ::-1] * 2])
    values = np.asarray(na4(batch))
    for b in range(2):
        for j in range(records):
            r = batch[b, j] - batch[b, j].mean()
            variances = [np.var(batch[b, i]) for i in range(j + 1)]
            np.testing.assert_allclose(
                values[b, j], np.mean(r**4) / np.mean(variances) ** 2, rtol=1e-12
            )
    np.testing.assert_allclose(values[:, 0], kurtosis(batch[:, 0]), rtol=1e-12)
    # near 3 while the variance is steady; above it once it grows
    assert np.all(np.abs(values[0, :3] - 3) < 1) and np.all(values[0, 3:] > values[0, :3].max())
    with pytest.raises(ValueError, match="residuals"):
        na4(residuals[0])


def test_sideband_level():
    n, mesh = 256, 20
    theta = angles(n)
    x = np.cos(mesh * theta) + 0.2 * np.cos((mesh - 1) * theta) + 0.1 * np.sin((mesh + 1) * theta)
    x = x + 0.05 * np.cos((mesh + 2) * theta) + 0.3 * np.cos(2 * mesh * theta)
    orders, amplitude = order_spectrum(x, n)
    np.testing.assert_allclose(
        sideband_level(amplitude, orders, mesh, tsa_std=np.std(x)), 0.3 / np.std(x), rtol=1e-12
    )
    np.testing.assert_allclose(
        sideband_level(amplitude, orders, mesh, 2, tsa_std=np.std(x)),
        0.35 / np.std(x),
        rtol=1e-12,
    )
    # a longer record's spectrum: bins every 1/2 order, the same orders found
    orders2, amplitude2 = order_spectrum(np.tile(x, 2), n)
    np.testing.assert_allclose(
        sideband_level(amplitude2, orders2, mesh, tsa_std=np.std(x)), 0.3 / np.std(x), rtol=1e-12
    )
    with pytest.raises(ValueError, match="n_sidebands"):
        sideband_level(amplitude, orders, mesh, 0, tsa_std=1.0)


def test_indicators_match_the_parts_and_batch_under_jit_and_vmap():
    n, mesh = 256, 16
    rng = np.random.default_rng(6)
    tsas = np.stack([healthy_tsa(n, mesh, rng, 0.05) for _ in range(3)])
    tsas[2, 40:43] += 0.8
    batched = indicators(tsas, mesh)
    assert isinstance(batched, Indicators)
    assert list(batched.as_dict()) == [
        "rms",
        "kurtosis",
        "crest_factor",
        "fm0",
        "fm4",
        "na4",
        "sideband_level",
    ]
    # each indicator written out with NumPy from its definition (tests/helpers.py), and
    # the kurtosis by SciPy
    written = [numpy_indicators(t, mesh) for t in tsas]
    expected = {name: np.array([w[name] for w in written]) for name in written[0]}
    np.testing.assert_allclose(
        expected["kurtosis"], scipy.stats.kurtosis(tsas, axis=-1, fisher=False), rtol=1e-12
    )
    for name, value in batched.as_dict().items():
        np.testing.assert_allclose(value, expected[name], rtol=1e-10, err_msg=name)

    def one(x):
        return indicators(x, mesh)

    jitted = jax.jit(eqx.debug.assert_max_traces(one, max_traces=1))
    looped = [jitted(x) for x in tsas]  # one compilation for the three
    vmapped = jax.jit(jax.vmap(one))(jnp.asarray(tsas))
    for name in Indicators.__dataclass_fields__:
        loop = np.array([getattr(r, name) for r in looped])
        np.testing.assert_allclose(getattr(vmapped, name), loop, rtol=1e-12, err_msg=name)
        np.testing.assert_allclose(getattr(batched, name), loop, rtol=1e-12, err_msg=name)


@pytest.mark.parametrize(
    ("call", "name"),
    [
        (lambda x: time_synchronous_average(x, 100), "samples_per_revolution"),
        (lambda x: time_synchronous_average(x, 2.5), "samples_per_revolution"),
        (lambda x: time_synchronous_average(x.astype(int), 16), "signal"),
        (lambda x: residual_signal(x, 0), "mesh_order"),
        (lambda x: residual_signal(x, 200), "mesh_order"),
        (lambda x: regular_signal(x, 8, n_sidebands=8), "n_sidebands"),
        (lambda x: regular_signal(x, 8, n_sidebands=-1), "n_sidebands"),
        (lambda x: difference_signal(x, 8, n_shaft_orders=8), "n_shaft_orders"),
        (lambda x: fm0(x, 8, n_harmonics=20), "n_harmonics"),
        (lambda x: fm4(x, True), "mesh_order"),
        (lambda x: indicators(x, 8, n_sidebands=0), "n_sidebands"),
        (lambda x: kurtosis(x[:0]), "x"),
    ],
)
def test_bad_input_names_the_argument(call, name):
    with pytest.raises(ValueError, match=name):
        call(jnp.ones(256))
