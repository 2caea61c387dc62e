"""Tooth modifications and the loaded static transmission error: the separation's shape and
checks, the unmodified limit `F / mesh_stiffness`, an independent SciPy load-sharing solve,
the face integral's exactness, the tip-relief trend, gradients, compilation and the CLI."""

import json

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import zhang_pair
from numpy.polynomial import chebyshev
from scipy import integrate, optimize
from typer.testing import CliRunner

import jaxgear as jg
from jaxgear._cli._app import app


N_PHASE = 64  # one phase count throughout, so that the solve compiles once per structure
PHASES = jnp.asarray((np.arange(N_PHASE) + 0.5) / N_PHASE)
mesh_stiffness = eqx.filter_jit(jg.mesh_stiffness)  # compiled: op by op takes seconds
path_stiffness = eqx.filter_jit(jg.path_stiffness)
THREE_CYCLES = 3 * PHASES  # for errors of three successive tooth pairs
ERRORS = jnp.asarray([0.0, 1.5e-6, -0.5e-6])


@pytest.fixture(scope="module")
def helical():
    return zhang_pair()


@pytest.fixture(scope="module")
def spur():
    return zhang_pair(helix_angle=0)


def path_length(pair) -> float:
    geo = pair.geometry()
    return float(geo.path_end - geo.path_start)


def mixed_modification(pair, scale=1.0) -> jg.PairModification:
    """Every kind of modification at once: parabolic pinion tip relief, linear pinion root
    relief, linear gear tip relief, crowning on both (`scale` times their amounts)."""
    path = path_length(pair)
    pinion = jg.ToothModification(
        tip_relief=scale * 6e-6,
        tip_relief_length=0.3 * path,
        tip_relief_exponent=2,
        root_relief=scale * 2e-6,
        root_relief_length=0.15 * path,
        crowning=scale * 3e-6,
    )
    gear = jg.ToothModification(
        tip_relief=scale * 4e-6, tip_relief_length=0.25 * path, crowning=scale * 1e-6
    )
    return jg.PairModification(pinion, gear)


def long_relief(pair, torque) -> jg.PairModification:
    """Linear tip relief on pinion and gear sized for `torque`: the amount the deflection
    of one tooth pair across the face, `F / (b <k>)`, over the double-contact zone
    `(eps_alpha - 1) p_bt` (the classical long relief)."""
    geo = pair.geometry()
    force = torque / float(geo.pinion.base_radius)
    mean = float(path_stiffness(pair).total) / path_length(pair)  # mean_slice_stiffness
    amount = force / (float(pair.face_width) * mean)
    length = float((geo.contact_ratio - 1) * geo.transverse_base_pitch)
    tooth = jg.ToothModification(tip_relief=amount, tip_relief_length=length)
    return jg.PairModification(tooth, tooth)


# --- the modification ---


def test_separation_of_each_modification(helical):
    pair, geo = helical, helical.geometry()
    start, end, b = float(geo.path_start), float(geo.path_end), float(pair.face_width)
    none = jg.ToothModification()
    path = path_length(pair)
    ell, c = 0.3 * path, 4e-6
    cases = [  # (pinion, gear, roll, y, expected)
        (jg.ToothModification(tip_relief=c, tip_relief_length=ell), none, end, b / 2, c),
        (jg.ToothModification(tip_relief=c, tip_relief_length=ell), none, end - ell / 2, 0, c / 2),
        (jg.ToothModification(tip_relief=c, tip_relief_length=ell), none, end - ell, 0, 0.0),
        (
            jg.ToothModification(tip_relief=c, tip_relief_length=ell, tip_relief_exponent=2),
            none,
            end - ell / 2,
            0,
            c / 4,
        ),
        (none, jg.ToothModification(tip_relief=c, tip_relief_length=ell), start, 0, c),
        (none, jg.ToothModification(tip_relief=c, tip_relief_length=ell), end, 0, 0.0),
        (jg.ToothModification(root_relief=c, root_relief_length=ell), none, start, 0, c),
        (none, jg.ToothModification(root_relief=c, root_relief_length=ell), end, 0, c),
        (jg.ToothModification(crowning=c), jg.ToothModification(crowning=c), start, 0, 2 * c),
        (jg.ToothModification(crowning=c), none, start, b / 2, 0.0),
        (jg.ToothModification(crowning=c), none, start, b / 4, c / 4),
    ]
    for pinion, gear, roll, y, expected in cases:
        got = float(jg.separation(pinion, gear, pair, roll, y))
        assert got == pytest.approx(expected, rel=1e-12, abs=1e-20), (pinion, gear, roll, y)
    pinion = jg.ToothModification(tip_relief=c, tip_relief_length=ell, crowning=c)
    normal = jg.separation(pinion, none, pair, end, 0.0, direction="normal")
    transverse = jg.separation(pinion, none, pair, end, 0.0)
    assert float(normal) == pytest.approx(float(transverse * jnp.cos(geo.base_helix_angle)))
    # Unmodified: exactly zero everywhere.
    roll = jnp.linspace(start, end, 41)[:, None]
    y = jnp.linspace(0.0, b, 17)[None, :]
    assert np.all(np.asarray(jg.separation(none, none, pair, roll, y)) == 0.0)


