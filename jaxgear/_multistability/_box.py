"""The box of initial states an attractor search draws from, and the draw itself."""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float


class StateBox(eqx.Module):
    """A box of initial states: `center ± half_width`, per state, in the units of the
    states the search reports (SI for a gear model).

    **Raises:** `ValueError` naming `center` or `half_width` when they are not finite
    vectors of one length, or a half-width is negative (a zero half-width keeps that state
    at the centre)."""

    center: Float[Array, " state"]
    half_width: Float[Array, " state"]

    def __init__(self, center: ArrayLike, half_width: ArrayLike):
        center = np.asarray(center, float)
        half = np.broadcast_to(np.asarray(half_width, float), center.shape)
        if center.ndim != 1 or center.size == 0 or not np.all(np.isfinite(center)):
            raise ValueError(f"center must be a non-empty vector of finite numbers, got {center}")
        if not np.all(np.isfinite(half)) or np.any(half < 0):
            raise ValueError(f"half_width must be finite and >= 0, got {half}")
        if not np.any(half > 0):
            raise ValueError("half_width: the box is empty (every half-width is zero)")
        self.center = jnp.asarray(center)
        self.half_width = jnp.asarray(np.array(half))

    @property
    def n_states(self) -> int:
        return int(self.center.shape[0])

    def draw(self, members: int, seed: int = 0) -> Float[Array, "member state"]:
        """`members` initial states: the centre first, then states drawn uniformly in the
        box from `numpy.random.default_rng(seed)` (independent draws, so that a basin
        fraction is a binomial proportion).

        **Raises:** `ValueError` if `members < 1`."""
        if not isinstance(members, int | np.integer) or members < 1:
            raise ValueError(f"members must be an integer >= 1, got {members!r}")
        rng = np.random.default_rng(seed)
        unit = rng.uniform(-1.0, 1.0, (int(members) - 1, self.n_states))
        center, half = np.asarray(self.center), np.asarray(self.half_width)
        return jnp.asarray(np.concatenate([center[None], center + unit * half]))

    def grid(
        self, coordinates: tuple[int, int], shape: tuple[int, int]
    ) -> tuple[Float[Array, "member state"], np.ndarray, np.ndarray]:
        """A grid of `shape` states over the two states `coordinates` across the box, the
        other states at the centre: `(states (n1 * n2, state), axis1, axis2)`, row-major.

        **Raises:** `ValueError` for a grid of fewer than 2 points along an axis, or
        coordinates that are not two distinct states of the box."""
        i, j = coordinates
        n = self.n_states
        if not (0 <= i < n and 0 <= j < n and i != j):
            raise ValueError(
                f"coordinates must be two distinct states in [0, {n}), got {coordinates}"
            )
        if len(shape) != 2 or min(shape) < 2:
            raise ValueError(f"grid must have at least 2 points along each axis, got {shape}")
        center, half = np.asarray(self.center), np.asarray(self.half_width)
        if half[i] == 0 or half[j] == 0:
            raise ValueError("grid: the box has zero width along a grid coordinate")
        a = np.linspace(center[i] - half[i], center[i] + half[i], shape[0])
        b = np.linspace(center[j] - half[j], center[j] + half[j], shape[1])
        states = np.repeat(center[None], shape[0] * shape[1], 0)
        ai, bj = np.meshgrid(a, b, indexing="ij")
        states[:, i], states[:, j] = ai.reshape(-1), bj.reshape(-1)
        return jnp.asarray(states), a, b
