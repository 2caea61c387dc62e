"""The stability of a harmonic-balance orbit: how the Floquet multipliers of a periodic
orbit held as a truncated Fourier series (`jaxgear.HarmonicBalance`) are found. Two
options, each an `AbstractSeriesStability`:

- `HillStability`, Hill's method: the multipliers from the eigenvalues of the balance's own
  Jacobian, with no further integration.
- `MonodromyStability`: the multipliers as the eigenvalues of the monodromy matrix of the
  variational equation along the series, integrated over the base period by a
  fourth-order Magnus method at fixed steps.

**Hill's method.** A perturbation `exp(lambda t) p(t)` with `p` of period `T` satisfies
`(D - dF/dc) p = -lambda p` in the series' basis (`D` the derivative of the series, `F`
the Fourier coefficients of the vector field), so the eigenvalues of the residual's
Jacobian `dR/dc = (D - dF/dc) / omega` are `-lambda / omega`, and the Floquet multipliers
are `mu = exp(lambda T) = exp(-2 pi eig(dR/dc))`. The Jacobian has `(2H + 1) n`
eigenvalues: each physical exponent `lambda` appears with its copies `lambda + i k omega`
(the same multiplier), and the truncation adds spurious ones. For a large matrix the `n`
exponents of the strip `|Im| <= 1/2` are taken, found by shift-invert Arnoldi near the
origin (`_strip_exponents`); otherwise, or when the strip does not hold exactly `n`, the
dense eigenproblem's `n` physical ones are chosen by their eigenvectors (the symmetry
criterion): written in the complex basis `exp(i k omega t)`, a copy shifted by `i j omega`
has its harmonic content shifted by `j`, so the `n` whose content is centred nearest
`k = 0` are taken, a copy of an exponent already chosen (a difference of `i k omega`,
`k != 0`) passed over. The eigenproblem costs the cube of `(2H + 1) n`, on the host.

**The monodromy along the series.** The orbit's series gives its state `u(t)` at any
time, so the variational equation `dPhi/dt = J(t) Phi`, `J = df/du` at `(t, u(t))`, is
linear with known coefficients. It is integrated over the base period in `M` equal steps
of the fourth-order Magnus method with two Gauss points per step,

    Omega_j = h/2 (J_1 + J_2) + sqrt(3)/12 h^2 [J_2, J_1],   Phi = exp(Omega_M) ... exp(Omega_1),

`J_1`, `J_2` at `t_j + (1/2 -+ sqrt(3)/6) h`. The `2M` Jacobians are one batched
evaluation, the exponentials one batched Taylor polynomial (`batched_expm`), the product a
pairwise reduction and the eigenvalues an `n x n` problem, all inside the compiled
corrector. Its
error is that of the series plus the method's `O(h^4)`, which the convergence study in
the docs measures against shooting.
"""

import abc

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from ._orbit_method import largest_first


COPY_TOLERANCE = 1e-3
"""Two Hill exponents (in units of `omega`) closer than this to a difference of `i k`,
`k != 0`, are one physical exponent: a negative real multiplier appears as the conjugate
pair `sigma +- i / 2`, which truncation leaves only nearly a copy of each other (the one
kept is taken as the real multiplier `-exp(2 pi sigma)`)."""


class AbstractSeriesStability(eqx.Module):
    """How the Floquet multipliers of a harmonic-balance orbit are found: an array built
    inside the compiled corrector at the converged orbit (`source`), and the multipliers
    read from it on the host (`multipliers`)."""

    @abc.abstractmethod
    def source(self, method, family, parameter, t0, n_periods: int, z, jacobian) -> Array:
        """The array that the multipliers are read from, for the orbit of unknowns `z` of
        the `HarmonicBalance` `method`, `jacobian` its residual's square Jacobian
        `dR/dc` (traced)."""

    @abc.abstractmethod
    def multipliers(self, source: np.ndarray, n: int, harmonics: int) -> np.ndarray:
        """The `n` multipliers, largest modulus first, from `source` (host), for a series
        of `harmonics` harmonics."""

    bifurcation_tolerance: eqx.AbstractClassVar[float]
    """The method's `bifurcation_tolerance` with this option."""

    def check(self, harmonics: int) -> None:
        """Refuse a series of `harmonics` harmonics that this option cannot serve
        (`ValueError` naming `stability`); any here."""
        del harmonics

    @abc.abstractmethod
    def doubled(self) -> "AbstractSeriesStability":
        """The same resolution over twice the base period."""

    @abc.abstractmethod
    def describe(self) -> str:
        """The option in a few words, for datasets and messages."""


