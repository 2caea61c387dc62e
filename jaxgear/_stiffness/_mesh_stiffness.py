"""Mesh-stiffness models: interchangeable descriptions of `k(phase)` for one mesh.

Every model gives the stiffness (N/m) along the normal to the flanks in the plane of
action, the direction of the dynamic model's mesh deflection, as a function of the mesh
phase in cycles (one cycle is one transverse base pitch of roll, one mesh period; at
phase 0 a tooth pair enters contact at the front face). The family:

- `SliceMeshStiffness`: the potential-energy slice TVMS of the pair, evaluated piecewise
  between its kinks (a Chebyshev interpolant on each smooth piece): no truncation, so a
  spur pair's jumps stay jumps with no overshoot. Its kinks are declared, so that the
  solvers land their steps on them.
- `FourierMeshStiffness`: a truncated Fourier series (smooth; what jaxgear used before
  the gear-train core), with its truncation error.
- `TabulatedMeshStiffness`: a user's table of stiffness against phase (for example from
  FE or loaded-tooth-contact analysis), linear between the rows, read from CSV.
- `ConstantMeshStiffness`: one value (for example ISO 6336's `c_gamma`), for linear
  studies.

Models built from a `GearPair` (the first two) are rebuilt when a sweep or a design
changes the pair (`rebuilt`); the others are the user's and are kept as they are.
"""

from __future__ import annotations

import abc
import csv
import os

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from .._custom_types import Scalar
from .._elementary import cos_sin_turns
from .._geometry._involute import GearPair
from ._fourier import FourierSeries, harmonic_sum
from ._iso6336 import iso_mesh_stiffness
from ._tvms import (
    clenshaw,
    kink_phases,
    mean_mesh_stiffness,
    mesh_stiffness,
    mesh_stiffness_series,
)


class AbstractMeshStiffness(eqx.Module):
    """The mesh stiffness `k(phase)` of one mesh, N/m, periodic with period `cycles` mesh
    cycles.

    Subclasses give `mean`, `evaluate` and `divided`; `jump_phases` (default none) and
    `rebuilt` (default: unchanged) where they apply. `cycles` is the period of `k` in mesh
    cycles (1 for a healthy mesh; a pair with a faulty tooth repeats once per revolution of
    its gear, `FaultyMeshStiffness`): the train's section period takes it into account.
    """

    cycles = 1

    @property
    @abc.abstractmethod
    def mean(self) -> Array:
        """The mean over one period, N/m."""

    @abc.abstractmethod
    def evaluate(self, phase: Array, cos_sin: tuple[Array, Array]) -> Array:
        """`k` at `phase` (cycles, any shape), given `cos_sin = cos_sin_turns(phase)`
        (computed once by the caller and shared with the mesh error)."""

    @abc.abstractmethod
    def divided(self, reference: ArrayLike) -> AbstractMeshStiffness:
        """This model with every stiffness divided by `reference` (N/m): the
        nondimensional form, relative to a reference stiffness."""

    def scaled(self, stiffness: ArrayLike, length: ArrayLike) -> AbstractMeshStiffness:
        """The model in nondimensional form: stiffness over `stiffness` (N/m) and, for a
        model with lengths of its own (a load-dependent one), lengths over `length` (m)."""
        return self.divided(stiffness)

    @property
    def load_dependent(self) -> bool:
        """Whether the mesh force is not `k(phase) f(delta)` (modified teeth: the model then
        gives `deficit_at`; static)."""
        return False

    def deficit_at(self, phase: Array, approach: Array) -> tuple[Array, Array]:
        """For a load-dependent model: `(D, dD/df)`, the force `k f - F` that the
        modification gaps withhold at approach `f` (`ModifiedMeshStiffness`)."""
        raise NotImplementedError

    def __call__(self, phase: ArrayLike) -> Array:
        """`k` (N/m) at `phase` (cycles, any shape)."""
        phase = jnp.asarray(phase)
        return self.evaluate(phase, cos_sin_turns(phase))

    def jump_phases(self) -> Float[Array, " jump"]:
        """Phases in `[0, cycles)` where `k` or its slope is discontinuous, where an
        adaptive solver should end a step; empty for a smooth model."""
        return jnp.zeros((0,), jnp.asarray(self.mean).dtype)

    def next_jump_phase(self, phase: Array) -> Array:
        """The first phase after `phase` (cycles, any shape; lanes trailing) at which `k`
        has a declared jump or kink (`inf` if none); a phase within 1e-9 cycles after a
        jump counts as past it."""
        jumps = self.jump_phases()  # (jump, ...)
        if jumps.shape[0] == 0:
            return jnp.full_like(phase, jnp.inf)
        period = self.cycles
        ahead = period * (jnp.floor((phase[None] - jumps + 1e-9) / period) + 1) + jumps
        return jnp.min(ahead, 0)

    @property
    def has_error(self) -> bool:
        """Whether the model carries a mesh error of its own (`error`; static)."""
        return False

    def error(self, phase: Array) -> Array:
        """The model's own mesh error (m) at `phase` (for example from the pitch errors of
        its teeth), added to the mesh's harmonic error; zero unless `has_error`."""
        return jnp.zeros_like(phase)

    def rebuilt(self, pair: GearPair) -> AbstractMeshStiffness:
        """The model for a changed `pair`: recomputed if it derives from the pair, the same
        model otherwise (a user's table or constant does not follow the geometry)."""
        return self


