"""Run-ups: the response of a pair or a train to speed and torque profiles over time, in
one adaptive solve, and its order analysis (docs/runup.md).

**The vector field** (`RunUpSystem`) is the train's (`TrainSystem`, a pair as its
one-mesh train) with the excitation following the rotation: mesh `m` is at phase
`p_m(t) = o_m N(t) + p_m,0`, with `o_m` its mesh order (teeth per input revolution),
`N(t)` the input rotation in revolutions (the exact integral of the speed profile) and
`p_m,0` the mesh's phase offset, turning at `o_m n(t) / 60` cycles per second; its
stiffness, its error and the error's rate are evaluated there (`TrainSystem.forces_at`).
The torque profile scales the static load exactly: the connection forces are linear in
the input torque, so the load is `T(t)` times the load of a unit torque. The time scale
of the nondimensional system is the train's `omega_n` (it does not depend on speed).

**The solve** starts `lead_in` input-mesh periods before `t = 0` from the static
equilibrium at the start speed and torque (the profile holds its first values before
`t = 0`), so that the start transient has decayed when the profile begins; it ends its
steps at the stiffness models' declared jumps and kinks and at the profile's kinks. It
saves its outputs (`AbstractRunUpOutput`: the mesh deflections and forces by default, the
bearing forces and a housing-acceleration proxy on request) at uniform times and,
separately, at the times where the input has turned by `1 / samples_per_revolution` of a
revolution (the exact angle-domain signal: the inverse of the profile's integral, no
interpolation).
"""

import abc
import json
import math
import time as _time
from collections.abc import Sequence
from typing import ClassVar

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float, Int

from .._analysis._order_map import (
    short_time_order_spectrum,
    spectrogram,
    tracked_orders,
    window_starts,
)
from .._analysis._response import bearing_forces_at
from .._dynamics._helical_pair import HelicalPairDynamics
from .._dynamics._train import GearTrain, TrainSystem
from .._solve._profile import AbstractProfile
from .._solve._simulate import DEFAULT_SOLVER, DEFAULT_STEPSIZE_CONTROLLER, SimulationError


STEPS_PER_CYCLE_LIMIT = 2000
"""`max_steps` defaults to this many steps per input-mesh cycle of the run."""


class RunUpSystem(eqx.Module):
    """The train's vector field `(tau, u, args) -> du/dtau` under a speed profile (rpm)
    and an optional torque profile (input torque, N m); see the module docstring.

    **Fields:** `system`: the `TrainSystem` (its `rate` unused). `speed`, `torque`:
    profiles (`torque=None`: the train's own constant torque). `orders`: mesh orders,
    `(mesh,)`. `unit_load`: the nondimensional static load of 1 N m of input torque.
    """

    system: TrainSystem
    speed: AbstractProfile
    torque: AbstractProfile | None
    orders: Float[Array, " mesh"]
    unit_load: Float[Array, " connection"]

    @classmethod
    def from_train(
        cls,
        train: GearTrain,
        speed: AbstractProfile,
        torque: AbstractProfile | None = None,
    ) -> "RunUpSystem":
        """The run-up vector field of `train` (a pair: its `as_train()`)."""
        unit = eqx.tree_at(lambda t: t.torque, train, jnp.ones_like(train.torque))
        dtype = train.speed.dtype
        return cls(
            system=train.nondimensional(),
            speed=speed,
            torque=torque,
            orders=jnp.asarray([float(o) for o in train.mesh_orders()], dtype),
            unit_load=unit.nondimensional().rot_load,
        )

    @property
    def time_scale(self) -> Array:
        return self.system.time_scale

    def phases(self, tau) -> tuple[Array, Array]:
        """Mesh phases (cycles) and their rates (cycles per unit tau), each `(mesh,)`."""
        t = jnp.asarray(tau) / self.time_scale
        phase = self.orders * self.speed.revolutions(t) + self.system.offset
        rate = self.orders * (self.speed.value(t) / (60 * self.time_scale))
        return phase, rate

    def _loaded(self, tau) -> TrainSystem:
        if self.torque is None:
            return self.system
        load = self.unit_load * self.torque.value(jnp.asarray(tau) / self.time_scale)
        return eqx.tree_at(lambda s: s.rot_load, self.system, load)

    def mesh(self, tau, u) -> tuple[Array, Array]:
        """Nondimensional deflections and forces of every mesh, each `(mesh,)`."""
        phase, rate = self.phases(tau)
        delta, force, _ = self.system.forces_at(phase, rate, u)
        return delta, force

    def __call__(self, tau, u, args=None):
        phase, rate = self.phases(tau)
        _, force, _ = self.system.forces_at(phase, rate, u)
        return self._loaded(tau)._rates(u, force, True)


