"""Time-varying mesh stiffness (TVMS) of a helical pair by integration along contact lines.

Slice `y` of the face meets its mate at roll `xi(y) = xi_front - y tan(beta_b)`: each
tooth pair in contact touches along a line whose ends move with the mesh. Instead of
summing a fixed set of slices with a hard in-contact test (piecewise constant in the
helix angle), the stiffness of each contact line is the exact integral

    K_line = (1 / tan(beta_b)) * integral of k(xi) d(xi) over [xi_back, xi_front] ∩ path,

where `k` is the slice-pair stiffness per unit width. `k` is smooth on the path of
contact, so it is interpolated at Chebyshev nodes and integrated exactly; the result
is smooth in every geometric input. The spur case (`beta_b = 0`) is the limit
`K_line = b k(xi_front)` and runs through the same function.

Mesh phase is measured in mesh cycles (one transverse base pitch of roll is one cycle).
At phase 0 a tooth pair enters contact at the front face of the gear.

Direction: the slice model gives stiffness along the transverse line of action
(`direction="transverse"`, the paper's Fig. 4 and Table 2). Along the normal to the
flanks in the plane of action, the direction of the dynamic model's deflection,
`k_normal = k_transverse / cos^2(beta_b)` (`direction="normal"`).
"""

from __future__ import annotations

from typing import Literal

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from .._geometry._involute import GearPair, PairGeometry, _is_concrete, pair_geometry
from ._fourier import FourierSeries
from ._slice import StiffnessQuadrature, _gauss_legendre, slice_stiffness


Direction = Literal["transverse", "normal"]
OnError = Literal["raise", "nan"]


class PathStiffness(eqx.Module):
    """The slice-pair stiffness along the path of contact as a Chebyshev series, and its
    antiderivative; the building block of every TVMS function here.

    `coefficients` (N/m^2) and `integral_coefficients` (N/m) are Chebyshev coefficients
    in `x = (2 xi - start - end) / (end - start)`, `start` and `end` (m) the ends of the
    path; `integral(xi)` is zero at `start`.
    """

    coefficients: Float[Array, " n"]
    integral_coefficients: Float[Array, " n1"]
    start: Array
    end: Array

    def __call__(self, roll: ArrayLike) -> Array:
        """Slice-pair stiffness per unit width (N/m^2) at `roll` (m), clamped to the path."""
        return _path_series(self.coefficients, self.start, self.end, roll)

    def integral(self, roll: ArrayLike) -> Array:
        """`integral of k from start to clip(roll)` (N/m), any shape of `roll` (m)."""
        return _path_series(self.integral_coefficients, self.start, self.end, roll)

    @property
    def total(self) -> Array:
        """Integral of `k` over the whole path (N/m)."""
        return jnp.sum(self.integral_coefficients)


@jax.jit
def clenshaw(c: Array, x: Array) -> Array:
    """`sum_k c_k T_k(x)`, the coefficients along the leading axis of `c` (its trailing
    axes broadcast against `x`).

    Compiled on its own: a contact model evaluates dozens of these series in its vector
    field, and the recurrence is a loop unrolled over the coefficients, so each call site
    would otherwise trace that loop again; as a `jit` it is traced once per shape and
    inlined by XLA."""
    b1 = jnp.zeros_like(x)
    b2 = jnp.zeros_like(x)
    for k in range(c.shape[0] - 1, 0, -1):
        b1, b2 = 2 * x * b1 - b2 + c[k], b1
    return x * b1 - b2 + c[0]


@jax.jit
def _path_series(coefficients: Array, start: Array, end: Array, roll: ArrayLike) -> Array:
    """The Chebyshev series `coefficients` on the path `[start, end]` at `roll` (m),
    clamped to the path. Compiled on its own, so that a call outside a program (a plot,
    a test) compiles once per shape rather than op by op."""
    roll = jnp.clip(jnp.asarray(roll), start, end)
    return clenshaw(coefficients, (2 * roll - start - end) / (end - start))


def _trailing(v: Array, ndim: int) -> Array:
    """The 1-D `v` as an array of rank `ndim + 1`, along its last axis."""
    return v.reshape((1,) * ndim + v.shape)


def _chebyshev_nodes(n: int) -> np.ndarray:
    return np.cos(np.pi * (np.arange(n) + 0.5) / n)


