"""Elementary functions as polynomials that XLA vectorises across a batch.

On CPU, XLA evaluates float64 `cos`, `sin` and `log1p` one element at a time in libm;
in the sweep's right-hand side that was over a third of the time. These versions use only
multiplications, additions, divisions and selects, are accurate to a few units in the
last place on their stated ranges and are differentiable.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike


# Taylor coefficients of sin(x) / x and cos(x) in x^2: on |x| <= pi / 4 the first
# omitted terms are below 5e-17 and 2e-18.
_SIN_TAYLOR = tuple((-1) ** k / math.factorial(2 * k + 1) for k in range(8))
_COS_TAYLOR = tuple((-1) ** k / math.factorial(2 * k) for k in range(9))


@jax.jit
def cos_sin_turns(phase: ArrayLike) -> tuple[Array, Array]:
    """`cos(2 pi phase)` and `sin(2 pi phase)`, `phase` in cycles (any shape), to within
    a few units in the last place.

    The phase is reduced exactly to the nearest quarter cycle, `phase = n / 4 + r` with
    `|r| <= 1/8`, the pair is evaluated by Taylor polynomials in `x = 2 pi r` and rotated
    by `n` quarter turns. Only multiplications, additions and selects, so XLA vectorises
    it across a batch (unlike `jnp.cos`, `jnp.sin` in float64 on CPU); differentiable in
    `phase`."""
    phase = jnp.asarray(phase)
    quarters = jnp.round(4 * phase)
    x = 2 * jnp.pi * (phase - 0.25 * quarters)
    x2 = x * x
    sin = _polynomial(_SIN_TAYLOR, x2) * x
    cos = _polynomial(_COS_TAYLOR, x2)
    n = quarters - 4 * jnp.floor(0.25 * quarters)
    c = jnp.where(n == 0, cos, jnp.where(n == 1, -sin, jnp.where(n == 2, -cos, sin)))
    s = jnp.where(n == 0, sin, jnp.where(n == 1, cos, jnp.where(n == 2, -sin, -cos)))
    return c, s


def _polynomial(coefficients, x):
    out = jnp.full_like(x, coefficients[-1])
    for a in coefficients[-2::-1]:
        out = out * x + a
    return out


# 2 atanh(s) = 2 (s + s^3/3 + ...): on |s| <= 1/3 the first omitted term is below 2e-17.
_ATANH_SERIES = tuple(1 / (2 * k + 1) for k in range(17))


@jax.jit
def log1p_near_one(w: ArrayLike) -> Array:
    """`log(1 + w)` for `-1/2 <= w <= 1` (any shape), by `2 atanh(w / (2 + w))`."""
    w = jnp.asarray(w)
    s = w / (2 + w)
    return 2 * s * _polynomial(_ATANH_SERIES, s * s)
