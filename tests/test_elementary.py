"""The vectorisable elementary functions of the right-hand side against numpy."""

import jax
import jax.numpy as jnp
import numpy as np

from jaxgear._elementary import cos_sin_turns, log1p_near_one
from jaxgear._stiffness._fourier import harmonic_sum


def test_cos_sin_turns_against_numpy():
    rng = np.random.default_rng(0)
    phase = np.concatenate(
        [rng.uniform(-3, 3, 50000), rng.uniform(0, 2e4, 50000), np.arange(-16, 17) / 8]
    )
    c, s = cos_sin_turns(phase)
    # numpy on the exactly reduced phase (numpy on 2 pi phase itself loses 1e-11 at 2e4)
    r = phase - np.round(phase)
    np.testing.assert_allclose(c, np.cos(2 * np.pi * r), rtol=0, atol=5e-16)
    np.testing.assert_allclose(s, np.sin(2 * np.pi * r), rtol=0, atol=5e-16)
    # exact at the quarter turns, and the derivative is 2 pi (-sin, cos)
    quarter_turns = cos_sin_turns(jnp.array([0.0, 0.25, 0.5, 0.75]))
    np.testing.assert_array_equal(quarter_turns[0], [1, 0, -1, 0])
    np.testing.assert_array_equal(quarter_turns[1], [0, 1, 0, -1])
    grad = jax.vmap(jax.grad(lambda p: cos_sin_turns(p)[1]))(jnp.asarray(phase[:1000]))
    np.testing.assert_allclose(grad, 2 * np.pi * np.cos(2 * np.pi * r[:1000]), atol=5e-15)


def test_log1p_near_one_against_numpy():
    w = np.linspace(-0.5, 1.0, 100001)
    np.testing.assert_allclose(log1p_near_one(w), np.log1p(w), rtol=5e-16, atol=1e-300)


def test_harmonic_sum_against_direct_sum():
    rng = np.random.default_rng(1)
    h, lanes = 24, 50
    a, b = rng.normal(size=(h, lanes)), rng.normal(size=(h, lanes))
    theta = np.concatenate([rng.uniform(0, 2 * np.pi, lanes - 4), [0.0, 1e-9, np.pi, -np.pi]])
    k = np.arange(1, h + 1)[:, None]
    direct = np.sum(a * np.cos(k * theta) + b * np.sin(k * theta), 0)
    got = harmonic_sum(a, b, np.cos(theta), np.sin(theta))
    np.testing.assert_allclose(got, direct, rtol=0, atol=2e-13)
