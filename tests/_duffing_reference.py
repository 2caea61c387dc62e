"""The harmonically forced Duffing oscillator and its one-term harmonic balance (a closed
form), the reference of the continuation, harmonic-balance and attractor tests; and the two-well
Duffing oscillator, whose period-1 orbit period-doubles."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from jaxgear import ForcedFamily


class Duffing(eqx.Module):
    """x'' + 2 zeta x' + x + alpha x^3 = force cos(drive t)."""

    drive: jax.Array
    alpha: jax.Array
    zeta: jax.Array
    force: jax.Array

    def __call__(self, t, u, args):
        x, v = u[0], u[1]
        a = -2 * self.zeta * v - x - self.alpha * x**3 + self.force * jnp.cos(self.drive * t)
        return jnp.stack([v, a])


class TwoWellDuffing(eqx.Module):
    """x'' + 0.3 x' - x + x^3 = gamma cos(1.2 t), as in tests/test_periodic.py."""

    gamma: jax.Array

    def __call__(self, t, u, args):
        x, v = u[0], u[1]
        return jnp.stack([v, -0.3 * v + x - x**3 + self.gamma * jnp.cos(1.2 * t)])


def _gamma(f):
    return f.gamma


def two_well_family(gamma=0.2):
    """`TwoWellDuffing` in its forcing amplitude `gamma`."""
    return ForcedFamily(TwoWellDuffing(jnp.asarray(gamma)), where=_gamma, period=2 * np.pi / 1.2)


def _drive(f):
    return f.drive


def _period(f):
    return 2 * jnp.pi / f.drive


ZETA, FORCE = 0.01, 0.015


def duffing_family(alpha, zeta=ZETA, force=FORCE):
    vf = Duffing(*(jnp.asarray(v) for v in (0.8, alpha, zeta, force)))
    return ForcedFamily(vf, where=_drive, period=_period)


def harmonic_balance_drive(amplitude, alpha, zeta=ZETA, force=FORCE):
    """The one-term harmonic balance of `Duffing`, x = A cos(w t - phi):
    `[(1 - w^2 + 3/4 alpha A^2)^2 + (2 zeta w)^2] A^2 = force^2`, solved for `w^2` (a
    quadratic): the lower and upper drive frequency at amplitude `A` (NaN where none)."""
    a = np.asarray(amplitude, float)
    k = 1 + 0.75 * alpha * a**2
    b = k - 2 * zeta**2
    disc = b**2 - k**2 + force**2 / a**2
    root = np.sqrt(np.where(disc >= 0, disc, np.nan))
    low = np.where(b - root >= 0, b - root, np.nan)
    return np.sqrt(low), np.sqrt(b + root)


def harmonic_balance_folds(alpha, zeta=ZETA, force=FORCE):
    """The drive frequencies of the folds of the harmonic-balance curve: the extrema of
    `w(A)` on its two roots, refined by a bounded scalar search."""
    from scipy.optimize import minimize_scalar

    amplitudes = np.linspace(1e-3, force / (2 * zeta), 40001)[1:-1]
    folds = []
    for which in (0, 1):
        w = harmonic_balance_drive(amplitudes, alpha, zeta, force)[which]
        ok = np.isfinite(w)
        a, w = amplitudes[ok], w[ok]
        d = np.diff(w)
        for i in np.nonzero(np.sign(d[1:]) != np.sign(d[:-1]))[0]:
            sign = 1.0 if d[i] > 0 else -1.0  # a maximum of w where it rises before
            result = minimize_scalar(
                lambda x, sign=sign, which=which: (
                    -sign * harmonic_balance_drive(x, alpha, zeta, force)[which]
                ),
                bounds=(a[i], a[i + 2]),
                method="bounded",
                options={"xatol": 1e-12},
            )
            folds.append(float(harmonic_balance_drive(result.x, alpha, zeta, force)[which]))
    return sorted(folds)
