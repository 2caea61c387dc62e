"""A mesh with modified teeth in the dynamic model: a load-dependent mesh force.

With tip or root relief or lead crowning, each slice of each tooth pair in contact carries
load only once the mesh approach `f` exceeds its own modification gap `s`: the mesh force
is `F(f, phase) = sum over slices of k_s max(f - s, 0)`, not `k(phase) f`. It is written
here as the unmodified force less a **deficit**,

    F(f, phase) = k(phase) f - D(f, phase),   D = sum over slices of k_s min(f, s),

with `k` the slice TVMS (every slice touching) and `D >= 0` the load the gaps withhold. `D`
is zero for unmodified teeth and constant once `f` exceeds the largest gap. It is
tabulated with its exact slope in `f` over one mesh period and over `f` in `[0, largest
gap]` on a uniform grid, from the per-slice contact lines of the static transmission error
(`_transmission_error.py`), and interpolated in the vector field by bicubic Hermite patches
through the exact values and slopes (continuously differentiable, so the adaptive solver
keeps its steps). The back flank (`f < 0`) is unmodified.
The table's values are differentiable functions of the modification amounts and lengths,
so a response is differentiable in them.

The form was chosen by measurement (`docs/transmission_error.md`, Dynamics): the slices
directly cost tens of Chebyshev sums per evaluation; the table costs four look-ups.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Float

from .._custom_types import Scalar
from .._geometry._involute import GearPair, pair_geometry
from ._mesh_stiffness import AbstractMeshStiffness, SliceMeshStiffness
from ._modifications import PairModification, check_modification
from ._transmission_error import FaceQuadrature, _bounds, _contact_lines, _force
from ._tvms import path_stiffness


class ModifiedMeshStiffness(AbstractMeshStiffness):
    """The mesh of a pair with modified teeth: the slice TVMS (`healthy`, every slice
    touching; its mean and kinks are the model's) and the deficit table of the modification
    gaps (module text), normal direction.

    **Arguments** (build with `ModifiedMeshStiffness.from_pair`): `healthy`, `deficit` (N,
    `(phase, approach)`: rows at phases `i / n_phase`, columns at approaches `j * step`) and
    its slopes in the approach `deficit_slope` (N/m) and in phase `deficit_phase` (N per
    cycle) and the cross slope `deficit_cross`, `step` (m), `modification`.
    """

    healthy: SliceMeshStiffness
    deficit: Float[Array, "phase approach"]
    deficit_slope: Float[Array, "phase approach"]
    deficit_phase: Float[Array, "phase approach"]
    deficit_cross: Float[Array, "phase approach"]
    step: Scalar
    modification: PairModification

    @classmethod
    def from_pair(
        cls,
        pair: GearPair,
        modification: PairModification,
        *,
        n_phase: int = 128,
        n_approach: int = 64,
        face: FaceQuadrature = FaceQuadrature(),
    ) -> ModifiedMeshStiffness:
        """The model of `pair` with `modification` (a `PairModification`), its deficit on
        `n_phase` phases per mesh cycle and `n_approach` approaches from 0 to the largest gap.

        **Raises:** `ValueError` naming a relief longer than the path of contact."""
        if not isinstance(modification, PairModification):
            raise ValueError(
                f"modification must be a PairModification, got {type(modification).__name__}"
            )
        if n_phase < 4 or n_approach < 2:
            raise ValueError("need n_phase >= 4 and n_approach >= 2")
        leaves = jax.tree_util.tree_leaves((pair, modification))
        if not any(isinstance(x, jax.core.Tracer) for x in leaves):
            check_modification(modification.pinion, modification.gear, pair_geometry(pair))
        return _modified_model(pair, modification, n_phase, n_approach, face)

    @property
    def load_dependent(self) -> bool:
        return True

    @property
    def mean(self) -> Array:
        return self.healthy.mean

    def evaluate(self, phase, cos_sin):
        return self.healthy.evaluate(phase, cos_sin)

    def deficit_at(self, phase: Array, approach: Array) -> tuple[Array, Array]:
        """`(D, dD/df)` at mesh `phase` (cycles) and approach `f` (the dead zone's output,
        in the model's length unit); zero where `f <= 0`. Bicubic Hermite through the exact
        values, slopes and cross slope at the table's nodes, so `D` is continuously
        differentiable in phase and in `f`, which an adaptive solver needs. Lanes trailing,
        as `evaluate`."""
        n_phase, n_approach = self.deficit.shape[0], self.deficit.shape[1]
        r = jnp.mod(phase, 1.0) * n_phase
        i0 = jnp.floor(r)
        a = r - i0
        i0 = i0.astype(jnp.int32) % n_phase
        i1 = (i0 + 1) % n_phase
        x = jnp.clip(approach, 0.0, None) / self.step
        top = n_approach - 1
        j0 = jnp.clip(jnp.floor(x), 0, top - 1)
        c = jnp.clip(x - j0, 0.0, 1.0)  # beyond the table: the last value, flat
        j0 = j0.astype(jnp.int32)

        def at(values, i, j):
            if values.ndim == 2:
                return values[i, j]
            flat = values.reshape((n_phase * n_approach,) + values.shape[2:])
            return jnp.take_along_axis(flat, (i * n_approach + j)[None], 0)[0]

        def basis(t):
            """Hermite basis `(h00, h10, h01, h11)` and its derivative in `t`."""
            return (
                (2 * t**3 - 3 * t**2 + 1, t**3 - 2 * t**2 + t, -2 * t**3 + 3 * t**2, t**3 - t**2),
                (6 * t**2 - 6 * t, 3 * t**2 - 4 * t + 1, -6 * t**2 + 6 * t, 3 * t**2 - 2 * t),
            )

        hp, hf = 1.0 / n_phase, self.step  # node spacings in phase and in f
        (p0, p1, p2, p3), _ = basis(a)
        (f0, f1, f2, f3), (g0, g1, g2, g3) = basis(c)
        value = jnp.zeros_like(c)
        slope = jnp.zeros_like(c)
        for i, (w, w_p) in ((i0, (p0, p1)), (i1, (p2, p3))):
            for j, (u, u_f), (du, du_f) in ((j0, (f0, f1), (g0, g1)), (j0 + 1, (f2, f3), (g2, g3))):
                d = at(self.deficit, i, j)
                d_f = at(self.deficit_slope, i, j) * hf
                d_p = at(self.deficit_phase, i, j) * hp
                d_pf = at(self.deficit_cross, i, j) * hp * hf
                value = value + w * (u * d + u_f * d_f) + w_p * (u * d_p + u_f * d_pf)
                slope = slope + w * (du * d + du_f * d_f) + w_p * (du * d_p + du_f * d_pf)
        slope = jnp.where(x >= top, 0.0, slope / hf)
        positive = approach > 0
        return jnp.where(positive, value, 0.0), jnp.where(positive, slope, 0.0)

    def divided(self, reference):
        return eqx.tree_at(
            lambda m: (m.healthy, m.deficit, m.deficit_slope, m.deficit_phase, m.deficit_cross),
            self,
            (
                self.healthy.divided(reference),
                self.deficit / reference,
                self.deficit_slope / reference,
                self.deficit_phase / reference,
                self.deficit_cross / reference,
            ),
        )

    def scaled(self, stiffness, length):
        """Nondimensional: stiffness over `stiffness`, lengths over `length`, so the deficit
        over `stiffness * length` (a force) on approaches over `length`."""
        return eqx.tree_at(
            lambda m: (
                m.healthy,
                m.deficit,
                m.deficit_slope,
                m.deficit_phase,
                m.deficit_cross,
                m.step,
            ),
            self,
            (
                self.healthy.divided(stiffness),
                self.deficit / (stiffness * length),
                self.deficit_slope / stiffness,
                self.deficit_phase / (stiffness * length),
                self.deficit_cross / stiffness,
                self.step / length,
            ),
        )

    def jump_phases(self):
        return self.healthy.jump_phases()

    def next_jump_phase(self, phase):
        return self.healthy.next_jump_phase(phase)

    def rebuilt(self, pair):
        return ModifiedMeshStiffness.from_pair(
            pair,
            self.modification,
            n_phase=self.deficit.shape[0],
            n_approach=self.deficit.shape[1],
        )


@eqx.filter_jit
def _modified_model(pair, modification, n_phase, n_approach, face) -> ModifiedMeshStiffness:
    geo = pair_geometry(pair)
    pinion, gear = check_modification(modification.pinion, modification.gear, geo)
    modification = PairModification(pinion, gear)
    healthy = SliceMeshStiffness.from_pair(pair)
    k = path_stiffness(pair)
    cos_b = jnp.cos(geo.base_helix_angle)
    dtype = geo.path_start.dtype
    errors = jnp.zeros(1, dtype)
    phases = jnp.arange(n_phase, dtype=dtype) / n_phase

    def lines_at(p):
        return _contact_lines(pair, geo, k, modification, p, errors, face)

    def largest_gap(p):
        return _bounds(lines_at(p))[1]

    # the approach grid (transverse) up to the largest gap of any slice on the path
    largest = jnp.max(jax.vmap(largest_gap)(phases))
    step_t = jnp.maximum(largest, 1e-12) / (n_approach - 1)
    approach_t = jnp.arange(n_approach, dtype=dtype) * step_t

    def row(p):
        lines = lines_at(p)
        full = _bounds(lines)[2]  # every slice on the path touching (transverse, N/m)
        force, stiffness = jax.vmap(lambda f: _force(f, lines))(approach_t)
        return full * approach_t - force, full - stiffness

    def row_and_rate(p):
        return jax.jvp(row, (p,), (jnp.ones_like(p),))

    (deficit_t, slope_t), (phase_t, cross_t) = jax.vmap(row_and_rate)(phases)
    # normal direction: approach f_n = f_t cos(beta_b), force F_n = F_t / cos(beta_b)
    return ModifiedMeshStiffness(
        healthy,
        deficit_t / cos_b,
        slope_t / cos_b**2,
        phase_t / cos_b,
        cross_t / cos_b**2,
        step_t * cos_b,
        modification,
    )