def path_stiffness(
    pair: GearPair,
    *,
    quadrature: StiffnessQuadrature = StiffnessQuadrature(),
    geometry: PairGeometry | None = None,
    crack_offsets: tuple[ArrayLike | None, ArrayLike | None] = (None, None),
) -> PathStiffness:
    """Interpolate the slice-pair stiffness over the active path of contact.

    `crack_offsets`: as for `slice_stiffness` (a pair of teeth with root cracks).

    **Returns:** a `PathStiffness` built from `quadrature.n_path` Chebyshev nodes.
    """
    geo = pair_geometry(pair) if geometry is None else geometry
    n = quadrature.n_path
    x = jnp.asarray(_chebyshev_nodes(n), geo.path_start.dtype)
    start, end = geo.path_start, geo.path_end
    roll = (start + end) / 2 + (end - start) / 2 * x
    values = slice_stiffness(
        pair, roll, quadrature=quadrature, geometry=geo, crack_offsets=crack_offsets
    ).total
    k = np.arange(n)
    transform = 2 / n * np.cos(np.outer(k, np.pi * (np.arange(n) + 0.5) / n))
    transform[0] /= 2
    c = jnp.asarray(transform, values.dtype) @ values
    # Antiderivative in x: C_k = (c_{k-1} - c_{k+1}) / (2k), scaled by d(xi)/dx.
    padded = jnp.concatenate([c, jnp.zeros(2, c.dtype)])
    kk = jnp.arange(1, n + 1, dtype=c.dtype)
    upper = (padded[:-2] - padded[2:]) / (2 * kk)
    upper = upper.at[0].set(c[0] - c[2] / 2 if n > 2 else c[0])
    integral = jnp.concatenate([jnp.zeros(1, c.dtype), upper]) * (end - start) / 2
    signs = (-1.0) ** np.arange(n + 1)
    integral = integral.at[0].set(-jnp.sum(integral * jnp.asarray(signs, c.dtype)))
    return PathStiffness(c, integral, start, end)


def _direction_factor(geo: PairGeometry, direction: Direction) -> Array:
    if direction == "transverse":
        return jnp.ones_like(geo.base_helix_angle)
    if direction == "normal":
        return 1 / jnp.cos(geo.base_helix_angle) ** 2
    raise ValueError(f"direction must be 'transverse' or 'normal', got {direction!r}")


def _is_spur(geo: PairGeometry) -> Array:
    return jnp.tan(geo.base_helix_angle) < 1e-9


def _line_stiffness(k: PathStiffness, front: Array, width: Array, tan_b: Array, spur: Array):
    """Stiffness (N/m) of contact lines with front ends at roll `front` (m)."""
    safe_tan = jnp.where(spur, 1.0, tan_b)
    helical = (k.integral(front) - k.integral(front - width * tan_b)) / safe_tan
    inside = (front >= k.start) & (front <= k.end)
    straight = width * jnp.where(inside, k(front), 0.0)
    return jnp.where(spur, straight, helical)


def _bad_contact_ratio(contact_ratio, quadrature: StiffnessQuadrature):
    """Where the transverse contact ratio lies outside `[1, max_pairs - 1)` (NumPy or JAX)."""
    return (contact_ratio < 1) | (contact_ratio >= quadrature.max_pairs - 1)


def _pairs_message(quadrature: StiffnessQuadrature) -> str:
    return (
        f"transverse contact ratio must lie in [1, {quadrature.max_pairs - 1}) (raise "
        "StiffnessQuadrature.max_pairs for larger ones)"
    )


def _check_pairs(
    geo: PairGeometry, quadrature: StiffnessQuadrature, on_error: OnError = "raise"
) -> PairGeometry:
    """`geo`, through `eqx.error_if` on its contact ratio: `"raise"` a runtime error (a
    host callback), or set it to NaN (`"nan"`, no callback)."""
    bad = _bad_contact_ratio(geo.contact_ratio, quadrature)
    return eqx.error_if(geo, bad, _pairs_message(quadrature), on_error=on_error)