class FourierMeshStiffness(AbstractMeshStiffness):
    """`k` as a truncated Fourier series in mesh phase (smooth; rings where `k` jumps).

    **Arguments:** `series`: a `FourierSeries` (N/m over cycles); build it from a pair with
    `FourierMeshStiffness.from_pair`. `series.truncation_error` is the largest deviation
    from the exact TVMS on the sampling grid.
    """

    series: FourierSeries
    from_geometry: bool = eqx.field(static=True, default=False)

    @classmethod
    def from_pair(cls, pair: GearPair, *, n_harmonics: int = 24) -> FourierMeshStiffness:
        """The slice TVMS of `pair` (normal direction) as `n_harmonics` exact Fourier
        coefficients (`mesh_stiffness_series`)."""
        return cls(_normal_series(pair, n_harmonics), from_geometry=True)

    @property
    def mean(self) -> Array:
        return self.series.mean

    @property
    def truncation_error(self) -> Array:
        return self.series.truncation_error

    def evaluate(self, phase, cos_sin):
        x, y = cos_sin
        s = self.series
        return s.mean + harmonic_sum(s.cos, s.sin, x, y)

    def divided(self, reference):
        s = self.series
        series = FourierSeries(
            s.mean / reference, s.cos / reference, s.sin / reference, s.truncation_error
        )
        return FourierMeshStiffness(series, from_geometry=self.from_geometry)

    def rebuilt(self, pair):
        if not self.from_geometry:
            return self
        return FourierMeshStiffness.from_pair(pair, n_harmonics=self.series.n_harmonics)


@eqx.filter_jit
def _normal_series(pair: GearPair, n_harmonics: int) -> FourierSeries:
    return mesh_stiffness_series(pair, n_harmonics=n_harmonics, direction="normal")


def _chebyshev_transform(n: int) -> np.ndarray:
    """Values at the `n` Chebyshev points of the first kind -> Chebyshev coefficients."""
    k = np.arange(n)
    transform = 2 / n * np.cos(np.outer(k, np.pi * (np.arange(n) + 0.5) / n))
    transform[0] /= 2
    return transform


class SliceMeshStiffness(AbstractMeshStiffness):
    """The potential-energy slice TVMS of a pair, exact up to interpolation on each smooth
    piece: between consecutive kinks (`kink_phases`) the TVMS is analytic and is held as a
    Chebyshev interpolant of degree `n_nodes - 1` through the exact TVMS at Chebyshev points
    of the first kind (which avoid the ends, so a jump is never sampled from its wrong
    side). The error falls spectrally with `n_nodes`; there is no Gibbs ringing, and a spur
    pair's single/double-contact jumps stay jumps.

    **Arguments** (build with `SliceMeshStiffness.from_pair`): `breaks` (cycles, `(5,)`:
    the four sorted kinks and 1 + the first), `coefficients` (N/m, `(4, n_nodes)`), `mean`
    (N/m, the exact mean `b eps_alpha <k>`).
    """

    breaks: Float[Array, " 5"]
    coefficients: Float[Array, "4 node"]
    mean_value: Scalar

    @classmethod
    def from_pair(cls, pair: GearPair, *, n_nodes: int = 16) -> SliceMeshStiffness:
        """The slice TVMS of `pair` in the normal direction, `n_nodes` per smooth piece."""
        return _slice_model(pair, n_nodes)

    @property
    def mean(self) -> Array:
        return self.mean_value

    def evaluate(self, phase, cos_sin):
        breaks = self.breaks
        # phase relative to the first kink, reduced to [0, 1)
        r = jnp.mod(jnp.asarray(phase) - _lead(breaks, 0), 1.0) + _lead(breaks, 0)
        out = jnp.zeros_like(r)
        for j in range(4):
            a, b = _lead(breaks, j), _lead(breaks, j + 1)
            span = jnp.maximum(b - a, 1e-300)
            x = jnp.clip((2 * r - a - b) / span, -1.0, 1.0)
            value = clenshaw(self.coefficients[j], x)
            inside = (r >= a) & (r < b) if j < 3 else r >= a
            out = jnp.where(inside, value, out)
        return out

    def divided(self, reference):
        return SliceMeshStiffness(
            self.breaks, self.coefficients / reference, self.mean_value / reference
        )

    def jump_phases(self):
        return self.breaks[:4]

    def rebuilt(self, pair):
        return SliceMeshStiffness.from_pair(pair, n_nodes=self.coefficients.shape[1])


