"""Run-up figures of docs/runup.md (all on the zhang2025_v0 preset, as the page's figures).

python benchmarks/bench_runup.py time [PRESET]     # 1,000-16,000 rpm over 10 s: time, steps,
                                                   # each output's crossings against `modes`
python benchmarks/bench_runup.py rates             # the linear crossing at eight ramp rates
python benchmarks/bench_runup.py stationary UP.nc DOWN.nc  # run-up, run-down against simulate
python benchmarks/bench_runup.py crossing          # the 3.6 kHz mode's crossings: stationary
                                                   # peaks of the DTE and the bearing forces
python benchmarks/bench_runup.py windows           # the same crossings in a run-up, by window
"""

import sys
import time
from pathlib import Path

import jax


jax.config.update("jax_enable_x64", True)
import equinox as eqx  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import jaxgear as jg  # noqa: E402


sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from _runup_reference import linear_pair, steady_state  # noqa: E402


PRESET = "zhang2025_v0"
ALL = (jg.DTEOutput(), jg.MeshForceOutput(), jg.BearingForceOutput(), jg.AccelerationOutput())


def peak(speeds, amplitude, near):
    """The speed of the largest `amplitude` among the indices `near`, refined by a parabola
    through the log amplitudes of its neighbours; and whether it is at the search's edge."""
    i = near[np.argmax(amplitude[near])]
    if i in (near[0], near[-1]):
        return speeds[i], True
    y0, y1, y2 = np.log(amplitude[i - 1 : i + 2])
    d = 0.5 * (y0 - y2) / (y0 - 2 * y1 + y2)
    return speeds[i] + d * (speeds[i + 1] - speeds[i - 1]) / 2, False


def tracked_curves(ds):
    """`(label, mesh, harmonic, amplitude(window))` of every output: each mesh's own
    harmonics of a mesh output, every mesh's harmonics of each channel of the others."""
    for name in ds.attrs["outputs"].split(","):
        values = ds[f"{name}_tracked"].values
        labels = [str(v) for v in ds[ds[f"{name}_tracked"].dims[0]].values]
        for k in range(ds.sizes["mesh"]):
            for j, h in enumerate(ds.harmonic.values):
                if values.ndim == 3:
                    yield f"{name} mesh {k + 1}", k, h, values[k, :, j]
                else:
                    for c, label in enumerate(labels):
                        yield f"{name} {label} (mesh {k + 1})", k, h, values[c, :, k, j]


def crossings(ds) -> None:
    """Each tracked curve's peak within 7 % of each mode's crossing (the window speed of
    the largest amplitude, and refined); a peak at the edge of the search is no crossing
    (a mode with no share of the mesh energy, such as the 4.1 kHz one, shows none)."""
    f_n = ds.natural_frequency.values
    speeds = ds.window_speed.values
    for label, k, h, amplitude in tracked_curves(ds):
        z = ds.mesh_order.values[k]
        for j, f in enumerate(f_n):
            predicted = 60 * f / (h * z)
            near = np.flatnonzero((speeds > 0.93 * predicted) & (speeds < 1.07 * predicted))
            if near.size < 3:
                continue
            i = near[np.argmax(amplitude[near])]
            refined, edge = peak(speeds, amplitude, near)
            print(
                f"{label} order {h} x mode {j + 1} ({f:.0f} Hz): predicted {predicted:.0f} rpm, "
                f"peak {speeds[i]:.0f} rpm ({100 * (speeds[i] / predicted - 1):+.2f} %; refined "
                f"{100 * (refined / predicted - 1):+.2f} %), {amplitude[i]:.4g}"
                f"{' (at the edge of the search)' if edge else ''}"
            )


def model_of(preset: str):
    if preset.startswith("zhang2025"):
        return jg.dynamics_from_config(jg.load_config(preset))
    return jg.train_from_config(jg.load_train_config(preset))


def timed(preset: str) -> None:
    start = time.perf_counter()
    ds = jg.runup(model_of(preset), jg.SpeedRamp(1000.0, 16000.0, 10.0), outputs=ALL)
    print(
        f"{preset}: {time.perf_counter() - start:.1f} s in all, solve with compilation "
        f"{ds.attrs['solve_seconds']:.1f} s, {ds.attrs['num_steps']} steps"
    )
    crossings(ds)