def mesh_stiffness(
    pair: GearPair,
    phase: Float[ArrayLike, "*phase"],
    *,
    direction: Direction = "transverse",
    quadrature: StiffnessQuadrature = StiffnessQuadrature(),
) -> Float[Array, "*phase"]:
    """Time-varying mesh stiffness (N/m) of the helical pair at mesh `phase`.

    **Arguments:**

    - `pair`: the `GearPair`.
    - `phase`: mesh phase in cycles (period 1 = one transverse base pitch), any shape.
    - `direction`: `"transverse"` (along the transverse line of action) or `"normal"`
      (normal to the flanks in the plane of action, `/cos^2(beta_b)`).
    - `quadrature`: a `StiffnessQuadrature`.

    **Returns:** the stiffness, shape of `phase`.
    """
    return _mesh_stiffness(pair, phase, direction, quadrature, "raise")


def _mesh_stiffness(
    pair: GearPair,
    phase: ArrayLike,
    direction: Direction,
    quadrature: StiffnessQuadrature,
    on_error: OnError,
) -> Array:
    """`mesh_stiffness`, its contact-ratio check as `on_error` says (`_check_pairs`)."""
    geo = _check_pairs(pair_geometry(pair), quadrature, on_error)
    k = path_stiffness(pair, quadrature=quadrature, geometry=geo)
    phase = jnp.asarray(phase, geo.path_start.dtype)
    p_bt, tan_b, b = geo.transverse_base_pitch, jnp.tan(geo.base_helix_angle), pair.face_width
    spur = _is_spur(geo)
    # Contact lines are b tan(beta_b) = n_w p_bt + rest long. The n_w whole base pitches
    # add n_w * total, so only lines of length `rest` need summing (floor(eps_a) + 2 of
    # them), which keeps the number of terms independent of the overlap ratio.
    length = b * tan_b
    n_whole = jnp.floor(length / p_bt)
    rest = length - n_whole * p_bt
    rest_width = jnp.where(spur, b, rest / jnp.where(spur, 1.0, tan_b))
    j = _trailing(jnp.arange(quadrature.max_pairs, dtype=phase.dtype), phase.ndim)
    front = geo.path_start + (jnp.mod(phase, 1.0)[..., None] + j) * p_bt
    lines = _line_stiffness(k, front, rest_width, tan_b, spur)
    whole = jnp.where(spur, 0.0, n_whole * k.total / jnp.where(spur, 1.0, tan_b))
    return (jnp.sum(lines, -1) + whole) * _direction_factor(geo, direction)


def single_pair_stiffness(
    pair: GearPair,
    phase: Float[ArrayLike, "*phase"],
    *,
    direction: Direction = "transverse",
    quadrature: StiffnessQuadrature = StiffnessQuadrature(),
) -> Float[Array, "*phase"]:
    """Stiffness (N/m) of one tooth pair over its passage through the mesh.

    `phase` (cycles) counts from the moment the pair enters contact at the front face;
    the pair is in contact for `0 <= phase <= eps_alpha + eps_beta` and zero outside.
    """
    geo = pair_geometry(pair)
    k = path_stiffness(pair, quadrature=quadrature, geometry=geo)
    phase = jnp.asarray(phase, geo.path_start.dtype)
    front = geo.path_start + phase * geo.transverse_base_pitch
    tan_b = jnp.tan(geo.base_helix_angle)
    stiffness = _line_stiffness(k, front, pair.face_width, tan_b, _is_spur(geo))
    stiffness = jnp.where(phase >= 0, stiffness, 0.0)
    return stiffness * _direction_factor(geo, direction)


def mean_mesh_stiffness(
    pair: GearPair,
    *,
    direction: Direction = "transverse",
    quadrature: StiffnessQuadrature = StiffnessQuadrature(),
) -> Array:
    """Mean of the TVMS over a mesh period (N/m), exactly `b eps_alpha <k>`, with `<k>`
    the mean slice-pair stiffness per unit width over the path of contact."""
    geo = pair_geometry(pair)
    k = path_stiffness(pair, quadrature=quadrature, geometry=geo)
    mean = pair.face_width * k.total / geo.transverse_base_pitch
    return mean * _direction_factor(geo, direction)


def spur_equivalent_pair_stiffness(
    pair: GearPair,
    *,
    direction: Direction = "transverse",
    quadrature: StiffnessQuadrature = StiffnessQuadrature(),
    n_points: int = 513,
) -> Array:
    """Largest stiffness (N/m) of one full-width tooth pair of the equivalent spur pair,
    `b max k(xi)` over the path of contact: the quantity ISO 6336's single stiffness `c'`
    describes (a helical tooth pair never carries the whole face width at once, see
    `single_pair_stiffness`). The maximum is taken over `n_points` along the path."""
    geo = pair_geometry(pair)
    k = path_stiffness(pair, quadrature=quadrature, geometry=geo)
    roll = jnp.linspace(geo.path_start, geo.path_end, n_points)
    return pair.face_width * jnp.max(k(roll)) * _direction_factor(geo, direction)


