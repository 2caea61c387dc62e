"""The gear-train core: the one-mesh train is the pair; a spur pair's exact stiffness and
its response against SciPy stopping at every jump; the two-stage reducer against an
independent eigensolution, energy balance and the analytic linear steady state; vmap
equals a loop; no retracing; a CSV stiffness round trip; train files and paths."""

import functools
import json
import math

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.linalg
from _dynamics_reference import numpy_model_like, preset_model
from scipy.integrate import solve_ivp

import jaxgear as jg
from jaxgear._config._train_config import load_train_config, train_from_config
from jaxgear._dynamics._contact import ExactDeadZone
from jaxgear._dynamics._train import GearTrain, train_modes
from jaxgear._solve._simulate import simulate
from jaxgear._stiffness._mesh_stiffness import (
    ConstantMeshStiffness,
    SliceMeshStiffness,
    TabulatedMeshStiffness,
)


@functools.lru_cache(maxsize=1)
def ev_train() -> GearTrain:
    return train_from_config(load_train_config("ev_reducer_2stage"))


def _pair_at(speed):
    return eqx.tree_at(lambda m: m.speed, preset_model(), jnp.asarray(speed))


# --- the single pair as a one-mesh train ---


def test_one_mesh_train_has_the_pairs_vector_field_equilibrium_and_modes():
    model = preset_model()
    train = GearTrain.from_pair(model)
    assert train.state_names() == jg.STATE_NAMES
    a, b = model.nondimensional(), train.nondimensional()
    rng = np.random.default_rng(1)
    for _ in range(4):
        u, v = (jnp.asarray(rng.normal(size=10) * 5) for _ in range(2))
        tau = float(rng.uniform(0, 100))
        np.testing.assert_allclose(b(tau, u), a(tau, u), rtol=1e-15, atol=1e-15)
        for x, y in zip(b.linearised(tau, u, v), a.linearised(tau, u, v), strict=True):
            np.testing.assert_allclose(x, y, rtol=1e-15, atol=1e-15)
    np.testing.assert_array_equal(train.static_equilibrium(), model.static_equilibrium())
    np.testing.assert_allclose(
        train_modes(train).frequencies, jg.modes(model).frequencies, rtol=1e-12
    )
    assert float(train.mesh_period) == float(model.mesh_period)


@pytest.mark.claim(
    "the single pair is a one-mesh train with the same response",
    reference="the pair's own model (HelicalPairDynamics), integrated separately",
    tolerance="1e-10 of the largest displacement",
)
def test_one_mesh_train_response_equals_the_pairs():
    """With fixed steps the two agree to roundoff at 10,000 rpm. With adaptive steps the
    last-bit differences of compiled sums (fused multiply-adds placed differently) can flip
    a step-size decision, so at a period-1 speed they agree to the solver's tolerance."""
    fixed = dict(
        transient_periods=20, kept_periods=10, stepsize_controller=diffrax.ConstantStepSize()
    )
    model = _pair_at(10000.0)
    a, b = simulate(model, **fixed), simulate(GearTrain.from_pair(model), **fixed)
    scale = float(jnp.max(jnp.abs(a.ys[:, :5])))
    np.testing.assert_allclose(b.ys[:, :5], a.ys[:, :5], rtol=0, atol=1e-10 * scale)
    model = _pair_at(3000.0)
    kw = dict(transient_periods=100, kept_periods=20)
    a, b = simulate(model, **kw), simulate(GearTrain.from_pair(model), **kw)
    scale = float(jnp.max(jnp.abs(a.poincare_ys[:, :5])))
    np.testing.assert_allclose(b.poincare_ys[:, :5], a.poincare_ys[:, :5], atol=1e-6 * scale)


# --- a spur pair: exact piecewise stiffness ---


@functools.lru_cache(maxsize=1)
def spur_pair():
    cfg = jg.load_config("zhang2025_v0", overrides=["helix_angle=0"])
    return cfg, jg.gear_pair_from_config(cfg)


