"""Linear modes of the pair about its static equilibrium, and Campbell data.

Linearised with the mean mesh stiffness `k_m` in contact (the dead zone's slope is 1 on
the loaded flank), the 5-DOF model is `M q'' + C q' + K q = 0` with

    M = diag(m1, m1, m2, m2, m_e),  K = diag(k1y, k1z, k2y, k2z, 0) + k_m g g^T,
    C = diag(c1y, c1z, c2y, c2z, 0) + c_m g g^T,

`g = d delta / d q` (see `HelicalPairDynamics.mesh_direction`).
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float

from ._helical_pair import HelicalPairDynamics


class Modes(eqx.Module):
    """Undamped modes of the linearised pair, ascending in frequency.

    **Fields:**

    - `frequencies`: natural frequencies, Hz, shape `(5,)`.
    - `damping_ratios`: modal damping ratios `phi^T C phi / (2 omega phi^T M phi)` (the
      diagonal of the modal damping matrix; exact for proportional damping), shape `(5,)`.
    - `shapes`: mass-normalised mode shapes, columns over `(y1, z1, y2, z2, x)`, shape
      `(5, 5)`.
    - `mesh_energy_share`: fraction of each mode's strain energy stored in the mesh
      spring, `k_m (g . phi)^2 / (phi^T K phi)`, shape `(5,)`.
    - `pinion_teeth`: `z1` (static), for mesh orders.
    """

    frequencies: Float[Array, " mode"]
    damping_ratios: Float[Array, " mode"]
    shapes: Float[Array, "dof mode"]
    mesh_energy_share: Float[Array, " mode"]
    pinion_teeth: int = eqx.field(static=True)

    def resonance_speeds(self, orders: ArrayLike = (1, 2, 3)) -> Float[Array, "order mode"]:
        """Speeds (rpm) at which mesh order `k` meets each natural frequency:
        `60 f / (k z1)`, shape `(len(orders), 5)`."""
        orders = jnp.asarray(orders, dtype=self.frequencies.dtype)
        return 60 * self.frequencies[None, :] / (orders[:, None] * self.pinion_teeth)


def linear_matrices(model: HelicalPairDynamics) -> tuple[Array, Array, Array]:
    """`(M, C, K)` of the linearised 5-DOF model (kg, N s/m, N/m), each shape `(5, 5)`."""
    g = model.mesh_direction()
    zero = jnp.zeros_like(g[:1])
    mesh = jnp.outer(g, g)
    mass = jnp.diag(model.masses())
    stiffness = jnp.diag(jnp.concatenate([model.bearing_stiffness, zero]))
    stiffness = stiffness + model.stiffness.mean * mesh
    damping = jnp.diag(jnp.concatenate([model.bearing_damping(), zero]))
    damping = damping + model.mesh_damping_coefficient * mesh
    return mass, damping, stiffness


def modes(model: HelicalPairDynamics) -> Modes:
    """The linear modes of `model` about its static equilibrium (mean stiffness, teeth in
    contact). Differentiable (a symmetric eigenproblem). A `GearTrain` gets
    `jaxgear.train_modes` (per-mesh energy shares)."""
    from ._train import GearTrain, train_modes

    if isinstance(model, GearTrain):
        return train_modes(model)
    mass, damping, stiffness = linear_matrices(model)
    scale = 1 / jnp.sqrt(jnp.diag(mass))
    reduced = stiffness * scale[:, None] * scale[None, :]
    omega2, vectors = jnp.linalg.eigh(reduced)
    shapes = vectors * scale[:, None]  # mass-normalised: phi^T M phi = 1
    omega = jnp.sqrt(omega2)
    modal_damping = jnp.einsum("im,ij,jm->m", shapes, damping, shapes)
    g = model.mesh_direction()
    mesh_energy = model.stiffness.mean * (g @ shapes) ** 2
    strain = jnp.einsum("im,ij,jm->m", shapes, stiffness, shapes)
    return Modes(
        frequencies=omega / (2 * jnp.pi),
        damping_ratios=modal_damping / (2 * omega),
        shapes=shapes,
        mesh_energy_share=mesh_energy / strain,
        pinion_teeth=model.pair.pinion.teeth,
    )


class CampbellData(eqx.Module):
    """Campbell-chart data: mesh-order frequencies against speed, beside the natural
    frequencies.

    **Fields:** `speeds` (rpm, `(speed,)`), `orders` (`(order,)`), `order_frequencies`
    (Hz, `orders x z1 n / 60`, shape `(order, speed)`), `natural_frequencies` (Hz,
    `(mode,)`), `crossings` (rpm, `(order, mode)`, where order `k` meets mode `j`),
    `mesh_energy_share` (`(mode,)`).
    """

    speeds: Float[Array, " speed"]
    orders: Float[Array, " order"]
    order_frequencies: Float[Array, "order speed"]
    natural_frequencies: Float[Array, " mode"]
    crossings: Float[Array, "order mode"]
    mesh_energy_share: Float[Array, " mode"]


def campbell(
    model: HelicalPairDynamics,
    speeds: ArrayLike = (0.0, 16000.0),
    orders: ArrayLike = (0.5, 1, 2, 3),
) -> CampbellData:
    """Campbell data of `model` over `speeds` (rpm) for mesh `orders` (multiples of the
    mesh frequency; 0.5 shows where a period-2 response would meet a mode)."""
    m = modes(model)
    dtype = m.frequencies.dtype
    speeds = jnp.asarray(speeds, dtype=dtype)
    orders = jnp.asarray(orders, dtype=dtype)
    mesh = model.pair.pinion.teeth * speeds / 60
    return CampbellData(
        speeds=speeds,
        orders=orders,
        order_frequencies=orders[:, None] * mesh[None, :],
        natural_frequencies=m.frequencies,
        crossings=m.resonance_speeds(orders),
        mesh_energy_share=m.mesh_energy_share,
    )
