"""The static transmission error (STE) of a loaded pair with tooth modifications: quasi-static
load sharing between the slices of all tooth pairs in contact (docs/transmission_error.md).

At one mesh phase every slice of every contact line is a spring of stiffness `k(xi)` per
unit face width (the slice-pair stiffness along the path of contact, `path_stiffness`)
behind an initial gap `s(xi, y)` (the modifications' `separation`, plus an optional error of
its tooth pair). The gears approach by `delta` (the STE, m, along the transverse line of
action) and the slice carries `w(y) = k(xi(y)) max(delta - s(xi(y), y), 0)` per unit width.
The approach balances the transverse force of the torque, `F = T / r_b1`:

    F(delta) = sum over contact lines of integral over the face of w(y) dy = T / r_b1.

`F` is convex and increasing in `delta` above the unloaded (kinematic) transmission error,
the least gap among the slices in contact, so Newton's method started to the right of the
root converges monotonically (a bisection guard catches rounding). Its derivative
`dF/d(delta)`, the integral of `k` over the slices in contact, is the load-dependent mesh
stiffness. The root is differentiated by the implicit-function theorem (a `custom_jvp`).

The face integral is exact for the Chebyshev interpolant of `k`: each contact line is cut
where it leaves the path and at the onsets of the reliefs, so that on each piece the gap is
a quadratic in `y` (linear or parabolic reliefs, parabolic crowning); the slices in contact
on a piece are the interval between the roots of `delta - s`; and `FaceQuadrature.n_nodes`
Gauss-Legendre nodes integrate the polynomial `k (delta - s)` there exactly when
`2 n_nodes - 1 >= n_path + 1`.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Bool, Float, Int

from .._custom_types import Scalar
from .._geometry._involute import GearPair, PairGeometry, _is_concrete, pair_geometry
from ._modifications import (
    PairModification,
    check_modification,
    crowning_total,
    profile_reliefs,
)
from ._slice import StiffnessQuadrature, _gauss_legendre
from ._tvms import Direction, PathStiffness, path_stiffness


class FaceQuadrature(eqx.Module):
    """Settings of the face integral of the loaded contact (all static).

    **Arguments:**

    - `n_nodes`: Gauss-Legendre nodes on each piece of a contact line in contact; exact
      for the interpolated slice stiffness when `2 n_nodes - 1 >= StiffnessQuadrature.n_path
      + 1` (20 for the default 32 path nodes).
    - `max_pairs`: the most tooth pairs in contact at once; the total contact ratio
      `eps_alpha + eps_beta` must stay below it.
    """

    n_nodes: int = eqx.field(static=True, default=20)
    max_pairs: int = eqx.field(static=True, default=8)

    def __check_init__(self):
        for name in ("n_nodes", "max_pairs"):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < 2:
                raise ValueError(f"{name} must be an integer of at least 2, got {value!r}")


class LoadedContact(eqx.Module):
    """The loaded static contact at each mesh phase (see `loaded_contact`), in the direction
    asked for.

    - `transmission_error`: the loaded STE, m, shape of `phase`.
    - `kinematic_error`: the unloaded STE, the least gap among the slices in contact, m.
    - `stiffness`: the load-dependent mesh stiffness `dF/d(delta)` at the loaded point, N/m.
    - `force`: the mesh force balanced, N (scalar).
    - `steps`: Newton steps taken at each phase. `converged`: whether the force balance
      met its tolerance there.
    """

    transmission_error: Float[Array, "*phase"]
    kinematic_error: Float[Array, "*phase"]
    stiffness: Float[Array, "*phase"]
    force: Scalar
    steps: Int[Array, "*phase"]
    converged: Bool[Array, "*phase"]


class _Lines(eqx.Module):
    """The contact lines of one mesh phase, cut into pieces. On piece `(l, p)` the axial
    position is `y = centre + half u`, `u` in [-1, 1], the roll `xi = front_l - tan_b y`, and
    the gap the quadratic `c0 + c1 u + c2 u^2` (`c2 >= 0`: the gap is convex)."""

    k: PathStiffness
    front: Float[Array, " line"]
    tan_b: Scalar
    centre: Float[Array, "line piece"]
    half: Float[Array, "line piece"]
    c0: Float[Array, "line piece"]
    c1: Float[Array, "line piece"]
    c2: Float[Array, "line piece"]
    n_nodes: int = eqx.field(static=True)


def _contact_lines(
    pair: GearPair,
    geo: PairGeometry,
    k: PathStiffness,
    modification: PairModification,
    phase: Scalar,
    errors: Float[Array, " n"],
    face: FaceQuadrature,
) -> _Lines:
    dtype = geo.path_start.dtype
    start, end, p_bt = geo.path_start, geo.path_end, geo.transverse_base_pitch
    b = pair.face_width
    tan_b = jnp.tan(geo.base_helix_angle)
    spur = tan_b < 1e-9
    safe_tan = jnp.where(spur, 1.0, tan_b)
    j = jnp.arange(face.max_pairs, dtype=dtype)
    front = start + (jnp.mod(phase, 1.0) + j) * p_bt
    # Slices of line j lie on the path for y in [y_lo, y_hi] (all or none in the spur case).
    inside = (front >= start) & (front <= end)
    zero = jnp.zeros_like(front)
    y_lo = jnp.where(spur, zero, jnp.clip((front - end) / safe_tan, 0.0, b))
    y_hi = jnp.where(spur, jnp.where(inside, b, zero), jnp.clip((front - start) / safe_tan, 0.0, b))
    reliefs = profile_reliefs(modification.pinion, modification.gear, geo)
    cuts = [
        jnp.where(spur, y_lo, jnp.clip((front - r.onset) / safe_tan, y_lo, y_hi)) for r in reliefs
    ]
    ends = jnp.sort(jnp.stack([y_lo, *cuts, y_hi], -1), -1)
    centre = (ends[:, 1:] + ends[:, :-1]) / 2
    half = (ends[:, 1:] - ends[:, :-1]) / 2
    # The gap at u = -1, 0, 1 of each piece, each relief on or off as at the piece's middle:
    # a quadratic in u, fitted exactly by the three values.
    u = jnp.asarray([-1.0, 0.0, 1.0], dtype).reshape(1, 1, 3)
    y = centre[..., None] + half[..., None] * u
    roll = front[:, None, None] - tan_b * y
    roll_middle = front[:, None] - tan_b * centre
    gap = crowning_total(modification.pinion, modification.gear) * (2 * y / b - 1) ** 2
    entered = jnp.floor(phase) - j  # the tooth pair of line j entered at this whole phase
    index = jnp.mod(entered, errors.shape[0]).astype(jnp.int32)
    gap = gap + errors[index][:, None, None]
    for r in reliefs:
        on = (r.signed(roll_middle) > 0)[..., None]
        gap = gap + jnp.where(on, r.amount * r.signed(roll) ** r.exponent, 0.0)
    c0 = gap[..., 1]
    c1 = (gap[..., 2] - gap[..., 0]) / 2
    c2 = jnp.maximum((gap[..., 2] + gap[..., 0]) / 2 - c0, 0.0)
    return _Lines(k, front, tan_b, centre, half, c0, c1, c2, face.n_nodes)


def _contact_interval(cq: Array, c1: Array, c2: Array) -> tuple[Array, Array]:
    """The interval of `u` in [-1, 1] where `c2 u^2 + c1 u + cq < 0` (`c2 >= 0`), as
    `(lo, hi)`, `lo = hi` when empty. Branch-free, with finite gradients everywhere."""
    constant = (c1 == 0) & (c2 == 0)
    disc = c1**2 - 4 * c2 * cq
    real = (disc > 0) & ~constant
    root = jnp.sqrt(jnp.where(real, disc, 1.0))
    q = -(c1 + jnp.where(c1 >= 0, 1.0, -1.0) * root) / 2  # the stable pair of roots
    near = real & (q != 0)
    inner = cq / jnp.where(near, q, 1.0)
    # The other root, q / c2, is outside [-1, 1] when |q| >= 2 c2 (always for c2 = 0).
    far = jnp.abs(q) >= 2 * c2
    outer = jnp.where(far, 2 * jnp.sign(q), q / jnp.where(far, 1.0, c2))
    lo = jnp.clip(jnp.minimum(inner, outer), -1.0, 1.0)
    hi = jnp.clip(jnp.maximum(inner, outer), -1.0, 1.0)
    full = constant & (cq < 0)
    lo = jnp.where(full, -1.0, jnp.where(near, lo, 0.0))
    hi = jnp.where(full, 1.0, jnp.where(near, hi, 0.0))
    return lo, hi


def _integrate(lines: _Lines, delta: Array, lo: Array, hi: Array) -> tuple[Array, Array]:
    """`(integral of k (delta - s), integral of k)` over the parts `[lo, hi]` of the pieces."""
    dtype = lines.c0.dtype
    t, w = (jnp.asarray(v, dtype).reshape(1, 1, -1) for v in _gauss_legendre(lines.n_nodes))
    u = lo[..., None] + (hi - lo)[..., None] * t
    weight = (lines.half * (hi - lo))[..., None] * w
    y = lines.centre[..., None] + lines.half[..., None] * u
    k = _chebyshev(lines.k, lines.front[:, None, None] - lines.tan_b * y)
    c0, c1, c2 = (c[..., None] for c in (lines.c0, lines.c1, lines.c2))
    load = (delta - c0) - u * (c1 + c2 * u)
    return jnp.sum(weight * k * load), jnp.sum(weight * k)


def _chebyshev(k: PathStiffness, roll: Array) -> Array:
    """`k(roll)` by Clenshaw's recurrence in a `scan` (one small loop body to compile)."""
    x = (2 * jnp.clip(roll, k.start, k.end) - k.start - k.end) / (k.end - k.start)

    def step(carry, c):
        b1, b2 = carry
        return (2 * x * b1 - b2 + c, b1), None

    zero = jnp.zeros_like(x)
    (b1, b2), _ = jax.lax.scan(step, (zero, zero), k.coefficients[:0:-1])
    return x * b1 - b2 + k.coefficients[0]


