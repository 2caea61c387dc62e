"""Faulty teeth in the slice TVMS: cracks, spalls, chipped and missing teeth."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import HELIX, with_field, zhang_pair
from scipy.integrate import quad

import jaxgear as jg
from jaxgear._stiffness._slice import (
    _beam_compliances,
    _load_angle,
    root_crack_offset,
    tooth_section,
)


Z1 = 21  # pinion teeth of the preset
PHASE = jnp.linspace(0.0, Z1, Z1 * 48, endpoint=False)


def _conditions(**fields):
    return jg.ToothConditions(pinion={3: jg.ToothCondition(**fields)})


def test_healthy_conditions_give_the_healthy_tvms_exactly():
    pair = zhang_pair()
    healthy = jg.mesh_stiffness(pair, PHASE)
    for conditions in (jg.ToothConditions(), _conditions()):
        np.testing.assert_array_equal(jg.faulty_mesh_stiffness(pair, conditions, PHASE), healthy)


def test_zero_sized_faults_on_the_traced_path_give_the_healthy_tvms():
    """Depth 0, spall length 0 and lost height 0 as traced values go through the fault code
    (bands, bisection, cut integrals) and still give the healthy TVMS to 1e-12."""
    pair = zhang_pair()
    healthy = jg.mesh_stiffness(pair, PHASE)

    @jax.jit
    def k(depth, length, lost):
        c = _conditions(crack_depth=depth, spall_length=length, spall_start=1e-3, lost_height=lost)
        return jg.faulty_mesh_stiffness(pair, c, PHASE)

    got = k(0.0, 0.0, 0.0)
    assert float(jnp.max(jnp.abs(got - healthy)) / jnp.max(healthy)) < 1e-12


def _cracked_bending_by_quad(pair, roll, depth, angle):
    """Bending compliance per unit width of the cracked pinion tooth loaded at `roll`,
    integrated adaptively by SciPy along the profile, written out independently: the
    involute, the straight part and the fillet with the section `h + min(h, h_q)`."""
    geo = pair.geometry()
    gg = geo.pinion
    rb, a2 = float(gg.base_radius), float(gg.base_half_angle)
    sec = tooth_section(gg)
    hq = float(root_crack_offset(gg, depth, angle)) / rb
    a1 = float(_load_angle(jnp.asarray(roll), gg))
    c1, s1 = np.cos(a1), np.sin(a1)

    def section(h):
        return h + min(h, hq)

    def involute(alpha):
        lever = a2 - alpha
        h = np.sin(alpha) + lever * np.cos(alpha)
        m = 1 + c1 * (lever * np.sin(alpha) - np.cos(alpha))
        return 8 * m**2 * lever * np.cos(alpha) / section(h) ** 3

    end = float(sec.involute_end)
    bend = quad(involute, -a1, end, limit=200, epsabs=0, epsrel=1e-13)[0]
    d = c1 + (a1 + a2) * s1 - np.cos(a2)
    hc = (a1 + a2) * c1 - s1
    arm0 = d * c1 - hc * s1
    length = float(sec.straight_length) / rb
    hb = np.sin(a2)
    bend += quad(lambda s: 8 * (arm0 + s * c1) ** 2 / section(hb) ** 3, 0, length, epsrel=1e-13)[0]
    rho = float(sec.fillet_radius) / rb

    def fillet(phi):
        h = hb + rho * (1 - np.cos(phi))
        return (
            8
            * (arm0 + (length + rho * np.sin(phi)) * c1) ** 2
            * rho
            * np.cos(phi)
            / section(h) ** 3
        )

    bend += quad(fillet, 0, np.pi / 2, limit=200, epsrel=1e-13)[0]
    return 1.5 * bend / float(pair.pinion.youngs_modulus)


@pytest.mark.parametrize("depth", [0.4e-3, 1.2e-3, 2.0e-3])
def test_cracked_bending_compliance_against_adaptive_quadrature(depth):
    pair = zhang_pair()
    geo = pair.geometry()
    angle = np.pi / 4
    for roll in np.linspace(float(geo.path_start), float(geo.path_end), 4):
        alpha_1 = _load_angle(jnp.asarray(roll), geo.pinion)
        hq = root_crack_offset(geo.pinion, depth, angle)
        bending, _, _ = _beam_compliances(alpha_1, geo.pinion, pair.pinion, 40, hq)
        reference = _cracked_bending_by_quad(pair, roll, depth, angle)
        np.testing.assert_allclose(float(bending), reference, rtol=1e-8)


def _slice_sum(pair, conditions, phase, n_slices):
    """Classical slice sum written out with hard in-contact tests: every slice of every tooth
    pair in contact, with its own crack depth and spall, as the reference."""
    geo = pair.geometry()
    tan_b = float(jnp.tan(geo.base_helix_angle))
    p_bt, start, end = (
        float(geo.transverse_base_pitch),
        float(geo.path_start),
        float(geo.path_end),
    )
    b = float(pair.face_width)
    y = (np.arange(n_slices) + 0.5) / n_slices * b
    c = conditions.of("pinion", 3)
    depth = np.where(y < float(c.crack_extent), float(c.crack_depth), 0.0)  # a straight front
    healthy_k = jg.path_stiffness(pair)
    cracked_k = jg.path_stiffness(
        pair, crack_offsets=(root_crack_offset(geo.pinion, c.crack_depth, c.crack_angle), None)
    )
    a = start + float(c.spall_start)
    on_face = (y >= float(c.spall_face_start)) & (y <= float(c.spall_face_start + c.spall_width))
    out = np.zeros(np.shape(phase))
    for j in range(-4, 10):
        roll = start + (np.asarray(phase)[:, None] - j) * p_bt - y[None, :] * tan_b
        inside = (roll >= start) & (roll <= end)
        k = np.asarray(healthy_k(jnp.asarray(roll)))
        if j == 3:
            k = np.where(depth[None, :] > 0, np.asarray(cracked_k(jnp.asarray(roll))), k)
            inside &= ~((roll >= a) & (roll <= a + float(c.spall_length)) & on_face[None, :])
        out += np.sum(np.where(inside, k, 0.0), -1) * b / n_slices
    return out


def test_partial_crack_and_spall_against_the_classical_slice_sum():
    """A crack over half the face and a spall on the other half: the change they make to
    the TVMS by the exact contact-line integrals against the classical slice sum's, whose
    error falls like 1/n."""
    pair = zhang_pair()
    conditions = _conditions(
        crack_depth=1.5e-3,
        crack_extent=16e-3,
        spall_start=1.0e-3,
        spall_length=1.5e-3,
        spall_face_start=20e-3,
        spall_width=8e-3,
    )
    phase = jnp.linspace(1.0, 8.0, 281)
    exact = np.asarray(
        jg.faulty_mesh_stiffness(pair, conditions, phase) - jg.mesh_stiffness(pair, phase)
    )
    errors = []
    for n in (250, 1000):
        change = _slice_sum(pair, conditions, phase, n) - _slice_sum(pair, _conditions(), phase, n)
        errors.append(np.max(np.abs(change - exact)) / np.max(np.abs(exact)))
    assert errors[1] < 1e-2
    assert errors[1] < errors[0] / 3  # first order in the slice width


def test_a_missing_tooth_removes_one_pair_in_z_from_the_mean():
    pair = zhang_pair()
    healthy = jg.SliceMeshStiffness.from_pair(pair)
    model = jg.FaultyMeshStiffness.from_pair(
        pair, jg.ToothConditions(pinion={5: jg.ToothCondition.missing()})
    )
    assert model.cycles == Z1
    np.testing.assert_allclose(float(model.mean), float(healthy.mean) * (1 - 1 / Z1), rtol=1e-12)


def test_the_model_equals_the_exact_function_and_its_mean_is_the_integral():
    pair = zhang_pair()
    conditions = _conditions(crack_depth=1.2e-3, spall_start=0.5e-3, spall_length=1e-3)
    model = jg.FaultyMeshStiffness.from_pair(pair, conditions)
    exact = jg.faulty_mesh_stiffness(pair, conditions, PHASE, direction="normal")
    assert float(jnp.max(jnp.abs(model(PHASE) - exact)) / jnp.max(exact)) < 1e-10
    # the mean against Gauss-Legendre on a fine partition of the revolution
    x, w = np.polynomial.legendre.leggauss(24)
    edges = np.linspace(0.0, Z1, Z1 * 64 + 1)
    nodes = (edges[:-1, None] + (edges[1:] - edges[:-1])[:, None] * (x + 1) / 2).reshape(-1)
    weights = np.repeat(np.diff(edges), 24) * np.tile(w / 2, edges.size - 1)
    k = np.asarray(jg.faulty_mesh_stiffness(pair, conditions, nodes, direction="normal"))
    np.testing.assert_allclose(float(model.mean), np.sum(weights * k) / Z1, rtol=2e-6)


def test_stiffness_falls_with_depth_and_a_partial_crack_costs_less():
    pair = zhang_pair()

    def mean(**fields):
        return float(jg.FaultyMeshStiffness.from_pair(pair, _conditions(**fields)).mean)

    depths = [0.0, 0.5e-3, 1.0e-3, 1.5e-3, 2.0e-3]
    means = [mean(crack_depth=d) for d in depths]
    assert np.all(np.diff(means) < 0)
    full = mean(crack_depth=2e-3)
    half = mean(crack_depth=2e-3, crack_extent=16e-3)
    runs_out = mean(crack_depth=2e-3, crack_front="parabolic", crack_slices=8)
    assert means[0] > half > full and means[0] > runs_out > full


@pytest.mark.parametrize(
    "fields, name, value",
    [
        pytest.param(  # 22 s (a traced depth compiles the cracked section's split)
            {"crack_depth": 1.2e-3, "crack_extent": 20e-3},
            "crack_depth",
            1.2e-3,
            marks=pytest.mark.slow(
                repeats="test_faults.py::test_derivatives_in_fault_sizes_match_central_differences"
            ),
        ),
        ({"crack_depth": 1.2e-3, "crack_extent": 20e-3}, "crack_extent", 20e-3),
        (
            {"spall_start": 1e-3, "spall_length": 1.2e-3, "spall_width": 10e-3},
            "spall_length",
            1.2e-3,
        ),
        ({"lost_height": 0.6e-3}, "lost_height", 0.6e-3),
    ],
)
def test_derivatives_in_fault_sizes_match_central_differences(fields, name, value):
    pair = zhang_pair()
    phase = jnp.asarray([3.37, 3.91, 4.55, 5.2])  # the faulty pair is in contact, off its kinks

    def k(x):
        c = _conditions(**{**fields, name: x})
        return jg.faulty_mesh_stiffness(pair, c, phase)

    grad = jax.jacfwd(k)(jnp.asarray(value))
    h = value * 1e-5
    fd = (k(value + h) - k(value - h)) / (2 * h)
    scale = jnp.max(jnp.abs(fd))
    assert float(scale) > 0
    np.testing.assert_allclose(
        np.asarray(grad), np.asarray(fd), rtol=1e-5, atol=1e-5 * float(scale)
    )


def test_a_spur_pair_with_a_missing_tooth_loses_contact_in_single_contact():
    spur = with_field(zhang_pair(), HELIX, 0.0)
    k = jg.faulty_mesh_stiffness(
        spur, jg.ToothConditions(pinion={3: jg.ToothCondition.missing()}), PHASE
    )
    assert float(jnp.min(k)) == 0.0  # single-tooth contact of the missing tooth: no pair
    healthy = jg.mesh_stiffness(spur, PHASE)
    away = (PHASE < 2.0) | (PHASE > 5.0)
    np.testing.assert_array_equal(
        np.asarray(k)[np.asarray(away)], np.asarray(healthy)[np.asarray(away)]
    )


@pytest.mark.parametrize(
    "fields, message",
    [
        ({"crack_depth": 3.5e-3}, "pinion[3].crack_depth"),
        ({"spall_start": 6e-3, "spall_length": 2e-3}, "pinion[3].spall_start + spall_length"),
        (
            {"spall_length": 1e-3, "spall_face_start": 30e-3, "spall_width": 5e-3},
            "spall_face_start",
        ),
        ({"lost_height": 5e-3}, "pinion[3].lost_height"),
    ],
)
def test_conditions_a_tooth_cannot_have_are_refused_by_name(fields, message):
    with pytest.raises(
        ValueError, match=message.replace("[", r"\[").replace("]", r"\]").replace("+", r"\+")
    ):
        jg.FaultyMeshStiffness.from_pair(zhang_pair(), _conditions(**fields))


def test_bad_condition_values_and_tooth_indices_are_refused():
    with pytest.raises(ValueError, match="crack_depth"):
        jg.ToothCondition(crack_depth=-1e-3)
    with pytest.raises(ValueError, match="crack_front"):
        jg.ToothCondition(crack_front="wavy")
    with pytest.raises(ValueError, match="pinion tooth index 30"):
        jg.FaultyMeshStiffness.from_pair(
            zhang_pair(), jg.ToothConditions(pinion={30: jg.ToothCondition(crack_depth=1e-3)})
        )


def test_a_train_with_a_cracked_tooth_repeats_once_per_pinion_revolution():
    cfg = jg.load_config("zhang2025_v0", overrides=["speed=4000"])
    model = jg.dynamics_from_config(cfg)
    stiffness = jg.FaultyMeshStiffness.from_pair(model.pair, _conditions(crack_depth=1.5e-3))
    train = eqx.tree_at(lambda t: t.meshes[0].stiffness, jg.GearTrain.from_pair(model), stiffness)
    assert train.section_mesh_periods == Z1
    response = jg.simulate(train, transient_periods=6, kept_periods=3, samples_per_period=Z1 * 16)
    assert bool(response.successful)
    # period-1 at the revolution: the Poincare points agree, while one mesh period apart
    # the deflection differs (the crack's once-per-revolution pattern)
    points = np.asarray(response.poincare_ys)
    np.testing.assert_allclose(
        points[-1], points[-2], rtol=1e-4, atol=1e-9 * np.max(np.abs(points))
    )
    delta, _ = jg.mesh_deflection_and_force(response)
    delta = np.asarray(delta)[:, 0]
    per_mesh = delta[: Z1 * 16].reshape(Z1, 16)
    assert np.ptp(per_mesh[:, 0]) > 1e-3 * np.ptp(delta)


def test_pitch_errors_give_the_load_shared_mesh_error():
    """One tooth's pitch error: on a spur pair it is the whole mesh error while that tooth
    pair is alone in contact and zero when it is out of mesh; the same error on every tooth
    is a constant error; a train carries it into its mesh deflection."""
    spur = with_field(zhang_pair(), HELIX, 0.0)
    e0 = 2e-6
    model = jg.FaultyMeshStiffness.from_pair(
        spur, jg.ToothConditions(pinion={3: jg.ToothCondition(pitch_error=e0)})
    )
    assert model.has_error and model.cycles == Z1 and not model.passages
    eps = float(spur.geometry().contact_ratio)
    phase = jnp.linspace(0.0, Z1, Z1 * 64, endpoint=False)
    e = np.asarray(model.error(phase))
    window = np.asarray(phase) - 3
    alone = (window > eps - 1 + 1e-6) & (window < 1 - 1e-6)  # the only pair in contact
    np.testing.assert_allclose(e[alone], e0, rtol=1e-14)
    out = (window < -1e-6) | (window > eps + 1e-6)
    np.testing.assert_array_equal(e[out], 0.0)
    everywhere = jg.FaultyMeshStiffness.from_pair(
        zhang_pair(),
        jg.ToothConditions(pinion={i: jg.ToothCondition(pitch_error=e0) for i in range(Z1)}),
    )
    np.testing.assert_allclose(np.asarray(everywhere.error(phase)), e0, rtol=1e-13)
    # in a train: the mesh deflection of the constant error is the healthy one, the
    # kinematic coordinates carrying the offset
    cfg = jg.load_config("zhang2025_v0", overrides=["speed=4000"])
    pair_model = jg.dynamics_from_config(cfg)
    train = jg.GearTrain.from_pair(pair_model)
    healthy = eqx.tree_at(
        lambda t: t.meshes[0].stiffness, train, jg.SliceMeshStiffness.from_pair(pair_model.pair)
    )
    shifted = eqx.tree_at(lambda t: t.meshes[0].stiffness, train, everywhere)
    system, shifted_system = healthy.nondimensional(), shifted.nondimensional()
    u = jnp.zeros(system.n_dof * 2).at[4].set(3e-6 / float(system.length_scale))
    tau = jnp.asarray(0.37)
    d0, _ = system.mesh(tau, u)
    d1, _ = shifted_system.mesh(tau, u)
    np.testing.assert_allclose(float(d0[0] - d1[0]) * float(system.length_scale), e0, rtol=1e-12)