@pytest.mark.parametrize(
    "fields, named",
    [
        ({"tip_relief": -1e-6, "tip_relief_length": 1e-3}, "tip_relief must be >= 0"),
        ({"root_relief_length": -1e-3}, "root_relief_length must be >= 0"),
        ({"crowning": -1e-6}, "crowning must be >= 0"),
        ({"tip_relief": 1e-6}, "tip_relief_length must be positive"),
        ({"tip_relief_exponent": 3}, "tip_relief_exponent must be 1"),
    ],
)
def test_bad_modification_is_refused_naming_the_field(fields, named):
    with pytest.raises(ValueError, match=named):
        jg.ToothModification(**fields)


def test_relief_longer_than_the_path_and_bad_inputs_are_refused(helical):
    too_long = jg.ToothModification(tip_relief=1e-6, tip_relief_length=1.01 * path_length(helical))
    none = jg.ToothModification()
    with pytest.raises(ValueError, match="pinion.tip_relief_length .* longer than the path"):
        jg.separation(too_long, none, helical, 0.01, 0.0)
    with pytest.raises(ValueError, match="gear.tip_relief_length .* longer than the path"):
        jg.static_transmission_error(
            helical, 10.0, PHASES, modification=jg.PairModification(none, too_long)
        )
    with pytest.raises(ValueError, match="torque must not be negative"):
        jg.static_transmission_error(helical, -1.0, PHASES)
    with pytest.raises(ValueError, match="pair_errors must have shape"):
        jg.static_transmission_error(helical, 1.0, PHASES, pair_errors=jnp.zeros((2, 2)))
    with pytest.raises(ValueError, match="direction"):
        jg.static_transmission_error(helical, 1.0, PHASES, direction="axial")


# --- the unmodified limit and simple analytic cases ---


@pytest.mark.parametrize("direction", ["transverse", "normal"])
def test_unmodified_ste_is_force_over_mesh_stiffness(helical, spur, direction):
    for pair in (helical, spur):
        geo = pair.geometry()
        contact = jg.loaded_contact(pair, 40.0, PHASES, direction=direction)
        k = mesh_stiffness(pair, PHASES, direction=direction)
        force = 40.0 / float(geo.pinion.base_radius)
        if direction == "normal":
            force /= float(jnp.cos(geo.base_helix_angle))
        assert float(contact.force) == pytest.approx(force, rel=1e-14)
        np.testing.assert_allclose(contact.transmission_error, force / k, rtol=1e-12)
        np.testing.assert_allclose(contact.stiffness, k, rtol=1e-12)
        assert np.all(np.asarray(contact.kinematic_error) == 0.0)
        assert np.all(np.asarray(contact.converged))


def test_pair_errors_and_the_kinematic_error(spur):
    """A common error `e` on every tooth pair shifts the STE by `e`; a linear pinion tip
    relief alone leaves, unloaded, the gap of the pair nearest to the path's end in single
    contact zero and in double contact that of the other pair (zero too): the kinematic
    error is zero, and one pair proud by `e` makes it `-e` while in contact."""
    force = 40.0 / float(spur.geometry().pinion.base_radius)
    shifted = jg.static_transmission_error(spur, 40.0, PHASES, pair_errors=jnp.full(1, 2e-6))
    k = mesh_stiffness(spur, PHASES)
    np.testing.assert_allclose(shifted, 2e-6 + force / k, rtol=1e-12)
    pinion = jg.ToothModification(tip_relief=5e-6, tip_relief_length=0.2 * path_length(spur))
    mod = jg.PairModification(pinion, jg.ToothModification())
    unloaded = jg.kinematic_transmission_error(spur, PHASES, modification=mod)
    assert np.all(np.asarray(unloaded) == 0.0)
    errors = jnp.asarray([0.0, -1e-6, 0.0])
    none = mixed_modification(spur, scale=0.0)  # unmodified, of the reference test's kind
    unloaded = jg.kinematic_transmission_error(
        spur, THREE_CYCLES, modification=none, pair_errors=errors
    )
    unloaded = np.asarray(unloaded)
    # The pair entering at phase 1 is in mesh over [1, 1 + eps_alpha].
    eps = float(spur.geometry().contact_ratio)
    phase = np.asarray(THREE_CYCLES)
    in_mesh = (phase % 3 >= 1) & (phase % 3 <= 1 + eps)
    np.testing.assert_array_equal(unloaded, np.where(in_mesh, -1e-6, 0.0))


