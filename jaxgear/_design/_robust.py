"""Design over what the gearbox does: at each speed of the band, the attractors of the
design are searched (`jaxgear.find_attractors`), and an attractor choice says which of them
the band objective takes, as diffrax takes `solver=`.

- `WorstAttractor()`: the loudest attractor found at each speed (the default of
  `optimize`): a design is as good as the worst state the gearbox may settle in.
- `BasinWeighted()`: the mean over the attractors weighted by their basin fractions: the
  expected figure when the start is drawn from the search's box.
- `FromRest()`: the attractor reached from the static equilibrium at rest, where
  `simulate` starts.
- `SingleOrbit()`: no search; one orbit per speed, found from a finite-horizon simulation
  from rest at the first design and followed from design to design (each step's orbit
  solve starts from the previous step's orbit).

Each search settles an ensemble (the static equilibrium, random draws in the box and the
attractors of the previous design as seeds) through the work-queue engine and groups the
settled states. Each attractor that the objective may use then fills a slot of one compiled
evaluation: a period-1 orbit is solved by shooting from its section state and its figure
differentiated by the implicit function theorem, as for a single orbit. The orbit stands
for the attractor when it is stable and its figure agrees with the attractor's
finite-horizon figure (`AttractorSearch.agreement`): so an attractor whose members had not
settled to the period test's tolerance (labelled aperiodic or of a long period) is still
differentiated when it is a period-1 orbit. An attractor that is not (the shooting fails,
is unstable or ends on another orbit) enters with its finite-horizon figure from the
search, without a gradient.
"""

import abc
import dataclasses

import equinox as eqx
import numpy as np

from .._multistability._attractors import Attractors, Ensemble, Grouping, find_attractors
from .._multistability._settle import Settling
from .._solve._horizon import FixedTransient, Horizon
from ._objectives import combine_meshes


@dataclasses.dataclass(frozen=True)
class AttractorSearch:
    """How the attractors of a design are searched at each speed of the band.

    - `members`: initial states of the ensemble, the static equilibrium first and the rest
      drawn in the model's default box (`Ensemble`); `seed` of the draws.
    - `seeds`: states on the previous design's attractors added to the ensemble (the
      loudest first), so that an attractor followed from step to step is found again
      where a draw would miss its small basin.
    - `slots`: attractors per speed that the objective may use (the loudest first, the one
      reached from rest always among them): the evaluation's compiled shape.
    - `settling`, `grouping`: the integration and the grouping of the search.
    - `screening_members`: initial states per design and speed in a screening
      (`jaxgear._design._screening.screen`): the static equilibrium and draws in the same
      box, each integrated over the screening's finite horizon without grouping.
    - `agreement`: the largest relative difference between an attractor's finite-horizon
      figure and that of the orbit solved from its section state for the orbit to stand
      for the attractor (else the solve found another orbit, and the finite-horizon
      figure is used).
    """

    members: int = 16
    seeds: int = 3
    slots: int = 3
    seed: int = 0
    settling: Settling = Settling(
        Horizon(FixedTransient(300), kept_periods=32, samples_per_period=16), lyapunov_periods=0
    )
    grouping: Grouping = Grouping(max_period=8)
    screening_members: int = 8
    agreement: float = 0.05

    def __post_init__(self):
        for name in ("members", "slots", "screening_members"):
            value = getattr(self, name)
            if not isinstance(value, int | np.integer) or value < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
        if not isinstance(self.seeds, int | np.integer) or self.seeds < 0:
            raise ValueError(f"seeds must be an integer >= 0, got {self.seeds!r}")
        if not self.agreement > 0:
            raise ValueError(f"agreement must be > 0, got {self.agreement!r}")

    def run(self, model, speeds, measure: str, seeds=None) -> "list[Slots]":
        """The attractors of `model` at each of `speeds` (rpm) in `Slots`; `seeds (speed,
        k, state)` SI states on earlier attractors (or `None`)."""
        out = []
        for i, speed in enumerate(np.asarray(speeds, float)):
            extra = None
            if self.seeds > 0 and seeds is not None:
                extra = np.asarray(seeds[i])[: self.seeds]
                extra = extra[np.all(np.isfinite(extra), -1)]
                extra = extra if extra.size else None
            found = find_attractors(
                model,
                float(speed),
                ensemble=Ensemble(self.members, self.seed, extra=extra),
                settling=self.settling,
                grouping=self.grouping,
                refine=False,
            )
            out.append(Slots.of(found, self.slots, measure))
        return out


