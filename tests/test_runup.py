"""Run-ups: profiles (exact integrals and inverses, bad input), the run-up vector field
against the constant-speed one, a linear run-up against the analytic steady state, the
resonance crossing's shift with ramp rate, the dataset, the command line."""

import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from _runup_reference import linear_pair, steady_state
from typer.testing import CliRunner

import jaxgear as jg
from jaxgear._cli._app import app
from jaxgear._solve._profile import ConstantProfile
from jaxgear._sweep._runup import RunUpSystem, runup_dataset, simulate_runups


runner = CliRunner()


# --- profiles ---


def test_ramp_integral_and_inverse_exact():
    ramp = jg.SpeedRamp(1000.0, 16000.0, 10.0)
    t = jnp.linspace(-1.0, 11.0, 25)
    tc = np.clip(np.asarray(t), 0, 10)
    exact = 1000 * tc + 1500 * tc**2 / 2 + 1000 * np.minimum(t, 0) + 16000 * np.maximum(t - 10, 0)
    np.testing.assert_allclose(ramp.integral(t), exact, rtol=1e-15, atol=1e-12)
    np.testing.assert_allclose(ramp.time_at(ramp.integral(t)), t, atol=1e-12)
    np.testing.assert_allclose(ramp.revolutions(10.0), 8500 * 10 / 60, rtol=1e-15)
    down = jg.SpeedRamp(16000.0, 1000.0, 10.0)  # a run-down
    np.testing.assert_allclose(down.time_at(down.integral(t)), t, atol=1e-12)


def test_piecewise_and_callable_profiles_against_quadrature():
    times, values = np.array([0.0, 2.0, 5.0, 10.0]), np.array([1000.0, 3000.0, 3000.0, 16000.0])
    table = jg.PiecewiseLinearProfile(times, values)
    t = np.linspace(0, 10, 2001)
    fine = np.concatenate(
        [
            [0],
            np.cumsum(
                np.diff(t)
                * (np.interp(t, times, values)[1:] + np.interp(t, times, values)[:-1])
                / 2
            ),
        ]
    )
    np.testing.assert_allclose(table.integral(jnp.asarray(t)), fine, rtol=1e-12)
    np.testing.assert_allclose(table.time_at(table.integral(jnp.asarray(t))), t, atol=1e-11)
    smooth = jg.CallableProfile(lambda s: 5000.0 + 2000.0 * jnp.sin(s), 10.0)
    exact = 5000 * t + 2000 * (1 - np.cos(t))
    np.testing.assert_allclose(smooth.integral(jnp.asarray(t)), exact, rtol=1e-13, atol=1e-9)
    np.testing.assert_allclose(smooth.time_at(jnp.asarray(exact)), t, atol=1e-10)


def test_profile_from_csv(tmp_path):
    path = tmp_path / "speed.csv"
    path.write_text("time,speed\n1.0,1000\n3.0,3000\n6.0,2000\n", encoding="utf-8")
    table = jg.PiecewiseLinearProfile.from_csv(path)
    np.testing.assert_array_equal(table.times, [0.0, 2.0, 5.0])
    np.testing.assert_array_equal(table.values, [1000.0, 3000.0, 2000.0])
    path.write_text("t_s,rpm\n0,1000\n2,3000\n1.5,4000\n", encoding="utf-8")
    with pytest.raises(ValueError, match="time column 't_s' is not strictly increasing"):
        jg.PiecewiseLinearProfile.from_csv(path)


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda: jg.SpeedRamp(0.0, 3000.0, 1.0), "start_rpm must be positive"),
        (lambda: jg.SpeedRamp(3000.0, -5.0, 1.0), "end_rpm must be positive"),
        (lambda: jg.SpeedRamp(3000.0, 5.0, 0.0), "duration must be positive"),
        (lambda: jg.PiecewiseLinearProfile([0.0, 2.0, 1.0], [1.0, 2.0, 3.0]), "monotone"),
        (lambda: jg.PiecewiseLinearProfile([1.0, 2.0], [1.0, 2.0]), "start at 0"),
        (
            lambda: jg.PiecewiseLinearProfile([0.0, 1.0], [1000.0, 0.0]).check_speed(),
            "zero or negative speed",
        ),
        (
            lambda: jg.CallableProfile(lambda t: 1000.0 - 200.0 * t, 10.0).check_speed(),
            "zero or negative speed",
        ),
    ],
)
def test_bad_profiles_refused_by_name(make, match):
    with pytest.raises(ValueError, match=match):
        make()