def test_spur_slice_stiffness_keeps_its_jumps_without_overshoot():
    _, pair = spur_pair()
    model = SliceMeshStiffness.from_pair(pair, n_nodes=16)
    kinks = np.asarray(model.jump_phases())
    phase = jnp.linspace(0.0, 1.0, 3001)[:-1] + 1.234e-7
    exact = jg.mesh_stiffness(pair, phase, direction="normal")
    np.testing.assert_allclose(model(phase), exact, rtol=1e-9)
    assert float(jnp.max(model(phase))) <= 1.001 * float(jnp.max(exact))
    # the fourier series of the same stiffness rings past it (Gibbs)
    fourier = jg.mesh_stiffness_series(pair, n_harmonics=24, direction="normal")
    assert float(jnp.max(fourier(phase))) > 1.003 * float(jnp.max(exact))
    # both sides of the single/double contact jump are held
    jump = float(kinks[2])
    sides = jnp.asarray([jump - 1e-9, jump + 1e-9])
    np.testing.assert_allclose(
        model(sides), jg.mesh_stiffness(pair, sides, direction="normal"), rtol=1e-8
    )
    assert abs(float(model(sides)[1] - model(sides)[0])) > 0.2 * float(model.mean)


@pytest.mark.claim(
    "the response of a gear pair through the jumps of its exact slice stiffness",
    reference="SciPy's DOP853 (rtol 1e-12), stopped and restarted at every stiffness jump, "
    "on the same equations written with NumPy",
    tolerance="1e-8 of the largest displacement",
)
def test_spur_response_matches_scipy_stopping_at_every_jump():
    cfg, pair = spur_pair()
    cfg = {**cfg, "speed": 3000.0}
    from jaxgear._config._dynamics_config import dynamics_from_config

    pair_model = dynamics_from_config(cfg)
    train = GearTrain.from_pair(pair_model)
    slice_model = SliceMeshStiffness.from_pair(pair, n_nodes=24)
    train = eqx.tree_at(lambda t: t.meshes[0].stiffness, train, slice_model)
    n_periods = 12
    controller = diffrax.PIDController(rtol=1e-11, atol=1e-13)
    r = simulate(
        train,
        transient_periods=0,
        kept_periods=n_periods,
        samples_per_period=4,
        stepsize_controller=controller,
    )
    # SciPy: the same equations in numpy (tests/_dynamics_reference.py) with the exact TVMS,
    # integrated piece by piece between the jump times, each piece on its own side
    ref = numpy_model_like(pair_model, cfg)
    exact = jax.jit(lambda p: jg.mesh_stiffness(pair, p, direction="normal"))
    f_mesh = float(pair_model.mesh_frequency)
    kinks = np.unique(np.asarray(slice_model.jump_phases()))
    jumps = np.sort((np.arange(n_periods + 1)[:, None] + kinks[None, :]).ravel()) / f_mesh
    ts = np.asarray(r.ts)
    edges = np.unique(np.concatenate([[0.0], jumps[jumps < ts[-1]], [ts[-1]]]))
    y = np.asarray(pair_model.static_equilibrium())
    out = {}
    omega = math.sqrt(ref.k_mean / ref.me)
    atol = np.concatenate([np.full(5, 1e-6), np.full(5, 1e-6 * omega)]) * 1e-13
    for t0, t1 in zip(edges[:-1], edges[1:], strict=True):

        def stiffness(t, t0=t0, t1=t1):
            # the side of this piece: never the value across a jump at its ends
            margin = 1e-9 * (t1 - t0)
            return float(exact(min(max(t, t0 + margin), t1 - margin) * f_mesh))

        ref.stiffness = stiffness
        inside = ts[(ts >= t0) & (ts <= t1)]
        sol = solve_ivp(
            ref.rhs,
            (t0, t1),
            y,
            method="DOP853",
            rtol=1e-12,
            atol=atol,
            t_eval=inside,
            dense_output=False,
        )
        assert sol.success, sol.message
        for t, state in zip(sol.t, sol.y.T, strict=True):
            out[t] = state
        y = (
            sol.y[:, -1]
            if sol.t.size and sol.t[-1] == t1
            else solve_ivp(ref.rhs, (t0, t1), y, method="DOP853", rtol=1e-12, atol=atol).y[:, -1]
        )
    got = np.asarray(r.ys)[:, :5]
    want = np.stack([out[t] for t in ts])[:, :5]
    scale = np.max(np.abs(want))
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-8 * scale)


# --- the two-stage reducer ---