@dataclasses.dataclass(frozen=True)
class Slots:
    """The attractors of one speed that the objective may use, padded to a fixed count:
    per slot `state (slot, state)` a section state (SI), `fraction` the basin fraction,
    `rest` reached from rest, `figure` its finite-horizon measure, `valid` a real
    attractor (not padding); `found` the whole search."""

    state: np.ndarray
    fraction: np.ndarray
    rest: np.ndarray
    figure: np.ndarray
    valid: np.ndarray
    found: Attractors

    @classmethod
    def of(cls, found: Attractors, slots: int, measure: str) -> "Slots":
        chosen = list(found.attractors[:slots])  # loudest first
        rest = found.from_rest
        if rest is not None and all(a is not rest for a in chosen):
            chosen[-1] = rest
        n = found.initial.shape[1]
        state = np.full((slots, n), np.nan)
        fraction, figure = np.zeros(slots), np.full(slots, np.nan)
        flags = np.zeros((2, slots), bool)  # rest, valid
        for k, a in enumerate(chosen):
            state[k] = a.orbit_state if a.orbit_state is not None else a.section[-1]
            fraction[k] = a.basin_fraction
            figure[k] = finite_horizon_figure(a.signals, found.signal_names, measure)
            flags[:, k] = (a.from_rest, True)
        if not chosen:  # every member failed: padding only
            state[:] = found.initial[0]
        state[~flags[1]] = state[0]
        return cls(state, fraction, flags[0], figure, flags[1], found)

    def as_list(self) -> list[dict]:
        """JSON-ready records of every attractor found: label, basin fraction and its
        interval, contact regime, reached from rest, and the RMS and peak of each
        signal."""
        return [
            {
                "label": a.label,
                "basin_fraction": a.basin_fraction,
                "basin_interval": list(a.basin_interval),
                "contact": a.contact,
                "from_rest": a.from_rest,
                **{
                    f"{name}_{stat}": a.signals[name][stat]
                    for name in self.found.signal_names
                    for stat in ("rms", "peak")
                },
            }
            for a in self.found.attractors
        ]


def finite_horizon_figure(signals: dict, names, measure: str) -> float:
    """The figure `measure` (`dte_rms`, `dte_peak_to_peak` or `mesh_force_rms`) of an
    attractor from its search statistics, a train's meshes combined by `combine_meshes`."""
    signal, stat = {
        "dte_rms": ("dte", "rms"),
        "dte_peak_to_peak": ("dte", "range"),
        "mesh_force_rms": ("mesh_force", "rms"),
    }[measure]
    rows = [signals[n] for n in names if n == signal or n.startswith(signal + "[")]
    values = [r["max"] - r["min"] if stat == "range" else r[stat] for r in rows]
    return float(combine_meshes(np.asarray(values)))