class AbstractRunUpOutput(eqx.Module):
    """A signal that a run-up saves and analyses: SI values of some channels at a state.

    **Class attributes:** `name` (the dataset's variable and the command line's
    `--output`), `units`, `dim` (the dataset's channel dimension; `"mesh"`: one channel a
    mesh, whose own harmonics are tracked).
    """

    name: ClassVar[str]
    units: ClassVar[str]
    dim: ClassVar[str]

    @abc.abstractmethod
    def channels(self, train: GearTrain) -> tuple[str, ...]:
        """The channels' labels."""

    @abc.abstractmethod
    def __call__(self, train: GearTrain, run: RunUpSystem, tau, u) -> Array:
        """The channels' values at nondimensional time `tau` and state `u`, `(channel,)`."""


class _AbstractMeshOutput(AbstractRunUpOutput):
    """An output with one channel a mesh (`"1"`, `"2"`, ...)."""

    dim: ClassVar[str] = "mesh"

    def channels(self, train):
        return tuple(str(k + 1) for k in range(train.n_meshes))


class DTEOutput(_AbstractMeshOutput):
    """Each mesh's dynamic transmission error (its deflection along the normal), m."""

    name: ClassVar[str] = "dte"
    units: ClassVar[str] = "m"

    def __call__(self, train, run, tau, u):
        return run.mesh(tau, u)[0] * run.system.length_scale


class MeshForceOutput(_AbstractMeshOutput):
    """Each mesh's dynamic mesh force, N."""

    name: ClassVar[str] = "mesh_force"
    units: ClassVar[str] = "N"

    def __call__(self, train, run, tau, u):
        return run.mesh(tau, u)[1] * run.system.force_scale


class BearingForceOutput(AbstractRunUpOutput):
    """The bearing forces of every body (`jaxgear.bearing_forces`: `k q + c dq/dt`, the
    static part included), along the line of action (`y`) and the axis (`z`), N; the
    channels `body:y`, `body:z` in the train's body order."""

    name: ClassVar[str] = "bearing_force"
    units: ClassVar[str] = "N"
    dim: ClassVar[str] = "bearing"

    def channels(self, train):
        return tuple(f"{b}:{d}" for b in train.body_names() for d in "yz")

    def __call__(self, train, run, tau, u):
        return jnp.reshape(bearing_forces_at(train, run.system.to_si(u)), (-1,))


class AccelerationOutput(AbstractRunUpOutput):
    """The housing-acceleration proxy of `jaxgear.housing_acceleration`: the sum of the
    bodies' bearing forces along the line of action over `housing_mass` (kg), m/s^2 (its
    static part included; each order window removes its mean)."""

    housing_mass: float = 20.0
    name: ClassVar[str] = "acceleration"
    units: ClassVar[str] = "m/s^2"
    dim: ClassVar[str] = "housing"

    def __check_init__(self):
        if not (isinstance(self.housing_mass, (int, float)) and self.housing_mass > 0):
            raise ValueError(f"housing_mass must be a positive number, got {self.housing_mass}")

    def channels(self, train):
        return ("housing",)

    def __call__(self, train, run, tau, u):
        force = bearing_forces_at(train, run.system.to_si(u))
        return jnp.sum(force[:, 0], keepdims=True) / self.housing_mass


RUNUP_OUTPUTS: dict[str, type[AbstractRunUpOutput]] = {
    o.name: o for o in (DTEOutput, MeshForceOutput, BearingForceOutput, AccelerationOutput)
}
"""The run-up outputs by name (the command line's `--output`)."""
DEFAULT_OUTPUTS = (DTEOutput(), MeshForceOutput())


def _checked_outputs(outputs) -> tuple[AbstractRunUpOutput, ...]:
    outputs = tuple(outputs)
    bad = [o for o in outputs if not isinstance(o, AbstractRunUpOutput)]
    if bad or not outputs:
        raise ValueError(
            "outputs must be one or more run-up outputs (DTEOutput(), MeshForceOutput(), "
            f"BearingForceOutput(), AccelerationOutput()), got {outputs!r}"
        )
    names = [o.name for o in outputs]
    if len(set(names)) != len(names):
        raise ValueError(f"each output once: got {', '.join(names)}")
    return outputs


