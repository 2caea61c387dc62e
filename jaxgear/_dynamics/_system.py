"""What every model's nondimensional system shares: the vector field and its tangent
written from the mesh forces, and the scaling of the states.

A system gives `_forces(tau, u, v=None) -> (delta, F, dF)` (each mesh's deflection and force,
with the force's derivative along the tangent `v`), `_rates(u, forces, loaded)` (the state's
rate under those forces, the static load included when `loaded`), `n_dof` and the fields
`time_scale` and `length_scale`; the state is `u = (q / L, (dq/dt) / (L omega_n))`.
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array


class AbstractMeshSystem(eqx.Module):
    """A nondimensional vector field `(tau, u, args) -> du/dtau` from mesh forces (module
    docstring); states may carry trailing lane axes."""

    def mesh(self, tau, u) -> tuple[Array, Array]:
        """Nondimensional deflections and forces of every mesh, each with a leading mesh
        axis."""
        delta, force, _ = self._forces(tau, u)
        return delta, force

    def __call__(self, tau, u, args=None):
        _, force, _ = self._forces(tau, u)
        return self._rates(u, force, True)

    def linearised(self, tau, u, v):
        """`(du/dtau, J(u) v)`: the vector field and its Jacobian along the tangent `v`."""
        _, force, d_force = self._forces(tau, u, v)
        return self._rates(u, force, True), self._rates(v, d_force, False)

    def to_nondimensional(self, y: Array) -> Array:
        """SI state -> nondimensional state."""
        return y / self._state_scale(y)

    def to_si(self, u: Array) -> Array:
        """Nondimensional state -> SI state."""
        return u * self._state_scale(u)

    def _state_scale(self, y: Array) -> Array:
        ones = jnp.ones(self.n_dof, y.dtype)
        scale = self.length_scale * jnp.concatenate([ones, ones * self.time_scale])
        return jnp.reshape(scale, (1,) * (jnp.ndim(y) - 1) + (2 * self.n_dof,))