# --- an independent reference: SciPy quadrature and root finding on the slice balance ---


def reference_ste(pair, torque, phases, mod, errors=(0.0,)):
    """The loaded STE by `quad` across the face of each contact line and `brentq` on the
    force balance, with the gap written out from the definitions and the slice stiffness
    a NumPy evaluation of the path's Chebyshev series."""
    geo = pair.geometry()
    start, end = float(geo.path_start), float(geo.path_end)
    p_bt, tan_b = float(geo.transverse_base_pitch), float(np.tan(geo.base_helix_angle))
    b = float(pair.face_width)
    c = np.asarray(path_stiffness(pair).coefficients)
    stiffness = lambda xi: chebyshev.chebval((2 * xi - start - end) / (end - start), c)
    crown = float(mod.pinion.crowning + mod.gear.crowning)
    reliefs = []  # (amount, onset, length, +1 at the path's end / -1 at its start, exponent)
    for m, tip_at_end in ((mod.pinion, True), (mod.gear, False)):
        for part, at_end in (("tip", tip_at_end), ("root", not tip_at_end)):
            amount, length = (float(getattr(m, f"{part}_relief{s}")) for s in ("", "_length"))
            if amount > 0:
                onset = end - length if at_end else start + length
                exponent = getattr(m, f"{part}_relief_exponent")
                reliefs.append((amount, onset, length, 1 if at_end else -1, exponent))

    def gap(xi, y, e):
        s = crown * (2 * y / b - 1) ** 2 + e
        for amount, onset, length, side, exponent in reliefs:
            s += amount * max(side * (xi - onset) / length, 0.0) ** exponent
        return s

    force = torque / float(geo.pinion.base_radius)
    out = []
    for phase in phases:
        lines = []  # (front, y range, error, break points)
        for j in range(12):
            front = start + (phase % 1 + j) * p_bt
            e = errors[int(np.floor(phase) - j) % len(errors)]
            if tan_b == 0:
                if start <= front <= end:
                    lines.append((front, 0.0, b, e, []))
                continue
            lo, hi = max((front - end) / tan_b, 0.0), min((front - start) / tan_b, b)
            if hi > lo:
                cuts = [(front - r[1]) / tan_b for r in reliefs]
                lines.append((front, lo, hi, e, [q for q in cuts if lo < q < hi]))

        def line_load(d, front, lo, hi, e, cuts):
            def load(y):
                xi = front - tan_b * y
                return stiffness(xi) * max(d - gap(xi, y, e), 0.0)

            options = {"points": cuts or None, "epsabs": 0, "epsrel": 1e-12, "limit": 200}
            return integrate.quad(load, lo, hi, **options)[0]

        def balance(d, lines=lines):
            return sum(line_load(d, *line) for line in lines) - force

        least = min(
            min(gap(f - tan_b * at, at, e) for at in np.linspace(lo, hi, 201))
            for f, lo, hi, e, _ in lines
        )
        upper = least + 1e-6
        while balance(upper) < 0:
            upper = least + 2 * (upper - least)
        out.append(optimize.brentq(balance, least, upper, xtol=1e-22, rtol=1e-15))
    return np.asarray(out)