@pytest.fixture(scope="module")
def pair():
    return jg.dynamics_from_config(jg.load_config("zhang2025_v0"))


def test_bad_runups_refused_by_name(pair):
    with pytest.raises(ValueError, match="too short for one mesh period"):
        jg.simulate_runup(pair, jg.SpeedRamp(1000.0, 2000.0, 1e-3))
    with pytest.raises(ValueError, match="fewer than one order window"):
        jg.simulate_runup(pair, jg.SpeedRamp(1000.0, 2000.0, 0.1), window_revolutions=8)
    falling = jg.CallableProfile(lambda t: 3000.0 - 4000.0 * t, 1.0)
    with pytest.raises(ValueError, match="zero or negative speed"):
        jg.simulate_runup(pair, falling)
    with pytest.raises(ValueError, match="cannot show mesh order"):
        jg.simulate_runup(pair, jg.SpeedRamp(1000.0, 2000.0, 1.0), samples_per_revolution=32)


# --- the vector field ---


def test_constant_speed_run_up_field_is_the_train_field(pair):
    """At constant speed and torque the run-up field is the train's (the phase through the
    integrated speed rounds differently: 1e-12); the train's own path goes through
    `forces_at` with its constant phase, bit for bit."""
    train = jg.GearTrain.from_pair(eqx.tree_at(lambda m: m.speed, pair, jnp.asarray(7000.0)))
    system = train.nondimensional()
    run = RunUpSystem.from_train(
        train, jg.SpeedRamp(7000.0, 7000.0, 1.0), ConstantProfile(train.torque)
    )
    key = jax.random.PRNGKey(3)
    u = system.to_nondimensional(train.static_equilibrium()) + jax.random.normal(key, (10,))
    for tau in (0.0, 17.3, 2500.0):
        np.testing.assert_allclose(run(tau, u), system(tau, u), rtol=1e-11, atol=1e-11)
        phase = system.rate * jnp.asarray(tau) + system.offset
        _, force, _ = system.forces_at(phase, system.rate, u)
        np.testing.assert_array_equal(system.mesh(tau, u)[1], force)


def test_callable_profiles_give_the_ramps_field(pair):
    """A `CallableProfile` equal to a ramp (speed) and to a table (torque): the same mesh
    phases, rates and vector field, to float64 rounding (quadrature and Newton against the
    closed forms); the solve itself: `test_callable_profiles_give_the_ramps_response`."""
    train = jg.GearTrain.from_pair(pair)
    t0 = float(train.torque)
    closed = RunUpSystem.from_train(
        train,
        jg.SpeedRamp(2000.0, 6000.0, 0.5),
        jg.PiecewiseLinearProfile([0.0, 0.5], [t0, 3 * t0]),
    )
    given = RunUpSystem.from_train(
        train,
        jg.CallableProfile(lambda t: 2000.0 + 8000.0 * t, 0.5),
        jg.CallableProfile(lambda t: t0 * (1 + 4 * t), 0.5),
    )
    system = train.nondimensional()
    u = system.to_nondimensional(train.static_equilibrium())
    taus = jnp.asarray([-0.01, 0.013, 0.31, 0.6]) * closed.time_scale  # before, in, after

    @eqx.filter_jit
    def evaluate(run):
        return jax.vmap(lambda tau: (*run.phases(tau), run(tau, u)))(taus)

    for a, b in zip(evaluate(given), evaluate(closed), strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-10, atol=1e-12 * float(jnp.max(jnp.abs(b))))


