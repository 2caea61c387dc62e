"""A fold of periodic orbits as a differentiable function of the family.

At a fold (a saddle-node of periodic orbits) the orbit method's residual `R(z, p) = 0`
has a Jacobian `A = dR/dz` that is singular. `fold_point` solves the extended system

    R(z, p) = 0,    A(z, p) phi = 0,    c . phi = 1

for the unknowns `z`, the parameter `p` and the null vector `phi` (`c` fixed, the null
vector's estimate at the start). At a quadratic fold the system is regular, so Newton
converges to it quadratically and the implicit-function theorem differentiates its root:
`jax.grad` of the fold's parameter in any array of the family (a damping ratio, a
backlash, a torque) is one linear solve at the fold, never a derivative through the
iterations, and needs no second continuation. The same system serves any
`AbstractOrbitMethod` (for shooting `A` is `M - I`; for harmonic balance the balance's
Jacobian).

`minimally_augmented` is the other form of the same condition, `R = 0` and the scalar
`g(z, p) = 0` of a bordered system, which `continue_fold` follows in two parameters.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Float

from .._dynamics._family import AbstractForcedFamily
from ._orbit_method import AbstractOrbitMethod, dense_tangent_solve


def minimally_augmented(residual, x: Array, m: int, b: Array, c: Array, shift: float):
    """The minimally augmented system of `residual` at `x` (its first `m` entries the
    unknowns `z`): `g`, the last entry of the solution of `[[A, b], [c^T, 0]] (w, g) =
    (0, 1)` with `A = dR/dz + shift I`, zero exactly where `A` is singular.

    **Returns:** `(R, g, jacobian, dR/dx)`: `jacobian` the `(m + 1, x.size)` Jacobian of
    `(R, g)`, the derivative of `g` as `-psi^T d(A w)` (`psi` the left solution), a second
    derivative of the residual in one direction, in forward mode."""

    def both(y):
        value = residual(y)
        return value, value

    jacobian, value = jax.jacfwd(both, has_aux=True)(x)
    a = jacobian[:, :m] + shift * jnp.eye(m, dtype=x.dtype)
    matrix = jnp.block([[a, b[:, None]], [c[None], jnp.zeros((1, 1), x.dtype)]])
    e = jnp.zeros(m + 1, x.dtype).at[m].set(1.0)
    wg = jnp.linalg.solve(matrix, e)
    psi = jnp.linalg.solve(matrix.T, e)
    w = jax.lax.stop_gradient(jnp.concatenate([wg[:m], jnp.zeros(x.shape[0] - m, x.dtype)]))
    second_derivative = jax.jacfwd(lambda y: jax.jvp(residual, (y,), (w,))[1])(x)
    dg = -psi[:m] @ second_derivative
    return value, wg[m], jnp.concatenate([jacobian, dg[None]], 0), jacobian


class FoldPoint(eqx.Module):
    """A fold of periodic orbits, as `fold_point` returns it.

    **Fields:** `parameter`, the fold's parameter (the family's unit); `unknowns`, the
    orbit there as its method holds it (vector-field units); `null_vector`, `phi` with
    `A phi = 0` (normalised by the start's estimate); `residual`, `max |R|` at the root
    over the unknowns' size (a convergence check, not differentiated)."""

    parameter: Float[Array, ""]
    unknowns: Float[Array, " unknown"]
    null_vector: Float[Array, " unknown"]
    residual: Float[Array, ""]


def fold_point(
    family: AbstractForcedFamily,
    method: AbstractOrbitMethod,
    parameter,
    z,
    *,
    t0: float = 0.0,
    n_periods: int = 1,
    newton_steps: int = 10,
) -> FoldPoint:
    """The fold nearest the orbit `z` at `parameter`, by Newton on the extended system
    (module docstring), differentiable in the family's arrays by the implicit-function
    theorem (`jax.lax.custom_root`).

    **Arguments:** `family`; `method`, the orbit's representation; `parameter` and `z`,
    an orbit near the fold (the fold a branch located: `fold_of` takes it from a
    branch); `t0`; `n_periods` (static); `newton_steps`, full Newton steps (static;
    check `residual` where convergence matters).

    **Returns:** a `FoldPoint`."""
    z = jax.lax.stop_gradient(jnp.asarray(z))
    m = z.shape[0]
    start = jax.lax.stop_gradient(jnp.asarray(parameter, z.dtype))
    sigma = jnp.maximum(jnp.max(jnp.abs(z)), jnp.finfo(z.dtype).tiny)
    scale = jnp.maximum(jnp.abs(start), 1.0)

    def residual(y):  # in the scaled unknowns (z / sigma, (p - start) / scale)
        g = method.residual(family, start + scale * y[m], t0, n_periods, y[:m] * sigma)
        return g / sigma

    y0 = jnp.concatenate([z / sigma, jnp.zeros(1, z.dtype)])
    a0 = jax.lax.stop_gradient(jax.jacfwd(residual)(y0)[:, :m])
    c = jnp.linalg.svd(a0)[2][-1]  # the null vector's estimate: A's last right singular one
    x0 = jnp.concatenate([y0, c])

    def extended(x):
        y, phi = x[: m + 1], x[m + 1 :]
        _, a_phi = jax.jvp(residual, (y,), (jnp.concatenate([phi, jnp.zeros(1, x.dtype)]),))
        return jnp.concatenate([residual(y), a_phi, (jnp.dot(c, phi) - 1.0)[None]])

    def newton(f, x):
        def step(_, x):
            return x - jnp.linalg.solve(jax.jacfwd(f)(x), f(x))

        return jax.lax.fori_loop(0, newton_steps, step, x)

    x = jax.lax.custom_root(extended, x0, newton, dense_tangent_solve)
    size = jax.lax.stop_gradient(jnp.max(jnp.abs(residual(x[: m + 1]))))
    return FoldPoint(start + scale * x[m], x[:m] * sigma, x[m + 1 :], size)


def fold_of(family: AbstractForcedFamily, branch, index: int, **options) -> FoldPoint:
    """`fold_point` of bifurcation `index` of `branch` (a fold), from the fold the branch
    located (its parameter and unknowns), with the branch's method and base period;
    `family` the branch's family, or one whose arrays differ from it (the fold's
    derivative in them is the point). `options`: `t0`, `newton_steps`.

    **Raises:** `ValueError` if bifurcation `index` is not a fold."""
    found = branch.bifurcations()
    if not 0 <= index < len(found) or found[index][0] != "fold":
        raise ValueError(f"index: bifurcation {index} of the branch is not a fold")
    return fold_point(
        family,
        branch.method,
        branch.bifurcation_parameter[index],
        branch.bifurcation_unknowns[index],
        n_periods=branch.n_periods,
        **options,
    )
