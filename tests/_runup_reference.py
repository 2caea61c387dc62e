"""The linear run-up case and its analytic steady state, shared by tests/test_runup.py and
benchmarks/bench_runup.py (which puts this folder on its path).

The zhang2025_v0 pair without backlash, with a constant mesh stiffness (a 25th of the
TVMS mean, which puts the mesh mode at 1.85 kHz) and a first error harmonic of 1 um: a
linear system forced at mesh order 1 only, whose steady state at each speed is
`(K - w^2 M + i w C) q = g (k + i w c) a` (the error `a sin(w t)` enters the mesh force
as `-k e - c e'`, so it forces the train along `g`).
"""

import equinox as eqx
import numpy as np

import jaxgear as jg


ERROR = 1e-6
"""The first error harmonic of the linear pair, m."""


def linear_pair(preset: str = "zhang2025_v0"):
    """`(train, resonance, f_r, zeta)`: the linear pair as a one-mesh train, the speed
    (rpm) where mesh order 1 meets its mesh mode, that mode's frequency (Hz) and damping
    ratio."""
    model = jg.dynamics_from_config(
        jg.load_config(preset, overrides=["backlash=0", f"error_amplitude={ERROR}"])
    )
    train = jg.GearTrain.from_pair(model)
    k = train.meshes[0].stiffness.mean / 25
    train = eqx.tree_at(lambda t: t.meshes[0].stiffness, train, jg.ConstantMeshStiffness(k))
    m = jg.modes(train)
    j = int(np.argmax(np.asarray(m.mesh_energy_share)))
    f_r = float(m.frequencies[j])
    return train, 60 * f_r / 21, f_r, float(m.damping_ratios[j])


def steady_state(train, speeds, housing_mass: float = 20.0) -> dict[str, np.ndarray]:
    """The analytic order-1 amplitudes of the linear pair at `speeds` (rpm), SI, by
    output: `"dte"` `(speed,)`, `"bearing_force"` `(speed, 2 * body)` (`|(k_b + i w c_b)
    q_b|` of each translation, `y` and `z` of each body) and `"acceleration"` `(speed,)`
    (their line-of-action sum over `housing_mass`)."""
    mass, damping, stiffness = (np.asarray(a) for a in train.linear_matrices())
    g = np.asarray(train.mesh_directions())[0]
    k = float(train.meshes[0].stiffness.mean)
    c = float(train.mesh_damping_coefficients()[0])
    k_s, c_s = (np.asarray(a)[: 2 * train.n_bodies] for a in train.support_matrices())
    dte, bearing, acceleration = [], [], []
    for n in np.asarray(speeds):
        w = 2 * np.pi * 21 * n / 60
        q = np.linalg.solve(stiffness - w**2 * mass + 1j * w * damping, g * (k + 1j * w * c))
        force = (k_s + 1j * w * c_s) * q[: k_s.size] * ERROR
        dte.append(abs(g @ q - 1) * ERROR)
        bearing.append(np.abs(force))
        acceleration.append(abs(np.sum(force[0::2])) / housing_mass)
    return {
        "dte": np.asarray(dte),
        "bearing_force": np.asarray(bearing),
        "acceleration": np.asarray(acceleration),
    }