def _force(delta: Array, lines: _Lines) -> tuple[Array, Array]:
    """The mesh force `F(delta)` (N, transverse) and its slope `dF/d(delta)` (N/m)."""
    lo, hi = _contact_interval(lines.c0 - delta, lines.c1, lines.c2)
    return _integrate(lines, delta, lo, hi)


def _bounds(lines: _Lines) -> tuple[Array, Array, Array]:
    """The least and the largest gap among the slices on the path (m), and the stiffness
    with every slice on the path in contact (N/m)."""
    c0, c1, c2 = lines.c0, lines.c1, lines.c2
    left, right = c0 - c1 + c2, c0 + c1 + c2
    interior = (c2 > 0) & (jnp.abs(c1) < 2 * c2)
    vertex = c0 - c1**2 / (4 * jnp.where(interior, c2, 1.0))
    lowest = jnp.minimum(jnp.minimum(left, right), jnp.where(interior, vertex, jnp.inf))
    on_path = lines.half > 0
    least = jnp.min(jnp.where(on_path, lowest, jnp.inf))
    largest = jnp.max(jnp.where(on_path, jnp.maximum(left, right), -jnp.inf))
    ones = jnp.ones_like(c0)
    _, full = _integrate(lines, jnp.zeros_like(least), -ones, ones)
    return least, largest, full


