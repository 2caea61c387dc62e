"""Mesh stiffness by ISO 6336-1 method B, the standard's reference for the TVMS.

ISO 6336-1:2006 (and 2019), section 9: the theoretical single stiffness of a pair of
solid spur gears `c'_th = 1 / q'`, from virtual tooth numbers `z_n = z / cos^3(beta)`,

    q' = C1 + C2/z_n1 + C3/z_n2 + C4 x1 + C5 x1/z_n1 + C6 x2 + C7 x2/z_n2 + C8 x1^2 + C9 x2^2

(mm um / N), corrected to the single stiffness `c' = c'_th C_M C_R C_B cos(beta)`
(the edition's `cos(beta)`, not the `cos^0.5(beta)` some texts print), and the mean mesh
stiffness `c_gamma_alpha = c' (0.75 eps_alpha + 0.25)` (times 0.9 below eps_alpha 1.2).
`C_M = 0.8` converts theory to measurement, `C_R = 1` is for solid blanks and
`C_B = [1 + 0.5 (1.2 - h_fP/m_n)] [1 - 0.02 (20 deg - alpha_n)]` accounts for the basic
rack (mean of pinion and gear).
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array

from .._geometry._involute import GearPair, pair_geometry


_C = np.array([0.04723, 0.15551, 0.25791, -0.00635, -0.11654, -0.00193, -0.24188, 0.00529, 0.00182])
_N_PER_MM_UM = 1e9  # 1 N/(mm um) in N/m^2


class IsoStiffness(eqx.Module):
    """ISO 6336-1 method B stiffness figures, SI.

    `c_prime` and `c_gamma` are per unit face width (N/m per m); `c_prime_total` and
    `c_gamma_total` are for the face width (N/m). `c_prime` is the maximum stiffness of
    one tooth pair, `c_gamma` the mean mesh stiffness (ISO's `c_gamma_alpha`).
    """

    c_prime: Array
    c_gamma: Array
    c_prime_total: Array
    c_gamma_total: Array


def iso_mesh_stiffness(
    pair: GearPair, *, blank_factor: float = 1.0, theory_factor: float = 0.8
) -> IsoStiffness:
    """ISO 6336-1 method B single stiffness `c'` and mesh stiffness `c_gamma` of `pair`.

    **Arguments:**

    - `pair`: the `GearPair`.
    - `blank_factor`: `C_R` (1 for solid blanks).
    - `theory_factor`: `C_M` (0.8, the standard's correction of theory to measurement).

    **Returns:** an `IsoStiffness`.
    """
    geo = pair_geometry(pair)
    beta = pair.helix_angle
    zn1 = pair.pinion.teeth / jnp.cos(beta) ** 3
    zn2 = pair.gear.teeth / jnp.cos(beta) ** 3
    x1, x2 = pair.pinion.profile_shift, pair.gear.profile_shift
    terms = jnp.stack(
        [jnp.ones_like(zn1), 1 / zn1, 1 / zn2, x1, x1 / zn1, x2, x2 / zn2, x1**2, x2**2]
    )
    q = jnp.asarray(_C, terms.dtype) @ terms
    alpha_n_deg = jnp.rad2deg(pair.normal_pressure_angle)
    h_fp = (pair.pinion.dedendum_coefficient + pair.gear.dedendum_coefficient) / 2
    c_b = (1 + 0.5 * (1.2 - h_fp)) * (1 - 0.02 * (20 - alpha_n_deg))
    c_prime = _N_PER_MM_UM / q * theory_factor * blank_factor * c_b * jnp.cos(beta)
    eps = geo.contact_ratio
    c_gamma = c_prime * (0.75 * eps + 0.25) * jnp.where(eps < 1.2, 0.9, 1.0)
    return IsoStiffness(
        c_prime=c_prime,
        c_gamma=c_gamma,
        c_prime_total=c_prime * pair.face_width,
        c_gamma_total=c_gamma * pair.face_width,
    )
