"""Harmonic balance with alternating frequency-time evaluation (AFT), and the stability of
its orbits.

A periodic orbit of `du/dt = f(t, u)` with base period `T` (a multiple `n_periods` of the
forcing period; 2 for an orbit born in a period doubling) is approximated by a truncated
real Fourier series in the phase `s = (t - t0) / T`,

    u(t) = c_0 + sum_{k=1}^{H} (c_k^c cos(2 pi k s) + c_k^s sin(2 pi k s)),

its `(2H + 1) n` coefficients the unknowns (but see below). The residual is the Galerkin balance of
`du/dt - f`, divided by `omega = 2 pi / T` so that it has the units of the state:

    R(c) = (D c - F(c)) / omega,

`D` the derivative of the series (`k omega` coupling each cosine with its sine) and `F(c)`
the Fourier coefficients of `f(t, u(t))`. `F` is evaluated by AFT: the series is summed at
`N` equally spaced times, the vector field (the contact's smoothed dead zone and gated
damping included) evaluated there, and its samples projected back on the harmonics. With
`N = 4 (2H + 1)` samples by default, a product of up to seven Fourier series of `H`
harmonics (a polynomial nonlinearity of degree 7) is balanced without aliasing; the dead
zone is not a polynomial, and the convergence test in `H` (`harmonic_balance`) is what
bounds the error that remains. Newton's method solves `R = 0`, its Jacobian assembled from
the vector field's at the samples.

**The displacements alone.** When the family declares that its first `m` states are
displacements whose rates are the last `m` (`family.displacements()`; every gear model),
the displacements' rows of the balance, `D c_q - c_v / omega = 0`, hold exactly with
`c_v = omega D c_q`. The unknowns are then the displacements' `(2H + 1) m` coefficients,
and the residual the velocities' rows over `omega`: the same orbits, with half the
unknowns.

**Stability.** The Floquet multipliers come from a `stability` option
(`jaxgear._sweep._series_stability`): Hill's method, the eigenvalues of the balance's own
Jacobian (`HillStability`, the default), or the monodromy matrix of the variational
equation integrated along the series (`MonodromyStability`).
"""

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from .._solve._periodic import ORBIT_SOLVER, ORBIT_STEPSIZE_CONTROLLER, by_modulus
from ._orbit_method import AbstractOrbitMethod, sampled_period
from ._series_stability import AbstractSeriesStability, HillStability, MonodromyStability


SAMPLES_PER_TERM = 4
"""The default AFT samples per term of the series: `N = 4 (2H + 1)`."""


def fourier_basis(harmonics: int, phases: np.ndarray) -> np.ndarray:
    """The real Fourier basis at the phases `s` (fractions of the period): columns `1,
    cos(2 pi s), sin(2 pi s), ..., cos(2 pi H s), sin(2 pi H s)`, shape `(len(s), 2H + 1)`."""
    k = np.arange(1, harmonics + 1)
    angle = 2 * np.pi * np.asarray(phases, float)[:, None] * k[None]
    basis = np.empty((angle.shape[0], 2 * harmonics + 1))
    basis[:, 0] = 1.0
    basis[:, 1::2] = np.cos(angle)
    basis[:, 2::2] = np.sin(angle)
    return basis


def projection(harmonics: int, samples: int) -> np.ndarray:
    """The `(2H + 1, N)` matrix taking `N` equally spaced samples over a period to the
    coefficients of the series of `H` harmonics (exact on it when `N > 2H`)."""
    basis = fourier_basis(harmonics, np.arange(samples) / samples)
    weights = np.full(2 * harmonics + 1, 2.0 / samples)
    weights[0] = 1.0 / samples
    return basis.T * weights[:, None]