def _newton(lines: _Lines, target, least, start, rtol: float, max_steps: int):
    """Safeguarded Newton iteration for `F(delta) = target` from `start >= root`, bracketed
    by `[least, 2 start - least]`: `(delta, steps, converged)`, not differentiated."""

    def keep_going(state):
        _, residual, _, _, _, n = state
        return (target > 0) & (n < max_steps) & (jnp.abs(residual) > rtol * target)

    def step(state):
        delta, residual, slope, lo, hi, n = state
        lo = jnp.where(residual < 0, delta, lo)
        hi = jnp.where(residual > 0, delta, hi)
        new = delta - residual / slope
        new = jnp.where((new > lo) & (new < hi), new, (lo + hi) / 2)
        force, slope = _force(new, lines)
        return new, force - target, slope, lo, hi, n + 1

    force, slope = _force(start, lines)
    state = (start, force - target, slope, least, 2 * start - least, jnp.asarray(0))
    delta, residual, _, _, _, n = jax.lax.while_loop(keep_going, step, state)
    return delta, n, (target <= 0) | (jnp.abs(residual) <= rtol * target)


@jax.custom_jvp
def _implicit_root(delta, lines: _Lines, target):
    """`delta` (a root of `F(., lines) = target` found without gradients), differentiated
    by the implicit-function theorem: `d delta = (d target - dF/d lines . d lines) / F'`."""
    return delta