def test_torque_profile_scales_the_load(pair):
    train = jg.GearTrain.from_pair(pair)
    half = eqx.tree_at(lambda t: t.torque, train, train.torque / 2)
    run = RunUpSystem.from_train(
        train,
        jg.SpeedRamp(3000.0, 3000.0, 1.0),
        jg.PiecewiseLinearProfile([0.0, 1.0], [train.torque / 2] * 2),
    )
    np.testing.assert_allclose(
        run._loaded(0.3).rot_load, half.nondimensional().rot_load, rtol=1e-14
    )


# --- a linear run-up against the analytic steady state ---

RAMPS = (2.0, 0.3, 0.1)  # s over the same speed range: slow, faster, fastest
OUTPUTS = (jg.DTEOutput(), jg.BearingForceOutput(), jg.AccelerationOutput())


@pytest.fixture(scope="module")
def linear():
    """The linear pair of `_runup_reference` (mesh mode at 1.85 kHz), its DTE, bearing
    forces and acceleration proxy saved.
    Four runs in one vmapped solve: the three ramps across that mode's crossing at the
    pair's torque, and the slow ramp again under a torque ramp from that torque to twice
    it (all torques as two-node tables, so that the runs share their structure)."""
    train, resonance, _, _ = linear_pair()
    ramps = [jg.SpeedRamp(0.6 * resonance, 1.4 * resonance, d) for d in RAMPS]
    torque = float(train.torque)
    held = [jg.PiecewiseLinearProfile([0.0, d], [torque, torque]) for d in RAMPS]
    ramped = jg.PiecewiseLinearProfile([0.0, RAMPS[0]], [torque, 2 * torque])
    responses = simulate_runups(
        [train],
        [*ramps, ramps[0]],
        torques=[*held, ramped],
        outputs=OUTPUTS,
        max_order=2,
        window_revolutions=2,
    )
    return train, resonance, responses


def test_slow_linear_run_up_matches_the_steady_state(linear):
    """2 s across the crossing (2,100 rpm/s): the tracked order-1 DTE at each window's
    centre speed is within 2 % of the analytic steady state (measured: 1.1 %)."""
    train, resonance, responses = linear
    ds = runup_dataset(responses[0])
    speeds = ds["window_speed"].values
    amplitude = ds["dte_tracked"].values[0, :, 0]
    reference = steady_state(train, speeds)["dte"]
    assert speeds.min() < 0.65 * resonance and speeds.max() > 1.35 * resonance
    assert reference.max() > 8 * reference.min()  # the crossing is in the range
    np.testing.assert_allclose(amplitude, reference, rtol=0.02)
    assert ds.attrs["kind"] == "runup" and ds.attrs["window_revolutions"] == 2


def test_bearing_forces_and_acceleration_match_the_steady_state(linear):
    """The same run: the tracked order-1 bearing force of each body along the line of
    action and the axis, and the housing-acceleration proxy, within 2 % of the analytic
    steady state `|(k_b + i w c_b) q_b|` (measured: 1.1 %, as the DTE)."""
    train, _, responses = linear
    ds = runup_dataset(responses[0])
    reference = steady_state(train, ds["window_speed"].values)
    assert ds["bearing_force_tracked"].dims == ("bearing", "window", "mesh", "harmonic")
    assert list(ds["bearing"].values) == ["1:y", "1:z", "2:y", "2:z"]
    bearing = ds["bearing_force_tracked"].values[:, :, 0, 0].T
    np.testing.assert_allclose(bearing, reference["bearing_force"], rtol=0.02)
    acceleration = ds["acceleration_tracked"].values[0, :, 0, 0]
    np.testing.assert_allclose(acceleration, reference["acceleration"], rtol=0.02)
    assert ds["acceleration"].attrs["housing_mass"] == 20.0


