"""The dynamics of an epicyclic stage: `simulate` against a SciPy float64 solution of the
equations written here in NumPy, the static load against the torque, and the phasing rules
measured on the periodic steady state (shooting): harmonic `l` of the ring's mesh forces gives
a net torque only when `l z_s / N` is an integer and a net force only when `(l z_s +- 1) / N`
is (Parker and Lin 2004, J. Mech. Des. 126, 365)."""

import functools

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.integrate
from helpers import assert_first_rates_are_velocities, fixed_horizon, stage_member

import jaxgear as jg
from jaxgear._solve._periodic import periodic_response
from jaxgear._sweep._continuation import ContinuationOptions, continue_response
from jaxgear.planetary import (
    EpicyclicGeometry,
    PlanetaryDynamics,
    equally_spaced,
    housing_signal,
    planetary_stage,
)


def _fourier(mean, c1, c2):
    return jg.FourierMeshStiffness(
        jg.FourierSeries(
            jnp.asarray(mean), jnp.asarray([c1, c2]), jnp.asarray([0.0, 0.3 * c1]), jnp.asarray(0.0)
        )
    )


def _model(z_s, z_p, z_r, planets, **options):
    """A small stage: ring held and carrier on its output shaft (torsional supports 1e9 N/m
    at 50 mm), stiffness with two harmonics (10 % and 2.5 %), 2000 rpm, 50 N m."""
    geometry = EpicyclicGeometry(z_s, z_p, z_r, 1.5e-3, np.radians(20.0), equally_spaced(planets))
    stage = planetary_stage(
        carrier=stage_member(3.0, 2.0, 1e8, 1e9),
        ring=stage_member(2.0, 2.5, 1e8, 1e9),
        sun=stage_member(0.5, 0.3, 1e8),
        planet=stage_member(0.3, 0.2, 1e8),
        sun_mesh_stiffness=4e8,
        ring_mesh_stiffness=5e8,
        geometry=geometry,
    )
    return PlanetaryDynamics(
        stage,
        geometry,
        _fourier(4e8, 4e7, 1e7),
        _fourier(5e8, 5e7, 1e7),
        **{"speed": 2000.0, "torque": 50.0, "backlash": 10e-6, "ring_phase": 0.3, **options},
    )


def test_the_stages_first_rates_are_its_velocities():
    assert_first_rates_are_velocities(_model(31, 23, 77, 3), seed=2)


def _numpy_field(model):
    """`y' = F(t, y)` in SI, written from the module docstring's equations with NumPy: the
    stage's matrices, the mesh rows, the smoothed dead zone (softplus), phased Fourier
    stiffness and the bearing damping `2 zeta sqrt(k m)` on every bearing spring."""
    stage = model.linear_stage()
    mats = stage.matrices()
    m = np.diag(np.asarray(mats.mass))
    rows = np.stack([np.asarray(mesh.row(stage)) for mesh in stage.meshes()])
    omega = float(model.carrier_speed())
    c_b = np.zeros_like(np.asarray(mats.bearing))
    for element in stage.bearings():
        k, a = (np.asarray(x) for x in element.springs(stage))
        mass = np.asarray(element.masses(stage))
        c_b += (a.T * (2 * 0.03 * np.sqrt(k * mass))) @ a
    damping = c_b + omega * np.asarray(mats.gyroscopic)
    stiffness = np.asarray(mats.bearing) - omega**2 * np.asarray(mats.centripetal)
    n = stage.n_planets
    gamma_s, gamma_r = (np.asarray(g) for g in model.geometry.mesh_phases())
    offset = np.r_[-gamma_s, -gamma_r - 0.3]
    f_mesh = float(model.mesh_frequency)
    means = np.r_[np.full(n, 4e8), np.full(n, 5e8)]
    amp1, amp2 = 0.1 * means, np.full(2 * n, 1e7)  # as `_model` builds them

    def rotational_mass(member):  # I / r^2 at the base radius the geometry gives
        return np.asarray(member.inertia / member.radius**2).ravel()[0]

    m_p, m_s, m_r = (rotational_mass(x) for x in (stage.planets, stage.sun, stage.ring))
    m_e = np.r_[np.full(n, m_s * m_p / (m_s + m_p)), np.full(n, m_r * m_p / (m_r + m_p))]
    c_m = 2 * 0.05 * np.sqrt(means * m_e)
    load = np.zeros(stage.n_dofs)
    load[8] = 50.0 / float(stage.sun.radius)
    b, eps = 10e-6, 1e-7

    def softplus(x):
        return np.maximum(x, 0) + np.log1p(np.exp(-np.abs(x)))

    def field(t, y):
        q, dq = y[: stage.n_dofs], y[stage.n_dofs :]
        phase = 2 * np.pi * (f_mesh * t + offset)
        k = means + amp1 * np.cos(phase) + amp2 * np.cos(2 * phase) + 0.3 * amp1 * np.sin(2 * phase)
        delta = rows @ q
        f = eps * (softplus((delta - b) / eps) - softplus((-delta - b) / eps))
        force = k * f + c_m * (rows @ dq)
        acc = (load - damping @ dq - stiffness @ q - rows.T @ force) / m
        return np.r_[dq, acc]

    return field