def rates() -> None:
    train, resonance, f_r, zeta = linear_pair(PRESET)
    durations = [4.0, 2.0, 1.0, 0.6, 0.4, 0.3, 0.2, 0.1]
    ramps = [jg.SpeedRamp(0.6 * resonance, 1.4 * resonance, d) for d in durations]
    responses = jg.simulate_runups([train], ramps, max_order=2, window_revolutions=2)
    print(f"mode {f_r:.1f} Hz, zeta {zeta:.4f}, order-1 crossing {resonance:.0f} rpm")
    for d, response in zip(durations, responses, strict=True):
        ds = jg.runup_dataset(response)
        steady = steady_state(train, ds.window_speed.values)["dte"]
        amplitude = ds.dte_tracked.values[0, :, 0]
        rate = 0.8 * resonance / d
        eta = (2 * np.pi * 21 * rate / 60) / (2 * np.pi * f_r) ** 2
        print(
            f"{rate:7.0f} rpm/s, eta/zeta^2 {eta / zeta**2:.3f}: largest deviation "
            f"{100 * np.max(np.abs(amplitude / steady - 1)):.2f} %"
        )


def stationary(up_path: str, down_path: str) -> None:
    model = jg.dynamics_from_config(jg.load_config(PRESET))
    speeds = np.linspace(1500, 15500, 29)

    def point(speed):
        m = eqx.tree_at(lambda m: m.speed, model, speed)
        response = jg.simulate(m, transient_periods=400, kept_periods=64, throw=False)
        delta, _ = jg.mesh_deflection_and_force(response)
        strobe = delta[:-1:32]  # once a mesh period: one value for period-1 motion
        return jnp.std(delta[:-1]), jnp.max(strobe) - jnp.min(strobe)

    rms, spread = (np.asarray(a) for a in jax.jit(jax.vmap(point))(jnp.asarray(speeds)))

    def windowed(path):
        ds = jg.load_runup(path)
        per_rev = ds.attrs["samples_per_revolution"]
        window = ds.attrs["window_revolutions"] * per_rev
        x = ds.dte_angle.values[0]
        starts = range(0, x.size - window + 1, window // 2)
        values = np.asarray([x[i : i + window].std() for i in starts])[: ds.sizes["window"]]
        order = np.argsort(ds.window_speed.values)
        return np.interp(speeds, ds.window_speed.values[order], values[order])

    up, down = windowed(up_path), windowed(down_path)
    print(
        "speed (rpm), stationary DTE RMS (um), period-1, run-up / stationary, run-down / stationary"
    )
    for s, a, p, u, d in zip(speeds, rms, spread, up, down, strict=True):
        print(
            f"{s:6.0f} {a * 1e6:9.4f} {'yes' if p < 1e-3 * a else 'no':>4} "
            f"{u / a:7.3f} {d / a:7.3f}"
        )


CROSSING_MODE = 2  # the 3.6 kHz mode (index into `modes`)


def crossing() -> None:
    """Where the order-2 and order-3 amplitudes of the DTE, the bearing forces and the
    acceleration proxy peak near the 3.6 kHz mode's crossings at fixed speeds (`simulate`,
    41 speeds over +-7 %, numpy's FFT over 64 mesh periods), for the preset and for its
    linear time-invariant counterpart (mean mesh stiffness, no backlash, a second error
    harmonic of 1 um to force order 2), and the analytic steady state of the latter."""
    train = jg.GearTrain.from_pair(model_of(PRESET))
    mesh = train.meshes[0]
    lti = eqx.tree_at(
        lambda t: (t.meshes[0].backlash, t.meshes[0].stiffness, t.meshes[0].error_amplitudes),
        train,
        (
            jnp.asarray(0.0),
            jg.ConstantMeshStiffness(mesh.stiffness.mean),
            jnp.asarray([1e-5, 1e-6]),
        ),
    )
    f_n = float(jg.modes(train).frequencies[CROSSING_MODE])
    labels = ["dte", *(f"bearing {b}" for b in ("1:y", "1:z", "2:y", "2:z")), "acceleration"]
    for h in (2, 3):
        predicted = 60 * f_n / (21 * h)
        speeds = np.linspace(0.93 * predicted, 1.07 * predicted, 41)
        for name, model in (("preset", train), ("linear time-invariant", lti)):
            if name != "preset" and h != 2:
                continue  # the LTI model has no third error harmonic

            def point(speed, model=model, h=h):
                m = eqx.tree_at(lambda t: t.speed, model, speed)
                r = jg.simulate(m, transient_periods=400, kept_periods=64, throw=False)
                delta, _ = jg.mesh_deflection_and_force(r)
                b = jg.bearing_forces(r).reshape(r.ts.shape[0], -1)
                a = jg.housing_acceleration(r)[:, None]
                x = jnp.concatenate([jnp.reshape(delta, (-1, 1)), b, a], 1)
                x = x[:-1]
                return (jnp.abs(jnp.fft.rfft(x - x.mean(0), axis=0)) * 2 / x.shape[0])[64 * h]

            amp = np.asarray(jax.jit(jax.vmap(point))(jnp.asarray(speeds)))
            near = np.arange(speeds.size)
            found = [peak(speeds, amp[:, j], near)[0] for j in range(len(labels))]
            print(
                f"order {h} x {f_n:.0f} Hz (predicted {predicted:.0f} rpm), {name}: "
                + ", ".join(
                    f"{label} {100 * (s / predicted - 1):+.2f} %"
                    for label, s in zip(labels, found, strict=True)
                )
            )
        if h == 2:
            fine = np.linspace(0.93 * predicted, 1.07 * predicted, 4001)
            steady = steady_state(train, h * fine)  # order h at n: order 1 at h n
            values = [steady["dte"], *steady["bearing_force"].T, steady["acceleration"]]
            print(
                "  analytic (the LTI steady state): "
                + ", ".join(
                    f"{label} {100 * (fine[np.argmax(v)] / predicted - 1):+.2f} %"
                    for label, v in zip(labels, values, strict=True)
                )
            )


def windows() -> None:
    """A 2,500-6,500 rpm run-up at 1,500 rpm/s (the 10 s ramp's rate) with every output,
    its crossings of the 3.6 kHz mode at orders 2 and 3 for several windows."""
    model = model_of(PRESET)
    start = time.perf_counter()
    response = jg.simulate_runup(model, jg.SpeedRamp(2500.0, 6500.0, 4000 / 1500), outputs=ALL)
    print(f"solve {time.perf_counter() - start:.0f} s, {int(response.num_steps)} steps")
    f_n = float(jg.modes(model).frequencies[CROSSING_MODE])
    for revolutions, overlap in ((8, 0.5), (8, 0.875), (4, 0.75), (2, 0.75), (16, 0.75)):
        ds = jg.runup_dataset(response, window_revolutions=revolutions, overlap=overlap)
        speeds = ds.window_speed.values
        step = np.interp(5000, speeds[1:], np.diff(speeds))
        span = 1500 * revolutions * 60 / 5000
        line = [f"R = {revolutions:2d}, overlap {overlap}: step {step:.0f}, span {span:.0f} rpm;"]
        for h in (2, 3):
            predicted = 60 * f_n / (h * 21)
            near = np.flatnonzero(np.abs(speeds / predicted - 1) < 0.07)
            curves = {
                "dte": ds.dte_tracked.values[0, :, h - 1],
                "1:y": ds.bearing_force_tracked.values[0, :, 0, h - 1],
                "2:y": ds.bearing_force_tracked.values[2, :, 0, h - 1],
                "acc": ds.acceleration_tracked.values[0, :, 0, h - 1],
            }
            for label, amplitude in curves.items():
                s, _ = peak(speeds, amplitude, near)
                line.append(f"{h}x {label} {100 * (s / predicted - 1):+.2f} %")
        print(" ".join(line))


if __name__ == "__main__":
    if sys.argv[1:2] == ["rates"]:
        rates()
    elif sys.argv[1:2] == ["stationary"]:
        stationary(sys.argv[2], sys.argv[3])
    elif sys.argv[1:2] == ["crossing"]:
        crossing()
    elif sys.argv[1:2] == ["windows"]:
        windows()
    else:
        timed(sys.argv[2] if len(sys.argv) > 2 else PRESET)