class RunUpResponse(eqx.Module):
    """The saved response of `simulate_runup` (SI).

    **Fields:**

    - `ts`: uniform sample times, s, `(time,)`, from 0 to the profile's end.
    - `signals`: each output's values at `ts` by its name (`"dte"`, ...), `(time,
      channel)`, SI.
    - `angle_ts`: the times at which the input has turned `k / samples_per_revolution`
      revolutions, `(angle,)`.
    - `angle_signals`: the same at `angle_ts`, `(angle, channel)`.
    - `result`, `num_steps`: the diffrax result code and the steps taken.
    - `train`, `speed`, `torque`, `outputs`: what was solved and saved.
    - static: `samples_per_revolution`, `samples_per_second`, `max_order` and
      `window_revolutions` (as given to `simulate_runup`), `lead_in` (input-mesh
      periods), `solver` (the solver and the step-size controller, as text).
    """

    ts: Float[Array, " time"]
    signals: dict[str, Float[Array, "time channel"]]
    angle_ts: Float[Array, " angle"]
    angle_signals: dict[str, Float[Array, "angle channel"]]
    result: diffrax.RESULTS
    num_steps: Int[Array, ""]
    train: GearTrain
    speed: AbstractProfile
    torque: AbstractProfile | None
    outputs: tuple[AbstractRunUpOutput, ...]
    samples_per_revolution: int = eqx.field(static=True)
    samples_per_second: float = eqx.field(static=True)
    max_order: float = eqx.field(static=True)
    window_revolutions: int = eqx.field(static=True)
    lead_in: float = eqx.field(static=True)
    solver: str = eqx.field(static=True)

    @property
    def successful(self) -> Array:
        return self.result == diffrax.RESULTS.successful


def _jump_times(run: RunUpSystem, train: GearTrain, t0, t1, n_cycles: int) -> Array | None:
    """Times (tau) in the solve at which a stiffness model declares a jump or kink, and
    the profiles' kinks; `None` if there are none."""
    times = [run.speed.kinks()]
    if run.torque is not None:
        times.append(run.torque.kinks())
    scale = run.time_scale
    start, _ = run.phases(t0 * scale)
    for k, m in enumerate(train.meshes):
        jumps = m.stiffness.jump_phases()
        if jumps.shape[0] == 0:
            continue
        period = m.stiffness.cycles
        ratio = float(train.mesh_orders()[k] / train.mesh_orders()[0])
        count = math.ceil(n_cycles * ratio / period) + 2
        first = jnp.floor(start[k] / period)
        cycle = period * (first + jnp.arange(count, dtype=jumps.dtype))
        phase = (cycle[:, None] + jumps[None, :]).reshape(-1)
        revolutions = (phase - run.system.offset[k]) / run.orders[k]
        times.append(run.speed.time_at_revolutions(revolutions))
    every = jnp.concatenate([jnp.reshape(t, (-1,)) for t in times])
    every = jnp.sort(jnp.clip(every, t0, t1))
    return every * scale


class _Plan(eqx.Module):
    """The static settings of one run-up solve (host numbers)."""

    outputs: tuple[AbstractRunUpOutput, ...]
    n_time: int
    n_angle: int
    samples_per_revolution: int
    samples_per_second: float
    n_cycles: int
    lead_in: float
    max_order: float
    window_revolutions: int
    solver: diffrax.AbstractSolver
    controller: diffrax.AbstractStepSizeController
    max_steps: int


@eqx.filter_jit
def _solve(train, speed, torque, plan: _Plan, meter):
    n_per_rev, sample_rate, lead_in = (
        plan.samples_per_revolution,
        plan.samples_per_second,
        plan.lead_in,
    )
    controller = plan.controller
    solver_text = f"{type(plan.solver).__name__}, {controller!r}"
    train = train.checked()
    run = RunUpSystem.from_train(train, speed, torque)
    dtype = train.speed.dtype
    scale = run.time_scale
    start_speed = speed.value(jnp.zeros((), dtype))
    t0 = -lead_in / (run.orders[0] * start_speed / 60)
    t1 = speed.duration
    start = eqx.tree_at(lambda t: t.speed, train, start_speed)
    if torque is not None:
        start = eqx.tree_at(lambda t: t.torque, start, torque.value(t0))
    u0 = run.system.to_nondimensional(start.static_equilibrium())
    ts = jnp.minimum(jnp.arange(plan.n_time, dtype=dtype) / sample_rate, t1)
    revolutions = jnp.arange(plan.n_angle, dtype=dtype) / n_per_rev
    angle_ts = jnp.minimum(speed.time_at_revolutions(revolutions), t1)

    def outputs(tau, u, args):
        return {o.name: o(train, run, tau, u) for o in plan.outputs}

    saveat = diffrax.SaveAt(
        subs=[
            diffrax.SubSaveAt(ts=ts * scale, fn=outputs),
            diffrax.SubSaveAt(ts=angle_ts * scale, fn=outputs),
        ]
    )
    jumps = _jump_times(run, train, t0, t1, plan.n_cycles)
    if isinstance(controller, diffrax.AbstractAdaptiveStepSizeController) and not isinstance(
        controller, diffrax.ClipStepSizeController
    ):
        controller = diffrax.ClipStepSizeController(controller, jump_ts=jumps)
    period = 1 / (run.orders[0] * start_speed / 60)
    solution = diffrax.diffeqsolve(
        diffrax.ODETerm(run),
        plan.solver,
        t0=t0 * scale,
        t1=t1 * scale,
        dt0=period * scale / 64,
        y0=u0,
        saveat=saveat,
        stepsize_controller=controller,
        max_steps=plan.max_steps,
        progress_meter=meter,
        throw=False,
    )
    signals, angle_signals = solution.ys
    return RunUpResponse(
        ts=ts,
        signals=signals,
        angle_ts=angle_ts,
        angle_signals=angle_signals,
        result=solution.result,
        num_steps=solution.stats["num_steps"],
        train=train,
        speed=speed,
        torque=torque,
        outputs=plan.outputs,
        samples_per_revolution=n_per_rev,
        samples_per_second=sample_rate,
        max_order=plan.max_order,
        window_revolutions=plan.window_revolutions,
        lead_in=lead_in,
        solver=solver_text,
    )