@pytest.mark.claim(
    "the response of a planetary stage",
    reference="SciPy's DOP853 (rtol 1e-11) on the same equations written with NumPy",
    tolerance="1e-6 of the motion",
)
def test_simulate_matches_a_scipy_float64_solution():
    model = _model(31, 23, 77, 3)
    y0 = np.array(model.static_equilibrium())
    y0[18 + 9] += 1e-3  # the first planet's radial velocity, m/s: a free vibration
    period = float(model.mesh_period)
    ts = np.linspace(0.0, 6 * period, 13)
    ours = np.asarray(jg.integrate(model, y0, ts))
    ref = scipy.integrate.solve_ivp(
        _numpy_field(model), (0, ts[-1]), y0, method="DOP853", t_eval=ts, rtol=1e-11, atol=1e-16
    )
    n = model.stage.n_dofs
    scale = np.abs(ref.y[:n] - y0[:n, None]).max()
    assert scale > 1e-8  # it moved
    # measured 1.6e-8 of the motion
    np.testing.assert_allclose(ours[:, :n], ref.y[:n].T, atol=1e-6 * scale, rtol=0)


def test_static_load_is_the_torque_shared_by_the_planets():
    model = _model(31, 23, 77, 3)
    y0 = model.static_equilibrium()
    system = model.nondimensional()
    _, force = system.mesh(0.0, system.to_nondimensional(y0))
    force = np.asarray(force) * float(system.length_scale)  # N
    sun = float(model.stage.sun.radius)
    # the mean stiffness: the static solve's forces, recomputed at the mean, are T / (N r_s)
    stage = model.linear_stage()
    rows = np.stack([np.asarray(m.row(stage)) for m in stage.meshes()])
    delta = rows @ np.asarray(y0)[: stage.n_dofs]
    mean_forces = np.r_[np.full(3, 4e8), np.full(3, 5e8)] * (delta - 10e-6)
    np.testing.assert_allclose(mean_forces, 50.0 / (3 * sun), rtol=1e-6)
    assert force.shape == (6,)


@functools.lru_cache(maxsize=1)
def _sequential_orbit():
    """The steady state of the z_s = 29, N = 4 stage (shared by two tests), shot from the
    static equilibrium (Newton converges from there: the teeth stay in contact)."""
    model = _model(29, 23, 75, 4)
    return model, periodic_response(model, transient_periods=0, samples=32)


def _ring_harmonics(model, orbit):
    """Net torque and net force of harmonic l = 1, ..., 4 of the ring's mesh forces over N
    times the first planet's, on the periodic steady state `orbit`."""
    assert bool(orbit.successful) and bool(orbit.orbit.stable)
    system = model.nondimensional()
    _, force = system.mesh(orbit.ts * system.time_scale, system.to_nondimensional(orbit.ys).T)
    n = model.stage.n_planets
    ring = np.asarray(force)[n:]
    psi = np.asarray(model.stage.planet_angles)
    line = np.exp(1j * (psi + float(model.stage.ring_pressure_angle) + np.pi / 2))
    torque, net = ring.sum(0), (ring * line[:, None]).sum(0)
    k = np.arange(ring.shape[1])
    out = []
    for harmonic in (1, 2, 3, 4):
        e = np.exp(-2j * np.pi * harmonic * k / ring.shape[1])
        single = abs((ring[0] * e).mean())
        force_l = max(abs((net * e).mean()), abs((np.conj(net) * e).mean()))
        out.append((abs((torque * e).mean()) / (n * single), force_l / (n * single)))
    return out


@pytest.mark.claim(
    "planet mesh phasing cancels or keeps each harmonic at the ring",
    reference="the phasing rules of Parker and Lin (2004), on the shot steady state",
    tolerance="1e-6 of N times one planet's harmonic",
)
def test_phasing_rules_hold_on_the_simulated_steady_state():
    """z_s = 29 with N = 4: harmonics 1 and 3 are sequential (29 +- 1 and 87 +- 1 divisible
    by 4: a net force), harmonic 2 counter-phase (58: neither, planet modes only) and
    harmonic 4 in phase (116: a net torque)."""
    harmonics = _ring_harmonics(*_sequential_orbit())
    for (torque, force), kind in zip(
        harmonics, ("force", "planet", "force", "torque"), strict=True
    ):
        assert torque == pytest.approx(1.0 if kind == "torque" else 0.0, abs=1e-6)
        assert force == pytest.approx(1.0 if kind == "force" else 0.0, abs=1e-6)


