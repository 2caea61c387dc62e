"""Mesh stiffness of the helical pair: identities, convergence, references, gradients,
vmap and compilation."""

import math
from functools import partial

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import (
    FACE_WIDTH,
    HELIX,
    MODULE,
    PRESSURE_ANGLE,
    mean_stiffness_by_quadrature,
    with_field,
    zhang_pair,
)
from scipy.integrate import quad

import jaxgear as jg


PHASES = jnp.arange(4096) / 4096


def test_path_interpolant_matches_direct_slice_stiffness():
    pair = zhang_pair()
    geo = pair.geometry()
    k = jg.path_stiffness(pair)
    roll = np.random.default_rng(0).uniform(float(geo.path_start), float(geo.path_end), 50)
    np.testing.assert_allclose(k(roll), jg.slice_stiffness(pair, roll).total, rtol=1e-10)
    at = jax.jit(lambda x: jg.slice_stiffness(pair, x).total)
    total = quad(
        lambda x: float(at(x)),
        float(geo.path_start),
        float(geo.path_end),
        epsabs=0,
        epsrel=1e-13,
    )[0]
    assert float(k.total) == pytest.approx(total, rel=1e-10)
    assert float(k.integral(geo.path_start)) == pytest.approx(0.0, abs=1e-9 * total)


@pytest.fixture(scope="module")
def mean_by_scipy():
    """b / p_bt times the integral of the slice stiffness along the active path, by SciPy's
    adaptive quadrature (epsrel 1e-12): the mean of the TVMS over a mesh period."""
    return mean_stiffness_by_quadrature(zhang_pair(), epsrel=1e-12)


# the quadrature's error against SciPy's, measured: -5.4e-6, -8.8e-10, 2e-16, 0
@pytest.mark.parametrize("n_path, rel", [(6, 1e-5), (12, 2e-9), (24, 1e-13), (48, 1e-13)])
def test_mean_converges_to_the_path_integral_of_the_slice_stiffness(n_path, rel, mean_by_scipy):
    """The mean TVMS from jaxgear's path quadrature of `n_path` nodes converges to SciPy's
    integral of the slice stiffness along the path; the phase average of the TVMS is that
    mean."""
    pair = zhang_pair()
    q = jg.StiffnessQuadrature(n_path=n_path)
    mean = jg.mean_mesh_stiffness(pair, quadrature=q)
    assert float(mean) == pytest.approx(mean_by_scipy, rel=rel)
    phase_average = jnp.mean(jg.mesh_stiffness(pair, PHASES, quadrature=q))
    assert float(phase_average) == pytest.approx(float(mean), rel=1e-6)


@pytest.mark.parametrize("n_slices", [8, 40, 200])
def test_classical_slice_sum_has_the_same_mean_and_converges(n_slices):
    """The paper's fixed-slice sum: the same mean for any slice count (to the phase-grid
    resolution) and it converges to the contact-line integral."""
    pair = zhang_pair()
    exact = jg.mesh_stiffness(pair, PHASES)
    sliced = jg.sliced_mesh_stiffness(pair, PHASES, n_slices)
    mean = float(jg.mean_mesh_stiffness(pair))
    assert float(jnp.mean(sliced)) == pytest.approx(mean, rel=2e-4)
    error = float(jnp.max(jnp.abs(sliced - exact))) / mean
    assert error < 1.0 / n_slices


def test_refinement_converges():
    """Mean to 1e-6 relative, min and max to 0.5 %, as path nodes and phases are refined."""
    pair = zhang_pair()
    rows = []
    for n_path, n_phase in [(6, 128), (12, 512), (24, 2048), (48, 8192)]:
        q = jg.StiffnessQuadrature(n_path=n_path, n_profile=n_path)
        phases = jnp.arange(n_phase) / n_phase
        k = jax.jit(partial(jg.mesh_stiffness, quadrature=q))(pair, phases)
        mean = jax.jit(partial(jg.mean_mesh_stiffness, quadrature=q))(pair)
        rows.append([float(mean), float(k.min()), float(k.max())])
    rows = np.array(rows)
    change = np.abs(np.diff(rows, axis=0)) / rows[1:]
    assert change[-1, 0] < 1e-6 and change[-2, 0] < 1e-6
    assert np.all(change[-2:, 1:] < 5e-3)