def _sampling(
    train: GearTrain, speed: AbstractProfile, max_order, samples_per_second, samples_per_revolution
):
    """`(samples_per_second, samples_per_revolution)`: what was given, else enough for
    mesh order `max_order` of the fastest mesh at the top speed (2.5 samples a period,
    the revolution's count a power of two)."""
    _, top = speed.bounds()
    fastest = max(float(o) for o in train.mesh_orders())
    if samples_per_revolution is None:
        samples_per_revolution = 2 ** math.ceil(math.log2(2.5 * max_order * fastest))
    if samples_per_second is None:
        samples_per_second = 2.5 * max_order * fastest * top / 60
    if samples_per_revolution < 2 * max_order * fastest:
        raise ValueError(
            f"samples_per_revolution = {samples_per_revolution} cannot show mesh order "
            f"{max_order} ({max_order * fastest:g} shaft orders): need at least "
            f"{math.ceil(2 * max_order * fastest)}"
        )
    if samples_per_second < 2 * max_order * fastest * top / 60:
        raise ValueError(
            f"samples_per_second = {samples_per_second:g} is below twice the frequency of "
            f"mesh order {max_order} at {top:g} rpm ({max_order * fastest * top / 60:g} Hz)"
        )
    return float(samples_per_second), int(samples_per_revolution)


def _checked_profiles(train: GearTrain, speed, torque, window_revolutions: int):
    if not isinstance(speed, AbstractProfile):
        raise ValueError(f"speed must be a profile (SpeedRamp, ...), got {type(speed).__name__}")
    if torque is not None and not isinstance(torque, AbstractProfile):
        raise ValueError(f"torque must be a profile or None, got {type(torque).__name__}")
    speed.check_speed()
    revolutions = float(speed.revolutions(speed.duration))
    cycles = revolutions * float(train.mesh_orders()[0])
    duration = float(speed.duration)
    if cycles < 1:
        raise ValueError(
            f"the profile's duration ({duration:g} s) is too short for one mesh period: it "
            f"covers {cycles:.3g} input-mesh periods"
        )
    if revolutions < window_revolutions:
        raise ValueError(
            f"the profile's duration ({duration:g} s) covers {revolutions:.3g} input "
            f"revolutions, fewer than one order window ({window_revolutions} revolutions)"
        )
    return revolutions, cycles


def _plan(
    train, speed, torque, outputs, max_order, samples_per_second, samples_per_revolution,
    lead_in, window_revolutions, solver, controller, max_steps,
) -> _Plan:  # fmt: skip
    """The checked settings of one run (see `simulate_runup`)."""
    _, cycles = _checked_profiles(train, speed, torque, window_revolutions)
    rate, per_rev = _sampling(train, speed, max_order, samples_per_second, samples_per_revolution)
    if not lead_in >= 0:
        raise ValueError(f"lead_in must be >= 0 input-mesh periods, got {lead_in}")
    n_cycles = math.ceil(cycles + lead_in) + 1
    return _Plan(
        outputs=_checked_outputs(outputs),
        n_time=math.floor(float(speed.duration) * rate * (1 + 1e-12)) + 1,
        n_angle=math.floor(float(speed.revolutions(speed.duration)) * per_rev * (1 + 1e-12)) + 1,
        samples_per_revolution=per_rev,
        samples_per_second=rate,
        n_cycles=n_cycles,
        lead_in=float(lead_in),
        max_order=float(max_order),
        window_revolutions=int(window_revolutions),
        solver=solver,
        controller=controller,
        max_steps=STEPS_PER_CYCLE_LIMIT * n_cycles if max_steps is None else int(max_steps),
    )


