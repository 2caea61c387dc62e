"""Attractors at an operating point (`jaxgear.find_attractors`): both period-1 orbits of
the forced Duffing oscillator in its bistable band against the folds of the one-term
harmonic balance (a closed form), one orbit outside it; on the gear pair, the orbits of
the up and down sweeps inside their hysteresis loop; the box, grouping and interval
helpers; bad input."""

import numpy as np
import pytest
from _duffing_reference import duffing_family, harmonic_balance_folds

import jaxgear as jg
from jaxgear._multistability._grouping import wilson_interval


ALPHA, ZETA, FORCE = 0.1, 0.02, 0.1
"""A hardening Duffing oscillator with a bistable band 7.7 % wide (one-term harmonic
balance: folds at drive 1.0785 and 1.1615)."""

DUFFING_SETTLING = jg.Settling(
    jg.Horizon(jg.FixedTransient(300), kept_periods=24, samples_per_period=4),
    lyapunov_periods=0,
)
"""300 forcing periods settle every member to the period test's 1e-3 (the slowest
decay, near the folds, is about 7 periods per e-fold); no Lyapunov run (every member found
is periodic)."""


@pytest.fixture(scope="module")
def duffing():
    lower, upper = harmonic_balance_folds(ALPHA, ZETA, FORCE)
    inside = np.concatenate([[lower * 1.005, upper * 0.995], np.linspace(lower, upper, 5)[1:-1]])
    outside = [lower * 0.98, upper * 1.02]
    family = duffing_family(ALPHA, zeta=ZETA, force=FORCE)
    ensemble = jg.Ensemble(members=64, box=jg.StateBox([0.0, 0.0], [3.0, 3.0]))
    search = lambda w: jg.find_attractors(family, w, ensemble=ensemble, settling=DUFFING_SETTLING)
    return (lower, upper), {w: search(w) for w in inside}, {w: search(w) for w in outside}


@pytest.mark.claim(
    "the attractor search finds every coexisting orbit, up to the folds",
    reference="the forced Duffing oscillator's one-term harmonic balance (closed-form folds)",
    tolerance="both orbits at 5 drives inside the band, the outermost 0.5 % from each "
    "fold; one orbit 2 % outside it (64 initial states)",
)
def test_both_duffing_orbits_are_found_across_the_bistable_band(duffing):
    """Inside the band (7.7 % wide; the outermost drives 0.5 % inside each fold, so within
    the 2 % asked) the 64 states settle on two stable period-1 orbits, a small one and a
    large one, each confirmed by shooting with multipliers inside the unit circle; outside
    it on one. Measured basins: the large orbit's falls from 80 % near the lower fold to
    20 % near the upper one."""
    (lower, upper), inside, outside = duffing
    for w, found in inside.items():
        assert found.count == 2 and found.failed == 0, (w, found.summary())
        sizes = []
        for a in found.attractors:
            assert a.label == "period-1" and a.stable, (w, found.summary())
            assert np.all(np.abs(a.multipliers) < 1)
            sizes.append(np.hypot(*a.orbit_state))
        small, large = sorted(sizes)
        assert large > 2 * small, (w, sizes)  # two distinct orbits, not one split in two
        fractions = [a.basin_fraction for a in found.attractors]
        assert sum(fractions) == pytest.approx(1.0)
        assert min(a.members for a in found.attractors) >= 3
    for w, found in outside.items():
        assert found.count == 1 and found.attractors[0].label == "period-1", (w, found.summary())
        assert found.attractors[0].from_rest and found.attractors[0].basin_fraction == 1.0


def test_grouping_is_relative_to_the_orbit_and_labels_every_member(duffing):
    """The labels index the attractors: member 0's is the one reached from rest, and each
    attractor's member count is the number of members labelled with it; the basin
    interval holds its fraction."""
    _, inside, _ = duffing
    found = next(iter(inside.values()))
    assert found.labels.shape == (64,) and set(found.labels) == {0, 1}
    assert found.initial.shape == (64, 2) and np.all(found.initial[0] == 0.0)
    assert sum(a.from_rest for a in found.attractors) == 1
    assert found.attractors[found.labels[0]].from_rest  # labels index the attractors
    counts = np.bincount(found.labels, minlength=found.count)
    assert [a.members for a in found.attractors] == counts.tolist()
    for a in found.attractors:
        lo, hi = a.basin_interval
        assert lo <= a.basin_fraction <= hi
        assert a.section.shape == (1, 2)