@pytest.mark.claim(
    "a run-up's order map and tracked orders are the amplitudes of its stored signals",
    reference="NumPy's FFT of the stored angle-domain signals (Hann windows, mean removed)",
    tolerance="1e-10 of each channel's largest amplitude",
)
def test_order_maps_of_the_new_outputs_against_numpy(linear):
    """The order maps and tracked orders of the bearing forces and the acceleration proxy
    against numpy's FFT of the saved angle-domain signals (periodic Hann windows, mean
    removed, `2 |X| / sum(w)`, once at 0 and Nyquist); the proxy is the line-of-action
    sum over 20 kg."""
    _, _, responses = linear
    ds = runup_dataset(responses[1])
    per_rev, revs = ds.attrs["samples_per_revolution"], ds.attrs["window_revolutions"]
    n = revs * per_rev
    hop = round(n * (1 - ds.attrs["overlap"]))
    w = 0.5 - 0.5 * np.cos(2 * np.pi * np.arange(n) / n)
    force = ds["bearing_force_angle"].values
    total = (force[0] + force[2]) / 20.0
    np.testing.assert_allclose(
        ds["acceleration_angle"].values[0], total, rtol=0, atol=1e-13 * np.abs(total).max()
    )
    names = [n for n in ("dte", "bearing_force", "acceleration") if f"{n}_order_map" in ds]
    assert names[-2:] == ["bearing_force", "acceleration"]
    for name in names:
        x = ds[f"{name}_angle"].values
        order_map, tracked = ds[f"{name}_order_map"].values, ds[f"{name}_tracked"].values
        assert order_map.shape[1] == ds.sizes["window"] == (x.shape[1] - n) // hop + 1
        for j in range(ds.sizes["window"]):
            frame = x[:, j * hop : j * hop + n]
            frame = frame - frame.mean(1, keepdims=True)
            spectrum = np.abs(np.fft.rfft(frame * w, axis=1)) * 2 / w.sum()
            spectrum[:, [0, -1]] /= 2  # one-sided: the mean's and Nyquist's bins once
            for c, channel in enumerate(spectrum):  # each channel to its own largest bin
                atol = 1e-10 * channel.max()
                np.testing.assert_allclose(order_map[c, j], channel, rtol=0, atol=atol)
                # mesh orders 21 and 42 fall on bins 21 R and 42 R
                expected = channel[21 * revs * np.arange(1, 3)]
                # the DTE's tracked orders are (mesh, window, harmonic); the bearing
                # channels' (channel, window, mesh, harmonic)
                found = tracked[c, j] if name == "dte" else tracked[c, j, 0]
                np.testing.assert_allclose(found, expected, rtol=0, atol=atol)


def test_torque_ramp_moves_the_mean_deflection_quasi_statically(linear):
    """The slow ramp under a torque ramp `T0 -> 2 T0` against the same ramp at `T0`: the
    pair is linear, so their DTE differ by the static deflection of the extra torque at
    each instant, `(delta(2 T0) - delta(T0)) t / 2 s`, to 2e-4 of it (measured: 5e-5, the
    ringing of the 470-510 Hz bearing modes where the torque's slope jumps at `t = 0`)."""
    train, _, responses = linear
    held, ramped = responses[0], responses[3]
    g = np.asarray(train.mesh_directions())[0]

    def static_dte(torque):
        loaded = eqx.tree_at(lambda t: t.torque, train, jnp.asarray(torque))
        return float(g @ np.asarray(loaded.static_equilibrium())[: train.n_dof])

    t0 = float(train.torque)
    extra = static_dte(2 * t0) - static_dte(t0)
    assert abs(extra) > 1e-7  # the load moves the deflection by microns
    np.testing.assert_allclose(extra, static_dte(t0), rtol=1e-9)  # linear in the torque
    ts = np.asarray(ramped.ts)
    difference = np.asarray(ramped.signals["dte"][:, 0] - held.signals["dte"][:, 0])
    np.testing.assert_allclose(difference, extra * ts / RAMPS[0], atol=2e-4 * abs(extra))
    ds = runup_dataset(ramped)
    np.testing.assert_allclose(
        ds["torque"].values, t0 * (1 + ts / RAMPS[0]), rtol=1e-14
    )  # the dataset records the profile