class HillStability(AbstractSeriesStability):
    """Hill's method (the module docstring).

    **Fields:** `harmonics`, the harmonics of the Hill matrix whose eigenvalues give the
    multipliers (static); default all of the series'. The Hill matrix of fewer harmonics is
    the leading block of the Jacobian; its physical exponents converge fast in its size,
    and its eigenvalues cost the cube of it.

    **Raises:** `ValueError` for `harmonics < 1`; `HarmonicBalance` refuses more than its
    own."""

    harmonics: int | None = eqx.field(static=True, default=None)
    bifurcation_tolerance = 1e-3  # the multipliers of the Jacobian the roots are found on

    def __check_init__(self):
        if self.harmonics is not None and not (
            isinstance(self.harmonics, int) and self.harmonics >= 1
        ):
            raise ValueError(f"harmonics: need at least 1, got {self.harmonics!r}")

    def check(self, harmonics):
        if self.harmonics is not None and self.harmonics > harmonics:
            raise ValueError(
                f"stability: a Hill matrix of {self.harmonics} harmonics needs a series of at "
                f"least as many, got harmonics = {harmonics}"
            )

    def source(self, method, family, parameter, t0, n_periods, z, jacobian):
        matrix = method.hill_matrix(family, parameter, t0, n_periods, z, jacobian)
        n = matrix.shape[0] // method.terms
        size = (2 * (self.harmonics or method.harmonics) + 1) * n
        return matrix[:size, :size]

    def multipliers(self, source, n, harmonics):
        return hill_multipliers(source, n, self.harmonics or harmonics)

    def doubled(self):
        return HillStability(None if self.harmonics is None else 2 * self.harmonics)

    def describe(self):
        kept = "all harmonics" if self.harmonics is None else f"{self.harmonics} harmonics"
        return f"Hill's method ({kept})"


class MonodromyStability(AbstractSeriesStability):
    """The monodromy matrix of the variational equation along the series, by the
    fourth-order Magnus method (the module docstring).

    **Fields:** `steps`, the Magnus steps per base period (static); default the series'
    AFT samples, `4 (2H + 1)`.

    **Raises:** `ValueError` for `steps < 1`."""

    steps: int | None = eqx.field(static=True, default=None)
    bifurcation_tolerance = 1e-2
    """A fold is located where the balance's Jacobian is singular, and the monodromy
    along the series has its multiplier at +1 only to the series' accuracy, which the
    multiplier's square-root dependence on the parameter there magnifies (1.0022 at the
    `zhang2025_v0` pair's fold near 8,769 rpm with 12 harmonics, whose speed the balance
    gives to 0.002 rpm)."""

    def __check_init__(self):
        if self.steps is not None and not (isinstance(self.steps, int) and self.steps >= 1):
            raise ValueError(f"steps: need at least 1, got {self.steps!r}")

    def source(self, method, family, parameter, t0, n_periods, z, jacobian):
        """The monodromy matrix's eigenvalues (the multipliers, unsorted)."""
        del jacobian
        vector_field, period = family(parameter)
        period = n_periods * period
        steps = self.steps or method.n_samples
        h = period / steps
        gauss = 0.5 + np.asarray([-1.0, 1.0]) * np.sqrt(3.0) / 6.0
        phases = ((np.arange(steps)[:, None] + gauss[None]) / steps).reshape(-1)
        us = method.states_at(family, parameter, n_periods, z, phases)
        n = us.shape[1]
        ts = t0 + period * jnp.asarray(phases, z.dtype)
        local = jax.vmap(jax.jacfwd(lambda t, u: vector_field(t, u, None), argnums=1))(ts, us)
        local = local.reshape(steps, 2, n, n)
        first, second = local[:, 0], local[:, 1]
        commutator = second @ first - first @ second
        omega = 0.5 * h * (first + second) + (np.sqrt(3.0) / 12.0) * h**2 * commutator
        return jnp.linalg.eigvals(ordered_product(batched_expm(omega)))

    def multipliers(self, source, n, harmonics):
        del n, harmonics
        return largest_first(source)

    def doubled(self):
        return MonodromyStability(None if self.steps is None else 2 * self.steps)

    def describe(self):
        steps = "the AFT samples" if self.steps is None else str(self.steps)
        return f"the monodromy along the series (Magnus, {steps} steps)"


TAYLOR_DEGREE = 12
"""The degree of the Taylor polynomial of `batched_expm`, after scaling to a norm of at most
1/2: its truncation error is below `0.5^13 / 13! = 2e-14`."""


def batched_expm(matrices: Float[Array, "k n n"]) -> Float[Array, "k n n"]:
    """`expm` of each matrix, by one scaling for the whole batch (to a largest 1-norm of
    1/2), a Taylor polynomial of degree `TAYLOR_DEGREE` and as many squarings; cheaper for
    a batch than `jax.scipy.linalg.expm`, which evaluates each of its Pade branches and
    squarings for every member under `vmap`."""
    norm = jnp.max(jnp.sum(jnp.abs(matrices), -2))
    squarings = jnp.maximum(0, jnp.ceil(jnp.log2(norm / 0.5))).astype(int)
    scaled = matrices * jnp.exp2(-squarings.astype(matrices.dtype))
    eye = jnp.broadcast_to(jnp.eye(matrices.shape[-1], dtype=matrices.dtype), matrices.shape)
    result = eye + scaled / TAYLOR_DEGREE
    for k in range(TAYLOR_DEGREE - 1, 0, -1):
        result = eye + scaled @ result / k
    return jax.lax.fori_loop(0, squarings, lambda _, e: e @ e, result)