def test_a_free_carrier_is_refused_for_the_dynamics():
    model = _model(31, 23, 77, 3)
    free = planetary_stage(
        carrier=stage_member(3.0, 2.0, 1e8, 0.0),
        ring=model.stage.ring,
        sun=model.stage.sun,
        planet=stage_member(0.3, 0.2, 1e8),
        sun_mesh_stiffness=4e8,
        ring_mesh_stiffness=5e8,
        geometry=model.geometry,
    )
    with pytest.raises(ValueError, match="carrier.torsional_stiffness must be > 0"):
        PlanetaryDynamics(
            free,
            model.geometry,
            model.sun_stiffness,
            model.ring_stiffness,
            speed=2000.0,
            torque=50.0,
        )


@pytest.mark.claim(
    "a planetary stage's speed sweep",
    reference="simulate at each speed, on the same horizon",
    tolerance="1e-6 of the largest sample",
)
def test_speed_sweep_equals_simulate_point_by_point():
    """The sweep's queue engine on the stage (through the one model interface): each
    point's Poincare samples of the sun's rotation and each mesh force equal `simulate` at
    that speed; the dataset keeps one value a mesh. (The Lyapunov run on the stage is the
    slow test's, which compares the engines.)"""
    model = _model(31, 23, 77, 3)
    speeds = np.array([1500.0, 2000.0, 2600.0])
    kw = dict(transient_periods=30, kept_periods=6, samples_per_period=16)
    ds = jg.sweep(
        model,
        "speed",
        speeds,
        outputs=("s_u", "mesh_force"),
        lyapunov_periods=0,
        max_period=2,
        horizon=fixed_horizon(**kw),
    )
    assert ds.poincare_mesh_force.dims == ("speed", "poincare_sample", "mesh")
    assert ds.sizes["mesh"] == 6
    for k, speed in enumerate(speeds):
        point = eqx.tree_at(lambda m: m.speed, model, jnp.asarray(speed))
        r = jg.simulate(point, **kw)
        u_s = np.asarray(r.poincare_ys)[:, model.state_names().index("s_u")]
        scale = np.abs(u_s).max()
        np.testing.assert_allclose(ds.poincare_s_u.values[k], u_s, atol=1e-6 * scale, rtol=0)
        system = point.nondimensional()
        _, force = system.mesh(
            r.poincare_ts * system.time_scale, system.to_nondimensional(r.poincare_ys).T
        )
        force = np.asarray(force).T * float(system.force_scale)
        np.testing.assert_allclose(ds.poincare_mesh_force.values[k], force, rtol=1e-6)


@pytest.mark.slow(
    repeats="test_planetary_dynamics.py::test_speed_sweep_equals_simulate_point_by_point"
)
def test_speed_sweep_engines_agree_on_the_stage():
    """The vmap (diffrax) engine gives the queue engine's sweep of the stage: samples to
    1e-9 of their largest, the same Lyapunov exponents to 1e-6."""
    model = _model(31, 23, 77, 3)
    speeds = np.array([1500.0, 2000.0, 2600.0])
    kw = dict(
        horizon=jg.Horizon(jg.FixedTransient(30), kept_periods=6, samples_per_period=16),
        outputs=("s_u",),
        lyapunov_periods=4,
        lyapunov_transient=1,
        max_period=2,
    )
    a = jg.sweep(model, "speed", speeds, engine=jg.Diffrax(), **kw)
    b = jg.sweep(model, "speed", speeds, **kw)
    scale = np.abs(b.poincare_s_u.values).max()
    np.testing.assert_allclose(a.poincare_s_u.values, b.poincare_s_u.values, atol=1e-9 * scale)
    np.testing.assert_allclose(a.lyapunov.values, b.lyapunov.values, rtol=1e-6)