def _order_one_envelope(response):
    """The order-1 amplitude over each mesh cycle (one revolution's 21 cycles at a time
    is too coarse for the fast ramps): the Fourier sum over exactly one cycle of the
    angle-domain DTE, and the speed there."""
    x = np.asarray(response.angle_signals["dte"][:, 0])
    per_rev = response.samples_per_revolution
    revolutions = np.arange(x.size) / per_rev
    phase = 21 * revolutions
    cycles = np.floor(phase).astype(int)
    n = cycles.max()
    amp, where = np.zeros(n), np.zeros(n)
    for i in range(n):
        sel = cycles == i
        z = np.exp(-2j * np.pi * phase[sel])
        amp[i] = 2 * abs(np.mean((x[sel] - x[sel].mean()) * z))
        where[i] = revolutions[sel].mean()
    t = np.asarray(response.speed.time_at_revolutions(jnp.asarray(where)))
    return np.asarray(response.speed.value(jnp.asarray(t))), amp


def test_faster_ramps_peak_later_and_lower(linear):
    _, resonance, responses = linear
    peaks = []
    for response in responses[:3]:
        speed, amp = _order_one_envelope(response)
        i = int(np.argmax(amp))
        peaks.append((speed[i], amp[i]))
    speeds, heights = np.asarray(peaks).T
    assert np.all(np.diff(speeds) > 0), peaks
    assert np.all(np.diff(heights) < 0), peaks
    assert abs(speeds[0] / resonance - 1) < 0.01  # the slow ramp peaks at the crossing


@pytest.mark.slow(repeats="test_runup.py::test_callable_profiles_give_the_ramps_field")
def test_callable_profiles_give_the_ramps_response(linear):
    """The fastest ramp and its torque given as `CallableProfile`s of the same functions:
    the same DTE, bearing forces and proxy as the ramp's and the table's, to the solver's
    tolerance (the integral and its inverse come from quadrature and Newton instead of
    closed forms; measured: 4e-10 of the largest value for the DTE, 1.2e-8 for the
    proxy). Slow: its own compilation."""
    train, resonance, responses = linear
    ramp = responses[2]
    start, end, duration = 0.6 * resonance, 1.4 * resonance, RAMPS[2]
    torque = float(train.torque)
    speed = jg.CallableProfile(lambda t: start + (end - start) * t / duration, duration)
    held = jg.CallableProfile(lambda t: torque + 0.0 * t, duration)
    one = jg.simulate_runup(
        train,
        speed,
        torque=held,
        outputs=OUTPUTS,
        max_order=2,
        window_revolutions=2,
        samples_per_second=ramp.samples_per_second,
        samples_per_revolution=ramp.samples_per_revolution,
    )
    np.testing.assert_allclose(one.angle_ts, ramp.angle_ts, rtol=1e-13, atol=1e-15)
    for name in ("dte", "bearing_force", "acceleration"):
        scale = float(np.max(np.abs(one.angle_signals[name])))
        np.testing.assert_allclose(
            one.angle_signals[name], ramp.angle_signals[name], atol=1e-7 * scale
        )


@pytest.mark.slow(repeats="test_runup.py::test_slow_linear_run_up_matches_the_steady_state")
def test_vmapped_run_ups_equal_single_ones(linear):
    train, resonance, responses = linear
    one = jg.simulate_runup(
        train,
        jg.SpeedRamp(0.6 * resonance, 1.4 * resonance, RAMPS[1]),
        max_order=2,
        window_revolutions=2,
        samples_per_second=responses[1].samples_per_second,
        samples_per_revolution=responses[1].samples_per_revolution,
    )
    scale = float(np.max(np.abs(one.angle_signals["dte"])))
    np.testing.assert_allclose(
        one.angle_signals["dte"], responses[1].angle_signals["dte"], atol=1e-6 * scale
    )