def mean_slice_stiffness(
    pair: GearPair, *, quadrature: StiffnessQuadrature = StiffnessQuadrature()
) -> Array:
    """Mean slice-pair stiffness per unit width over the path of contact (N/m^2)."""
    geo = pair_geometry(pair)
    k = path_stiffness(pair, quadrature=quadrature, geometry=geo)
    return k.total / (geo.path_end - geo.path_start)


def kink_phases(pair: GearPair) -> Float[Array, " 4"]:
    """Mesh phases (cycles, in [0, 1), sorted) where the TVMS is not smooth: a contact
    line's front end meets the start (0) or the end (`eps_alpha`) of the path, or its
    back end meets them (`eps_beta`, `eps_alpha + eps_beta`), all modulo 1. Between them
    the TVMS is analytic; in the spur case the kinks at 0 and `eps_alpha` are jumps."""
    geo = pair_geometry(pair)
    eps_a = geo.contact_ratio
    eps_b = pair.face_width * jnp.tan(geo.base_helix_angle) / geo.transverse_base_pitch
    return jnp.sort(jnp.mod(jnp.stack([jnp.zeros_like(eps_a), eps_a, eps_b, eps_a + eps_b]), 1.0))


def mesh_stiffness_series(
    pair: GearPair,
    *,
    n_harmonics: int = 24,
    n_samples: int = 512,
    direction: Direction = "transverse",
    quadrature: StiffnessQuadrature = StiffnessQuadrature(),
) -> FourierSeries:
    """The TVMS as a truncated Fourier series in mesh phase, cheap inside an ODE.

    The coefficients are the exact Fourier integrals of the TVMS, by Gauss-Legendre
    quadrature on each of the four smooth pieces between its `kink_phases`, so they are
    smooth functions of the geometry (a fit to equispaced samples is not: a sample that a
    kink crosses as the helix angle moves makes its derivative one-sided).

    **Arguments:**

    - `n_harmonics`: harmonics kept (static).
    - `n_samples`: quadrature nodes over the period (`n_samples / 4` on each piece), and
      the equispaced phases on which `truncation_error` is measured (static).
    - `direction`, `quadrature`: as for `mesh_stiffness`.

    **Returns:** a `FourierSeries` (N/m, phase in cycles) whose `truncation_error` is the
    largest deviation from the TVMS at the `n_samples` equispaced phases. Helical TVMS has
    kinks where contact lines meet the ends of the path, so the coefficients fall off like
    `1/k^2`.
    """
    _check_samples(n_harmonics, n_samples)
    return _series(pair, n_harmonics, n_samples, direction, quadrature, "raise")


def _check_samples(n_harmonics: int, n_samples: int) -> None:
    if n_samples < 8 or n_samples <= 2 * n_harmonics:
        raise ValueError(f"need n_samples >= 8 and > 2 n_harmonics, got {n_samples}")