def test_a_settling_search_finds_the_fixed_searchs_attractors_for_less(duffing):
    """At a drive inside the band, the search with each member's transient ended once it
    has settled (`SettledTransient`, at most the same 300 periods) puts every member on the
    attractor the fixed search does, and integrates fewer steps (measured: 0.56 of them)."""
    import dataclasses

    import jax.numpy as jnp

    from jaxgear._multistability._settle import settle

    (lower, upper), inside, _ = duffing
    w = float(np.linspace(lower, upper, 5)[2])
    fixed = inside[w]
    settling = dataclasses.replace(
        DUFFING_SETTLING,
        horizon=jg.Horizon(jg.SettledTransient(300), kept_periods=24, samples_per_period=4),
    )
    family = duffing_family(ALPHA, zeta=ZETA, force=FORCE)
    ensemble = jg.Ensemble(members=64, box=jg.StateBox([0.0, 0.0], [3.0, 3.0]))
    found = jg.find_attractors(family, w, ensemble=ensemble, settling=settling)
    assert found.count == fixed.count == 2
    np.testing.assert_array_equal(found.initial, fixed.initial)
    np.testing.assert_array_equal(found.labels, fixed.labels)
    for a, b in zip(found.attractors, fixed.attractors, strict=True):
        assert a.members == b.members
        np.testing.assert_allclose(a.orbit_state, b.orbit_state, rtol=1e-6, atol=1e-9)
    u0 = jnp.asarray(found.initial)
    steps = [
        int(np.sum(settle(family, s, jnp.asarray(w), u0).steps))
        for s in (DUFFING_SETTLING, settling)
    ]
    assert steps[1] < 0.8 * steps[0], steps


def test_wilson_interval_against_its_formula():
    """The Wilson score interval at 95 %: 8 of 64 gives [0.06472, 0.22775] (Wilson 1927's
    formula, evaluated by hand with z = 1.95996); the ends at 0 and n of n stay in [0,
    1]."""
    lo, hi = wilson_interval(8, 64)
    assert lo == pytest.approx(0.06472, abs=1e-5) and hi == pytest.approx(0.22775, abs=1e-5)
    assert wilson_interval(0, 10)[0] == 0.0 and wilson_interval(10, 10)[1] == 1.0


def _on(attractor, state, tolerance=2e-8):
    """Whether the refined orbit passes through the SI section `state` (displacements to
    `tolerance` m)."""
    if attractor.orbit_state is None:
        return False
    return bool(np.max(np.abs(attractor.orbit_state[:5] - state[:5])) < tolerance)


