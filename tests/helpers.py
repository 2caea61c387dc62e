"""Shared fixtures-as-functions for the tests."""

import contextlib
import importlib.util

import equinox as eqx
import jax.monitoring
import jax.numpy as jnp
import numpy as np

import jaxgear as jg


def simulated_dte_rms(
    model,
    y0=None,
    *,
    transient_periods: int,
    kept_periods: int,
    samples_per_period: int,
    with_end: bool = False,
) -> float:
    """The RMS DTE of `model` by `simulate` from `y0` (SI; default the static equilibrium):
    the mesh deflection over the kept window, its RMS by NumPy, the window's end sample
    left out (whole periods) unless `with_end` (as the sweep engine's statistics keep it).
    The independent reference of the design tests: a transient solve, no shooting, no
    search, no sensitivities."""
    from jaxgear._analysis._response import mesh_deflection_and_force

    r = jg.simulate(
        model,
        None if y0 is None else jnp.asarray(y0),
        transient_periods=transient_periods,
        kept_periods=kept_periods,
        samples_per_period=samples_per_period,
    )
    dte = np.asarray(mesh_deflection_and_force(r)[0])
    return float(np.std(dte if with_end else dte[:-1]))


def zhang_pair(**overrides) -> jg.GearPair:
    """The zhang2025 preset pair, with `key=value` overrides as on the command line."""
    cfg = jg.load_config("zhang2025_v0", overrides=[f"{k}={v}" for k, v in overrides.items()])
    return jg.gear_pair_from_config(cfg)


def with_field(pair, where, value):
    """`pair` with the leaf `where(pair)` replaced by the array `value`."""
    return eqx.tree_at(where, pair, jnp.asarray(value, jnp.float64))


HELIX = lambda p: p.helix_angle
FACE_WIDTH = lambda p: p.face_width
MODULE = lambda p: p.normal_module
PRESSURE_ANGLE = lambda p: p.normal_pressure_angle


def missing_modules(names) -> list[str]:
    """The modules of `names` that cannot be imported."""
    missing = []
    for name in names:
        try:
            found = importlib.util.find_spec(name) is not None
        except ModuleNotFoundError:  # a parent package is missing
            found = False
        if not found:
            missing.append(name)
    return missing


def require_extra(names, extra: str) -> None:
    """Fail (not skip) when a module of `names` is missing: the README's test command installs
    the `extra` that holds them."""
    missing = missing_modules(names)
    assert not missing, f"install the {extra} extra (pip install -e '.[tests,docs]'): {missing}"


def assert_refused(result, message: str) -> None:
    """A command's input error (typer's `CliRunner` result): exit status 2, one line
    `error: ...` on stderr containing `message`, nothing on stdout, no traceback."""
    assert result.exit_code == 2, result.output
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), result.stderr
    assert message in lines[0], lines[0]
    assert result.stdout == "", result.stdout
    assert "Traceback" not in result.output


def kurtosis(x):
    d = x - x.mean()
    return np.mean(d**4) / np.mean(d**2) ** 2