def simulate_runup(
    model: HelicalPairDynamics | GearTrain,
    speed: AbstractProfile,
    *,
    torque: AbstractProfile | None = None,
    outputs: Sequence[AbstractRunUpOutput] = DEFAULT_OUTPUTS,
    max_order: float = 4.0,
    samples_per_second: float | None = None,
    samples_per_revolution: int | None = None,
    lead_in: float = 200.0,
    window_revolutions: int = 8,
    solver: diffrax.AbstractSolver = DEFAULT_SOLVER,
    stepsize_controller: diffrax.AbstractStepSizeController = DEFAULT_STEPSIZE_CONTROLLER,
    max_steps: int | None = None,
    progress_meter: diffrax.AbstractProgressMeter = diffrax.NoProgressMeter(),
    throw: bool = True,
) -> RunUpResponse:
    """Solve a run-up: `model` under the speed profile `speed` (rpm) and the torque
    profile `torque` (input torque, N m; default the model's own, constant).

    **Arguments:**

    - `model`: a `HelicalPairDynamics` or a `GearTrain` (its `speed` is not used).
    - `speed`, `torque`: `AbstractProfile`s (`SpeedRamp`, `PiecewiseLinearProfile`,
      `CallableProfile`, `ConstantProfile`).
    - `outputs`: what to save (`AbstractRunUpOutput`s, each once): `DTEOutput()`,
      `MeshForceOutput()` (the default), `BearingForceOutput()`, `AccelerationOutput()`.
    - `max_order`: the highest mesh order to resolve (of the fastest mesh); sets the
      default sampling (2.5 samples a period of that order).
    - `samples_per_second`: uniform time samples a second. `samples_per_revolution`:
      angle samples a revolution of the input (static).
    - `lead_in`: input-mesh periods solved at the start speed before `t = 0`.
    - `window_revolutions`: checked here (the profile must cover one window) and kept as
      the default of `runup_dataset`.
    - `solver`, `stepsize_controller`, `max_steps`, `progress_meter`: diffrax's (default
      `Dopri8`, PID at `rtol = 1e-8`, `STEPS_PER_CYCLE_LIMIT` a mesh cycle, none).
    - `throw`: raise `SimulationError` if the solver fails; else see `result`.

    **Returns:** a `RunUpResponse`.

    **Raises:** `ValueError` for a profile that reaches zero or negative speed, a duration
    shorter than one input-mesh period or one order window, sampling too coarse for
    `max_order`, or outputs that are not run-up outputs; `SimulationError` as above.
    """
    train = model.as_train()
    plan = _plan(
        train, speed, torque, outputs, max_order, samples_per_second, samples_per_revolution,
        lead_in, window_revolutions, solver, stepsize_controller, max_steps,
    )  # fmt: skip
    response = _solve(train, speed, torque, plan, progress_meter)
    if throw and not bool(np.all(np.asarray(response.successful))):
        raise SimulationError(
            f"the run-up solve failed ({response.result}) at {train.describe()} after "
            f"{int(response.num_steps)} steps"
        )
    return response


# ----------------------------------------------------------------------------------------
# order analysis and the dataset


@eqx.filter_jit
def _spectra(response: RunUpResponse, tracked, centre_rev, frame_t, statics) -> dict:
    """The order maps, tracked orders, spectrograms and profile values of a run-up, in
    one compiled program (op by op they take seconds)."""
    from .._dynamics._modal import modes

    per_rev, window_revolutions, overlap, spectrogram_window, rate = statics
    speed, ts = response.speed, response.ts
    window_t = speed.time_at_revolutions(centre_rev)
    out = {
        "speed": speed.value(ts),
        "input_revolutions": speed.revolutions(ts),
        "window_time": window_t,
        "window_speed": speed.value(window_t),
        "frame_speed": speed.value(frame_t),
        "natural_frequency": modes(response.train).frequencies,
    }
    if response.torque is not None:
        out["torque"] = response.torque.value(ts)
    windows = dict(window_revolutions=window_revolutions, overlap=overlap)
    for name in response.signals:
        x_t = response.signals[name].T  # (channel, sample)
        x_a = response.angle_signals[name].T
        out["orders"], _, out[f"{name}_order_map"] = short_time_order_spectrum(
            x_a, per_rev, **windows
        )
        _, out[f"{name}_tracked"] = tracked_orders(x_a, per_rev, tracked, **windows)
        out["frequencies"], _, out[f"{name}_spectrogram"] = spectrogram(
            x_t, rate, window=spectrogram_window, overlap=overlap
        )
        out[name], out[f"{name}_angle"] = x_t, x_a
    return out