def _full_matrices(train: GearTrain):
    """Mass and stiffness in the body coordinates (y, z, theta per body), written out
    from the parts with the geometry re-derived here (rigid rotation kept)."""
    n = train.n_bodies
    mass = np.zeros((3 * n, 3 * n))
    stiffness = np.zeros((3 * n, 3 * n))
    for i, b in enumerate(train.bodies):
        mass[3 * i, 3 * i] = mass[3 * i + 1, 3 * i + 1] = float(b.mass)
        mass[3 * i + 2, 3 * i + 2] = float(b.inertia)
        stiffness[3 * i, 3 * i], stiffness[3 * i + 1, 3 * i + 1] = np.asarray(b.bearing_stiffness)
    radius = {}
    for m in train.meshes:
        p = m.pair
        mn, an, beta = float(p.normal_module), float(p.normal_pressure_angle), float(p.helix_angle)
        at = math.atan(math.tan(an) / math.cos(beta))
        for body, gear in ((m.driver, p.pinion), (m.driven, p.gear)):
            radius[body] = gear.teeth * mn / math.cos(beta) / 2 * math.cos(at)
        bb = math.asin(math.sin(beta) * math.cos(an))
        g = np.zeros(3 * n)
        a, b = m.driver, m.driven
        g[3 * a], g[3 * b] = math.cos(bb), -math.cos(bb)
        g[3 * a + 1], g[3 * b + 1] = m.hand * math.sin(bb), -m.hand * math.sin(bb)
        g[3 * a + 2], g[3 * b + 2] = radius[a] * math.cos(bb), -radius[b] * math.cos(bb)
        stiffness += float(m.stiffness.mean) * np.outer(g, g)
    for s in train.shafts:
        h = np.zeros(3 * n)
        h[3 * s.a + 2], h[3 * s.b + 2] = 1.0, -1.0
        stiffness += float(s.torsional_stiffness) * np.outer(h, h)
    return mass, stiffness


@pytest.mark.claim(
    "a gear train's natural frequencies",
    reference="SciPy's generalised eigensolution of the mass and stiffness matrices "
    "assembled in body coordinates by the test",
    tolerance="rtol 1e-9",
)
def test_two_stage_modes_equal_the_eigensolution_in_body_coordinates():
    train = ev_train()
    mass, stiffness = _full_matrices(train)
    omega2 = scipy.linalg.eigh(stiffness, mass, eigvals_only=True)
    # one rigid-body rotation (zero), then the train's modes
    assert abs(omega2[0]) < 1e-6 * omega2[1]
    want = np.sqrt(omega2[1:]) / (2 * np.pi)
    np.testing.assert_allclose(train_modes(train).frequencies, want, rtol=1e-9)
    # the overall ratio (65/21) (z4/z3) of the preset's tooth counts, 9.0166
    assert train.n_dof == 11 and float(1 / train.speed_ratios()[-1]) == pytest.approx(9.0166, 1e-4)


def _conservative(train: GearTrain, backlash=2e-6) -> GearTrain:
    """No damping, no error, constant stiffness, exact dead zone."""
    bodies = tuple(
        eqx.tree_at(lambda b: b.bearing_damping_ratio, b, jnp.asarray(0.0)) for b in train.bodies
    )
    meshes = tuple(
        eqx.tree_at(
            lambda m: (m.stiffness, m.damping_ratio, m.error_amplitudes, m.backlash, m.contact),
            m,
            (
                ConstantMeshStiffness(m.stiffness.mean),
                jnp.asarray(0.0),
                jnp.zeros(1),
                jnp.asarray(backlash),
                ExactDeadZone(),
            ),
        )
        for m in train.meshes
    )
    shafts = tuple(
        eqx.tree_at(lambda s: s.damping_ratio, s, jnp.asarray(0.0)) for s in train.shafts
    )
    return eqx.tree_at(lambda t: (t.bodies, t.meshes, t.shafts), train, (bodies, meshes, shafts))