def ordered_product(factors: Float[Array, "k n n"]) -> Float[Array, "n n"]:
    """`factors[k-1] @ ... @ factors[0]`, by pairwise products (log2 k batched levels)."""
    while factors.shape[0] > 1:
        if factors.shape[0] % 2:
            eye = jnp.eye(factors.shape[1], dtype=factors.dtype)
            factors = jnp.concatenate([factors, eye[None]], 0)
        factors = factors[1::2] @ factors[0::2]
    return factors[0]


def hill_multipliers(jacobian: np.ndarray, n: int, harmonics: int) -> np.ndarray:
    """The `n` Floquet multipliers of an orbit from the Jacobian of its harmonic-balance
    residual (the module docstring: the eigenvalues whose eigenvectors' harmonic content is
    centred nearest zero, copies `lambda + i k omega` passed over), largest modulus
    first."""
    jacobian = np.asarray(jacobian)
    if jacobian.shape[0] > DENSE_HILL_SIZE:
        exponents = _strip_exponents(jacobian, n)
        if exponents is not None:
            return _multipliers(exponents)
    sigma, vectors = np.linalg.eig(jacobian)
    return _multipliers(-sigma[_physical(sigma, vectors, n, harmonics)])


def _strip_exponents(jacobian: np.ndarray, n: int) -> np.ndarray | None:
    """The `n` exponents `lambda / omega` of the strip `|Im| <= 1/2`, found among the
    `2n + 4` eigenvalues nearest `HILL_SHIFT` by shift-invert Arnoldi; `None` unless exactly
    `n` distinct ones are there. Each physical exponent has one copy in the strip (its
    multiplier is the same), and the poorly resolved copies that truncation spoils lie
    about `H` units away; a heavily damped exponent can lie beyond the eigenvalues found,
    and then the dense eigenproblem decides."""
    from scipy.sparse.linalg import ArpackError, ArpackNoConvergence, eigs

    try:
        sigma = eigs(jacobian, k=2 * n + 4, sigma=HILL_SHIFT, return_eigenvectors=False)
    except (ArpackError, ArpackNoConvergence, RuntimeError):
        return None
    exponents = -sigma[np.abs(sigma.imag) <= 0.5 + COPY_TOLERANCE]
    kept = _distinct(exponents, np.argsort(np.abs(exponents.imag), kind="stable"))
    return exponents[kept] if len(kept) == n else None


def _distinct(exponents: np.ndarray, order: np.ndarray, count: int | None = None) -> list[int]:
    """Indices, taken in `order`, of the `exponents` that are not copies of one taken
    before (a difference of `i k`, `k != 0`, to `COPY_TOLERANCE`); the first `count` of them
    (all when `None`)."""
    kept: list[int] = []
    for i in order:
        difference = exponents[kept] - exponents[i]
        shift = np.round(difference.imag)
        if np.any((shift != 0) & (np.abs(difference - 1j * shift) < COPY_TOLERANCE)):
            continue
        kept.append(int(i))
        if len(kept) == count:
            break
    return kept


DENSE_HILL_SIZE = 120
"""Hill matrices of more rows than this have their exponents taken from the strip
`|Im| <= 1/2` by shift-invert Arnoldi (`_strip_exponents`) rather than from the dense
eigenproblem, whose cost grows as the cube of the size."""
HILL_SHIFT = 0.01
"""The shift of the Arnoldi iteration, in units of `omega`: off zero, where the Jacobian is
singular at a fold."""


def _physical(sigma, vectors, n, harmonics) -> list[int]:
    """Indices of the `n` physical exponents among the eigenpairs `(sigma, vectors)` of a
    Hill matrix, by the symmetry criterion."""
    blocks = vectors.reshape(2 * harmonics + 1, n, -1)
    # The eigenvectors in the complex basis exp(i k omega t), k = -H .. H: harmonic k of
    # the real basis, (a cos + b sin), is (a - i b) / 2 at +k and (a + i b) / 2 at -k.
    cos, sin = blocks[1::2], blocks[2::2]
    plus = (np.abs(cos - 1j * sin) ** 2).sum(1) / 4  # (harmonic, eigenvalue)
    minus = (np.abs(cos + 1j * sin) ** 2).sum(1) / 4
    k = np.arange(1, harmonics + 1)[:, None]
    total = (np.abs(blocks[0]) ** 2).sum(0) + plus.sum(0) + minus.sum(0)
    centroid = np.abs((k * (plus - minus)).sum(0) / total)
    return _distinct(-sigma, np.argsort(centroid, kind="stable"), n)  # -sigma: lambda / omega


def _multipliers(exponents):
    """Multipliers of the exponents `lambda / omega`, largest modulus first."""
    mu = np.exp(2 * np.pi * exponents)
    # An exponent at i / 2 (its conjugate, the copy passed over) is a negative real
    # multiplier; truncation leaves it only nearly there.
    half = np.abs(np.abs(exponents.imag) - 0.5) < COPY_TOLERANCE
    return largest_first(np.where(half, -np.exp(2 * np.pi * exponents.real), mu))
