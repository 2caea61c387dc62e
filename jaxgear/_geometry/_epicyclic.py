"""The geometry and kinematics of a simple epicyclic stage: a sun and a ring (internal gear)
joined by planets on one carrier.

**Centre distances.** Every planet meshes with the sun (an external mesh) and with the ring
(an internal mesh) at one carrier radius `a`. With the profile shifts `x_s, x_p, x_r`, the
working pressure angles follow from the involute function,

    inv(alpha_sp) = inv(alpha) + 2 tan(alpha) (x_s + x_p) / (z_s + z_p),
    inv(alpha_rp) = inv(alpha) + 2 tan(alpha) (x_r - x_p) / (z_r - z_p),

and the two centre distances, `a_sp = m (z_s + z_p) cos(alpha) / (2 cos(alpha_sp))` and
`a_rp = m (z_r - z_p) cos(alpha) / (2 cos(alpha_rp))`, must agree: the stage does not assume
`z_r = z_s + 2 z_p`, which profile-shifted sets break.

**Assembly.** With the ring held, turning the carrier by a planet's angle `psi_n` turns the
sun by `(1 + z_r / z_s) psi_n`; the planet fits there when the sun's teeth have come round
to a tooth, `(z_s + z_r) psi_n / (2 pi)` an integer. For equally spaced planets this is
`(z_s + z_r) / N` an integer.

**Mesh phases.** Mesh `n`'s tooth-passing cycle lags mesh 1's by the fraction `gamma_n` of a
mesh period. The sun turns past the planets at `omega_s - omega_c` and the ring at
`omega_r - omega_c`, of opposite signs, at one mesh frequency; so, counted for a sun turning
forward relative to the carrier,

    gamma_s,n = frac(z_s psi_n / (2 pi)),      gamma_r,n = frac(-z_r psi_n / (2 pi)),

and an assemblable set has `gamma_s,n = gamma_r,n` for every planet.

**Kinematics.** Relative to the carrier every mesh is a fixed-axis mesh, which gives
Willis's relation `(omega_s - omega_c) / (omega_r - omega_c) = -z_r / z_s` and the planet's
spin `omega_p - omega_c = -(z_s / z_p) (omega_s - omega_c)`.
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from .._custom_types import Scalar
from ._involute import _is_concrete, inverse_involute, involute


MEMBERS = ("sun", "ring", "carrier")


def equally_spaced(planets: int) -> np.ndarray:
    """The angles (rad) of `planets` equally spaced planets, the first at 0."""
    if planets < 1:
        raise ValueError(f"planets must be >= 1, got {planets}")
    return 2 * np.pi * np.arange(planets) / planets


def planet_gaps(angles) -> np.ndarray:
    """The angles (rad) from each planet to the next round the carrier, after checking that
    no two planets share an angle. **Raises:** `ValueError` naming `planet_angles`."""
    angles = np.mod(np.asarray(angles, dtype=float), 2 * np.pi)
    order = np.argsort(angles)
    gaps = np.diff(np.append(angles[order], angles[order[0]] + 2 * np.pi))
    if len(angles) > 1 and gaps.min() < 1e-9:
        i = order[int(np.argmin(gaps))]
        raise ValueError(
            f"planet_angles: two planets at one angle ({np.degrees(angles[i]):.6g} deg)"
        )
    return gaps


class EpicyclicGeometry(eqx.Module):
    """The gears of a simple epicyclic stage, SI.

    **Arguments:**

    - `sun_teeth`, `planet_teeth`, `ring_teeth`: tooth counts (static; the ring's is its
      internal tooth count).
    - `module`: normal module, m. `pressure_angle`: reference pressure angle, rad.
    - `planet_angles`: the planets' angles about the stage axis, rad, shape `(N,)`, counted
      in the carrier's running direction from the first planet.
    - `sun_shift`, `planet_shift`, `ring_shift`: profile-shift coefficients (the ring's
      positive outward, into its rim, as for an external gear's into its blank).

    **Raises:** `ValueError` naming the field for a set that cannot be assembled, two planets
    at one angle, neighbouring planets whose tips touch, or shifts that give the sun and the
    ring meshes different centre distances.
    """

    sun_teeth: int = eqx.field(static=True)
    planet_teeth: int = eqx.field(static=True)
    ring_teeth: int = eqx.field(static=True)
    module: Scalar = eqx.field(converter=jnp.asarray)
    pressure_angle: Scalar = eqx.field(converter=jnp.asarray)
    planet_angles: Float[Array, " planet"] = eqx.field(converter=jnp.asarray)
    sun_shift: Scalar = eqx.field(converter=jnp.asarray, default=0.0)
    planet_shift: Scalar = eqx.field(converter=jnp.asarray, default=0.0)
    ring_shift: Scalar = eqx.field(converter=jnp.asarray, default=0.0)

    def __check_init__(self):
        for name in ("sun_teeth", "planet_teeth", "ring_teeth"):
            if getattr(self, name) < 5:
                raise ValueError(f"{name} must be >= 5, got {getattr(self, name)}")
        if self.ring_teeth <= self.sun_teeth + self.planet_teeth:
            raise ValueError(
                f"ring_teeth must exceed sun_teeth + planet_teeth (the planets sit between "
                f"the sun and the ring), got {self.ring_teeth} <= "
                f"{self.sun_teeth} + {self.planet_teeth}"
            )
        if jnp.ndim(self.planet_angles) != 1:
            raise ValueError(
                f"planet_angles must have shape (N,), got {jnp.shape(self.planet_angles)}"
            )
        if _is_concrete(self.planet_angles, self.module, self.pressure_angle):
            self._check_concrete()

    def _check_concrete(self):
        if not float(self.module) > 0:
            raise ValueError(f"module must be > 0 (m), got {float(self.module)}")
        if not 0 < float(self.pressure_angle) < np.pi / 4:
            raise ValueError(
                "pressure_angle must lie in (0, 45) deg, got "
                f"{np.degrees(float(self.pressure_angle)):.6g} deg"
            )
        angles = np.mod(np.asarray(self.planet_angles, dtype=float), 2 * np.pi)
        gaps = planet_gaps(angles)
        a_sp, a_rp = (float(a) for a in self.centre_distances())
        if abs(a_sp - a_rp) > 1e-9 * a_sp:
            raise ValueError(
                f"ring_shift: the sun mesh needs a centre distance of {1e3 * a_sp:.6g} mm and "
                f"the ring mesh {1e3 * a_rp:.6g} mm with sun_shift="
                f"{float(self.sun_shift):.6g}, planet_shift={float(self.planet_shift):.6g}, "
                f"ring_shift={float(self.ring_shift):.6g}; the shifts must give one carrier "
                "radius"
            )
        turns = (self.sun_teeth + self.ring_teeth) * angles / (2 * np.pi)
        bad = np.abs(turns - np.round(turns)) > 1e-6
        if bad.any():
            n = int(np.argmax(bad))
            step = 360 / (self.sun_teeth + self.ring_teeth)
            raise ValueError(
                f"planet_angles: planet {n + 1} at {np.degrees(angles[n]):.6g} deg cannot be "
                f"assembled with {self.sun_teeth} sun and {self.ring_teeth} ring teeth; a "
                f"planet fits only at multiples of 360/(z_s + z_r) = {step:.6g} deg"
            )
        if len(angles) > 1:
            tip = self.module * (self.planet_teeth / 2 + 1 + self.planet_shift)
            clearance = 2 * a_sp * np.sin(gaps.min() / 2) - 2 * float(tip)
            if clearance <= 0:
                raise ValueError(
                    f"planet_angles: neighbouring planets {np.degrees(gaps.min()):.6g} deg "
                    f"apart overlap (their tips need {2e3 * float(tip):.6g} mm between "
                    "centres)"
                )

    @property
    def planets(self) -> int:
        """The number of planets `N`."""
        return int(jnp.shape(self.planet_angles)[0])

    def _reference_radius(self, teeth: int) -> Array:
        return self.module * teeth / 2

    def working_pressure_angles(self) -> tuple[Array, Array]:
        """`(alpha_sp, alpha_rp)`: the sun and ring meshes' working pressure angles, rad."""
        alpha = self.pressure_angle
        t = 2 * jnp.tan(alpha)
        sun = involute(alpha) + t * (self.sun_shift + self.planet_shift) / (
            self.sun_teeth + self.planet_teeth
        )
        ring = involute(alpha) + t * (self.ring_shift - self.planet_shift) / (
            self.ring_teeth - self.planet_teeth
        )
        return inverse_involute(sun, alpha), inverse_involute(ring, alpha)

    def centre_distances(self) -> tuple[Array, Array]:
        """`(a_sp, a_rp)`, m: the centre distances the sun and the ring meshes need."""
        alpha_sp, alpha_rp = self.working_pressure_angles()
        c = self.module * jnp.cos(self.pressure_angle) / 2
        return (
            c * (self.sun_teeth + self.planet_teeth) / jnp.cos(alpha_sp),
            c * (self.ring_teeth - self.planet_teeth) / jnp.cos(alpha_rp),
        )

    def carrier_radius(self) -> Array:
        """The radius of the planet centres, m."""
        return self.centre_distances()[0]

    def base_radii(self) -> dict[str, Array]:
        """Base radii of the sun, planet and ring, m."""
        cos_alpha = jnp.cos(self.pressure_angle)
        return {
            name: self._reference_radius(z) * cos_alpha
            for name, z in (
                ("sun", self.sun_teeth),
                ("planet", self.planet_teeth),
                ("ring", self.ring_teeth),
            )
        }

    def mesh_phases(self) -> tuple[Float[Array, " planet"], Float[Array, " planet"]]:
        """`(gamma_s, gamma_r)`: each planet's sun and ring mesh phase behind planet 1's, as
        fractions of a mesh period in `[0, 1)` (module docstring)."""
        turns = self.planet_angles / (2 * jnp.pi)
        return jnp.mod(self.sun_teeth * turns, 1.0), jnp.mod(-self.ring_teeth * turns, 1.0)

    def ratio(self, held: str, driving: str) -> float:
        """The speed ratio `omega_driving / omega_driven` with `held` fixed, the third central
        member driven (Willis's relation). `held` and `driving` name two of `"sun"`, `"ring"`
        and `"carrier"`."""
        speeds = self.speeds(held=held, driving=driving, speed=1.0)
        (driven,) = set(MEMBERS) - {held, driving}
        return 1.0 / speeds[driven]

    def speeds(self, *, held: str, driving: str, speed: float) -> dict[str, float]:
        """The absolute speeds of the sun, ring and carrier, the planets' absolute spin
        (`"planet"`) and their spin relative to the carrier (`"planet_relative"`), in the
        units of `speed`, with `held` fixed and `driving` turning at `speed`."""
        for name, value in (("held", held), ("driving", driving)):
            if value not in MEMBERS:
                raise ValueError(f"{name} must be one of {MEMBERS}, got {value!r}")
        if held == driving:
            raise ValueError(f"driving must differ from held, both are {held!r}")
        z_s, z_r = self.sun_teeth, self.ring_teeth
        # Willis: omega_s z_s + omega_r z_r = omega_c (z_s + z_r); solve for the third.
        known = {held: 0.0, driving: float(speed)}
        (free,) = set(MEMBERS) - set(known)
        if free == "sun":
            known["sun"] = (known["carrier"] * (z_s + z_r) - known["ring"] * z_r) / z_s
        elif free == "ring":
            known["ring"] = (known["carrier"] * (z_s + z_r) - known["sun"] * z_s) / z_r
        else:
            known["carrier"] = (known["sun"] * z_s + known["ring"] * z_r) / (z_s + z_r)
        relative = -(z_s / self.planet_teeth) * (known["sun"] - known["carrier"])
        return {
            **{name: known[name] for name in MEMBERS},
            "planet": known["carrier"] + relative,
            "planet_relative": relative,
        }

    def mesh_frequency(self, *, held: str, driving: str, speed: float) -> float:
        """The mesh frequency, Hz, for `speed` in rpm: `z_s |n_s - n_c| / 60`."""
        n = self.speeds(held=held, driving=driving, speed=speed)
        return self.sun_teeth * abs(n["sun"] - n["carrier"]) / 60
