"""Options of a mesh's contact, as objects: how the mesh force crosses the backlash (the
dead zone, exact or smoothed with its width) and where the viscous mesh damping acts
(always, or in contact only). The pair (`HelicalPairDynamics`) and every mesh of a train
(`Mesh`) take them."""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp

from .._custom_types import Scalar


class AbstractDeadZone(eqx.Module):
    """How the mesh force depends on the deflection across the backlash."""

    @property
    def smoothing_width(self) -> Scalar | None:
        """The width (m) over which the dead zone's corners are smoothed, `None` for the
        exact dead zone (`jaxgear.dead_zone`)."""
        raise NotImplementedError


class ExactDeadZone(AbstractDeadZone):
    """`f(delta) = delta - b` above `b`, `0` inside, `delta + b` below `-b` (reference
    runs; the kink costs an adaptive solver steps)."""

    @property
    def smoothing_width(self) -> None:
        return None


class SmoothDeadZone(AbstractDeadZone):
    """The softplus-smoothed dead zone of width `width` (m), within `width log 2` of the
    exact one (see `jaxgear.dead_zone`). Keep the width well below the backlash and the
    static deflection."""

    width: Scalar = eqx.field(converter=jnp.asarray, default=1e-7)

    @property
    def smoothing_width(self) -> Scalar:
        return self.width


class AbstractMeshDamping(eqx.Module):
    """Where the viscous mesh damping `c_m delta'` acts."""


class ViscousMeshDamping(AbstractMeshDamping):
    """Always, also when the teeth are apart (the form of the reference paper)."""


class ContactMeshDamping(AbstractMeshDamping):
    """Only in contact: gated by the slope of the dead zone, so that the mesh pulls no
    tension in the gap."""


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