def test_spur_limit_and_jumps():
    """beta = 0 runs through the same code: two jumps per period (single/double contact),
    and a small helix angle tends to it."""
    spur = with_field(zhang_pair(), HELIX, 0.0)
    geo = spur.geometry()
    k = jg.mesh_stiffness(spur, PHASES)
    jumps = np.sum(np.abs(np.asarray(k) - np.roll(np.asarray(k), 1)) > 0.05 * float(k.mean()))
    assert jumps == 2
    # double-contact share of the period is eps_a - 1
    double = float(jnp.mean(k > k.mean()))
    assert double == pytest.approx(float(geo.contact_ratio) - 1, abs=2e-3)
    almost = jg.mesh_stiffness(with_field(spur, HELIX, 1e-7), jnp.array([0.2, 0.45, 0.8]))
    np.testing.assert_allclose(
        almost, jg.mesh_stiffness(spur, jnp.array([0.2, 0.45, 0.8])), rtol=1e-6
    )
    assert float(jg.mean_mesh_stiffness(spur)) == pytest.approx(float(k.mean()), rel=1e-3)


def test_single_pair_passage_and_sum():
    """A tooth pair is in contact for eps_a + eps_b cycles, and the shifted single-pair
    curves add up to the mesh stiffness."""
    pair = zhang_pair()
    geo = pair.geometry()
    duration = float(geo.contact_ratio + geo.overlap_ratio)
    phase = jnp.linspace(-0.5, duration + 0.5, 801)
    single = jg.single_pair_stiffness(pair, phase)
    on = np.asarray(phase[single > 0])
    assert on.min() == pytest.approx(0, abs=0.01) and on.max() == pytest.approx(duration, abs=0.01)
    phi = jnp.linspace(0.01, 0.99, 9)
    total = sum(jg.single_pair_stiffness(pair, phi + j) for j in range(6))
    np.testing.assert_allclose(total, jg.mesh_stiffness(pair, phi), rtol=1e-12)


def test_direction_convention():
    pair = zhang_pair()
    beta_b = float(pair.geometry().base_helix_angle)
    t = jg.mesh_stiffness(pair, 0.3, direction="transverse")
    n = jg.mesh_stiffness(pair, 0.3, direction="normal")
    assert float(n) == pytest.approx(float(t) / math.cos(beta_b) ** 2, rel=1e-14)
    with pytest.raises(ValueError, match="direction"):
        jg.mesh_stiffness(pair, 0.3, direction="axial")


def test_fourier_series_reports_its_truncation_error():
    pair = zhang_pair()
    fine = jg.mesh_stiffness(pair, PHASES)
    errors = []
    for h in (8, 24, 64):
        series = jg.mesh_stiffness_series(pair, n_harmonics=h)
        actual = float(jnp.max(jnp.abs(series(PHASES) - fine)))
        assert actual == pytest.approx(float(series.truncation_error), rel=0.3)
        assert float(series.mean) == pytest.approx(float(jg.mean_mesh_stiffness(pair)), rel=1e-6)
        errors.append(actual)
    assert errors[0] > errors[1] > errors[2]
    assert errors[1] < 2e-3 * float(fine.mean())


FIELDS = (HELIX, FACE_WIDTH, MODULE, PRESSURE_ANGLE)
GRAD_PHASES = jnp.array([0.137, 0.412, 0.771])


def _with_design(pair, x):
    for i, where in enumerate(FIELDS):
        pair = eqx.tree_at(where, pair, x[i])
    return pair


@jax.jit
def _design_outputs(pair, x):
    """TVMS at three fixed phases and the mean, as functions of (beta, b, m_n, alpha_n)."""
    p = _with_design(pair, x)
    return jnp.concatenate([jg.mesh_stiffness(p, GRAD_PHASES), jg.mean_mesh_stiffness(p)[None]])


