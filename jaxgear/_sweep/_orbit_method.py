"""How a periodic orbit is represented when it is solved for and continued: its unknowns,
their residual, and its stability.

`continue_orbits` is one pseudo-arclength code over any such representation. Two implement
it:

- `Shooting`: the unknowns are the orbit's state at the section time, the residual is
  `P(u) - u` (the stroboscopic map over the orbit's period), and the Floquet multipliers are
  the eigenvalues of `dP/du = I + dG/du`.
- `jaxgear.HarmonicBalance`: the unknowns are the orbit's Fourier coefficients, the
  residual their Galerkin balance, and the multipliers come from Hill's method or from the
  monodromy along the series (`jaxgear._sweep._harmonic_balance`).
"""

import abc
import typing

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Complex, Float

from .._custom_types import Scalar
from .._solve._periodic import (
    ORBIT_SOLVER,
    ORBIT_STEPSIZE_CONTROLLER,
    floquet_multipliers,
    period_map,
)


class AbstractOrbitMethod(eqx.Module):
    """A representation of the periodic orbits of a forced system (see the module's
    docstring). A method's unknowns `z` are a vector, their number set by the method and
    the system's `n` states; the orbit's base period is `n_periods` forcing periods, its
    section time `t0`. All in the vector field's units."""

    name: eqx.AbstractClassVar[str]
    """The method's name in datasets and messages."""

    follows_period_doubling_curves: typing.ClassVar[bool] = False
    """Whether a curve of period doublings (`continue_period_doubling`) can be followed on a
    branch of this method: it needs the monodromy matrix of the doubled orbit's map."""

    @property
    def bifurcation_tolerance(self) -> float:
        """How near the multipliers at a located root of a test function must come to the
        bifurcation's (+1, -1, the unit circle) to confirm it: 1e-3 here, for multipliers
        from the Jacobian that the root is located on."""
        return 1e-3

    def check(self, family, n_periods: int) -> None:
        """Refuse a family that this representation cannot hold (`ValueError`); any here."""
        del family, n_periods

    @abc.abstractmethod
    def encode(self, family, parameter: Scalar, t0: Scalar, n_periods: int, u: Array) -> Array:
        """Unknowns near the orbit through the state `u` at `t0` (a state after a transient,
        or a point of the orbit)."""

    @abc.abstractmethod
    def residual(self, family, parameter: Scalar, t0: Scalar, n_periods: int, z: Array) -> Array:
        """The residual of the unknowns `z`, zero on a periodic orbit, in the units of `z`
        (a failed evaluation gives NaN)."""

    def linearise(self, family, parameter, t0, n_periods, z) -> tuple[Array, Array, Array]:
        """`(G, dG/dz, dG/dp)`: the residual and its derivatives in the unknowns and in the
        parameter (here by `jax.jacfwd`)."""

        def residual(z, p):
            g = self.residual(family, p, t0, n_periods, z)
            return g, g

        (dz, dp), g = jax.jacfwd(residual, argnums=(0, 1), has_aux=True)(z, parameter)
        return g, dz, dp

    def residual_and_jacobian(self, family, parameter, t0, n_periods, z) -> tuple[Array, Array]:
        """`(G, dG/dz)` at fixed parameter (here by `jax.jacfwd`), Newton's system in
        `solve`."""

        def residual(z):
            g = self.residual(family, parameter, t0, n_periods, z)
            return g, g

        jacobian, g = jax.jacfwd(residual, has_aux=True)(z)
        return g, jacobian

    def solve(
        self,
        family,
        parameter,
        z,
        *,
        t0=0.0,
        n_periods: int = 1,
        newton_steps: int = 12,
        rtol: float = 1e-10,
    ) -> Array:
        """The orbit's unknowns at `parameter` by Newton from `z` (at most `newton_steps`,
        static; until `max |G| <= rtol max |z|`), under `jit` and `vmap`, differentiable
        (`jax.grad`, `jax.jvp`) in the family's arrays and in `parameter` by the
        implicit-function theorem, `dz/dtheta = -(dG/dz)^-1 dG/dtheta`
        (`jax.lax.custom_root`): no derivative goes through the iterations. Check the
        residual of the result where convergence matters.

        **Arguments:** `family` (an `AbstractForcedFamily`), `parameter` (its unit), `z`
        unknowns near the orbit (`encode`, or a branch's `unknowns`), `t0`, `n_periods`
        (static), `newton_steps` (static) and `rtol`.

        **Returns:** the unknowns, shaped as `z`."""

        def residual(y):
            return self.residual(family, parameter, t0, n_periods, y)

        def newton(_, y):
            p = jax.lax.stop_gradient(parameter)

            def body(carry):
                y, k, _ = carry
                g, jacobian = self.residual_and_jacobian(family, p, t0, n_periods, y)
                done = jnp.max(jnp.abs(g)) <= rtol * jnp.max(jnp.abs(y))
                return jnp.where(done, y, y - jnp.linalg.solve(jacobian, g)), k + 1, done

            def cond(carry):
                _, k, done = carry
                return (~done) & (k < newton_steps)

            return jax.lax.while_loop(cond, body, (y, 0, False))[0]

        return jax.lax.custom_root(residual, jax.lax.stop_gradient(z), newton, dense_tangent_solve)

    def multiplier_source(self, family, parameter, t0, n_periods, z, jacobian) -> Array:
        """The array that `multipliers` reads, built inside the compiled corrector at the
        converged unknowns `z` from the residual's square Jacobian `jacobian` (`dG/dz`):
        here that Jacobian itself."""
        del family, parameter, t0, n_periods, z
        return jacobian

    @abc.abstractmethod
    def multipliers(self, source: np.ndarray, n: int) -> np.ndarray:
        """The `n` Floquet multipliers, largest modulus first, from the `multiplier_source`
        at an orbit (a host array)."""

    @abc.abstractmethod
    def traced_multipliers(self, family, parameter, t0, n_periods: int, z: Array, n: int) -> Array:
        """The `n` Floquet multipliers at the orbit `z`, largest modulus first, as a traced
        array (under `jit` and `vmap`, and differentiable where they are simple): what a
        compiled evaluation of the orbit, such as the design's band, reads."""

    @abc.abstractmethod
    def section_state(self, family, parameter, t0, n_periods: int, z: Array, n: int) -> Array:
        """The orbit's state at the section time `t0`, shape `(n,)`."""

    @abc.abstractmethod
    def orbit(
        self, family, parameter: Scalar, t0: Scalar, n_periods: int, z: Array, samples: int
    ) -> Float[Array, "sample state"]:
        """The orbit's states at `t0 + j T / samples`, `j = 0 .. samples - 1`, with `T` the
        orbit's period."""

    def doubled(self) -> "AbstractOrbitMethod":
        """The method for the orbits of twice the period, born in a period doubling, at the
        same resolution (here the same method)."""
        return self

    def dataset_variables(self, branch) -> dict:
        """Variables that this representation adds to a branch's dataset, as `name: (dims,
        values, attributes)` (none here)."""
        del branch
        return {}

    def dataset_attributes(self) -> dict:
        """Attributes that this representation adds to a branch's dataset (none here)."""
        return {}


