"""Families of response curves (`jaxgear.continue_family`, `continue_response_family`): every
branch of the family, stepped side by side in one compiled loop, is the branch that
`continue_orbits` follows alone at that value, and its folds are the closed form's."""

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import pytest
from _duffing_reference import duffing_family, harmonic_balance_folds
from helpers import assert_refused
from typer.testing import CliRunner

import jaxgear as jg
from jaxgear._cli._app import app
from jaxgear._sweep._continuation import ContinuationOptions, continue_orbits


def _with_force(family, value):
    return eqx.tree_at(lambda f: f.vector_field.force, family, value)


ONE_TERM = ContinuationOptions(step=0.02, max_step=0.05, rtol=1e-13, atol=1e-14)
FORCES = (0.003, 0.015, 0.02)  # below the cusp (no fold), the tests' force, above


@pytest.fixture(scope="module")
def one_term_family():
    family = duffing_family(0.1)
    method = jg.HarmonicBalance(harmonics=1)
    curves = jg.continue_family(
        family,
        _with_force,
        FORCES,
        0.8,
        1.2,
        jnp.zeros(2),
        options=ONE_TERM,
        method=method,
        parameter_name="drive",
        parameter2_name="force",
    )
    return family, method, curves


@pytest.mark.claim(
    "a family of response curves, stepped side by side, is each curve followed alone, folds "
    "included",
    reference="continue_orbits at each value; the one-term Duffing closed form's folds",
    tolerance="points 1e-12; folds 1e-8",
)
def test_each_curve_of_the_family_is_the_curve_followed_alone(one_term_family):
    family, method, curves = one_term_family
    assert curves.parameter2_name == "force" and len(curves.branches) == len(FORCES)
    for force, branch, folds in zip(FORCES, curves.branches, curves.folds(), strict=True):
        alone = continue_orbits(
            _with_force(family, jnp.asarray(force)),
            0.8,
            1.2,
            jnp.zeros(2),
            options=ONE_TERM,
            method=method,
            parameter_name="drive",
        )
        assert branch.status == alone.status == "reached stop"
        # The same steps, taken in a vmapped loop: measured 2e-15 in drive, 8e-15 in state.
        np.testing.assert_allclose(branch.parameter, alone.parameter, rtol=0, atol=1e-12)
        np.testing.assert_allclose(branch.state, alone.state, rtol=0, atol=1e-12)
        np.testing.assert_array_equal(branch.stability_code, alone.stability_code)
        # Below the cusp the curve has no fold; above it two, at the closed form's drives.
        expected = harmonic_balance_folds(0.1, force=force)
        assert len(folds) == len(expected) == (0 if force < 0.01 else 2)
        np.testing.assert_allclose(np.sort(folds), expected, atol=1e-8)


def test_the_family_as_one_dataset(one_term_family):
    _, _, curves = one_term_family
    ds = curves.to_dataset()
    assert ds.sizes["curve"] == len(FORCES) and list(ds["force"].values) == list(FORCES)
    assert ds.attrs["parameter2"] == "force" and list(ds["status"].values) == ["reached stop"] * 3
    for k, branch in enumerate(curves.branches):
        count = int(ds["points"].values[k])
        assert count == branch.parameter.shape[0]
        np.testing.assert_array_equal(ds["parameter"].values[k, :count], branch.parameter)
        assert np.isnan(ds["parameter"].values[k, count:]).all()  # the padding
    found = ds["bifurcation_parameter"].values
    assert np.isnan(found[0]).all() and np.isfinite(found[1:]).all()  # no fold below the cusp