@pytest.mark.claim(
    "the loaded static transmission error of modified teeth",
    reference="an independent load-sharing solve with SciPy's root finder",
    tolerance="rtol 1e-8",
)
def test_against_an_independent_scipy_load_sharing_solve(helical, spur):
    mod = mixed_modification(helical)
    got = jg.static_transmission_error(
        helical, 50.0, THREE_CYCLES, modification=mod, pair_errors=ERRORS
    )
    pick = np.asarray([2, 29])  # phases 0.117 and 1.383
    phases = np.asarray(THREE_CYCLES)[pick]
    want = reference_ste(helical, 50.0, phases, mod, tuple(np.asarray(ERRORS)))
    np.testing.assert_allclose(np.asarray(got)[pick], want, rtol=1e-8)
    # Spur: every slice of a line at one roll, the crowning alone varies across the face.
    path = path_length(spur)
    tooth = jg.ToothModification(tip_relief=8e-6, tip_relief_length=0.3 * path, crowning=2e-6)
    mod = jg.PairModification(tooth, tooth)
    got = jg.static_transmission_error(spur, 50.0, PHASES, modification=mod)
    pick = np.asarray([3, 25, 54])
    want = reference_ste(spur, 50.0, np.asarray(PHASES)[pick], mod)
    np.testing.assert_allclose(np.asarray(got)[pick], want, rtol=1e-8)


def test_face_integral_is_exact_for_the_interpolated_stiffness(helical):
    """17 Gauss-Legendre nodes a piece integrate the degree-33 polynomial `k (delta - s)`
    exactly (the default is 20): the STE agrees to rounding."""
    options = {"modification": mixed_modification(helical), "pair_errors": ERRORS}
    default = jg.static_transmission_error(helical, 30.0, THREE_CYCLES, **options)
    few = jg.FaceQuadrature(n_nodes=17)
    exact = jg.static_transmission_error(helical, 30.0, THREE_CYCLES, face=few, **options)
    np.testing.assert_allclose(exact, default, rtol=1e-12)


# --- the tip-relief trend (Harris' map) ---


def test_tip_relief_for_the_design_load_lowers_its_ste_and_raises_it_at_light_load(spur, helical):
    design = 50.0  # N m, a 7 um static deflection of this spur pair
    relief = long_relief(spur, design)
    peak = lambda pair, torque, mod: float(
        jg.ste_peak_to_peak(pair, torque, n_phase=N_PHASE, modification=mod)
    )
    plain_design, relieved_design = peak(spur, design, None), peak(spur, design, relief)
    plain_light, relieved_light = peak(spur, design / 10, None), peak(spur, design / 10, relief)
    assert relieved_design < 0.4 * plain_design  # 1.05 um against 3.44 um
    assert relieved_light > 5 * plain_light  # 3.91 um against 0.34 um
    # Unloaded, the STE is the lesser gap of the two pairs in double contact, at most C_a / 2
    # (mid-way through it), and zero in single contact.
    unloaded = np.asarray(jg.kinematic_transmission_error(spur, PHASES, modification=relief))
    amount = float(relief.pinion.tip_relief)
    assert 0.49 * amount < unloaded.max() <= 0.5 * amount * (1 + 1e-12)
    assert np.mean(unloaded == 0.0) == pytest.approx(
        2 - float(spur.geometry().contact_ratio), abs=0.02
    )
    # Helical: it runs, converges, and a zero relief reproduces the unmodified STE exactly.
    zero = jg.ToothModification(tip_relief=0.0, tip_relief_length=1e-3)
    same = jg.static_transmission_error(
        helical, design, PHASES, modification=jg.PairModification(zero, zero)
    )
    plain = jg.static_transmission_error(helical, design, PHASES)
    np.testing.assert_allclose(same, plain, rtol=1e-13)
    contact = jg.loaded_contact(helical, design, PHASES, modification=long_relief(helical, design))
    assert np.all(np.asarray(contact.converged)) and int(jnp.max(contact.steps)) < 10
    assert np.all(np.asarray(contact.transmission_error) > np.asarray(plain))


# --- derivatives, compilation ---


def test_loaded_stiffness_is_the_slope_of_the_force_balance(helical):
    """`dF/d(delta)` at the loaded point against a central difference of the STE in the
    torque: `d(delta)/dT = 1 / (r_b1 dF/d(delta))`; below the unmodified stiffness."""
    tooth = jg.ToothModification(tip_relief=6e-6, tip_relief_length=0.3 * path_length(helical))
    mod = jg.PairModification(tooth, tooth)
    r_b1 = float(helical.geometry().pinion.base_radius)
    stiffness = jg.loaded_mesh_stiffness(helical, 30.0, PHASES, modification=mod)
    ste = lambda t: jg.static_transmission_error(helical, t, PHASES, modification=mod)
    h = 30.0 * 1e-5
    difference = (ste(30.0 + h) - ste(30.0 - h)) / (2 * h)
    np.testing.assert_allclose(difference, 1 / (r_b1 * stiffness), rtol=1e-6)
    assert np.all(np.asarray(stiffness) < np.asarray(mesh_stiffness(helical, PHASES)))