def _lead(array: Array, index: int) -> Array:
    """`array[index]` along the leading axis (trailing lane axes kept)."""
    return array[index]


@eqx.filter_jit
def _slice_model(pair: GearPair, n_nodes: int) -> SliceMeshStiffness:
    kinks = kink_phases(pair)
    breaks = jnp.concatenate([kinks, kinks[:1] + 1.0])
    nodes = jnp.asarray(np.cos(np.pi * (np.arange(n_nodes) + 0.5) / n_nodes), kinks.dtype)
    a, b = breaks[:-1, None], breaks[1:, None]
    phase = (a + b) / 2 + (b - a) / 2 * nodes[None, :]
    values = mesh_stiffness(pair, phase, direction="normal")
    coefficients = values @ jnp.asarray(_chebyshev_transform(n_nodes).T, values.dtype)
    return SliceMeshStiffness(breaks, coefficients, mean_mesh_stiffness(pair, direction="normal"))


class TabulatedMeshStiffness(AbstractMeshStiffness):
    """A user's table of stiffness against mesh phase, linear between rows, periodic.

    **Arguments:**

    - `phase`: cycles, non-decreasing, in `[0, 1)`, shape `(row,)`; a phase given twice is
      a jump (the first row holds the value from the left, the second from the right).
    - `stiffness`: N/m along the normal in the plane of action, shape `(row,)`.

    The mean is the exact integral of the periodic linear interpolant. Jumps are declared
    for the solvers (`jump_phases`). Read and write with `from_csv` and `to_csv`.
    """

    phase: Float[Array, " row"]
    stiffness: Float[Array, " row"]
    jump_rows: tuple[int, ...] = eqx.field(static=True)

    def __init__(self, phase, stiffness, jump_rows: tuple[int, ...] | None = None):
        self.phase = jnp.asarray(phase)
        self.stiffness = jnp.asarray(stiffness)
        if jump_rows is None:  # the second row of each repeated phase (found on the host)
            p = np.asarray(phase)
            jump_rows = tuple(int(i) + 1 for i in np.flatnonzero(np.diff(p) == 0))
        self.jump_rows = jump_rows

    def __check_init__(self):
        if jnp.ndim(self.phase) != 1 or jnp.shape(self.phase) != jnp.shape(self.stiffness):
            raise ValueError(
                "phase and stiffness must be 1-D of equal length, got shapes "
                f"{jnp.shape(self.phase)} and {jnp.shape(self.stiffness)}"
            )
        if jnp.shape(self.phase)[0] < 2:
            raise ValueError("a stiffness table needs at least 2 rows")
        if not isinstance(self.phase, jax.core.Tracer):
            p = np.asarray(self.phase)
            if not (np.all(np.diff(p) >= 0) and p[0] >= 0 and p[-1] < 1):
                raise ValueError("phase must be non-decreasing and lie in [0, 1) cycles")
            if np.sum(np.diff(p) == 0) and np.any(np.diff(np.flatnonzero(np.diff(p) == 0)) == 1):
                raise ValueError("phase: a value may appear at most twice (a jump)")
        if not isinstance(self.stiffness, jax.core.Tracer):
            k = np.asarray(self.stiffness)
            if not np.all(np.isfinite(k) & (k > 0)):
                raise ValueError("stiffness must be finite and positive (N/m)")

    def _closed(self):
        """Knots and values over one period with the wrap-around row added at `1 + p[0]`."""
        p = jnp.concatenate([self.phase, self.phase[:1] + 1.0])
        k = jnp.concatenate([self.stiffness, self.stiffness[:1]])
        return p, k

    @property
    def mean(self) -> Array:
        p, k = self._closed()
        return jnp.sum((p[1:] - p[:-1]) * (k[1:] + k[:-1]) / 2, 0)

    def evaluate(self, phase, cos_sin):
        p, k = self._closed()
        start = self.phase[0]
        r = jnp.mod(jnp.asarray(phase) - start, 1.0) + start
        if p.ndim == 1:
            return jnp.interp(r, p, k)
        # a state-major batch: a table per lane along the trailing axis
        return jax.vmap(jnp.interp, in_axes=(-1, -1, -1), out_axes=-1)(r, p, k)

    def divided(self, reference):
        return TabulatedMeshStiffness(self.phase, self.stiffness / reference, self.jump_rows)

    def jump_phases(self):
        return self.phase[np.asarray(self.jump_rows, dtype=np.int64)]

    @classmethod
    def from_csv(cls, path: str | os.PathLike) -> TabulatedMeshStiffness:
        """Read a table with the header `phase,stiffness` (cycles, N/m); `#` lines are
        comments.

        **Raises:** `ValueError` naming the file and the row for a bad table."""
        rows = []
        with open(path, newline="") as f:
            lines = (line for line in f if line.strip() and not line.lstrip().startswith("#"))
            reader = csv.DictReader(lines)
            if reader.fieldnames is None or {"phase", "stiffness"} - set(reader.fieldnames):
                raise ValueError(f"{path}: the header must name the columns phase,stiffness")
            for n, row in enumerate(reader, start=1):
                try:
                    rows.append((float(row["phase"]), float(row["stiffness"])))
                except (TypeError, ValueError):
                    raise ValueError(f"{path}: row {n} is not two numbers: {row}") from None
        if not rows:
            raise ValueError(f"{path}: no rows")
        data = np.asarray(rows, np.float64)
        try:
            return cls(data[:, 0], data[:, 1])
        except ValueError as error:
            raise ValueError(f"{path}: {error}") from None

    def to_csv(self, path: str | os.PathLike) -> None:
        """Write the table (`phase,stiffness`, full float64 precision)."""
        with open(path, "w", newline="") as f:
            f.write("# mesh stiffness along the normal in the plane of action\n")
            f.write("# phase: mesh cycles (one base pitch of roll; 0 = a pair enters contact)\n")
            f.write("phase,stiffness\n")
            for p, k in zip(np.asarray(self.phase), np.asarray(self.stiffness), strict=True):
                f.write(f"{float(p)!r},{float(k)!r}\n")

    @classmethod
    def sampled(cls, model: AbstractMeshStiffness, n_rows: int = 1024) -> TabulatedMeshStiffness:
        """`model` sampled at `n_rows` equispaced phases (for example to write a CSV)."""
        phase = jnp.arange(n_rows, dtype=jnp.asarray(model.mean).dtype) / n_rows
        return cls(phase, model(phase))


class ConstantMeshStiffness(AbstractMeshStiffness):
    """A constant mesh stiffness (N/m, normal direction), for linear studies.

    **Arguments:** `value`: N/m. `ConstantMeshStiffness.iso6336(pair)` gives ISO 6336-1's
    mean mesh stiffness `c_gamma` of the pair, turned to the normal direction.
    """

    value: Scalar = eqx.field(converter=jnp.asarray)

    @classmethod
    def iso6336(cls, pair: GearPair) -> ConstantMeshStiffness:
        """ISO 6336-1 method B `c_gamma` for the face width (transverse, N/m), divided by
        `cos^2(beta_b)` for the normal direction."""
        beta_b = pair.geometry().base_helix_angle
        return cls(iso_mesh_stiffness(pair).c_gamma_total / jnp.cos(beta_b) ** 2)

    @property
    def mean(self) -> Array:
        return self.value

    def evaluate(self, phase, cos_sin):
        return self.value + jnp.zeros_like(phase)

    def divided(self, reference):
        return ConstantMeshStiffness(self.value / reference)