_design_jacobian = jax.jit(jax.jacfwd(_design_outputs, argnums=1))
_mean_gradient = jax.jit(jax.grad(lambda pair, x: jg.mean_mesh_stiffness(_with_design(pair, x)), 1))


@pytest.mark.parametrize("helix_deg", [5.0, 12.0, 20.0, 27.5, 35.0])
def test_gradients_match_central_differences(helix_deg):
    """d/d(beta, b, m_n, alpha_n) of the TVMS at fixed phases and of its mean, against
    central differences: 1e-5 relative, across helix angles where the number of tooth
    pairs in contact changes."""
    pair = with_field(zhang_pair(), HELIX, math.radians(helix_deg))
    x = jnp.stack([where(pair) for where in FIELDS])
    jacobian = _design_jacobian(pair, x)
    mean_grad = _mean_gradient(pair, x)
    for i, step in enumerate((1e-6, 1e-8, 1e-10, 1e-6)):
        dx = jnp.zeros(4).at[i].set(step)
        fd = (_design_outputs(pair, x + dx) - _design_outputs(pair, x - dx)) / (2 * step)
        scale = float(jnp.max(jnp.abs(fd)))
        np.testing.assert_allclose(jacobian[:, i], fd, rtol=1e-5, atol=1e-5 * scale)
        # reverse mode agrees with forward mode
        assert float(mean_grad[i]) == pytest.approx(float(jacobian[-1, i]), rel=1e-10)


def test_vmap_over_helix_angles_equals_loop_and_compiles_once():
    pair = zhang_pair()
    angles = jnp.deg2rad(jnp.linspace(5, 35, 64))
    phases = jnp.linspace(0, 1, 33)

    @eqx.filter_jit
    @eqx.debug.assert_max_traces(max_traces=1)
    def batched(pair, angles):
        return jax.vmap(lambda a: jg.mesh_stiffness(with_field(pair, HELIX, a), phases))(angles)

    got = batched(pair, angles)
    single = jax.jit(lambda p: jg.mesh_stiffness(p, phases))
    loop = np.stack([single(with_field(pair, HELIX, a)) for a in angles])
    np.testing.assert_allclose(got, loop, rtol=1e-12)
    again = batched(with_field(pair, FACE_WIDTH, 30e-3), angles + 0.01)  # no new trace
    assert again.shape == (64, 33)


ISO_Q_CONSTANTS = (
    0.04723,
    0.15551,
    0.25791,
    -0.00635,
    -0.11654,
    -0.00193,
    -0.24188,
    0.00529,
    0.00182,
)
"""C1 ... C9 of ISO 6336-1 method B's `q'` (the standard's table, copied from it)."""


def _iso_c_prime(z1, z2, x1, x2, beta, alpha_n_deg, h_fp=1.25):
    """ISO 6336-1 method B's single stiffness `c'` (N/m per m of face width) of a solid
    external pair, written out from the standard: `q' = C1 + C2/zn1 + C3/zn2 + C4 x1 + C5
    x1/zn1 + C6 x2 + C7 x2/zn2 + C8 x1^2 + C9 x2^2` with `zn = z / cos^3 beta`, `c'_th =
    1/q'`, `c' = c'_th C_M C_R C_B cos beta`, `C_M = 0.8`, `C_R = 1`, `C_B = (1 + 0.5 (1.2 -
    h_fP/m_n)) (1 - 0.02 (20 - alpha_n/deg))`."""
    zn1, zn2 = z1 / math.cos(beta) ** 3, z2 / math.cos(beta) ** 3
    terms = (1, 1 / zn1, 1 / zn2, x1, x1 / zn1, x2, x2 / zn2, x1**2, x2**2)
    q = sum(c * t for c, t in zip(ISO_Q_CONSTANTS, terms, strict=True))
    c_b = (1 + 0.5 * (1.2 - h_fp)) * (1 - 0.02 * (20 - alpha_n_deg))
    return 1 / q * 0.8 * c_b * math.cos(beta) * 1e9  # N/(mm um) = 1e9 N/m^2