def _output_variables(output: AbstractRunUpOutput, spectra: dict, n_mesh: int, n_windows: int):
    """The dataset's variables of one output: its signals, order map, tracked orders and
    spectrogram."""
    name, unit, dim = output.name, output.units, output.dim
    attrs = {"units": unit, **{k: v for k, v in vars(output).items() if not k.startswith("_")}}
    track = spectra[f"{name}_tracked"]
    track = track.reshape(track.shape[0], n_windows, n_mesh, -1)
    if dim == "mesh":  # each mesh's own harmonics
        track = np.stack([track[k, :, k, :] for k in range(n_mesh)])
        dims, what = (dim, "window", "harmonic"), f"each mesh's harmonics of its {name}"
    else:
        dims, what = (dim, "window", "mesh", "harmonic"), f"each mesh's harmonics in {name}"
    tracked = (dims, track, {**attrs, "long_name": f"amplitude of {what}"})
    return {
        name: ((dim, "time"), spectra[name], attrs),
        f"{name}_angle": (
            (dim, "revolution"),
            spectra[f"{name}_angle"],
            {**attrs, "long_name": f"{name} sampled uniformly in input angle"},
        ),
        f"{name}_order_map": (
            (dim, "window", "order"),
            spectra[f"{name}_order_map"],
            {**attrs, "long_name": f"{name} amplitude against input shaft order"},
        ),
        f"{name}_tracked": tracked,
        f"{name}_spectrogram": (
            (dim, "frame", "frequency"),
            spectra[f"{name}_spectrogram"],
            {**attrs, "long_name": f"{name} amplitude against frequency"},
        ),
    }


def runup_dataset(
    response: RunUpResponse,
    *,
    window_revolutions: int | None = None,
    overlap: float = 0.5,
    spectrogram_window: int | None = None,
    attrs: dict | None = None,
):
    """The order analysis of a run-up as an `xarray.Dataset` (see `runup`).

    **Arguments:** `response` (`simulate_runup`'s); `window_revolutions`: input
    revolutions per order window (default: the response's); `overlap`: the fraction of a
    window (and of a spectrogram frame) shared with the next, in `[0, 1)`;
    `spectrogram_window`: samples a frame (default about 300 frames at half overlap);
    `attrs`: more attributes."""
    import xarray as xr

    from ._store import jaxgear_version
    from ._sweeps import model_attributes, model_fingerprint

    train = response.train
    per_rev = response.samples_per_revolution
    max_order = response.max_order
    if window_revolutions is None:
        window_revolutions = response.window_revolutions
    orders_m = np.asarray([float(o) for o in train.mesh_orders()])
    n_mesh = orders_m.size
    harmonics = np.arange(1, math.floor(max_order) + 1)
    ts = np.asarray(response.ts)
    angle_ts = np.asarray(response.angle_ts)
    rate = response.samples_per_second
    speed = response.speed
    if spectrogram_window is None:  # about 300 frames at half overlap
        spectrogram_window = int(np.clip(2 ** round(math.log2(max(ts.size / 150, 2))), 256, 16384))
    tracked = (harmonics[None, :] * orders_m[:, None]).reshape(-1)
    window = window_revolutions * per_rev
    starts = window_starts(angle_ts.size, window, overlap)
    frames = window_starts(ts.size, spectrogram_window, overlap)
    centre_rev = (starts + window / 2) / per_rev
    frame_t = ts[frames] + spectrogram_window / (2 * rate)
    spectra = _spectra(
        response,
        jnp.asarray(tracked),
        jnp.asarray(centre_rev),
        jnp.asarray(frame_t),
        (per_rev, window_revolutions, overlap, spectrogram_window, rate),
    )
    spectra = jax.tree_util.tree_map(np.asarray, spectra)
    data = {}
    coords = {}
    for output in response.outputs:
        data.update(_output_variables(output, spectra, n_mesh, starts.size))
        if output.dim != "mesh":
            coords[output.dim] = (output.dim, np.asarray(output.channels(train)))
    orders, freqs, centre_t = spectra["orders"], spectra["frequencies"], spectra["window_time"]
    f_n = spectra["natural_frequency"]
    data["speed"] = (("time",), spectra["speed"], {"units": "rpm"})
    data["input_revolutions"] = (
        ("time",),
        spectra["input_revolutions"],
        {"units": "rev", "long_name": "input rotation since t = 0"},
    )
    data["revolution_time"] = (("revolution",), angle_ts, {"units": "s"})
    if response.torque is not None:
        data["torque"] = (("time",), spectra["torque"], {"units": "N m"})
    data["window_speed"] = (
        ("window",),
        spectra["window_speed"],
        {"units": "rpm", "long_name": "input speed at the window's centre"},
    )
    data["frame_speed"] = (
        ("frame",),
        spectra["frame_speed"],
        {"units": "rpm", "long_name": "input speed at the frame's centre"},
    )
    data["natural_frequency"] = (("mode",), f_n, {"units": "Hz"})
    coords |= {
        "time": ("time", ts, {"units": "s"}),
        "revolution": ("revolution", np.arange(angle_ts.size) / per_rev, {"units": "rev"}),
        "window": ("window", np.arange(starts.size)),
        "window_time": ("window", centre_t, {"units": "s"}),
        "order": ("order", np.asarray(orders), {"long_name": "input shaft order"}),
        "frame": ("frame", np.arange(frames.size)),
        "frame_time": ("frame", frame_t, {"units": "s"}),
        "frequency": ("frequency", np.asarray(freqs), {"units": "Hz"}),
        "mesh": ("mesh", np.arange(1, n_mesh + 1)),
        "mesh_order": ("mesh", orders_m, {"long_name": "mesh cycles per input revolution"}),
        "harmonic": ("harmonic", harmonics),
        "mode": ("mode", np.arange(1, f_n.size + 1)),
    }
    profile = {
        "speed": _describe_profile(speed),
        "torque": None if response.torque is None else _describe_profile(response.torque),
    }
    attributes = {
        "title": "jaxgear runup",
        "kind": "runup",
        "jaxgear_version": jaxgear_version(),
        "profiles": json.dumps(profile, sort_keys=True),
        "outputs": ",".join(o.name for o in response.outputs),
        "samples_per_revolution": per_rev,
        "samples_per_second": rate,
        "window": "periodic Hann, mean removed, amplitude-corrected",
        "window_revolutions": window_revolutions,
        "overlap": overlap,
        "order_resolution": 1 / window_revolutions,
        "spectrogram_window_samples": spectrogram_window,
        "spectrogram_resolution_hz": rate / spectrogram_window,
        "max_order": max_order,
        "solver": response.solver,
        "lead_in_mesh_periods": response.lead_in,
        "num_steps": int(response.num_steps),
        "successful": int(bool(response.successful)),
        "model_fingerprint": model_fingerprint(train),
        **model_attributes(train),
        **(attrs or {}),
    }
    return xr.Dataset(data, coords=coords, attrs=attributes)