@_implicit_root.defjvp
def _implicit_root_jvp(primals, tangents):
    delta, lines, target = primals
    _, d_lines, d_target = tangents
    (_, slope), (d_force, _) = jax.jvp(lambda ell: _force(delta, ell), (lines,), (d_lines,))
    positive = slope > 0
    d_delta = jnp.where(positive, (d_target - d_force) / jnp.where(positive, slope, 1.0), 0.0)
    return delta, d_delta


_path_stiffness = eqx.filter_jit(path_stiffness)
_pair_geometry = eqx.filter_jit(pair_geometry)  # for the host's checks: op by op is slow


@eqx.filter_jit
def _solve(
    pair: GearPair,
    k: PathStiffness,
    torque: Array,
    phase: Array,
    modification: PairModification,
    errors: Array,
    face: FaceQuadrature,
    rtol: float,
    max_steps: int,
) -> LoadedContact:
    """The loaded contact along the transverse line of action (`loaded_contact`)."""
    geo = pair_geometry(pair)
    eps_gamma = geo.contact_ratio + pair.face_width * jnp.tan(geo.base_helix_angle) / (
        geo.transverse_base_pitch
    )
    geo = eqx.error_if(
        geo,
        (geo.contact_ratio < 1) | (eps_gamma >= face.max_pairs),
        f"the contact ratios must satisfy eps_alpha >= 1 and eps_alpha + eps_beta < "
        f"{face.max_pairs} (raise FaceQuadrature.max_pairs for larger ones)",
    )
    torque = eqx.error_if(torque, torque < 0, "torque must not be negative")
    pinion, gear = check_modification(modification.pinion, modification.gear, geo)
    modification = PairModification(pinion, gear)
    target = torque / geo.pinion.base_radius  # transverse force on the line of action

    def one(p):
        lines = _contact_lines(pair, geo, k, modification, p, errors, face)
        least, largest, full = _bounds(lines)
        loaded = target > 0
        start = jnp.where(loaded, largest + target / full, least)
        fixed = jax.lax.stop_gradient((lines, target, least, start))
        root, steps, converged = _newton(*fixed, rtol, max_steps)
        delta = jnp.where(loaded, _implicit_root(root, lines, target), least)
        _, slope = _force(delta, lines)
        return delta, least, slope, steps, converged

    delta, least, slope, steps, converged = jax.vmap(one)(jnp.reshape(phase, (-1,)))
    shape = phase.shape
    return LoadedContact(
        transmission_error=jnp.reshape(delta, shape),
        kinematic_error=jnp.reshape(least, shape),
        stiffness=jnp.reshape(slope, shape),
        force=target,
        steps=jnp.reshape(steps, shape),
        converged=jnp.reshape(converged, shape),
    )


