"""The fault dataset generator and the `--fault` option of the command line."""

import json

import jax.numpy as jnp
import numpy as np
import pytest
from helpers import numpy_indicators
from typer.testing import CliRunner

import jaxgear as jg
from jaxgear._cli._app import app
from jaxgear._cli._faults import parse_faults
from jaxgear._sweep._dataset import fault_conditions, fault_dataset
from jaxgear._sweep._store import SweepStore


SMALL = dict(transient_revolutions=3, revolutions=2, samples_per_mesh=8)


def _model():
    return jg.dynamics_from_config(jg.load_config("zhang2025_v0"))


def test_parse_faults_reads_every_field_and_names_bad_entries():
    c = parse_faults(
        [
            "pinion[2].crack_depth=1e-3",
            "pinion[2].crack_angle=60deg",
            "pinion[2].crack_front=parabolic",
            "pinion[2].crack_slices=4",
            "gear[7].missing=true",
        ]
    )
    p = c.of("pinion", 2)
    assert float(p.crack_depth) == 1e-3 and p.crack_front == "parabolic" and p.crack_slices == 4
    np.testing.assert_allclose(float(p.crack_angle), np.pi / 3, rtol=1e-15)
    assert np.isinf(float(c.of("gear", 7).lost_height))
    for spec, message in [
        ("wheel[0].crack_depth=1", "expected GEAR"),
        ("pinion[0].crak=1", "crak is not a field"),
        ("pinion[0].crack_depth=deep", "not a number"),
        ("pinion[0].crack_depth=-1e-3", r"pinion\[0\]: crack_depth must be >= 0"),
    ]:
        with pytest.raises(ValueError, match=message):
            parse_faults([spec])


def test_severity_measures():
    pair = _model().pair
    geo = pair.geometry()
    crack = fault_conditions(pair, "crack", 0.25).of("pinion", 0)
    h_root = float(jg.tooth_section(geo.pinion).root_half_width)
    np.testing.assert_allclose(float(crack.crack_depth), 0.25 * 2 * h_root, rtol=1e-14)
    spall = fault_conditions(pair, "spall", 0.2).of("pinion", 0)
    path = float(geo.path_end - geo.path_start)
    np.testing.assert_allclose(float(spall.spall_length), 0.2 * path, rtol=1e-14)
    with pytest.raises(ValueError, match="fault must be one of"):
        fault_conditions(pair, "rust", 0.1)


@pytest.mark.claim(
    "the fault dataset's condition indicators are those of the signals it stores",
    reference="the TSA and every indicator recomputed with NumPy from the stored DTE and "
    "acceleration",
    tolerance="TSA rtol 1e-12; indicators rtol 1e-9",
)
def test_dataset_indicators_recomputed_with_numpy_from_its_signals(preset_v0):
    """A healthy and a cracked pinion at one speed (the small configuration: 3 transient
    and 2 kept revolutions, 8 samples a mesh period): the stored TSA is the average of the
    stored signal's revolutions, and every stored indicator of both signals equals the
    NumPy computation from that signal; the crack raises the DTE's FM0 and sideband level."""
    ds = fault_dataset(preset_v0, fault="crack", severities=[0.0, 0.5], speeds=[6000.0], **SMALL)
    z1, spr = int(ds.attrs["pinion_teeth"]), int(ds.attrs["samples_per_revolution"])
    assert spr == 8 * z1 and bool(np.all(ds.successful))
    for signal in ("dte", "acceleration"):
        x = ds[signal].values
        assert x.shape == (2, 2 * spr)
        tsa = x.reshape(2, 2, spr).mean(1)
        np.testing.assert_allclose(ds[f"{signal}_tsa"].values, tsa, rtol=1e-12, atol=0)
        for point in range(2):
            for name, expected in numpy_indicators(tsa[point], z1).items():
                found = float(ds[f"{signal}_{name}"].values[point])
                assert found == pytest.approx(expected, rel=1e-9), (signal, name, point)
    for name in ("dte_fm0", "dte_sideband_level"):
        assert ds[name].values[1] > ds[name].values[0], name