def _describe_profile(profile: AbstractProfile) -> dict:
    out: dict = {"type": type(profile).__name__}
    for name, value in vars(profile).items():
        if callable(value):
            out[name] = getattr(value, "__qualname__", repr(value))
        elif isinstance(value, int):
            out[name] = value
        else:
            out[name] = np.asarray(value).tolist()
    return out


def runup(
    model: HelicalPairDynamics | GearTrain,
    speed: AbstractProfile,
    *,
    overlap: float = 0.5,
    spectrogram_window: int | None = None,
    **options,
):
    """A run-up and its order analysis: one adaptive solve over the profile
    (`simulate_runup`), the signals resampled to the input angle, the short-time order
    spectrum (`short_time_order_spectrum`: periodic Hann windows of `window_revolutions`
    input revolutions, `overlap` shared), the amplitude of each mesh's harmonics
    `1..floor(max_order)` per window (`tracked_orders`) against the speed at the window's
    centre, and the spectrogram (`spectrogram`), for each output (default the DTE and the
    mesh force).

    **Arguments:** `model`, `speed` and the keyword `options` (`torque`, `outputs`,
    `max_order`, `samples_per_second`, `samples_per_revolution`, `window_revolutions`,
    `lead_in`, `solver`, `stepsize_controller`, `max_steps`, `progress_meter`, `throw`):
    as `simulate_runup`. `overlap`, `spectrogram_window`: as `runup_dataset`.

    **Returns:** an `xarray.Dataset` with `speed(time)`; for each output `X` (`dte`,
    `mesh_force`, `bearing_force`, `acceleration`) on its channel dimension `C` (`mesh`,
    `bearing`, `housing`): `X(C, time)`, its angle-domain signal `X_angle(C, revolution)`,
    order map `X_order_map(C, window, order)`, tracked amplitudes `X_tracked(mesh,
    window, harmonic)` (each mesh's own harmonics) or `X_tracked(C, window, mesh,
    harmonic)` (every mesh's, for the other outputs) with `window_speed(window)`,
    spectrogram `X_spectrogram(C, frame, frequency)` with `frame_speed(frame)`; the
    linear `natural_frequency(mode)`, and provenance attributes (the model, the profiles,
    the outputs, the windows, the solver's steps). Save it with `save_runup`.
    """
    started = _time.perf_counter()
    response = simulate_runup(model, speed, **options)
    jax.block_until_ready(response.signals)
    return runup_dataset(
        response,
        overlap=overlap,
        spectrogram_window=spectrogram_window,
        attrs={"solve_seconds": _time.perf_counter() - started},
    )