@pytest.mark.claim(
    "an undamped gear train conserves its energy",
    reference="the kinetic plus elastic energy computed with NumPy from the states (an "
    "analytic invariant)",
    tolerance="1e-7 of the largest kinetic energy",
)
def test_two_stage_energy_is_conserved_without_damping():
    train = _conservative(ev_train())
    mass, _, _ = (np.asarray(a) for a in train.linear_matrices())
    k_support = np.asarray(train.support_matrices()[0])
    g = np.asarray(train.mesh_directions())
    km = np.asarray(train.mean_stiffnesses())
    load = np.asarray(train.static_load())
    b = np.asarray([m.backlash for m in train.meshes])
    y0 = np.asarray(train.static_equilibrium()).copy()
    y0[train.n_dof :] = 0.5 * np.sign(np.arange(train.n_dof) % 3 - 1)  # m/s, a kick
    r = simulate(
        train,
        y0,
        transient_periods=0,
        kept_periods=2,
        samples_per_period=200,
        stepsize_controller=diffrax.PIDController(rtol=1e-11, atol=1e-13),
    )
    ys = np.asarray(r.ys)
    q, v = ys[:, : train.n_dof], ys[:, train.n_dof :]
    delta = q @ g.T
    gap = np.maximum(np.abs(delta) - b, 0.0)
    energy = (
        0.5 * np.einsum("ti,ij,tj->t", v, mass, v)
        + 0.5 * np.sum(k_support * q**2, 1)
        + 0.5 * np.sum(km * gap**2, 1)
        - q @ load
    )
    kinetic = 0.5 * np.einsum("ti,ij,tj->t", v, mass, v)
    assert np.max(kinetic) > 1e-4  # it moves
    assert np.max(np.abs(energy - energy[0])) < 1e-7 * np.max(kinetic)
    assert np.any(np.abs(delta) < b[None, :])  # and the teeth separate at some time


@pytest.mark.claim(
    "a gear train's linear limit",
    reference="the analytic harmonic steady state of the linear equations, solved with NumPy",
    tolerance="1e-6 of the dynamic amplitude",
)
def test_two_stage_linear_limit_equals_the_analytic_steady_state():
    train = _conservative(ev_train(), backlash=0.0)
    damped = tuple(
        eqx.tree_at(lambda b: b.bearing_damping_ratio, b, jnp.asarray(0.15)) for b in train.bodies
    )
    meshes = tuple(
        eqx.tree_at(
            lambda m: (m.damping_ratio, m.error_amplitudes), m, (jnp.asarray(0.1), jnp.asarray([a]))
        )
        for m, a in zip(train.meshes, (2e-6, 1e-6), strict=True)
    )
    shafts = tuple(
        eqx.tree_at(lambda s: s.damping_ratio, s, jnp.asarray(0.1)) for s in train.shafts
    )
    train = eqx.tree_at(
        lambda t: (t.bodies, t.meshes, t.shafts, t.speed),
        train,
        (damped, meshes, shafts, jnp.asarray(6000.0)),
    )
    r = simulate(train, transient_periods=3, kept_periods=1, samples_per_period=130)
    mass, damping, stiffness = (np.asarray(a) for a in train.linear_matrices())
    g = np.asarray(train.mesh_directions())
    km, cm = np.asarray(train.mean_stiffnesses()), np.asarray(train.mesh_damping_coefficients())
    q_static = np.asarray(train.static_equilibrium())[: train.n_dof]
    t = np.asarray(r.ts)
    want = np.tile(q_static, (t.size, 1))
    for k, (m, f) in enumerate(zip(train.meshes, np.asarray(train.mesh_frequencies), strict=True)):
        w = 2 * np.pi * f
        amplitude = float(m.error_amplitudes[0])
        z = np.linalg.solve(
            stiffness - w**2 * mass + 1j * w * damping, g[k] * (km[k] + 1j * w * cm[k])
        )
        want += np.imag(np.outer(np.exp(1j * w * t), z * amplitude))
    got = np.asarray(r.ys)[:, : train.n_dof]
    dynamic = np.max(np.abs(want - q_static))
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-6 * dynamic)


# 39 s in CI; test_solve checks the same of the pair
@pytest.mark.slow(repeats="test_train.py::test_one_mesh_train_response_equals_the_pairs")
def test_vmap_equals_a_loop_and_a_new_speed_does_not_retrace():
    train = ev_train()
    speeds = jnp.asarray([6000.0, 9000.0, 12000.0])

    def field(speed):
        t = eqx.tree_at(lambda t: t.speed, train, speed)
        s = t.nondimensional()
        u = s.to_nondimensional(t.static_equilibrium()) + 0.1
        return s(0.3, u)

    batched = jax.vmap(field)(speeds)
    for k, v in enumerate(speeds):
        np.testing.assert_allclose(batched[k], field(v), rtol=1e-14, atol=1e-14)

    @eqx.filter_jit
    @eqx.debug.assert_max_traces(max_traces=1)
    def last_state(t):
        return simulate(
            t, transient_periods=0, kept_periods=1, samples_per_period=65, throw=False
        ).ys[-1]

    for v in (9000.0, 12000.0):
        assert np.all(
            np.isfinite(last_state(eqx.tree_at(lambda t: t.speed, train, jnp.asarray(v))))
        )