def test_ste_rms_gradients_match_central_differences(helical):
    """`jax.grad` of the RMS objective in the relief amount, the relief length and the
    torque (the implicit gradient through the root and through its target)."""
    design = 50.0
    relief = long_relief(helical, design)
    grad_torque, grad = jax.grad(jg.ste_rms, argnums=(1, 2))(
        helical, jnp.asarray(design), relief, N_PHASE
    )
    rms = lambda torque, mod: float(jg.ste_rms(helical, torque, mod, N_PHASE))
    amount = lambda m: m.pinion.tip_relief
    length = lambda m: m.gear.tip_relief_length
    for where, scale in ((amount, 1e-6), (length, 1e-3)):
        h = 1e-5 * scale
        value = float(where(relief))
        up, down = (
            rms(design, eqx.tree_at(where, relief, jnp.asarray(value + s, jnp.float64)))
            for s in (h, -h)
        )
        difference = (up - down) / (2 * h)
        assert float(where(grad)) == pytest.approx(difference, rel=1e-5)
        assert abs(difference) > 0
    h = 1e-5 * design
    difference = (rms(design + h, relief) - rms(design - h, relief)) / (2 * h)
    assert float(grad_torque) == pytest.approx(difference, rel=1e-5)


# a compilation of its own (3 s)
@pytest.mark.slow(
    repeats="test_transmission_error.py::test_against_an_independent_scipy_load_sharing_solve"
)
def test_vmap_over_torques_equals_a_loop_and_compiles_once(helical):
    relief = long_relief(helical, 50.0)
    torques = jnp.asarray([10.0, 50.0, 90.0])

    @eqx.filter_jit
    @eqx.debug.assert_max_traces(max_traces=1)
    def batched(pair, mod, torques):
        ste = lambda t: jg.static_transmission_error(pair, t, PHASES, modification=mod)
        return jax.vmap(ste)(torques)

    got = batched(helical, relief, torques)
    loop = [jg.static_transmission_error(helical, t, PHASES, modification=relief) for t in torques]
    np.testing.assert_allclose(got, np.stack(loop), rtol=1e-12)
    batched(helical, long_relief(helical, 70.0), torques + 1.0)  # no new trace


# --- the command line ---


def test_cli_ste_json_figure_and_errors(tmp_path):
    runner = CliRunner()
    out = tmp_path / "ste.png"
    args = ["ste", "--preset", "zhang2025_v0", "--torque", "50", "--samples", str(N_PHASE)]
    args += ["--tip-relief", "5e-6", "--relief-length", "2e-3", "--json", "--out", str(out)]
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    assert result.stderr == ""
    data = json.loads(result.stdout)
    pair = zhang_pair()
    plain = jg.static_transmission_error(pair, 50.0, PHASES)
    assert data["unmodified"]["ste_mean"] == pytest.approx(float(jnp.mean(plain)), rel=1e-12)
    tooth = jg.ToothModification(tip_relief=5e-6, tip_relief_length=2e-3)
    mod = jg.PairModification(tooth, tooth)
    peak = float(jg.ste_peak_to_peak(pair, 50.0, n_phase=N_PHASE, modification=mod))
    assert data["modified"]["ste_peak_to_peak"] == pytest.approx(peak, rel=1e-12)
    assert out.stat().st_size > 10_000 and data["figures"] == [str(out)]
    set_args = ["ste", "-p", "zhang2025_v0", "--set", "helix_angle=0", "--samples", str(N_PHASE)]
    spur = runner.invoke(app, [*set_args, "--torque", "50", "--json"])
    assert spur.exit_code == 0, spur.output
    assert json.loads(spur.stdout)["helix_angle"] == 0.0
    for bad, named in (
        (["--tip-relief", "-1e-6"], "--tip-relief"),
        (["--relief-length", "1"], "--relief-length"),
        (["--torque", "-5"], "--torque"),
        (["--set", "pinion.foo=1"], "pinion.foo"),
    ):
        result = runner.invoke(app, ["ste", "-p", "zhang2025_v0", "--tip-relief", "1e-6", *bad])
        assert result.exit_code == 2, result.output
        assert result.stderr.startswith("error: ") and named in result.stderr, result.stderr
        assert len(result.stderr.strip().splitlines()) == 1 and result.stdout == ""