def test_iso6336_method_b_and_comparison():
    """ISO 6336-1 method B for the Table 1 pair and for a profile-shifted one (x1 = 0.3,
    x2 = -0.1, which the shift terms of `q'` and the working contact ratio enter), against
    the standard's formulas written out above. No independent worked example of method B
    with all its inputs and its result could be found for this project, so this check
    shares the standard's published constants with the implementation: it guards the
    assembly of the formulas, not the constants. Then the TVMS mean against `c_gamma` for
    this helical pair and a spur pair (the methods differ by a few to ~15 %)."""
    pair = zhang_pair()
    beta = math.radians(23.5)
    shifted = eqx.tree_at(
        lambda p: (p.pinion.profile_shift, p.gear.profile_shift),
        pair,
        (jnp.asarray(0.3), jnp.asarray(-0.1)),
    )
    for p, x1, x2 in ((pair, 0.0, 0.0), (shifted, 0.3, -0.1)):
        iso = jg.iso_mesh_stiffness(p)
        c_prime = _iso_c_prime(21, 65, x1, x2, beta, 19.0)
        eps = float(p.geometry().contact_ratio)
        assert float(iso.c_prime) == pytest.approx(c_prime, rel=1e-12)
        factor = 0.9 if eps < 1.2 else 1.0
        assert float(iso.c_gamma_total) == pytest.approx(
            c_prime * (0.75 * eps + 0.25) * factor * 32e-3, rel=1e-12
        )
    shifted_c, plain_c = (float(jg.iso_mesh_stiffness(p).c_prime) for p in (shifted, pair))
    assert shifted_c != plain_c
    for p in (pair, with_field(pair, HELIX, 0.0)):
        ratio = float(jg.mean_mesh_stiffness(p) / jg.iso_mesh_stiffness(p).c_gamma_total)
        assert 0.95 < ratio < 1.2


def test_sensitivity_to_unstated_inputs():
    """The mean grows with the bore radius (stiffer body) and the root fillet (thicker
    root); both are inputs the paper does not give."""
    base = float(jg.mean_mesh_stiffness(zhang_pair()))
    bores = [
        float(jg.mean_mesh_stiffness(zhang_pair(**{"pinion.bore_radius": r})))
        for r in (6e-3, 9e-3, 11e-3)
    ]
    fillets = [
        float(jg.mean_mesh_stiffness(zhang_pair(**{"pinion.fillet_radius_coefficient": c})))
        for c in (0.0, 0.2, 0.38)
    ]
    assert bores[0] < bores[1] < bores[2] and bores[1] == pytest.approx(base)
    assert fillets[0] < fillets[1] < fillets[2] and fillets[2] == pytest.approx(base)
    assert 0.02 < (bores[2] - bores[0]) / base < 0.2


def test_spur_pair_against_an_independent_open_implementation():
    """No published potential-energy TVMS with its full inputs could be retrieved for
    this project (see docs). As a cross-implementation check: the spur pair pinned in
    ROSS's regression tests (petrobras/ross, tests/test_gear_element.py; Ma et al. 2014
    formulas with a trochoidal fillet and Sainsot's foundation): z 62/62, m 2 mm, 20 deg,
    b 20 mm, bore radius 17.5 mm, r_b < r_f. Their contact ratio is 1.78977987 and their
    pinned double-contact stiffness values 3.9662e8 to 3.9708e8 N/m (a span of 0.12 %).

    The phase origins of the two codes differ, so the comparison is of the double-contact
    peak: jaxgear's is 3.9594e8 N/m (measured), 0.17 % below the lower end of ROSS's span.
    The two differ in the fillet (ROSS's trochoid against jaxgear's ISO fillet radius) and
    in the foundation's fit; the assertion allows 0.3 % below the span and none above."""
    pair = jg.GearPair(
        jg.Gear(62, 17.5e-3), jg.Gear(62, 17.5e-3), 2e-3, math.radians(20), 0.0, 20e-3
    )
    geo = pair.geometry()
    assert float(geo.contact_ratio) == pytest.approx(1.78977987, rel=1e-8)
    assert geo.pinion.base_radius < geo.pinion.root_radius
    k = jg.mesh_stiffness(pair, PHASES)
    peak = float(k.max())
    assert 3.9662e8 * (1 - 3e-3) <= peak <= 3.9708e8, peak