def loaded_contact(
    pair: GearPair,
    torque: ArrayLike,
    phase: Float[ArrayLike, "*phase"],
    *,
    modification: PairModification | None = None,
    pair_errors: Float[ArrayLike, " n"] | None = None,
    direction: Direction = "transverse",
    quadrature: StiffnessQuadrature = StiffnessQuadrature(),
    face: FaceQuadrature = FaceQuadrature(),
    rtol: float = 1e-13,
    max_steps: int = 50,
    throw: bool = True,
) -> LoadedContact:
    """The loaded static contact of `pair` under `torque` at each mesh `phase`: the static
    transmission error, the unloaded one and the load-dependent mesh stiffness.

    **Arguments:**

    - `pair`: the `GearPair`.
    - `torque`: pinion torque `T`, N m (`>= 0`; the drive flanks); the transverse mesh force
      is `T / r_b1`.
    - `phase`: mesh phase, cycles (one transverse base pitch of roll; at phase 0 a tooth
      pair enters contact at the front face), any shape.
    - `modification`: a `PairModification` (default: unmodified teeth).
    - `pair_errors`: optional gaps (m, transverse, shape `(n,)`) of successive tooth pairs:
      the pair entering contact at whole phase `m` has `pair_errors[m mod n]`, so the STE
      repeats every `n` cycles. Negative values are pairs that stand proud.
    - `direction`: `"transverse"` (along the transverse line of action, as the amounts) or
      `"normal"` (normal to the flanks in the plane of action: lengths times `cos(beta_b)`,
      force over it, stiffness over `cos^2(beta_b)`, as `mesh_stiffness`).
    - `quadrature`: the `StiffnessQuadrature` of the slice stiffness.
    - `face`: the `FaceQuadrature` of the face integral.
    - `rtol`: the force balance's relative tolerance. `max_steps`: Newton steps at most.
    - `throw`: raise (an `eqx.error_if` runtime error) where the balance did not converge;
      otherwise see `LoadedContact.converged`.

    **Returns:** a `LoadedContact`. With no modification and no errors the STE is exactly
    `F / mesh_stiffness(pair, phase)`.

    **Raises:** `ValueError` for a negative torque, a relief longer than the path of
    contact (naming the field), `pair_errors` not 1-D or an unknown direction.
    """
    if direction not in ("transverse", "normal"):
        raise ValueError(f"direction must be 'transverse' or 'normal', got {direction!r}")
    modification = PairModification() if modification is None else modification
    dtype = pair.face_width.dtype
    torque = jnp.asarray(torque, dtype)
    if jnp.ndim(torque):
        raise ValueError(f"torque must be a scalar, got shape {jnp.shape(torque)} (use vmap)")
    if _is_concrete(torque) and not float(torque) >= 0:
        raise ValueError(f"torque must not be negative, got {float(torque)} N m")
    errors = jnp.zeros(1, dtype) if pair_errors is None else jnp.asarray(pair_errors, dtype)
    if errors.ndim != 1 or errors.shape[0] < 1:
        raise ValueError(f"pair_errors must have shape (n,), got {errors.shape}")
    leaves = jax.tree_util.tree_leaves((pair, modification))
    if _is_concrete(*leaves):
        check_modification(modification.pinion, modification.gear, _pair_geometry(pair))
    phase = jnp.asarray(phase, dtype)
    k = _path_stiffness(pair, quadrature=quadrature)
    result = _solve(pair, k, torque, phase, modification, errors, face, rtol, max_steps)
    if direction == "normal":
        length = jnp.cos(_pair_geometry(pair).base_helix_angle)
        result = LoadedContact(
            transmission_error=result.transmission_error * length,
            kinematic_error=result.kinematic_error * length,
            stiffness=result.stiffness / length**2,
            force=result.force / length,
            steps=result.steps,
            converged=result.converged,
        )
    if throw:
        result = eqx.error_if(
            result,
            ~result.converged,
            "the static force balance did not converge (raise max_steps or rtol)",
        )
    return result