def test_continuation_branch_points_are_orbits_of_the_integrator():
    """A shooting branch of the stage in speed (through the one model interface): each
    point's state comes back to itself after one mesh period of `jaxgear.integrate` (the
    time solver, not the branch's period map) to 1e-7 of the state, its stability code
    agrees with its multipliers, and at its last speed the motion from the static
    equilibrium settles onto it (400 mesh periods of `integrate`)."""
    model = _model(31, 23, 77, 3)
    # steps of 0.3-0.4 of the range; Newton to 1e-10 (the default 1e-8 is the check's scale)
    options = ContinuationOptions(
        step=0.3, max_step=0.4, max_points=5, samples=0, rtol=1e-10, atol=1e-11
    )
    branch = continue_response(model, "speed", 1800.0, 2300.0, transient_periods=0, options=options)
    speeds = np.asarray(branch.parameter)
    assert speeds[0] == 1800.0 and len(speeds) >= 3
    radius = np.abs(np.asarray(branch.multipliers)).max(axis=-1)
    np.testing.assert_array_equal(np.asarray(branch.stability_code) == 0, radius < 1 - 1e-3)
    for k in range(len(speeds)):
        point = eqx.tree_at(lambda m: m.speed, model, jnp.asarray(speeds[k]))
        state = np.asarray(branch.state[k])
        after = np.asarray(jg.integrate(point, state, np.array([0.0, float(point.mesh_period)])))
        np.testing.assert_allclose(after[-1], state, atol=1e-7 * np.abs(state).max(), rtol=0)
    last = eqx.tree_at(lambda m: m.speed, model, jnp.asarray(speeds[-1]))
    window = np.array([0.0, 400 * float(last.mesh_period)])  # the shape integrated above
    settled = np.asarray(jg.integrate(last, last.static_equilibrium(), window))[-1]
    np.testing.assert_allclose(settled, branch.state[-1], atol=1e-4 * np.abs(settled).max(), rtol=0)


@pytest.mark.claim(
    "the sidebands a housing sensor sees on a planetary stage",
    reference="McFadden and Smith (1985): the lines of a mesh harmonic lie at multiples of N "
    "carrier orders, the strongest the one the phasing allows nearest the mesh frequency",
    tolerance="1e-6 of the strongest line",
)
def test_housing_sensor_sees_the_mcfadden_smith_sidebands():
    """z_r = 75, N = 4: the mesh frequency (75 carrier orders) is missing; about it only
    multiples of 4 carry power, and the strongest is 76 (planet n's harmonic 1 lags by
    29 n / 4 cycles, which puts the lines at 75 + k with k = 1 mod 4)."""
    model, orbit = _sequential_orbit()
    n = orbit.ts.shape[0]  # samples over one mesh period
    z_r = model.geometry.ring_teeth
    ts = np.arange(z_r * n) * float(model.mesh_period) / n  # one carrier revolution
    ys = np.tile(np.asarray(orbit.ys), (z_r, 1))
    signal = np.asarray(housing_signal(model, ts, ys))
    spectrum = np.abs(np.fft.rfft(signal)) / signal.size  # line c: c carrier orders
    near = np.arange(z_r - 12, z_r + 13)
    strongest = spectrum[near].max()
    assert near[np.argmax(spectrum[near])] == 76
    off = near[near % 4 != 0]
    assert spectrum[off].max() < 1e-6 * strongest
    assert spectrum[z_r] < 1e-6 * strongest


@pytest.mark.slow(repeats="test_hybrid.py::test_a_trains_shot_points_are_its_sweeps_orbits")
def test_a_hybrid_diagram_of_the_stage_shoots_the_sweeps_orbits():
    """The hybrid diagram takes the stage through the same model interface: over
    1,500-2,600 rpm (7 speeds, every 3rd coarse) its 4 shot points equal the brute-force
    sweep's orbits there, the sun's rotation and each mesh's DTE to 1e-9 of their largest."""
    model = _model(31, 23, 77, 3)
    speeds = np.linspace(1500.0, 2600.0, 7)
    kw = dict(
        outputs=("s_u", "dte"),
        horizon=jg.Horizon(jg.FixedTransient(400), kept_periods=6, samples_per_period=16),
        lyapunov_periods=0,
        max_period=2,
        chunk_size=4,
        engine=jg.Queue(lanes=4),
    )
    hybrid = jg.hybrid_diagram(model, "speed", speeds, every=3, batch=4, **kw)
    shot = hybrid["method"].values == 1
    np.testing.assert_array_equal(np.flatnonzero(shot), [1, 2, 4, 5])
    brute = jg.sweep(model, "speed", speeds, **kw)
    assert np.all(brute["motion"].values[shot] == 1)
    assert hybrid["poincare_dte"].dims == ("speed", "poincare_sample", "mesh")
    for key in ("poincare_s_u", "poincare_dte", "dte_rms"):
        scale = np.abs(brute[key].values).max()
        np.testing.assert_allclose(
            hybrid[key].values[shot], brute[key].values[shot], atol=1e-9 * scale, err_msg=key
        )