def simulate_runups(
    models: Sequence[HelicalPairDynamics | GearTrain],
    speeds: Sequence[AbstractProfile],
    *,
    torques: Sequence[AbstractProfile | None] | None = None,
    outputs: Sequence[AbstractRunUpOutput] = DEFAULT_OUTPUTS,
    max_order: float = 4.0,
    samples_per_second: float | None = None,
    samples_per_revolution: int | None = None,
    lead_in: float = 200.0,
    window_revolutions: int = 8,
    solver: diffrax.AbstractSolver = DEFAULT_SOLVER,
    stepsize_controller: diffrax.AbstractStepSizeController = DEFAULT_STEPSIZE_CONTROLLER,
    max_steps: int | None = None,
) -> list[RunUpResponse]:
    """Several run-ups in one `vmap`-ped solve: model `i` under profile `i` (a single model
    or profile is repeated). The models must share their structure (the same parts and
    options; values such as backlash or damping differ) and so must the profiles (the
    same kind, as many nodes). Each run is sampled as `simulate_runup` would sample it
    with the common rates (the densest run's); the shorter runs are cut to their own
    length. The keywords are `simulate_runup`'s.

    **Returns:** a `RunUpResponse` per run.
    """
    models, speeds = list(models), list(speeds)
    n = max(len(models), len(speeds))
    models = models * n if len(models) == 1 else models
    speeds = speeds * n if len(speeds) == 1 else speeds
    torques = [None] * n if torques is None else list(torques)
    torques = torques * n if len(torques) == 1 else torques
    if not len(models) == len(speeds) == len(torques) == n:
        raise ValueError(
            f"give one model, speed and torque profile per run, or one of each to repeat: "
            f"{len(models)}, {len(speeds)}, {len(torques)}"
        )
    trains = [m.as_train() for m in models]
    runs = list(zip(trains, speeds, torques, strict=True))

    def plans(rate, per_rev):
        return [
            _plan(
                train,
                speed,
                torque,
                outputs,
                max_order,
                rate,
                per_rev,
                lead_in,
                window_revolutions,
                solver,
                stepsize_controller,
                max_steps,
            )  # fmt: skip
            for train, speed, torque in runs
        ]

    alone = plans(samples_per_second, samples_per_revolution)
    each = plans(
        max(p.samples_per_second for p in alone), max(p.samples_per_revolution for p in alone)
    )
    plan = eqx.tree_at(
        lambda p: (p.n_time, p.n_angle, p.n_cycles, p.max_steps),
        each[0],
        tuple(
            max(getattr(p, f) for p in each) for f in ("n_time", "n_angle", "n_cycles", "max_steps")
        ),
    )
    stack = lambda items: jax.tree_util.tree_map(lambda *x: jnp.stack(x), *items)  # noqa: E731
    batch = (stack(trains), stack(speeds), None if torques[0] is None else stack(torques))

    @eqx.filter_vmap
    def solve(train, speed, torque):
        return _solve(train, speed, torque, plan, diffrax.NoProgressMeter())

    out = solve(*batch)
    responses = []
    for i, p in enumerate(each):
        one = jax.tree_util.tree_map(lambda x, i=i: x[i] if eqx.is_array(x) else x, out)
        cut = lambda tree, k: jax.tree_util.tree_map(lambda x: x[:k], tree)  # noqa: E731
        one = eqx.tree_at(
            lambda r: (r.ts, r.signals, r.angle_ts, r.angle_signals),
            one,
            (
                one.ts[: p.n_time],
                cut(one.signals, p.n_time),
                one.angle_ts[: p.n_angle],
                cut(one.angle_signals, p.n_angle),
            ),
        )
        responses.append(one)
    return responses


def save_runup(dataset, path) -> None:
    """Write a run-up dataset to netCDF (h5netcdf engine)."""
    dataset.to_netcdf(path, engine="h5netcdf")


def load_runup(path):
    """Read a run-up dataset written by `save_runup` (loaded into memory).

    **Raises:** `ValueError` if the file is not a run-up dataset."""
    import xarray as xr

    with xr.open_dataset(path, engine="h5netcdf") as ds:
        ds = ds.load()
    if ds.attrs.get("kind") != "runup":
        raise ValueError(f"{path}: not a run-up dataset written by jaxgear runup")
    return ds