class HarmonicBalance(AbstractOrbitMethod):
    """The orbit as a truncated Fourier series, solved by harmonic balance with AFT, its
    stability by Hill's method or the monodromy along the series (module docstring).

    **Fields:**

    - `harmonics`: `H`, the harmonics of the base period kept (static, >= 1).
    - `samples`: `N`, the AFT time samples per base period (static); default
      `4 (2H + 1)`. Must exceed `2H`.
    - `stability`: how the Floquet multipliers are found, an `AbstractSeriesStability`:
      `HillStability(harmonics=None)` (the default) or `MonodromyStability(steps=None)`.
    - `solver`, `stepsize_controller`, `max_steps`: of the one period integrated to turn
      a state into a first series (`encode`); defaults those of `periodic_orbit`.

    **Raises:** `ValueError` for `harmonics < 1`, `samples <= 2 harmonics`, or a Hill
    matrix of more harmonics than the series.
    """

    harmonics: int = eqx.field(static=True, default=16)
    samples: int | None = eqx.field(static=True, default=None)
    stability: AbstractSeriesStability = HillStability()
    solver: diffrax.AbstractSolver = eqx.field(static=True, default=ORBIT_SOLVER)
    stepsize_controller: diffrax.AbstractStepSizeController = eqx.field(
        static=True, default=ORBIT_STEPSIZE_CONTROLLER
    )
    max_steps: int = eqx.field(static=True, default=100_000)
    name = "harmonic-balance"

    def __check_init__(self):
        if not isinstance(self.harmonics, int) or self.harmonics < 1:
            raise ValueError(f"harmonics: need at least 1, got {self.harmonics!r}")
        if self.samples is not None and not self.samples > 2 * self.harmonics:
            raise ValueError(
                f"samples: {self.samples} time samples cannot resolve {self.harmonics} "
                f"harmonics (need more than 2 x harmonics = {2 * self.harmonics})"
            )
        if not isinstance(self.stability, AbstractSeriesStability):
            raise ValueError(
                f"stability: need HillStability() or MonodromyStability(), got {self.stability!r}"
            )
        self.stability.check(self.harmonics)

    @property
    def terms(self) -> int:
        """`2H + 1`: the coefficients of each state."""
        return 2 * self.harmonics + 1

    @property
    def n_samples(self) -> int:
        """`N`, the AFT samples per period."""
        return self.samples if self.samples is not None else SAMPLES_PER_TERM * self.terms

    def check(self, family, n_periods: int) -> None:
        """A base period of `n_periods` sections of `m` mesh periods each has the mesh
        frequency as its harmonic `n_periods m`: a series of fewer harmonics cannot hold
        the excitation (a train whose meshes share a common period only after many mesh
        periods).

        **Raises:** `ValueError` naming `harmonics`."""
        lowest = n_periods * family.mesh_periods_per_section()
        if lowest > self.harmonics:
            raise ValueError(
                f"harmonics: the excitation repeats only every {lowest} mesh periods, so its "
                f"mesh frequency is harmonic {lowest} of the base period, beyond the "
                f"{self.harmonics} harmonics asked (no common period within the harmonic set)"
            )

    def series(self, family, parameter, n_periods, z) -> Float[Array, "term state"]:
        """The series of every state as a `(2H + 1, n)` array (row 0 the mean, rows `2k - 1`
        and `2k` the cosine and sine of harmonic `k`) from the unknowns `z`: the states'
        coefficients, or, for a family that declares `m` displacements
        (`family.displacements()`), theirs alone, the velocities' then `omega` times the
        derivative of the displacements' series."""
        c = jnp.reshape(z, (self.terms, -1))
        if not self._reduced(family, c.shape[1]):
            return c
        _, period = family(parameter)
        omega = 2 * jnp.pi / (n_periods * period)
        return jnp.concatenate([c, omega * _derivative(c)], 1)

    def _reduced(self, family, width: int) -> bool:
        """Whether unknowns of `width` coefficients a term hold the displacements alone."""
        return width == family.displacements() > 0

    def encode(self, family, parameter, t0, n_periods, u):
        """The series of one base period integrated from `u`, projected on the harmonics
        (the displacements' alone for a family that declares them)."""
        vector_field, period = family(parameter)
        us = sampled_period(
            vector_field,
            u,
            t0,
            n_periods * period,
            self.n_samples,
            self.solver,
            self.stepsize_controller,
            self.max_steps,
        )
        matrix = jnp.asarray(projection(self.harmonics, self.n_samples), u.dtype)
        return jnp.reshape((matrix @ us)[:, : family.displacements() or u.shape[0]], -1)

    def residual(self, family, parameter, t0, n_periods, z):
        return self._balance(family, parameter, t0, n_periods, z, jacobian=False)[0]

    def linearise(self, family, parameter, t0, n_periods, z):
        """The Jacobian in the coefficients assembled from the vector field's Jacobian at
        the AFT samples, `dR/dc = D - P J(t_s) E / omega` (`n` tangents a sample rather
        than one evaluation of the whole residual per unknown), the derivative in the
        parameter by one forward-mode pass."""
        g, dz = self.residual_and_jacobian(family, parameter, t0, n_periods, z)
        _, dp = jax.jvp(
            lambda p: self.residual(family, p, t0, n_periods, z),
            (parameter,),
            (jnp.ones_like(parameter),),
        )
        return g, dz, dp

    def _balance(self, family, parameter, t0, n_periods, z, *, jacobian: bool, whole=False):
        """The residual and (with `jacobian`) its Jacobian in the unknowns. With the
        displacements alone as unknowns (`series`), the residual is the balance of the
        velocities' rows over `omega`, `R = D^2 c_q - P a(t_s) / omega^2` (`a` the
        velocities' rates), since the displacements' rows hold exactly; its Jacobian
        `D^2 - P (A_q E + omega A_v E D) / omega^2`. `whole` gives the balance of every
        state's rows instead, its Jacobian in every state's coefficients (Hill's
        matrix)."""
        vector_field, period = family(parameter)
        period = n_periods * period
        omega = 2 * jnp.pi / period
        c = self.series(family, parameter, n_periods, z)
        n = c.shape[1]
        m = z.shape[0] // self.terms  # the states held as unknowns: the first m
        first = 0 if whole or m == n else m  # the rows balanced
        n_samples = self.n_samples
        phases = np.arange(n_samples) / n_samples
        basis = jnp.asarray(fourier_basis(self.harmonics, phases), z.dtype)
        matrix = jnp.asarray(projection(self.harmonics, n_samples), z.dtype)
        ts = t0 + period * jnp.asarray(phases, z.dtype)
        us = basis @ c

        def field(t, u):
            return vector_field(t, u, None)

        rates = jax.vmap(field)(ts, us)
        g = _derivative(c[:, first:]) - (matrix @ rates[:, first:]) / omega
        scale = omega if first else 1.0  # the velocities' rows in displacement units
        g = jnp.reshape(g / scale, -1)
        if not jacobian:
            return g, None
        local = jax.vmap(jax.jacfwd(field, argnums=1))(ts, us)[:, first:]  # (sample, row, n)
        d = jnp.asarray(_derivative_matrix(self.harmonics), z.dtype)
        if first:  # the velocities' coefficients are omega D c_q
            forcing = jnp.einsum("ks,sij,sl->kilj", matrix, local[:, :, :m], basis)
            forcing += omega * jnp.einsum("ks,sij,sl->kilj", matrix, local[:, :, m:], basis @ d)
            forcing = forcing / omega**2
            d = d @ d
        else:
            forcing = jnp.einsum("ks,sij,sl->kilj", matrix, local, basis) / omega
            m = n
        derivative = jnp.einsum("kl,ij->kilj", d, jnp.eye(m, dtype=z.dtype))
        size = self.terms * m
        return g, jnp.reshape(derivative - forcing, (size, size))

    def hill_matrix(self, family, parameter, t0, n_periods, z, jacobian):
        """The Jacobian of every state's balance in every state's coefficients at the
        orbit of unknowns `z` (the residual's own Jacobian `jacobian` when the unknowns
        are every state's)."""
        if not self._reduced(family, z.shape[0] // self.terms):
            return jacobian
        c = jnp.reshape(self.series(family, parameter, n_periods, z), -1)
        return self._balance(family, parameter, t0, n_periods, c, jacobian=True, whole=True)[1]

    @property
    def bifurcation_tolerance(self) -> float:
        return self.stability.bifurcation_tolerance

    def multiplier_source(self, family, parameter, t0, n_periods, z, jacobian):
        return self.stability.source(self, family, parameter, t0, n_periods, z, jacobian)

    def multipliers(self, source: np.ndarray, n: int) -> np.ndarray:
        return self.stability.multipliers(source, n, self.harmonics)

    def traced_multipliers(self, family, parameter, t0, n_periods, z, n):
        """By the monodromy along the series (`MonodromyStability`) whatever `stability`
        says: Hill's eigenvalues are sorted on the host."""
        del n
        return by_modulus(
            MonodromyStability().source(self, family, parameter, t0, n_periods, z, None)
        )

    def states_at(self, family, parameter, n_periods, z, phases) -> Float[Array, "phase state"]:
        """The series' states at the `phases` (fractions of the base period from `t0`)."""
        basis = jnp.asarray(fourier_basis(self.harmonics, phases), z.dtype)
        return basis @ self.series(family, parameter, n_periods, z)

    def section_state(self, family, parameter, t0, n_periods, z, n):
        del t0, n
        c = self.series(family, parameter, n_periods, z)
        return c[0] + jnp.sum(c[1::2], 0)

    def orbit(self, family, parameter, t0, n_periods, z, samples):
        del t0
        return self.states_at(family, parameter, n_periods, z, np.arange(samples) / samples)

    def doubled(self) -> "HarmonicBalance":
        """Twice the harmonics (and samples) over twice the period: the same resolution."""
        return HarmonicBalance(
            harmonics=2 * self.harmonics,
            samples=None if self.samples is None else 2 * self.samples,
            stability=self.stability.doubled(),
            solver=self.solver,
            stepsize_controller=self.stepsize_controller,
            max_steps=self.max_steps,
        )

    def residual_and_jacobian(self, family, parameter, t0, n_periods, z):
        """The residual and its Jacobian assembled in one pass (`linearise`'s)."""
        return self._balance(family, parameter, t0, n_periods, z, jacobian=True)

    def dataset_attributes(self) -> dict:
        return {
            "harmonics": self.harmonics,
            "aft_samples": self.n_samples,
            "stability": self.stability.describe(),
        }

    def dataset_variables(self, branch) -> dict:
        """The series of each orbit, `harmonic_coefficients (point, term, state)` (SI; term
        0 the mean, `2k - 1` and `2k` the cosine and sine of harmonic `k`), and the
        amplitude of each output per harmonic, `amplitude_<output> (point, harmonic[,
        mesh])`, both from the branch's samples over one period (exact for the harmonics
        below half the sample count, to which they are cut)."""
        count = branch.samples.shape[1]
        if count < 3:
            return {}
        harmonics = min(self.harmonics, (count - 1) // 2)
        matrix = projection(harmonics, count)
        terms = ("mean",) + tuple(
            f"{w}{k}" for k in range(1, harmonics + 1) for w in ("cos", "sin")
        )
        variables = {
            "term": ("term", np.asarray(terms), {}),
            "harmonic": ("harmonic", np.arange(harmonics + 1), {}),
            "harmonic_coefficients": (
                ("point", "term", "state"),
                np.einsum("ts,psn->ptn", matrix, np.asarray(branch.samples)),
                {"units": "m (displacements), m/s (velocities)"}
                if branch.model is not None
                else {},
            ),
        }
        units = dict(branch.output_units)
        for name, value in branch.outputs.items():
            c = np.einsum("ts,ps...->pt...", matrix, np.asarray(value))
            amplitude = np.concatenate([np.abs(c[:, :1]), np.hypot(c[:, 1::2], c[:, 2::2])], 1)
            dims = ("point", "harmonic") + (("mesh",) if amplitude.ndim == 3 else ())
            variables[f"amplitude_{name}"] = (dims, amplitude, {"units": units.get(name, "")})
        return variables


def _derivative(c: Float[Array, "term state"]) -> Float[Array, "term state"]:
    """The coefficients of `du/ds / (2 pi)` (the derivative in units of `omega`)."""
    harmonics = (c.shape[0] - 1) // 2
    k = jnp.arange(1, harmonics + 1, dtype=c.dtype)[:, None]
    cos, sin = c[1::2], c[2::2]
    out = jnp.zeros_like(c)
    return out.at[1::2].set(k * sin).at[2::2].set(-k * cos)


def _derivative_matrix(harmonics: int) -> np.ndarray:
    """`_derivative` as a `(2H + 1, 2H + 1)` matrix."""
    matrix = np.zeros((2 * harmonics + 1, 2 * harmonics + 1))
    for k in range(1, harmonics + 1):
        matrix[2 * k - 1, 2 * k] = k
        matrix[2 * k, 2 * k - 1] = -k
    return matrix


# ----------------------------------------------------------------------------------------
# One orbit, and the number of harmonics by a convergence test
# ----------------------------------------------------------------------------------------

HARMONIC_LADDER = (4, 6, 8, 12, 16, 24, 32, 48, 64, 96, 128)
"""The harmonic counts that `harmonic_balance` tries in turn when none is given."""


class HarmonicOrbit(eqx.Module):
    """A periodic orbit by harmonic balance (see `harmonic_balance`).

    **Fields:**

    - `coefficients`: `(2H + 1, state)`, the series in the vector field's units (row 0 the
      mean, rows `2k - 1`, `2k` the cosine and sine of harmonic `k` of the base period).
    - `state`: the orbit's state at the section time `t0` (reported units: SI for a model).
    - `multipliers`: its Floquet multipliers (the method's `stability`), largest modulus
      first.
    - `residual`: the largest entry of the balance residual (state units).
    - `method`: the `HarmonicBalance` it was solved with.
    - `change`: the largest change of the orbit over a period, relative to its largest
      state, from the previous count of the convergence test to this one (NaN when the
      count was given).
    - `history`: `((harmonics, change), ...)`, the convergence test's steps.
    """

    coefficients: Float[Array, "term state"]
    state: Float[Array, " state"]
    multipliers: Array
    residual: float
    method: HarmonicBalance
    change: float
    history: tuple[tuple[int, float], ...] = eqx.field(static=True)

    @property
    def harmonics(self) -> int:
        return self.method.harmonics

    @property
    def stable(self) -> bool:
        return bool(np.max(np.abs(np.asarray(self.multipliers))) < 1)


def harmonic_balance(
    family,
    parameter: float,
    guess: Float[Array, " state"],
    *,
    method: HarmonicBalance | None = None,
    tolerance: float = 1e-6,
    n_periods: int = 1,
    t0: float = 0.0,
    options=None,
) -> HarmonicOrbit:
    """The periodic orbit of `family` at `parameter` by harmonic balance, near the state
    `guess` (the vector field's units, at `t0`), with its Floquet multipliers (by Hill's
    method unless `method` says otherwise).

    With `method=None` the number of harmonics is chosen by a convergence test: the orbit
    is solved with 4, 6, 8, 12, 16, ... harmonics (`HARMONIC_LADDER`), each from the last,
    until the orbit (its states over one period, `4 (2H + 1)` samples) changes by less
    than `tolerance` relative to its largest state from one count to the next; the
    coarser of the two is returned, its `change` the estimate of its error. The test
    fails with `RuntimeError` when the ladder ends first (a contact too sharp for its
    smoothing: see the docs' page on harmonic balance).

    **Arguments:** `family` an `AbstractForcedFamily` (`ModelFamily(model, name)` for a
    model); `parameter` in its unit; `guess`, shape `(n,)`; `method`, a `HarmonicBalance`
    to solve with as given; `tolerance` of the test; `n_periods` and `t0` as for
    `continue_orbits`; `options` a `ContinuationOptions` (its Newton settings; default
    Newton to a hundredth of `tolerance`, relative).

    **Returns:** a `HarmonicOrbit`.

    **Raises:** `ValueError` for a family the method cannot hold; `RuntimeError` when
    Newton does not converge or the test does not.
    """
    from ._continuation import (
        ContinuationOptions,
        _at_fixed_parameter,
        _encode,
        _Numerics,
        _si_state,
    )

    if options is None:  # Newton well inside the test's tolerance
        options = ContinuationOptions(
            rtol=min(1e-8, 1e-2 * tolerance), atol=1e-14, max_newton_steps=20
        )
    guess = jnp.asarray(guess)
    n = guess.shape[0]

    def solve(trial: HarmonicBalance, x=None):
        trial.check(family, n_periods)
        numerics = _Numerics.of(
            options,
            guess.dtype,
            t0=t0,
            start=parameter,
            scale=1.0,
            n_periods=n_periods,
            method=trial,
            n_states=n,
        )
        x = _encode(family, numerics, parameter, guess) if x is None else x
        point = _at_fixed_parameter(family, numerics, x)
        if point is None:
            raise RuntimeError(
                f"harmonic balance with {trial.harmonics} harmonics did not converge at "
                f"parameter = {parameter:g}: start from a settled state"
            )
        return numerics, point

    def samples_of(trial, point, count):
        z = jnp.asarray(point.x[:-1] * options.state_scale)
        return np.asarray(trial.orbit(family, parameter, t0, n_periods, z, count))

    def result(trial, numerics, point, change, history):
        z = jnp.asarray(point.x[:-1] * options.state_scale)
        return HarmonicOrbit(
            coefficients=trial.series(family, parameter, n_periods, z),
            state=_si_state(family, numerics, parameter, z),
            multipliers=jnp.asarray(point.multipliers),
            residual=point.residual,
            method=trial,
            change=change,
            history=tuple(history),
        )

    if method is not None:
        numerics, point = solve(method)
        return result(method, numerics, point, float("nan"), [])
    history: list[tuple[int, float]] = []
    previous = None
    for harmonics in HARMONIC_LADDER:
        trial = HarmonicBalance(harmonics=harmonics)
        x = None
        if previous is not None:  # the coarser series, padded with zero harmonics
            coarse = previous[2].x[:-1]
            z = np.zeros(coarse.size // previous[0].terms * trial.terms)
            z[: coarse.size] = coarse
            x = np.append(z, 0.0)
        numerics, point = solve(trial, x)
        if previous is None:
            history.append((harmonics, float("nan")))
            previous = (trial, numerics, point)
            continue
        count = trial.n_samples
        fine, coarse = samples_of(trial, point, count), samples_of(previous[0], previous[2], count)
        change = float(np.max(np.abs(fine - coarse)) / np.max(np.abs(fine)))
        history.append((harmonics, change))
        if change < tolerance:
            return result(*previous, change, history)
        previous = (trial, numerics, point)
    raise RuntimeError(
        f"harmonic balance: the orbit at parameter = {parameter:g} still changed by "
        f"{history[-1][1]:.1e} between {HARMONIC_LADDER[-2]} and {HARMONIC_LADDER[-1]} "
        f"harmonics (tolerance {tolerance:g}): shooting suits this orbit better"
    )