@pytest.mark.slow(
    repeats="test_dataset.py::test_dataset_indicators_recomputed_with_numpy_from_its_signals"
)
def test_a_dataset_resumes_and_its_indicators_rise_with_crack_depth(tmp_path):
    """Three crack depths at one speed, one chunk each: the sideband level and FM0 of the
    DTE's TSA rise monotonically with depth; a second run reads the stored chunks."""
    store = SweepStore(tmp_path / "store")
    computed = []
    kwargs = dict(fault="crack", severities=[0.0, 0.3, 0.6], speeds=[6000.0], chunk_size=1, **SMALL)
    first = fault_dataset(_model(), store=store, progress=lambda d, n: computed.append(d), **kwargs)
    assert computed == [1, 2, 3]
    assert bool(np.all(first.successful))
    assert first.sizes["time"] == 2 * 21 * 8 and first.sizes["angle"] == 21 * 8
    for name in ("dte_sideband_level", "dte_fm0", "dte_crest_factor"):
        assert np.all(np.diff(first[name].values) > 0), name
    again = []
    second = fault_dataset(_model(), store=store, progress=lambda d, n: again.append(d), **kwargs)
    assert again == []  # everything came from the store
    np.testing.assert_array_equal(second.dte.values, first.dte.values)
    # noise from a seeded key: reproducible, and of the stated size
    noisy = fault_dataset(_model(), store=store, noise=0.05, seed=3, **kwargs)
    again_noisy = fault_dataset(_model(), store=store, noise=0.05, seed=3, **kwargs)
    np.testing.assert_array_equal(noisy.dte.values, again_noisy.dte.values)
    added = noisy.dte.values - first.dte.values
    ratio = np.std(added, -1) / np.std(first.dte.values, -1)
    np.testing.assert_allclose(ratio, 0.05, rtol=0.15)


def test_bad_dataset_inputs_are_refused_by_name():
    for kwargs, message in [
        (dict(fault="crack", severities=[0.0, 0.8], speeds=[3000.0]), "severities"),
        (dict(fault="crack", severities=[0.1], speeds=[-3000.0]), "speeds"),
        (dict(fault="wear", severities=[0.1], speeds=[3000.0]), "fault"),
        (dict(fault="crack", severities=[0.1], speeds=[3000.0], revolutions=0), "revolutions"),
        (
            dict(fault="crack", severities=[0.1], speeds=[3000.0], mesh=1),
            r"mesh must be .*\[0, 1\)",
        ),
    ]:
        with pytest.raises(ValueError, match=message):
            fault_dataset(_model(), **kwargs)


def test_tvms_command_with_a_fault(tmp_path):
    out = tmp_path / "crack.png"
    result = CliRunner().invoke(
        app,
        [
            "tvms",
            "--preset",
            "zhang2025_v0",
            "--fault",
            "pinion[0].crack_depth=1.5e-3",
            "--out",
            str(out),
            "--json",
        ],
    )
    assert result.exit_code == 0, result.output
    record = json.loads(result.output)["faults"]
    assert record["period_cycles"] == 21
    assert 0 < record["largest_relative_loss"] < 0.1
    assert record["faulty_mean"] < record["healthy_mean"]
    # the figure: a PNG image with something drawn on it (not one flat colour)
    import matplotlib.image

    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    image = matplotlib.image.imread(out)
    assert image.ndim == 3 and min(image.shape[:2]) > 100 and float(image[..., :3].std()) > 0.01
    bad = CliRunner().invoke(
        app, ["tvms", "--preset", "zhang2025_v0", "--fault", "pinion[0].crack_depth=5e-3"]
    )
    assert bad.exit_code == 2
    assert "pinion[0].crack_depth" in bad.output and len(bad.output.strip().splitlines()) == 1