class AbstractAttractorChoice(eqx.Module):
    """Which of the attractors found at a speed the band objective takes (module
    docstring). `search` is the `AttractorSearch`, or `None` for no search."""

    search: eqx.AbstractVar[AttractorSearch | None]

    @abc.abstractmethod
    def weights(self, figures, fraction, rest, valid) -> np.ndarray:
        """Weights `(speed, slot)` of the slots in each speed's figure, summing to 1 over
        the slots: the objective there is `sum(weights * figures)`, so its gradient is
        that of the weighted slots. `figures (speed, slot)` the slots' current figures,
        `fraction`, `rest`, `valid` as in `Slots`."""

    def margined(self, weights, valid) -> np.ndarray:
        """The slots `(speed, slot)` whose stability margin is penalised: those the
        objective uses."""
        return valid & (weights > 0)

    def screening_members(self) -> int:
        """Initial states per design and speed that a screening integrates."""
        return 1 if self.search is None else self.search.screening_members

    def reduce_members(self, figures, regular) -> tuple[np.ndarray, np.ndarray]:
        """A screening's `(figure, regular)` per design and speed from its members'
        finite-horizon figures and regularity (1.0 for a period-1 motion with the margin
        met), each `(design, speed, member)`, member 0 from rest: here member 0's."""
        return figures[..., 0], regular[..., 0]


class WorstAttractor(AbstractAttractorChoice):
    """The loudest attractor found at each speed (largest figure)."""

    search: AttractorSearch | None = AttractorSearch()

    def weights(self, figures, fraction, rest, valid):
        loud = np.where(valid & np.isfinite(figures), figures, -np.inf)
        return np.eye(figures.shape[1])[np.argmax(loud, 1)]

    def margined(self, weights, valid):
        # any attractor may become the loudest at the next design
        return valid

    def reduce_members(self, figures, regular):
        """The loudest member (a failed one, infinitely loud)."""
        loud = np.where(np.isfinite(figures), figures, np.inf)
        pick = np.argmax(loud, -1)[..., None]
        return (
            np.take_along_axis(loud, pick, -1)[..., 0],
            np.take_along_axis(regular, pick, -1)[..., 0],
        )


class BasinWeighted(AbstractAttractorChoice):
    """The attractors' figures weighted by their basin fractions (an attractor that only
    the seeds reach, basin fraction 0, has no weight)."""

    search: AttractorSearch | None = AttractorSearch()

    def weights(self, figures, fraction, rest, valid):
        w = np.where(valid, fraction, 0.0)
        total = w.sum(1, keepdims=True)
        first = np.eye(figures.shape[1])[np.zeros(figures.shape[0], int)]
        return np.where(total > 0, w / np.where(total > 0, total, 1.0), first)

    def reduce_members(self, figures, regular):
        """The mean over the members (drawn uniformly in the box, so weighted by basin)."""
        return np.mean(figures, -1), np.mean(regular, -1)


class FromRest(AbstractAttractorChoice):
    """The attractor reached from the static equilibrium at rest (`simulate`'s start),
    searched afresh at every design: one member, no seeds, one slot."""

    search: AttractorSearch | None = AttractorSearch(
        members=1, seeds=0, slots=1, screening_members=1
    )

    def weights(self, figures, fraction, rest, valid):
        on = valid & rest
        first = np.eye(figures.shape[1])[np.zeros(figures.shape[0], int)]
        return np.where(on.any(1, keepdims=True), on.astype(float), first)


class SingleOrbit(AbstractAttractorChoice):
    """One orbit per speed, followed from design to design (no search)."""

    search: AttractorSearch | None = None

    def weights(self, figures, fraction, rest, valid):
        return np.ones_like(figures)


ROBUST_CHOICES = {
    "worst": WorstAttractor,
    "basin": BasinWeighted,
    "rest": FromRest,
    "orbit": SingleOrbit,
}
"""The attractor choices by their CLI names (`jaxgear optimize --robust`)."""


def flatten_slots(slots: "list[Slots]") -> np.ndarray:
    """The slots' states `(speed * slot, state)`, speed-major: the points of the compiled
    evaluation (each speed repeated `slot` times)."""
    return np.concatenate([s.state for s in slots])


def stack(slots: "list[Slots]", field: str) -> np.ndarray:
    """A `Slots` field stacked over the speeds, `(speed, slot, ...)`."""
    return np.stack([getattr(s, field) for s in slots])