def test_spur_equivalent_pair_stiffness_is_the_full_width_peak():
    """b max k(xi) over the path: above the largest helical single-pair stiffness (a
    helical pair never spans the face) and, for the spur pair, its single-pair maximum."""
    pair = zhang_pair()
    full = float(jg.spur_equivalent_pair_stiffness(pair))
    helical_single = float(jnp.max(jg.single_pair_stiffness(pair, jnp.linspace(0, 4.1, 2001))))
    assert full > helical_single
    spur = with_field(pair, HELIX, 0.0)
    spur_single = float(jnp.max(jg.single_pair_stiffness(spur, jnp.linspace(0, 1.7, 4001))))
    assert float(jg.spur_equivalent_pair_stiffness(spur)) == pytest.approx(spur_single, rel=1e-4)


@jax.jit
def _series_coefficients(beta):
    """The 8-harmonic series of the paper's pair at helix angle `beta` (traced), as one
    vector `(mean, cos, sin)`: one program for every angle below."""
    s = jg.mesh_stiffness_series(with_field(zhang_pair(), HELIX, beta), n_harmonics=8)
    return jnp.concatenate([s.mean[None], s.cos, s.sin])


_series_jacobian = jax.jit(jax.jacfwd(_series_coefficients))


@pytest.mark.parametrize("helix_deg", [12.0, 23.5, 31.0])
def test_fourier_series_is_exact_and_smooth_in_the_helix_angle(helix_deg):
    """The coefficients are the Fourier integrals of the piecewise-smooth TVMS: the mean
    equals the exact mean, and the derivatives in the helix angle match central
    differences (a fit to equispaced samples fails this at 23.5 deg, where a kink sits
    within 4e-4 of a sample)."""
    pair = with_field(zhang_pair(), HELIX, math.radians(helix_deg))
    beta = jnp.asarray(math.radians(helix_deg))
    c = _series_coefficients(beta)
    assert float(c[0]) == pytest.approx(float(jg.mean_mesh_stiffness(pair)), rel=1e-10)
    grad = _series_jacobian(beta)
    step = 1e-6
    fd = (_series_coefficients(beta + step) - _series_coefficients(beta - step)) / (2 * step)
    np.testing.assert_allclose(grad, fd, rtol=1e-5, atol=1e-6 * float(jnp.max(jnp.abs(fd))))


def test_the_models_stiffness_program_has_no_host_callback():
    """The series a model is built from (`_compiled_series`, concrete pair) compiles without
    a host callback, so JAX's persistent compilation cache keeps it and a warm start
    loads it; its contact-ratio check runs on the host instead. Under a trace the check
    stays `eqx.error_if` (a callback), and the two programs agree bit for bit."""
    from jaxgear._stiffness import _tvms

    pair = zhang_pair()
    q = jg.StiffnessQuadrature(n_path=8, n_profile=8)
    args = (8, 64, "normal", q)
    assert "callback" not in _tvms._series_program.lower(pair, *args, "nan").as_text()
    # what the test looks for is there when it should be
    assert "callback" in _tvms._series_program.lower(pair, *args, "raise").as_text()

    def series(p, quadrature=q):
        return _tvms._compiled_series(
            p, n_harmonics=8, n_samples=64, direction="normal", quadrature=quadrature
        )

    concrete, traced = series(pair), eqx.filter_jit(series)(pair)
    for name in ("mean", "cos", "sin", "truncation_error"):
        np.testing.assert_array_equal(getattr(concrete, name), getattr(traced, name))
    two = jg.StiffnessQuadrature(n_path=8, n_profile=8, max_pairs=2)
    with pytest.raises(ValueError, match=r"contact ratio must lie in \[1, 1\) .*, got 1\.5"):
        series(pair, two)
    with pytest.raises(eqx.EquinoxRuntimeError, match=r"contact ratio must lie in \[1, 1\)"):
        jax.block_until_ready(eqx.filter_jit(series)(pair, two))