def _series(
    pair: GearPair,
    n_harmonics: int,
    n_samples: int,
    direction: Direction,
    quadrature: StiffnessQuadrature,
    on_error: OnError,
) -> FourierSeries:
    """`mesh_stiffness_series`, its contact-ratio checks as `on_error` says."""
    dtype = pair.face_width.dtype
    ends = jnp.concatenate([kink_phases(pair), jnp.ones(1, dtype)])
    nodes, weights = (jnp.asarray(v, dtype) for v in _gauss_legendre(n_samples // 4))
    length = ends[1:] - ends[:-1]
    phase = (ends[:-1, None] + length[:, None] * nodes[None, :]).reshape(-1)
    weight = (length[:, None] * weights[None, :]).reshape(-1)
    k = _mesh_stiffness(pair, phase, direction, quadrature, on_error)
    order = jnp.arange(1, n_harmonics + 1, dtype=dtype)
    angle = 2 * jnp.pi * order[:, None] * phase[None, :]
    mean = jnp.sum(weight * k)
    cos = 2 * jnp.sum(weight[None, :] * k[None, :] * jnp.cos(angle), -1)
    sin = 2 * jnp.sum(weight[None, :] * k[None, :] * jnp.sin(angle), -1)
    grid = jnp.arange(n_samples, dtype=dtype) / n_samples
    series = FourierSeries(mean, cos, sin, jnp.asarray(jnp.nan, dtype))
    exact = _mesh_stiffness(pair, grid, direction, quadrature, on_error)
    error = jax.lax.stop_gradient(jnp.max(jnp.abs(series(grid) - exact)))
    return FourierSeries(mean, cos, sin, error)


def _compiled_series(
    pair: GearPair,
    *,
    n_harmonics: int = 24,
    n_samples: int = 512,
    direction: Direction = "transverse",
    quadrature: StiffnessQuadrature = StiffnessQuadrature(),
) -> FourierSeries:
    """`mesh_stiffness_series`, compiled (op by op it takes seconds), in a program that
    JAX's persistent compilation cache keeps from one process to the next when the pair
    is concrete.

    JAX never writes a program with a host callback to that cache, and the runtime error
    of `eqx.error_if` is one. So for a concrete pair the compiled checks only set the
    geometry to NaN (`on_error="nan"`) and the contact ratio the program returns is
    checked here on the host (`ValueError`); a traced pair is checked by `eqx.error_if` as
    in `mesh_stiffness_series`. Both programs take the geometry through the same
    conditional, so their values agree bit for bit.
    """
    _check_samples(n_harmonics, n_samples)
    if not _is_concrete(*jax.tree_util.tree_leaves(pair)):
        return _series_program(pair, n_harmonics, n_samples, direction, quadrature, "raise")[0]
    series, contact_ratio = _series_program(
        pair, n_harmonics, n_samples, direction, quadrature, "nan"
    )
    if not _is_concrete(contact_ratio):  # a concrete pair inside an outer trace
        bad = _bad_contact_ratio(contact_ratio, quadrature)
        return eqx.error_if(series, bad, _pairs_message(quadrature))
    value = np.asarray(contact_ratio)
    if np.any(_bad_contact_ratio(value, quadrature)):
        raise ValueError(f"{_pairs_message(quadrature)}, got {value}")
    return series


@eqx.filter_jit
def _series_program(
    pair: GearPair,
    n_harmonics: int,
    n_samples: int,
    direction: Direction,
    quadrature: StiffnessQuadrature,
    on_error: OnError,
) -> tuple[FourierSeries, Array]:
    """`_series` and the pair's contact ratio, compiled."""
    series = _series(pair, n_harmonics, n_samples, direction, quadrature, on_error)
    return series, pair_geometry(pair).contact_ratio


def sliced_mesh_stiffness(
    pair: GearPair,
    phase: Float[ArrayLike, "*phase"],
    n_slices: int,
    *,
    direction: Direction = "transverse",
    quadrature: StiffnessQuadrature = StiffnessQuadrature(),
) -> Float[Array, "*phase"]:
    """Reference TVMS by the classical slice sum: `n_slices` slices of width `b / n`
    at their mid-planes, each counted with a hard in-contact test.

    Piecewise constant in the helix angle, so not for gradients; it converges to
    `mesh_stiffness` as `n_slices` grows and shows what the contact-line integral
    replaces.
    """
    geo = pair_geometry(pair)
    k = path_stiffness(pair, quadrature=quadrature, geometry=geo)
    phase = jnp.asarray(phase, geo.path_start.dtype)
    y = (jnp.arange(n_slices, dtype=phase.dtype) + 0.5) / n_slices * pair.face_width
    offset = y * jnp.tan(geo.base_helix_angle)
    reach = int(np.ceil(float(geo.contact_ratio + geo.overlap_ratio))) + 1
    j = _trailing(jnp.arange(reach, dtype=phase.dtype), phase.ndim)
    front = geo.path_start + (jnp.mod(phase, 1.0)[..., None] + j) * geo.transverse_base_pitch
    roll = front[..., :, None] - _trailing(offset, front.ndim)
    inside = (roll >= geo.path_start) & (roll <= geo.path_end)
    slices = jnp.where(inside, k(roll), 0.0) * pair.face_width / n_slices
    return jnp.sum(slices, (-2, -1)) * _direction_factor(geo, direction)