def test_continue_command_writes_a_family(tmp_path):
    out, plot = tmp_path / "f.nc", tmp_path / "f.png"
    args = ["continue", "speed", "8700", "8710", "--preset", "zhang2025_v0", "--max-points", "4"]
    args += ["--samples", "8", "--family", "mesh_damping_ratio", "0.05,0.06"]
    result = CliRunner().invoke(app, [*args, "--out", str(out), "--plot", str(plot)])
    assert result.exit_code == 0, result.output
    assert "mesh_damping_ratio = 0.06: 4 orbits" in result.stdout
    ds = jg.load_sweep(out)
    assert list(ds["mesh_damping_ratio"].values) == [0.05, 0.06]
    assert ds.sizes["curve"] == 2 and ds.sizes["point"] == 4 and plot.stat().st_size > 0
    # The two curves differ: the heavier damping lowers the response.
    assert not np.allclose(ds["state_at_section"].values[0], ds["state_at_section"].values[1])
    for extra, message in (
        (["--fold", "backlash", "1e-5", "2e-5"], "--family: not with --fold or --flip"),
        (["--family", "mesh_damping_ratio", "0.05,x"], "--family mesh_damping_ratio: expected"),
        (["--family", "mesh_damping_ratio", "0.05,-1"], "--family mesh_damping_ratio = -1"),
    ):
        base = [a for a in args if a not in ("--family", "mesh_damping_ratio", "0.05,0.06")]
        family = [] if "--family" in extra else ["--family", "mesh_damping_ratio", "0.05,0.06"]
        result = CliRunner().invoke(app, [*base, *family, *extra, "--out", str(tmp_path / "g.nc")])
        assert_refused(result, message)
    assert not (tmp_path / "g.nc").exists()


def test_the_family_checks_its_input(one_term_family, preset_v0):
    family, method, _ = one_term_family
    args = (family, _with_force)
    with pytest.raises(ValueError, match="values must be a non-empty vector"):
        jg.continue_family(*args, [], 0.8, 1.2, jnp.zeros(2), method=method)
    with pytest.raises(ValueError, match="values must be a non-empty vector"):
        jg.continue_family(*args, [0.01, np.nan], 0.8, 1.2, jnp.zeros(2), method=method)
    with pytest.raises(ValueError, match="guess must have shape"):
        jg.continue_family(*args, [0.01, 0.02], 0.8, 1.2, jnp.zeros((3, 2)), method=method)
    with pytest.raises(RuntimeError, match="force = 0.01 from the guess"):
        jg.continue_family(
            *args,
            [0.01],
            0.8,
            1.2,
            jnp.full(2, 1e6),
            method=method,
            parameter2_name="force",
        )
    with pytest.raises(ValueError, match="second must differ from parameter"):
        jg.continue_response_family(preset_v0, "speed", 8000, 9000, "speed", [1.0])
    with pytest.raises(ValueError, match="mesh_damping_ratio"):
        jg.continue_response_family(
            preset_v0, "speed", 8000, 9000, "mesh_damping_ratio", [0.05, -1.0]
        )
    with pytest.raises(ValueError, match="guess must have shape"):
        jg.continue_response_family(
            preset_v0, "speed", 8000, 9000, "mesh_damping_ratio", [0.05], np.zeros((2, 4))
        )


@pytest.mark.claim(
    "a family of the gear pair's frequency-response curves by harmonic balance, one per "
    "damping ratio, is each curve followed alone",
    reference="continue_response at each damping ratio, the same method and options",
    tolerance="speeds 1e-8 rpm; folds 1e-6 rpm",
)
def test_gear_pair_family_in_the_damping_ratio(preset_v0):
    ratios = (0.05, 0.06)
    method = jg.HarmonicBalance(harmonics=8, stability=jg.MonodromyStability())
    options = ContinuationOptions(max_points=60)
    curves = jg.continue_response_family(
        preset_v0,
        "speed",
        8700,
        8900,
        "mesh_damping_ratio",
        ratios,
        method=method,
        options=options,
    )
    assert curves.parameter2_name == "mesh_damping_ratio"
    setter = jg.ModelParameter("mesh_damping_ratio")
    for ratio, branch in zip(ratios, curves.branches, strict=True):
        model = setter(preset_v0.forced_family("speed"), jnp.asarray(ratio)).base
        alone = jg.continue_response(model, "speed", 8700, 8900, method=method, options=options)
        assert branch.status == alone.status
        np.testing.assert_allclose(branch.parameter, alone.parameter, rtol=0, atol=1e-8)
        np.testing.assert_allclose(branch.state, alone.state, rtol=1e-8, atol=1e-12)
        a, b = branch.bifurcations(), alone.bifurcations()
        assert [label for label, _, _ in a] == [label for label, _, _ in b]
        np.testing.assert_allclose([p for _, p, _ in a], [p for _, p, _ in b], atol=1e-6)
    # The hysteresis loop of the lighter damping closes at the heavier one.
    folds = curves.folds()
    assert len(folds[0]) >= 2 and len(folds[1]) < len(folds[0])