def static_transmission_error(
    pair: GearPair,
    torque: ArrayLike,
    phase: Float[ArrayLike, "*phase"],
    *,
    modification: PairModification | None = None,
    pair_errors: Float[ArrayLike, " n"] | None = None,
    **options,
) -> Float[Array, "*phase"]:
    """The loaded static transmission error (m) of `pair` under `torque` (N m) at mesh
    `phase` (cycles, any shape): the approach of the gears that balances the mesh force
    with the slices in contact.

    **Arguments:** as for `loaded_contact`: `modification` (a `PairModification`, default
    none), `pair_errors` (m, per tooth pair) and the keyword options `direction`,
    `quadrature`, `face`, `rtol`, `max_steps`, `throw`.

    **Returns:** the STE, shape of `phase`; for unmodified teeth `F / mesh_stiffness`.
    """
    return loaded_contact(
        pair, torque, phase, modification=modification, pair_errors=pair_errors, **options
    ).transmission_error


def kinematic_transmission_error(
    pair: GearPair,
    phase: Float[ArrayLike, "*phase"],
    **options,
) -> Float[Array, "*phase"]:
    """The unloaded transmission error (m) at mesh `phase`: the least gap that the
    modifications (and pair errors) leave among the slices in contact. Keyword options as
    for `loaded_contact`."""
    dtype = pair.face_width.dtype
    zero = jnp.zeros((), dtype)
    return loaded_contact(pair, zero, phase, **options).kinematic_error


def loaded_mesh_stiffness(
    pair: GearPair,
    torque: ArrayLike,
    phase: Float[ArrayLike, "*phase"],
    **options,
) -> Float[Array, "*phase"]:
    """The load-dependent mesh stiffness `dF/d(delta)` (N/m) at the loaded point: the
    stiffness of the slices in contact under `torque` (N m) at mesh `phase` (cycles).
    Keyword options as for `loaded_contact`; unmodified it is `mesh_stiffness`."""
    return loaded_contact(pair, torque, phase, **options).stiffness


def _period_phases(n_phase: int, options: dict, dtype) -> Array:
    """Midpoints of `n_phase` equal intervals of each cycle of the STE's period."""
    if not isinstance(n_phase, int) or isinstance(n_phase, bool) or n_phase < 2:
        raise ValueError(f"n_phase must be an integer of at least 2, got {n_phase!r}")
    errors = options.get("pair_errors")
    cycles = np.shape(errors)[0] if errors is not None and np.ndim(errors) == 1 else 1
    return (jnp.arange(n_phase * cycles, dtype=dtype) + 0.5) / n_phase


def ste_peak_to_peak(pair: GearPair, torque: ArrayLike, *, n_phase: int = 256, **options) -> Array:
    """Peak-to-peak (m) of the loaded STE over its period (one mesh cycle, or `n` with
    `n` pair errors), sampled at `n_phase` midpoints per cycle. Keyword options as for
    `loaded_contact`. Not smooth in the inputs (a range of samples): see `ste_rms`."""
    ste = static_transmission_error(
        pair, torque, _period_phases(n_phase, options, pair.face_width.dtype), **options
    )
    return jnp.max(ste) - jnp.min(ste)


def ste_rms(
    pair: GearPair,
    torque: ArrayLike,
    modification: PairModification | None = None,
    n_phase: int = 64,
    **options,
) -> Array:
    """RMS (m) of the loaded STE about its mean over its period, by the midpoint rule on
    `n_phase` phases per cycle: a design objective for `jax.grad` (for example with
    respect to `modification`).

    It is differentiable wherever no kink of the STE in phase (a slice meeting an end of the
    path or the onset of a relief) sits on a sample; there its gradient jumps by
    `O(1 / n_phase)`. Keyword options as for `loaded_contact`.
    """
    ste = static_transmission_error(
        pair,
        torque,
        _period_phases(n_phase, options, pair.face_width.dtype),
        modification=modification,
        **options,
    )
    variance = jnp.mean((ste - jnp.mean(ste)) ** 2)
    positive = variance > 0
    return jnp.where(positive, jnp.sqrt(jnp.where(positive, variance, 1.0)), 0.0)