@pytest.mark.slow(
    repeats="test_dataset.py::test_dataset_indicators_recomputed_with_numpy_from_its_signals"
)
def test_the_dataset_command_writes_a_netcdf(tmp_path):
    import xarray as xr

    out = tmp_path / "faults.nc"
    args = ["dataset", "--preset", "zhang2025_v0", "--fault", "chip", "--severity", "0,0.5"]
    args += [
        "--speeds",
        "5000",
        "--transient",
        "2",
        "--revolutions",
        "2",
        "--samples-per-mesh",
        "8",
    ]
    args += ["--chunk-size", "2", "--out", str(out)]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    data = xr.open_dataset(out)
    assert data.attrs["fault"] == "chip" and list(data.severity.values) == [0.0, 0.5]
    assert float(jnp.max(jnp.abs(jnp.asarray(data.dte_tsa.values)))) > 0
    assert not (tmp_path / "faults.nc.chunks").exists()


def test_the_dataset_command_cracks_the_second_stages_pinion(tmp_path):
    """`jaxgear dataset` on the two-stage preset with the crack on the stage-2 pinion
    (`--mesh 1`; 23 teeth on the intermediate shaft, so one of its revolutions is one
    section period of the train, 65 input-mesh periods): the signals cover whole
    revolutions of that pinion and repeat from one to the next (the motion has settled);
    against the healthy run, the crack raises the DTE's FM0 and sideband level, and the
    change of the DTE's TSA is confined to under 2 tooth pitches of the revolution, as one
    cracked tooth's passage through the contact must be."""
    import xarray as xr

    out = tmp_path / "p2.nc"
    args = ["dataset", "--preset", "ev_reducer_2stage", "--mesh", "1", "--fault", "crack"]
    args += ["--severity", "0,0.5", "--speeds", "11000", "--transient", "3"]
    args += ["--revolutions", "2", "--samples-per-mesh", "8", "--chunk-size", "2"]
    result = CliRunner().invoke(app, [*args, "--out", str(out)])
    assert result.exit_code == 0, result.output
    data = xr.load_dataset(out)
    assert data.attrs["fault_mesh"] == 1 and data.attrs["pinion_teeth"] == 23
    spr = int(data.attrs["samples_per_revolution"])
    assert spr == 23 * 8 and bool(np.all(data.successful))
    dte = data.dte.values
    turns = dte.reshape(2, 2, spr)
    np.testing.assert_allclose(turns[:, 1], turns[:, 0], rtol=0, atol=1e-3 * np.ptp(dte))
    for name in ("dte_fm0", "dte_sideband_level"):
        assert data[name].values[1] > data[name].values[0], name
    change = np.abs(data.dte_tsa.values[1] - data.dte_tsa.values[0])
    where = np.flatnonzero(change > 0.5 * change.max())
    gaps = np.diff(np.r_[where, where[0] + spr])  # round the revolution
    span = spr - gaps.max()  # the shortest arc holding every such sample
    assert span / spr * 23 < 2  # in tooth pitches


def test_bearing_forces_of_the_pair_and_of_its_one_mesh_train_agree():
    """The same model as a pair and as a one-mesh train: the bearing forces, and their mean
    along the line of action equals minus the static mesh load's share on each gear."""
    model = jg.dynamics_from_config(jg.load_config("zhang2025_v0", overrides=["speed=5000"]))
    train = jg.GearTrain.from_pair(model)
    horizon = dict(transient_periods=20, kept_periods=4, samples_per_period=16)
    r = jg.simulate(model, **horizon)
    pair_forces = jg.bearing_forces(r)
    train_forces = jg.bearing_forces(jg.simulate(train, **horizon))
    assert pair_forces.shape == train_forces.shape == (4 * 16 + 1, 2, 2)
    scale = float(jnp.max(jnp.abs(pair_forces)))
    np.testing.assert_allclose(np.asarray(train_forces), np.asarray(pair_forces), atol=1e-6 * scale)
    # by hand from the states of the pair
    c = model.bearing_damping()
    y1 = model.bearing_stiffness[0] * r.ys[:, 0] + c[0] * r.ys[:, 5]
    np.testing.assert_allclose(np.asarray(pair_forces[:, 0, 0]), np.asarray(y1), rtol=1e-14)
    proxy = jg.housing_acceleration(r, housing_mass=10.0)
    total = pair_forces[:, 0, 0] + pair_forces[:, 1, 0]
    np.testing.assert_allclose(
        np.asarray(proxy), np.asarray((total - jnp.mean(total)) / 10.0), rtol=1e-12, atol=1e-12
    )
