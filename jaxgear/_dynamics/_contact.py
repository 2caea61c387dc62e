"""Options of a mesh's contact, as objects: how the mesh force crosses the backlash (the
dead zone, exact or smoothed with its width) and where the viscous mesh damping acts
(always, or in contact only). The pair (`HelicalPairDynamics`) and every mesh of a train
(`Mesh`) take them."""

from __future__ import annotations

import typing

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike

from .._custom_types import Scalar


class AbstractDeadZone(eqx.Module):
    """How the mesh force depends on the deflection across the backlash.

    - `name`: its name in a configuration (`dead_zone = "..."`).
    - `smoothing_width`: the width (m) over which the corners are smoothed, `None` for the
      exact dead zone (`jaxgear.dead_zone`).
    - `deflection(s, backlash)`: the deflection at which the dead zone gives `s`, its
      inverse (the static equilibrium's mesh deflection, `s = F / kbar`).
    """

    name: typing.ClassVar[str]

    @property
    def smoothing_width(self) -> Scalar | None:
        raise NotImplementedError

    def deflection(self, s: ArrayLike, backlash: ArrayLike) -> Array:
        raise NotImplementedError


class ExactDeadZone(AbstractDeadZone):
    """`f(delta) = delta - b` above `b`, `0` inside, `delta + b` below `-b` (reference
    runs; the kink costs an adaptive solver steps)."""

    name = "exact"

    @property
    def smoothing_width(self) -> None:
        return None

    def deflection(self, s: ArrayLike, backlash: ArrayLike) -> Array:
        """`s + sign(s) b`."""
        s = jnp.asarray(s)
        return s + jnp.sign(s) * backlash


class SmoothDeadZone(AbstractDeadZone):
    """The softplus-smoothed dead zone of width `width` (m), within `width log 2` of the
    exact one (see `jaxgear.dead_zone`). Keep the width well below the backlash and the
    static deflection."""

    width: Scalar = eqx.field(converter=jnp.asarray, default=1e-7)

    name = "smooth"

    @property
    def smoothing_width(self) -> Scalar:
        return self.width

    def deflection(self, s: ArrayLike, backlash: ArrayLike) -> Array:
        """The exact inverse of the smoothed law, odd in `s` and `0` at `s = 0`. With
        `a = |s|`, `m = 1 - exp(-a / eps)` and `g = exp(-(2 b + a) / eps)`, the law's
        `exp(delta / eps)` solves a quadratic whose root gives

            delta = sign(s) (b + a + eps log m + eps log((1 + sqrt(1 + 4 g / m^2)) / 2)).

        The last term is the far flank's share; it vanishes (to the last bit) once the
        deflection is a few widths beyond the backlash, leaving the one-flank inverse."""
        s, eps = jnp.asarray(s), self.width
        size = jnp.abs(s)
        safe = jnp.where(size > 0, size, eps)  # f_eps(0) = 0: sign 0 makes delta 0
        x = safe / eps
        log_m = jnp.where(  # log(1 - exp(-x)), accurate at either end
            x > 1,
            jnp.log1p(-jnp.exp(-jnp.maximum(x, 1.0))),
            jnp.log(-jnp.expm1(-jnp.minimum(x, 1.0))),
        )
        log_q = -(2 * backlash + safe) / eps - 2 * log_m  # log(g / m^2)
        small = jnp.minimum(log_q, 0.0)
        large = jnp.maximum(log_q, 0.0)
        far = jnp.where(
            log_q < 0,
            jnp.log1p(0.5 * (jnp.sqrt(1 + 4 * jnp.exp(small)) - 1)),
            0.5 * large + jnp.log(0.5 * (jnp.exp(-0.5 * large) + jnp.sqrt(jnp.exp(-large) + 4))),
        )
        return jnp.sign(s) * (backlash + safe + eps * (log_m + far))


class AbstractMeshDamping(eqx.Module):
    """Where the viscous mesh damping `c_m delta'` acts: `gated`, whether it is multiplied
    by the contact gate (the dead zone's slope); `name`, its name in a configuration
    (`mesh_damping = "..."`)."""

    name: typing.ClassVar[str]
    gated: typing.ClassVar[bool]


class ViscousMeshDamping(AbstractMeshDamping):
    """Always, also when the teeth are apart (the form of the reference paper)."""

    name = "paper"
    gated = False


class ContactMeshDamping(AbstractMeshDamping):
    """Only in contact: gated by the slope of the dead zone, so that the mesh pulls no
    tension in the gap."""

    name = "contact"
    gated = True


def dead_zone_option(
    name: str | AbstractDeadZone, width: object = None, where: str = "dead_zone"
) -> AbstractDeadZone:
    """The dead-zone object of a configuration's `dead_zone` (`"exact"` or `"smooth"`)
    and `smoothing_width` (m; default 0.1 um); an object is returned as it is.

    **Raises:** `ValueError` naming `where` for another name."""
    if isinstance(name, AbstractDeadZone):
        return name
    if name == "exact":
        return ExactDeadZone()
    if name == "smooth":
        return SmoothDeadZone() if width is None else SmoothDeadZone(width)
    raise ValueError(f"{where} must be 'exact' or 'smooth', got {name!r}")


def mesh_damping_option(
    name: str | AbstractMeshDamping, where: str = "mesh_damping"
) -> AbstractMeshDamping:
    """The mesh-damping object of a configuration's `mesh_damping` (`"paper"`: always;
    `"contact"`: in contact only); an object is returned as it is.

    **Raises:** `ValueError` naming `where` for another name."""
    if isinstance(name, AbstractMeshDamping):
        return name
    if name == "paper":
        return ViscousMeshDamping()
    if name == "contact":
        return ContactMeshDamping()
    raise ValueError(f"{where} must be 'paper' or 'contact', got {name!r}")