def numpy_indicators(tsa: np.ndarray, mesh: int) -> dict[str, float]:
    """The condition indicators of one revolution's TSA, written out with NumPy from their
    definitions (Stewart 1977; Zakrajsek, Townsend and Decker 1993; Lebold et al. 2000):
    RMS and crest factor about the mean, kurtosis m4 / m2^2, FM0 = peak-to-peak over the sum
    of the mesh harmonics' amplitudes, FM4 = kurtosis of the difference signal (the TSA
    without its mean, shaft orders 1-2, mesh harmonics and their first sidebands), NA4 of
    one record = kurtosis of the residual (the same without the sidebands removed), and the
    sideband level = the first sidebands' amplitudes over the TSA's standard deviation."""
    n = tsa.size
    spectrum = np.fft.rfft(tsa)
    amplitude = np.abs(spectrum) * 2 / n
    amplitude[0] /= 2
    if n % 2 == 0:
        amplitude[-1] /= 2
    harmonics = (n // 2) // mesh

    def without_regular(sidebands):
        keep = np.ones(n // 2 + 1, bool)
        keep[:3] = False
        for h in range(1, harmonics + 1):
            keep[h * mesh - sidebands : h * mesh + sidebands + 1] = False
        return np.fft.irfft(np.where(keep, spectrum, 0), n)

    fluctuation = tsa - tsa.mean()
    rms = np.sqrt(np.mean(fluctuation**2))
    return {
        "rms": rms,
        "kurtosis": kurtosis(tsa),
        "crest_factor": np.max(np.abs(fluctuation)) / rms,
        "fm0": np.ptp(tsa) / amplitude[mesh : harmonics * mesh + 1 : mesh].sum(),
        "fm4": kurtosis(without_regular(1)),
        "na4": kurtosis(without_regular(0)),
        "sideband_level": (amplitude[mesh - 1] + amplitude[mesh + 1]) / np.std(tsa),
    }


@eqx.filter_jit
def _slice_total(pair, roll):
    """The slice-pair stiffness of `pair` at `roll`, one program for every pair of a
    shape (a closure of each pair would compile again at each call)."""
    return jg.slice_stiffness(pair, roll).total


def mean_stiffness_by_quadrature(pair, epsrel: float) -> float:
    """The mean TVMS of `pair` over a mesh period from its definition: `b / p_bt` times the
    integral of the slice stiffness along the active path (every slice runs through the
    whole path once a base pitch), by SciPy's adaptive quadrature to `epsrel`, N/m."""
    import scipy.integrate

    geo = pair.geometry()
    integral = scipy.integrate.quad(
        lambda s: float(_slice_total(pair, jnp.asarray(s))),
        float(geo.path_start),
        float(geo.path_end),
        epsabs=0,
        epsrel=epsrel,
        limit=200,
    )[0]
    return float(pair.face_width) * integral / float(geo.transverse_base_pitch)


def stage_member(mass, inertia_over_r2, bearing, torsional=0.0, radius=0.05):
    """A member of a planetary stage from the quantities papers tabulate: mass (kg), `I/r^2`
    (kg), bearing stiffness (N/m) and torsional support at the radius (N/m)."""
    from jaxgear.planetary import StageMember

    return StageMember(
        mass=mass,
        inertia=inertia_over_r2 * radius**2,
        radius=radius,
        bearing_stiffness=bearing,
        torsional_stiffness=torsional * radius**2,
    )


@contextlib.contextmanager
def traced_functions():
    """The names of the functions JAX traces for a program inside the block (a list,
    filled as they are traced): empty when every call reused a compiled program."""
    names = []

    def on_duration(event, seconds, fun_name=None, **kwargs):
        if event == "/jax/core/compile/jaxpr_trace_duration":
            names.append(fun_name)

    jax.monitoring.register_event_duration_secs_listener(on_duration)
    try:
        yield names
    finally:
        jax.monitoring.unregister_event_duration_listener(on_duration)


def fixed_horizon(**simulate_keywords) -> jg.Horizon:
    """The sweep horizon of `simulate`'s `transient_periods`, `kept_periods` and
    `samples_per_period`: a fixed transient, so that a sweep and `simulate` given the same
    keywords integrate the same periods."""
    return jg.Horizon.pop_from(dict(simulate_keywords))


def assert_first_rates_are_velocities(model, seed: int = 1) -> None:
    """What `ModelFamily.displacements` declares of a gear model, and harmonic balance
    relies on: the first half of its system's rates equal the second half of the state,
    exactly, at five times over a mesh period from a random state."""
    family = jg.ModelFamily(model, "speed")
    field, period = family(jnp.asarray(family.own_value()))
    n = 2 * family.displacements()
    assert n == model.n_states
    u = jnp.asarray(np.random.default_rng(seed).normal(size=n)) * 1e-3
    for t in np.linspace(0.0, 1.0, 5) * float(period):
        rates = field(jnp.asarray(t), u, None)
        assert np.array_equal(np.asarray(rates[: n // 2]), np.asarray(u[n // 2 :]))
