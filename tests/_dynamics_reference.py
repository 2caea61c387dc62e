"""An independent numpy statement of the 6-DOF model (docs/model.md), for
SciPy reference solutions; shared by the dynamics tests. It re-derives the geometry from
the formulas of docs/model.md and never calls the model code."""

from __future__ import annotations

import copy
import functools
import math

import jax.numpy as jnp
import numpy as np

from jaxgear._config._pair_config import gear_pair_from_config, load_config
from jaxgear._stiffness._fourier import FourierSeries


def hand_stiffness(mean=6e8, cos=(5e7, 1e7), sin=(2e7, 0.0)) -> FourierSeries:
    """A mesh stiffness built by hand (N/m), independent of the TVMS code."""
    return FourierSeries(
        jnp.asarray(mean), jnp.asarray(cos), jnp.asarray(sin), jnp.asarray(jnp.nan)
    )


@functools.lru_cache(maxsize=1)
def preset_config():
    return load_config("zhang2025_v0")


@functools.lru_cache(maxsize=1)
def preset_pair():
    return gear_pair_from_config(preset_config())


def solid_disc_config():
    """The preset without its inertias: solid discs at the pitch radius, as in the
    independent float64 study of this model (a copy; the cached preset stays as it is)."""
    cfg = copy.deepcopy(preset_config())
    for gear in ("pinion", "gear"):
        cfg[gear].pop("inertia", None)
    return cfg


def solid_disc_pair():
    """The preset pair with solid-disc inertias (`solid_disc_config`)."""
    return gear_pair_from_config(solid_disc_config())


class NumpyModel:
    """The equations of docs/model.md in SI, numpy only.

    `dead_zone`: "exact" or a smoothing width (m). `gated`: mesh damping only in contact.
    """

    def __init__(
        self,
        cfg,
        *,
        k_mean,
        k_cos,
        k_sin,
        speed,
        torque,
        backlash,
        xi_m,
        error_amplitudes,
        error_phases,
        error_mean,
        bearing_k,
        bearing_zeta,
        dead_zone="exact",
        gated=False,
    ):
        p, g = cfg["pinion"], cfg["gear"]
        m_n, alpha_n, beta = cfg["normal_module"], cfg["normal_pressure_angle"], cfg["helix_angle"]
        m_t = m_n / math.cos(beta)
        alpha_t = math.atan(math.tan(alpha_n) / math.cos(beta))
        r1, r2 = p["teeth"] * m_t / 2, g["teeth"] * m_t / 2
        self.rb1, self.rb2 = r1 * math.cos(alpha_t), r2 * math.cos(alpha_t)
        self.beta_b = math.asin(math.sin(beta) * math.cos(alpha_n))
        self.m1, self.m2 = p["mass"], g["mass"]
        i1 = p.get("inertia", 0.5 * self.m1 * r1**2)
        i2 = g.get("inertia", 0.5 * self.m2 * r2**2)
        self.me = i1 * i2 / (i1 * self.rb2**2 + i2 * self.rb1**2)
        self.k_mean, self.k_cos, self.k_sin = k_mean, np.asarray(k_cos), np.asarray(k_sin)
        self.omega_m = 2 * math.pi * p["teeth"] * speed / 60
        self.load = torque / self.rb1
        self.b = backlash
        self.cm = 2 * xi_m * math.sqrt(k_mean * self.me)
        self.e_amp, self.e_phase, self.e0 = (
            np.asarray(error_amplitudes),
            np.asarray(error_phases),
            error_mean,
        )
        self.kb = np.asarray(bearing_k, float)
        masses = np.array([self.m1, self.m1, self.m2, self.m2])
        self.cb = 2 * bearing_zeta * np.sqrt(self.kb * masses)
        self.mass = np.array([self.m1, self.m1, self.m2, self.m2, self.me])
        c, s = math.cos(self.beta_b), math.sin(self.beta_b)
        self.g = np.array([c, s, -c, -s, c])
        self.dead_zone, self.gated = dead_zone, gated

    def stiffness(self, t):
        k = np.arange(1, len(self.k_cos) + 1)
        a = k * self.omega_m * t
        return self.k_mean + np.sum(self.k_cos * np.cos(a) + self.k_sin * np.sin(a))

    def error(self, t):
        i = np.arange(1, len(self.e_amp) + 1)
        a = i * self.omega_m * t + self.e_phase
        return self.e0 + np.sum(self.e_amp * np.sin(a)), np.sum(
            self.e_amp * i * self.omega_m * np.cos(a)
        )

    def f(self, d):
        b = self.b
        if self.dead_zone == "exact":
            return d - b if d > b else (d + b if d < -b else 0.0)
        w = self.dead_zone
        sp = lambda u: np.logaddexp(0.0, u)
        return w * (sp((d - b) / w) - sp((-d - b) / w))

    def gate(self, d):
        if self.dead_zone == "exact":
            return float(abs(d) > self.b)
        w = self.dead_zone
        sig = lambda u: 0.5 * (1 + np.tanh(u / 2))
        return sig((d - self.b) / w) + sig((-d - self.b) / w)

    def force(self, t, y):
        e, de = self.error(t)
        d = self.g @ y[:5] - e
        dd = self.g @ y[5:] - de
        damping = self.cm * dd * (self.gate(d) if self.gated else 1.0)
        return d, damping + self.stiffness(t) * self.f(d)

    def rhs(self, t, y):
        _, force = self.force(t, y)
        q, v = y[:5], y[5:]
        acc = -self.g * force
        acc[:4] += -self.kb * q[:4] - self.cb * v[:4]
        acc[4] += self.load
        return np.concatenate([v, acc / self.mass])