# --- a train ---


@pytest.mark.slow(
    repeats="test_runup.py::test_bearing_forces_and_acceleration_match_the_steady_state"
)
def test_train_bearing_forces_against_simulate():
    """The two-stage reducer held at 3,000 rpm: the run-up's angle-domain bearing forces
    and acceleration proxy over two forcing periods (65 stage-1 mesh periods each: whole
    revolutions of neither shaft) against `simulate` and `bearing_forces` at that speed,
    both by numpy's FFT at the harmonics of both meshes; and the tracked orders of every
    mesh (channel, window, mesh, harmonic) against the Hann-weighted Fourier sum of the
    saved signal. Measured: 7e-10 and 1e-9 of the largest amplitude."""
    train = jg.train_from_config(jg.load_train_config("ev_reducer_2stage"))
    train = eqx.tree_at(lambda t: t.speed, train, jnp.asarray(3000.0))
    per_rev = 168  # 8 a stage-1 mesh period: 520 samples a forcing period
    run = jg.simulate_runup(
        train,
        jg.SpeedRamp(3000.0, 3000.0, 0.15),
        outputs=(jg.BearingForceOutput(), jg.AccelerationOutput()),
        max_order=2,
        window_revolutions=2,
        samples_per_revolution=per_rev,
    )
    # a train's periods are forcing periods: 6 (390 stage-1 mesh periods) to settle, 2
    # kept (130 stage-1, 46 stage-2 periods) at 8 samples a stage-1 period
    section = train.section_mesh_periods
    response = jg.simulate(
        train, transient_periods=6, kept_periods=2, samples_per_period=8 * section
    )
    bins = [130, 260, 46, 92]  # mesh 1 harmonics 1, 2; mesh 2 harmonics 1, 2
    n = 16 * section

    def amplitudes(x):  # (sample, channel) over whole forcing periods
        x = np.asarray(x)[:n]
        return (np.abs(np.fft.rfft(x - x.mean(0), axis=0)) * 2 / n)[bins]

    ours = amplitudes(run.angle_signals["bearing_force"][per_rev:])
    reference = amplitudes(np.asarray(jg.bearing_forces(response)).reshape(n + 1, -1))
    np.testing.assert_allclose(ours, reference, atol=1e-7 * reference.max())
    ours = amplitudes(run.angle_signals["acceleration"][per_rev:])
    reference = amplitudes(np.asarray(jg.housing_acceleration(response))[:, None])
    np.testing.assert_allclose(ours, reference, atol=1e-7 * reference.max())
    ds = runup_dataset(run)
    assert ds["bearing_force_tracked"].dims == ("bearing", "window", "mesh", "harmonic")
    assert ds.sizes["bearing"] == 2 * train.n_bodies and ds.sizes["mesh"] == 2
    window = 2 * per_rev
    w = 0.5 - 0.5 * np.cos(2 * np.pi * np.arange(window) / window)
    x = ds["bearing_force_angle"].values[:, :window]
    x = x - x.mean(1, keepdims=True)
    orders = np.asarray([[21 * h, 21 * 23 / 65 * h] for h in (1, 2)]).T  # (mesh, harmonic)
    phase = np.exp(-2j * np.pi * np.arange(window)[:, None, None] * orders / per_rev)
    expected = 2 * np.abs(np.einsum("cs,smh->cmh", x * w, phase)) / w.sum()
    tracked = ds["bearing_force_tracked"].values[:, 0]
    np.testing.assert_allclose(tracked, expected, rtol=1e-9, atol=1e-12 * expected.max())


# --- the command line ---