class Shooting(AbstractOrbitMethod):
    """The orbit as its state at the section, solved by shooting on the stroboscopic map
    over its period: residual `P(u) - u`, multipliers the eigenvalues of the monodromy
    matrix `dP/du`.

    **Fields** (those of the period map): `solver`, `stepsize_controller`, `max_steps`;
    defaults those of `jaxgear.periodic_orbit` (Dopri8 at rtol 1e-10)."""

    solver: diffrax.AbstractSolver = eqx.field(static=True, default=ORBIT_SOLVER)
    stepsize_controller: diffrax.AbstractStepSizeController = eqx.field(
        static=True, default=ORBIT_STEPSIZE_CONTROLLER
    )
    max_steps: int = eqx.field(static=True, default=100_000)
    name = "shooting"
    follows_period_doubling_curves = True

    def encode(self, family, parameter, t0, n_periods, u):
        del family, parameter, t0, n_periods
        return u

    def residual(self, family, parameter, t0, n_periods, z):
        vector_field, period = family(parameter)
        u = period_map(
            vector_field,
            z,
            t0=t0,
            period=n_periods * period,
            solver=self.solver,
            stepsize_controller=self.stepsize_controller,
            max_steps=self.max_steps,
        )
        return u - z

    def multipliers(self, source: np.ndarray, n: int) -> np.ndarray:
        return sorted_eigenvalues(source + np.eye(n))

    def traced_multipliers(self, family, parameter, t0, n_periods, z, n):
        """The eigenvalues of the monodromy matrix `I + dG/du`."""
        jacobian = jax.jacfwd(lambda u: self.residual(family, parameter, t0, n_periods, u))(z)
        return floquet_multipliers(jnp.eye(n, dtype=z.dtype) + jacobian)

    def section_state(self, family, parameter, t0, n_periods, z, n):
        del family, parameter, t0, n_periods
        return z[:n]

    def orbit(self, family, parameter, t0, n_periods, z, samples):
        vector_field, period = family(parameter)
        return sampled_period(
            vector_field,
            z,
            t0,
            n_periods * period,
            samples,
            self.solver,
            self.stepsize_controller,
            self.max_steps,
        )


def dense_tangent_solve(g, y):
    """`jax.lax.custom_root`'s tangent solve: `g` linear, its matrix formed by `jax.jacfwd`
    and solved densely."""
    return jnp.linalg.solve(jax.jacfwd(g)(y), y)


def sampled_period(vector_field, u, t0, period, samples: int, solver, controller, max_steps):
    """The states at `t0 + j period / samples`, `j = 0 .. samples - 1`, integrated from `u`
    at `t0` (a failed solve leaves what the solver reached)."""
    ts = t0 + period * jnp.arange(samples + 1, dtype=u.dtype) / samples
    solution = diffrax.diffeqsolve(
        diffrax.ODETerm(vector_field),
        solver,
        t0=ts[0],
        t1=ts[-1],
        dt0=period / 64,
        y0=u,
        saveat=diffrax.SaveAt(ts=ts),
        stepsize_controller=controller,
        max_steps=max_steps,
        throw=False,
    )
    return solution.ys[:-1]


def sorted_eigenvalues(matrix: np.ndarray) -> Complex[np.ndarray, " n"]:
    """The eigenvalues of a square host matrix, largest modulus first."""
    return largest_first(np.linalg.eigvals(matrix))


def largest_first(mu: np.ndarray) -> np.ndarray:
    """Multipliers ordered by modulus, largest first (ties kept in their order)."""
    return mu[np.argsort(-np.abs(mu), kind="stable")]