@pytest.mark.claim(
    "at a speed inside the gear pair's hysteresis loop, the search finds both branches",
    reference="brute-force sweeps up and down in speed, the state carried from point to "
    "point (300 mesh periods a point)",
    tolerance="each sweep's state at the section on an orbit found, to 0.02 um",
)
def test_gear_pair_attractors_include_both_branches_of_its_hysteresis(preset_v0, hysteresis_sweeps):
    """`zhang2025_v0` inside its loop (folds 8,769.3 and 8,782.6 rpm) at 8,772.5 and
    8,777.5 rpm, and outside at 8,790 rpm: 16 states from the default box and the 4 states
    the two sweeps carry from the neighbouring speeds (2.5 rpm either side), 300 transient
    periods. Inside, the up sweep's and the down sweep's states each lie on a distinct
    stable period-1 orbit found; outside, both sweeps are on one orbit, found once. The
    start from rest settles on a third, large orbit (the one the down sweep from rest
    finds)."""
    speeds, up, down = hysteresis_sweeps
    state = lambda ds, v: ds["final_state"].values[int(np.argmin(np.abs(ds["speed"].values - v)))]
    settling = jg.Settling(
        jg.Horizon(jg.FixedTransient(300), kept_periods=24, samples_per_period=8),
        lyapunov_periods=0,
    )
    for speed, both in ((8772.5, True), (8777.5, True), (8790.0, False)):
        extra = [state(ds, speed + d) for ds in (up, down) for d in (-2.5, 2.5)]
        found = jg.find_attractors(
            preset_v0, speed, ensemble=jg.Ensemble(members=16, extra=extra), settling=settling
        )
        on_up = [a for a in found.attractors if _on(a, state(up, speed))]
        on_down = [a for a in found.attractors if _on(a, state(down, speed))]
        assert len(on_up) == 1 and len(on_down) == 1, (speed, found.summary())
        for a in on_up + on_down:
            assert a.label == "period-1" and a.stable and a.contact == "separating"
        assert (on_up[0] is not on_down[0]) == both, (speed, found.summary())
        rest = found.from_rest
        assert rest is not None and all(rest is not a for a in on_up + on_down)
        assert found.attractors[found.labels[0]] is rest  # labels index the sorted list
        assert rest.signals["dte"]["rms"] > 3 * on_up[0].signals["dte"]["rms"]


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda: jg.StateBox([0.0, np.nan], [1.0, 1.0]), "center"),
        (lambda: jg.StateBox([0.0, 0.0], [1.0, -1.0]), "half_width"),
        (lambda: jg.StateBox([0.0, 0.0], [0.0, 0.0]), "half_width"),
        (lambda: jg.Ensemble(members=0), "members"),
        (lambda: jg.StateBox([0.0, 0.0], [1.0, 1.0]).grid((0, 1), (1, 5)), "grid"),
        (lambda: jg.StateBox([0.0, 0.0], [1.0, 1.0]).grid((0, 2), (5, 5)), "coordinates"),
        (lambda: jg.Grouping(tolerance=0.0), "tolerance"),
        (lambda: jg.Settling(300), "horizon"),
        (
            lambda: jg.find_attractors(duffing_family(ALPHA), 1.0, ensemble=jg.Ensemble()),
            "box",
        ),
        (lambda: jg.find_attractors(duffing_family(ALPHA)), "value"),
    ],
)
def test_bad_input_is_refused_by_name(make, message):
    with pytest.raises(ValueError, match=message):
        make()


@pytest.fixture(scope="module")
def duffing_basins():
    """The Duffing oscillator's basins at the middle of its band on a 17 x 17 grid and on
    the grid of half its spacing (33 x 33), over the box `|x|, |v| <= 3`."""
    lower, upper = harmonic_balance_folds(ALPHA, ZETA, FORCE)
    family = duffing_family(ALPHA, zeta=ZETA, force=FORCE)
    box = jg.StateBox([0.0, 0.0], [3.0, 3.0])
    maps = {
        n: jg.basin_map(
            family,
            0.5 * (lower + upper),
            coordinates=(0, 1),
            grid=(n, n),
            box=box,
            settling=DUFFING_SETTLING,
            chunk_size=128,
        )
        for n in (17, 33)
    }
    return maps


def test_basin_fractions_converge_as_the_grid_is_refined(duffing_basins):
    """Two attractors of at least 10 % of the basin each at the band's middle; their
    fractions change by less than 2 points between the 17 x 17 grid and the grid of half
    its spacing (measured: 0.3-0.4 points); every grid state settles; the nested grid
    states of the fine grid that the coarse one also has get the same attractors' labels
    at all but a few boundary points."""
    coarse, fine = duffing_basins[17], duffing_basins[33]
    for ds in (coarse, fine):
        assert ds.sizes["attractor"] == 2 and ds.attrs["failed"] == 0
        assert np.all(ds["basin_fraction"].values >= 0.1)
        assert set(np.unique(ds["basin"].values)) == {0, 1}
    size = lambda ds: np.hypot(ds["section_u0"].values, ds["section_u1"].values)
    order_c, order_f = np.argsort(size(coarse)), np.argsort(size(fine))
    fc = coarse["basin_fraction"].values[order_c]
    ff = fine["basin_fraction"].values[order_f]
    assert np.max(np.abs(fc - ff)) < 0.02, (fc, ff)
    relabel = np.empty(2, int)
    relabel[order_f] = order_c  # fine label -> coarse label of the same orbit
    shared = relabel[fine["basin"].values[::2, ::2]]
    assert np.mean(shared == coarse["basin"].values) > 0.95


