"""Modified teeth in the dynamic model: the load-dependent mesh force of tip relief and
crowning (`ModifiedMeshStiffness`)."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxgear as jg
from jaxgear._stiffness._modified_mesh import ModifiedMeshStiffness


def _model(speed=2000.0):
    return jg.dynamics_from_config(jg.load_config("zhang2025_v0", overrides=[f"speed={speed}"]))


def _design_relief(model):
    """A linear tip relief on both gears sized for the preset torque: the static deflection
    `F / (b <k>)`, over 40 % of the path."""
    pair = model.pair
    geo = pair.geometry()
    force = float(model.torque) / float(geo.pinion.base_radius)
    amount = force / (float(pair.face_width) * float(jg.mean_slice_stiffness(pair)))
    length = 0.4 * float(geo.path_end - geo.path_start)
    tip = jg.ToothModification(tip_relief=amount, tip_relief_length=length)
    return jg.PairModification(tip, tip)


def _train(model, stiffness):
    train = jg.GearTrain.from_pair(model)
    return eqx.tree_at(lambda t: t.meshes[0].stiffness, train, stiffness)


def test_unmodified_teeth_give_the_slice_model_exactly():
    model = _model()
    plain = _train(model, jg.SliceMeshStiffness.from_pair(model.pair)).nondimensional()
    zero = _train(model, ModifiedMeshStiffness.from_pair(model.pair, jg.PairModification()))
    zero = zero.nondimensional()
    u = jnp.asarray(np.random.default_rng(0).normal(size=plain.n_dof * 2)) * 2.0
    for tau in (0.1, 3.7, 11.2):
        np.testing.assert_allclose(
            np.asarray(zero(tau, u)), np.asarray(plain(tau, u)), rtol=1e-12, atol=1e-12
        )


def test_the_force_at_the_loaded_static_transmission_error_is_the_load():
    """The static force balance of the per-slice contact (an independent solve of
    `loaded_contact`) against the dynamic model's force law at that approach."""
    model = _model()
    modification = _design_relief(model)
    mesh = ModifiedMeshStiffness.from_pair(model.pair, modification)
    phase = jnp.linspace(0.0, 1.0, 41)
    contact = jg.loaded_contact(
        model.pair, model.torque, phase, modification=modification, direction="normal"
    )
    f = contact.transmission_error
    deficit, slope = mesh.deficit_at(phase, f)
    force = mesh(phase) * f - deficit
    np.testing.assert_allclose(np.asarray(force), float(contact.force), rtol=5e-5)
    # the slope of the force law is the loaded mesh stiffness
    np.testing.assert_allclose(
        np.asarray(mesh(phase) - slope), np.asarray(contact.stiffness), rtol=1e-3
    )


@pytest.mark.slow(
    repeats="test_transmission_error.py::test_ste_rms_gradients_match_central_differences"
)
def test_deficit_slope_and_its_derivative_in_the_relief_amount():
    model = _model()
    pair = model.pair
    modification = _design_relief(model)
    mesh = ModifiedMeshStiffness.from_pair(pair, modification)
    phase, f = jnp.asarray(0.3137), jnp.asarray(1.9e-6)
    d = lambda x: mesh.deficit_at(phase, x)[0]  # noqa: E731
    h = 1e-10
    np.testing.assert_allclose(
        float(mesh.deficit_at(phase, f)[1]), float((d(f + h) - d(f - h)) / (2 * h)), rtol=1e-6
    )

    def deficit(amount):
        tip = eqx.tree_at(lambda m: m.tip_relief, modification.pinion, amount)
        m = ModifiedMeshStiffness.from_pair(pair, jg.PairModification(tip, modification.gear))
        return m.deficit_at(phase, f)[0]

    a = modification.pinion.tip_relief
    grad = jax.jvp(deficit, (a,), (jnp.ones_like(a),))[1]
    step = float(a) * 1e-5
    fd = (deficit(a + step) - deficit(a - step)) / (2 * step)
    np.testing.assert_allclose(float(grad), float(fd), rtol=1e-5)


def test_a_relief_sized_for_the_load_lowers_the_dynamic_transmission_error():
    """At low speed (quasi-static), as for the static transmission error: the relief sized
    for the preset torque halves the DTE's peak-to-peak; the solver's steps grow by less
    than a factor of two."""
    model = _model()
    horizon = dict(transient_periods=100, kept_periods=5, samples_per_period=64)
    out = {}
    for name, mesh in (
        ("plain", jg.SliceMeshStiffness.from_pair(model.pair)),
        ("relief", ModifiedMeshStiffness.from_pair(model.pair, _design_relief(model))),
    ):
        response = jg.simulate(_train(model, mesh), **horizon)
        delta, _ = jg.mesh_deflection_and_force(response)
        out[name] = (np.ptp(np.asarray(delta[:, 0])), int(response.num_steps))
    assert out["relief"][0] < 0.6 * out["plain"][0]
    assert out["relief"][1] < 2 * out["plain"][1]


def test_bad_modifications_are_refused_by_name():
    pair = _model().pair
    long = jg.ToothModification(tip_relief=5e-6, tip_relief_length=1.0)
    with pytest.raises(ValueError, match="tip_relief_length"):
        ModifiedMeshStiffness.from_pair(pair, jg.PairModification(long, jg.ToothModification()))
    with pytest.raises(ValueError, match="PairModification"):
        ModifiedMeshStiffness.from_pair(pair, long)