def test_csv_stiffness_round_trip_gives_the_same_response(tmp_path):
    model = preset_model()
    table = TabulatedMeshStiffness.sampled(SliceMeshStiffness.from_pair(model.pair), 2048)
    table.to_csv(tmp_path / "k.csv")
    read = TabulatedMeshStiffness.from_csv(tmp_path / "k.csv")
    np.testing.assert_array_equal(read.phase, table.phase)
    np.testing.assert_array_equal(read.stiffness, table.stiffness)
    train = GearTrain.from_pair(_pair_at(3000.0))
    kw = dict(transient_periods=20, kept_periods=5)
    responses = [
        simulate(eqx.tree_at(lambda t: t.meshes[0].stiffness, train, k), **kw).ys
        for k in (table, read, SliceMeshStiffness.from_pair(model.pair))
    ]
    scale = float(jnp.max(jnp.abs(responses[0][:, :5])))
    np.testing.assert_allclose(responses[1], responses[0], rtol=0, atol=1e-8 * scale)
    # and the table (2,048 rows, linear between them) is close to the exact stiffness
    np.testing.assert_allclose(responses[0][:, :5], responses[2][:, :5], atol=1e-4 * scale)


def test_bad_tables_and_train_files_are_refused_naming_the_input(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("phase,stiffness\n0.0,1e8\n0.5,x\n")
    with pytest.raises(ValueError, match="row 2"):
        TabulatedMeshStiffness.from_csv(bad)
    with pytest.raises(ValueError, match="non-decreasing"):
        TabulatedMeshStiffness(jnp.asarray([0.5, 0.1]), jnp.asarray([1e8, 1e8]))
    with pytest.raises(ValueError, match="unknown key 'meshes\\[1\\].backlush'"):
        load_train_config("ev_reducer_2stage", overrides=["meshes[1].backlush=1e-5"])
    with pytest.raises(ValueError, match="the train has 2 meshes"):
        load_train_config("ev_reducer_2stage", overrides=["meshes[2].backlash=1e-5"])
    with pytest.raises(ValueError, match="backlash must be >= 0"):
        train_from_config(
            load_train_config("ev_reducer_2stage", overrides=["meshes[1].backlash=-1e-5"])
        )
    for key, message in [
        ("dead_zone=soft", r"meshes\[1\]\.dead_zone must be 'exact' or 'smooth', got 'soft'"),
        ("mesh_damping=x", r"meshes\[1\]\.mesh_damping must be 'paper' or 'contact', got 'x'"),
    ]:
        with pytest.raises(ValueError, match=message):
            train_from_config(
                load_train_config("ev_reducer_2stage", overrides=[f"meshes[1].{key}"])
            )
    with pytest.raises(ValueError, match="gear train"):
        jg.load_config("ev_reducer_2stage")
    cfg = load_train_config(
        "ev_reducer_2stage", overrides=["meshes[1].backlash=2e-5", "gears.g2.inertia=0.04"]
    )
    train = train_from_config(cfg)
    assert float(train.meshes[1].backlash) == 2e-5 and float(train.bodies[3].inertia) == 0.04
    with pytest.raises(ValueError, match="tree"):
        GearTrain(train.bodies, train.meshes, (), train.speed, train.torque)


# --- command line ---


def _cli(*args):
    from typer.testing import CliRunner

    from jaxgear._cli._app import app

    return CliRunner().invoke(app, list(args))


def test_cli_modes_of_the_two_stage_preset(tmp_path):
    result = _cli(
        "modes", "--preset", "ev_reducer_2stage", "--json", "--out", str(tmp_path / "c.png")
    )
    assert result.exit_code == 0, result.output
    data = json.loads(result.output)
    np.testing.assert_allclose(data["frequencies"], train_modes(ev_train()).frequencies, rtol=1e-12)
    assert data["mesh_orders"] == [21.0, pytest.approx(483 / 65)]
    assert (tmp_path / "c.png").stat().st_size > 10_000


def test_cli_train_bad_path_is_one_line_and_exit_2():
    result = _cli("modes", "--preset", "ev_reducer_2stage", "--set", "meshes[1].backlash=-2e-5")
    assert result.exit_code == 2
    assert result.output.strip().splitlines() == [
        "error: meshes[1]: backlash must be >= 0 (m), got -2e-05"
    ]


@pytest.mark.slow(repeats="test_train_sweep.py::test_cli_sweeps_the_two_stage_preset")
def test_cli_simulate_two_stage_at_12000_rpm(tmp_path):
    result = _cli(
        "simulate",
        "--preset",
        "ev_reducer_2stage",
        "--speed",
        "12000",
        "--json",
        "--out",
        str(tmp_path / "r.png"),
    )
    assert result.exit_code == 0, result.output
    data = json.loads(result.output)
    assert data["section_input_mesh_periods"] == 65 and data["forcing_periodic_at_section"]
    # the static mesh forces follow from the torque: T / (r_b cos beta_b) on stage 1
    lam = ev_train().connection_forces()
    g = ev_train().mesh_directions()
    for k in range(2):
        static = float(lam[k] / g[k, 8 + k])
        assert data["meshes"][k]["mesh_force_mean"] == pytest.approx(static, rel=1e-3)


def test_a_users_stiffness_is_kept_when_a_pair_field_changes():
    """A sweep or design over a pair field rebuilds the TVMS of a model built from the pair,
    and keeps a stiffness the user gave (the pair and a train alike)."""
    from _dynamics_reference import hand_stiffness

    from jaxgear._sweep._point import parse_parameter

    model = preset_model()
    mine = jg.HelicalPairDynamics(model.pair, hand_stiffness(), 10000.0, 20.0)
    for m, rebuilt in ((model, True), (mine, False)):
        changed = parse_parameter(m, "helix_angle").set(m, jnp.asarray(0.45))
        same = np.array_equal(changed.stiffness.cos, m.stiffness.cos)
        assert same is not rebuilt
    train = GearTrain.from_pair(mine)
    changed = parse_parameter(train, "meshes[0].helix_angle").set(train, jnp.asarray(0.45))
    np.testing.assert_array_equal(
        changed.meshes[0].stiffness.series.cos, train.meshes[0].stiffness.series.cos
    )
    # `jaxgear.modes` dispatches a train to the train's modes: the same frequencies
    np.testing.assert_array_equal(
        jg.modes(ev_train()).frequencies, train_modes(ev_train()).frequencies
    )


# 80 s in CI; the vector field, tangent and response tests are the pair's
@pytest.mark.slow(repeats="test_train.py::test_one_mesh_train_response_equals_the_pairs")
def test_periodic_orbit_of_the_one_mesh_train_is_the_pairs():
    model = _pair_at(3000.0)
    a = jg.periodic_response(model, transient_periods=100)
    b = jg.periodic_response(GearTrain.from_pair(model), transient_periods=100)
    assert bool(a.successful) and bool(b.successful)
    scale = float(jnp.max(jnp.abs(a.state[:5])))
    np.testing.assert_allclose(b.state[:5], a.state[:5], atol=1e-9 * scale)
    np.testing.assert_allclose(jnp.abs(b.multipliers), jnp.abs(a.multipliers), atol=1e-8)


def test_zero_torque_equilibrium_and_bad_trains_are_refused():
    train = eqx.tree_at(lambda t: t.torque, ev_train(), jnp.asarray(0.0))
    y = np.asarray(train.static_equilibrium())
    assert np.all(np.isfinite(y)) and np.all(y == 0.0)
    pair = eqx.tree_at(lambda m: m.torque, preset_model(), jnp.asarray(0.0))
    assert np.all(np.isfinite(np.asarray(pair.static_equilibrium())))
    t = ev_train()
    with pytest.raises(ValueError, match="input_body"):
        GearTrain(t.bodies, t.meshes, t.shafts, t.speed, t.torque, input_body=7)
    with pytest.raises(ValueError, match="names must differ"):
        GearTrain(t.bodies, t.meshes, t.shafts, t.speed, t.torque, ("a", "a", "b", "c"))