def test_basin_map_resumes_from_its_store(tmp_path):
    """A map written chunk by chunk to a store: the progress callback sees every chunk;
    a second run with the same inputs reads the chunks back without rewriting them and
    gives the same map."""
    from jaxgear._sweep._store import SweepStore

    lower, upper = harmonic_balance_folds(ALPHA, ZETA, FORCE)
    family = duffing_family(ALPHA, zeta=ZETA, force=FORCE)
    kw = dict(
        coordinates=(0, 1),
        grid=(5, 5),
        box=jg.StateBox([0.0, 0.0], [3.0, 3.0]),
        settling=DUFFING_SETTLING,
        chunk_size=13,
        store=SweepStore(tmp_path / "s"),
    )
    calls, again = [], []
    first = jg.basin_map(family, 0.5 * (lower + upper), progress=lambda d, n: calls.append(d), **kw)
    assert calls == [13, 26]  # 25 grid states and the start from rest, 13 a chunk
    store = kw["store"]
    written = {k: store.chunk_path(k).stat().st_mtime_ns for k in store.finished()}
    assert sorted(written) == [0, 1]
    second = jg.basin_map(
        family, 0.5 * (lower + upper), progress=lambda d, n: again.append(d), **kw
    )
    assert again == [13, 26]  # the chunks read back are reported too
    assert {k: store.chunk_path(k).stat().st_mtime_ns for k in store.finished()} == written
    np.testing.assert_array_equal(first["basin"].values, second["basin"].values)


def test_basins_command_writes_the_map_and_its_figure(tmp_path):
    """`jaxgear basins` on a tiny grid and short horizon: the dataset with its attractors,
    the figure, and the chunk store removed; bad input gets one line and exit 2 and writes
    nothing."""
    from typer.testing import CliRunner

    from jaxgear._cli._app import app

    out, png = tmp_path / "b.nc", tmp_path / "b.png"
    args = ["basins", "--preset", "zhang2025_v0", "--speed", "6000", "--out", str(out)]
    small = [
        "--grid",
        "3x2",
        "--transient-periods",
        "20",
        "--kept-periods",
        "6",
        "--max-period",
        "4",
        "--quiet",
    ]
    result = CliRunner().invoke(app, [*args, *small, "--plot", str(png)])
    assert result.exit_code == 0, result.output
    ds = jg.load_sweep(out)
    assert ds["basin"].shape == (3, 2) and ds.attrs["grid_coordinates"] == "x,dx"
    assert ds.sizes["attractor"] >= 1 and png.stat().st_size > 0
    assert not (tmp_path / "b.nc.chunks").exists()
    for bad, name in (
        (["--grid", "1x5"], "--grid"),
        (["--grid", "ax5"], "--grid"),
        (["--coordinates", "x,nope"], "--coordinates"),
        (["--coordinates", "x,x"], "--coordinates"),
    ):
        target = tmp_path / "bad.nc"
        result = CliRunner().invoke(
            app,
            ["basins", "--preset", "zhang2025_v0", "--speed", "6000", "--out", str(target), *bad],
        )
        assert result.exit_code == 2 and name in result.output, (bad, result.output)
        assert len(result.output.strip().splitlines()) == 1
        assert not target.exists() and not (tmp_path / "bad.nc.chunks").exists()