def test_cli_refuses_bad_input(tmp_path):
    out = str(tmp_path / "r.nc")
    cases = [
        (["--from", "0", "--to", "3000", "--duration", "1"], "start_rpm must be positive"),
        (["--from", "1000", "--to", "2000", "--duration", "1e-4"], "too short for one mesh"),
        (["--from", "1000", "--to", "2000"], "needs --duration"),
        (
            ["--from", "1000", "--to", "2000", "--duration", "1", "--output", "dte,jerk"],
            "--output jerk: choose from dte, mesh_force, bearing_force, acceleration",
        ),
    ]
    for args, match in cases:
        result = runner.invoke(app, ["runup", "--preset", "zhang2025_v0", *args, "--out", out])
        assert result.exit_code == 2, result.output
        assert match in result.output and result.output.count("\n") == 1, result.output


def test_bad_outputs_refused_by_name(pair):
    with pytest.raises(ValueError, match="outputs must be one or more run-up outputs"):
        jg.simulate_runup(pair, jg.SpeedRamp(1000.0, 2000.0, 1.0), outputs=("dte",))
    with pytest.raises(ValueError, match="each output once"):
        jg.simulate_runup(
            pair, jg.SpeedRamp(1000.0, 2000.0, 1.0), outputs=(jg.DTEOutput(), jg.DTEOutput())
        )
    with pytest.raises(ValueError, match="housing_mass must be a positive number"):
        jg.AccelerationOutput(housing_mass=0.0)


@pytest.mark.slow(repeats="test_runup.py::test_order_maps_of_the_new_outputs_against_numpy")
def test_cli_runup_and_plot(tmp_path):
    out, fig = tmp_path / "r.nc", tmp_path / "r.png"
    args = ["runup", "--preset", "zhang2025_v0", "--from", "3000", "--to", "4000"]
    outputs = ["--output", "dte,bearing_force", "--output", "acceleration"]
    result = runner.invoke(
        app,
        [*args, "--duration", "0.2", *outputs, "--out", str(out), "--plot", str(fig), "--quiet"],
    )
    assert result.exit_code == 0, result.output
    assert "largest bearing_force amplitude" in result.output
    names = ["r.png", *(f"r.bearing_force{s}.png" for s in ("", ".1z", ".2y", ".2z"))]
    names.append("r.acceleration.png")
    assert sorted(p.name for p in tmp_path.glob("*.png")) == sorted(names)
    again = tmp_path / "again" / "a.png"
    again.parent.mkdir()
    result = runner.invoke(app, ["plot", str(out), "--out", str(again)])
    assert result.exit_code == 0, result.output
    assert len(list(again.parent.glob("a*.png"))) == len(names), result.output
    ds = jg.load_runup(out)
    assert math.isclose(float(ds["speed"].values[-1]), 4000.0)
    assert ds.attrs["outputs"] == "dte,bearing_force,acceleration"
    assert {"dte_order_map", "bearing_force_tracked", "acceleration_angle"} <= set(ds)
    assert "mesh_force_order_map" not in ds


@pytest.mark.slow(repeats="test_runup.py::test_order_maps_of_the_new_outputs_against_numpy")
def test_cli_runup_of_a_train(tmp_path):
    out, fig = tmp_path / "ev.nc", tmp_path / "ev.png"
    args = ["runup", "--preset", "ev_reducer_2stage", "--from", "3000", "--to", "3500"]
    result = runner.invoke(
        app,
        [*args, "--duration", "0.2", "--output", "dte,bearing_force", "--max-order", "2"]
        + ["--out", str(out), "--plot", str(fig), "--quiet"],
    )
    assert result.exit_code == 0, result.output
    ds = jg.load_runup(out)
    assert ds["dte_tracked"].dims == ("mesh", "window", "harmonic")
    assert ds.sizes["bearing"] == 8 and ds.sizes["mesh"] == 2
    assert (tmp_path / "ev.mesh2.png").is_file()
    assert (tmp_path / "ev.bearing_force.png").is_file()
    assert len(list(tmp_path.glob("ev.bearing_force*.png"))) == 8