def numpy_model_like(model, cfg) -> NumpyModel:
    """A `NumpyModel` with the parameter values of a `HelicalPairDynamics`."""
    amplitudes = np.concatenate(
        [[float(model.error_amplitude)], np.asarray(model.error_harmonics).ravel()]
    )
    phases = np.asarray(model.error_phases).ravel()
    if phases.size == 0:
        phases = np.zeros_like(amplitudes)
    return NumpyModel(
        cfg,
        k_mean=float(model.stiffness.mean),
        k_cos=np.asarray(model.stiffness.cos),
        k_sin=np.asarray(model.stiffness.sin),
        speed=float(model.speed),
        torque=float(model.torque),
        backlash=float(model.backlash),
        xi_m=float(model.mesh_damping_ratio),
        error_amplitudes=amplitudes,
        error_phases=phases,
        error_mean=float(model.error_mean),
        bearing_k=np.asarray(model.bearing_stiffness),
        bearing_zeta=float(model.bearing_damping_ratio),
        dead_zone="exact" if model.dead_zone == "exact" else float(model.smoothing_width),
        gated=model.mesh_damping == "contact",
    )


def scipy_solve(ref: NumpyModel, y0, ts, rtol=1e-10):
    """SciPy DOP853 solution at `ts` (s), absolute tolerance scaled to 1e-6 m states."""
    from scipy.integrate import solve_ivp

    omega = math.sqrt(ref.k_mean / ref.me)
    atol = np.concatenate([np.full(5, 1e-6), np.full(5, 1e-6 * omega)]) * 1e-12
    sol = solve_ivp(
        ref.rhs, (ts[0], ts[-1]), np.asarray(y0), method="DOP853", t_eval=ts, rtol=rtol, atol=atol
    )
    assert sol.success, sol.message
    return sol.y.T


@functools.lru_cache(maxsize=1)
def preset_model():
    """The zhang2025 preset model with its TVMS (computed once per test session)."""
    from jaxgear._config._dynamics_config import dynamics_from_config

    return dynamics_from_config(preset_config())