@pytest.mark.claim(
    "an attractor diagram shows where motions coexist",
    reference="the folds of the Duffing oscillator's one-term harmonic balance (closed form)",
    tolerance="the coexistence window's ends in the grid cells of the folds (0.01 in drive)",
)
def test_attractor_diagram_coexistence_window_brackets_the_folds():
    """15 drives 0.01 apart over 1.05-1.19, 16 draws a drive plus the neighbours' states,
    up and down: two attractors exactly at the drives between the two folds, one
    elsewhere; the window runs from the first drive above the lower fold to the last below
    the upper one; one attractor at each drive is the one reached from rest."""
    lower, upper = harmonic_balance_folds(ALPHA, ZETA, FORCE)
    drives = np.round(np.arange(1.05, 1.1901, 0.01), 2)
    ds = jg.attractor_diagram(
        duffing_family(ALPHA, zeta=ZETA, force=FORCE),
        drives,
        ensemble=jg.Ensemble(members=16, box=jg.StateBox([0.0, 0.0], [3.0, 3.0])),
        settling=DUFFING_SETTLING,
    )
    inside = (drives > lower) & (drives < upper)
    np.testing.assert_array_equal(ds["count"].values, np.where(inside, 2, 1))
    ((first, last),) = jg.coexistence_windows(ds)
    assert first - 0.01 < lower < first and last < upper < last + 0.01
    assert np.all(ds["label"].values[ds["count"].values == 2] == "period-1")
    assert np.all(ds["from_rest"].values.sum(1) == 1)


def test_sweep_attractors_command_finds_both_branches_of_the_loop(tmp_path, hysteresis_sweeps):
    """`jaxgear sweep speed ... --attractors 4` into `zhang2025_v0`'s hysteresis loop
    (folds 8,769.3 and 8,782.6 rpm) on the up sweep's 2.5 rpm grid: the attractor
    diagram's dataset and figure. At 8,777.5 rpm, inside the loop, the diagram holds an
    attractor with the RMS DTE of each of the up and down brute-force sweeps (carried
    state, 300 periods a point; 1.31 and 1.69 um) to 1 %: its upward pass follows the
    lower branch from below the loop as the up sweep does (from a grid 12.5 rpm apart the
    lower branch's orbit at 8,765 rpm lies in the upper branch's basin at 8,777.5 rpm, and
    the lower one is missed). Bad input is refused in one line, exit 2, nothing written."""
    from typer.testing import CliRunner

    from jaxgear._cli._app import app

    out, png = tmp_path / "a.nc", tmp_path / "a.png"
    args = ["sweep", "speed", "8765", "8777.5", "--points", "6", "--preset", "zhang2025_v0"]
    small = [
        "--attractors",
        "4",
        "--transient-periods",
        "300",
        "--kept-periods",
        "24",
        "--samples-per-period",
        "8",
        "--lyapunov-periods",
        "0",
    ]
    result = CliRunner().invoke(app, [*args, *small, "--out", str(out), "--plot", str(png)])
    assert result.exit_code == 0, result.output
    ds = jg.load_sweep(out)
    assert ds.attrs["kind"] == "attractor_diagram" and ds.attrs["members"] == 4
    np.testing.assert_allclose(ds["speed"].values, np.arange(8765.0, 8777.6, 2.5))
    assert np.all(ds["count"].values >= 1) and png.stat().st_size > 0
    _, up, down = hysteresis_sweeps
    found = ds["dte_rms"].values[-1][: int(ds["count"].values[-1])]
    for sweep_ds in (up, down):  # down is in descending speed
        rms = float(sweep_ds["dte_rms"].sel(speed=8777.5).values)
        assert np.min(np.abs(found / rms - 1)) < 0.01, (found, rms)
    for bad, name in (
        (["--attractors", "0"], "--attractors"),
        (["--attractors", "4", "--direction", "up"], "--attractors"),
    ):
        target = tmp_path / "bad.nc"
        result = CliRunner().invoke(app, [*args, *bad, "--out", str(target)])
        assert result.exit_code == 2 and name in result.output, (bad, result.output)
        assert len(result.output.strip().splitlines()) == 1
        assert not target.exists()
