"""The one interface of a gear model: what every layer above the model layer may ask of a
pair, a train or a planetary stage (the table of docs/architecture.md).

A model is an equinox Module holding one operating point. It gives its nondimensional
system (an `AbstractMeshSystem`: the vector field, its tangent, the mesh deflections and
forces), its static equilibrium, its states and their names, its excitation's period and
Poincare section, its sweep parameters by name, and what a dataset records of it. The
solver, the analysis, sweeps, continuation, hybrid diagrams, attractors, design and the
command line call these members and never test which model they hold.

A new model subclasses `AbstractGearModel` and defines every abstract member; a class that
leaves one out cannot be instantiated (`TypeError` naming it).
"""

from __future__ import annotations

import abc
from typing import Any

import equinox as eqx
from jaxtyping import Array


class AbstractGearModel(eqx.Module):
    """A gear model at one operating point (module docstring).

    **Members:**

    - `nondimensional()`: the `AbstractMeshSystem` that the solvers integrate.
    - `static_equilibrium()`: the SI state of static equilibrium, `(n_states,)`.
    - `checked()`: the model, its values checked on the host (`ValueError` naming a field).
    - `state_names()`, `n_states`, `n_meshes`: the states' names (displacements, then
      velocities) and counts. The first half of the system's rates are the velocities,
      the second half of the state (`ModelFamily.displacements`).
    - `mesh_period`: the period of the forcing at the Poincare section, s;
      `mesh_frequencies`: each mesh's frequency, Hz, `(mesh,)`; `forcing_periodic`,
      `section_mesh_periods`, `mesh_periods_per_section`: whether the forcing repeats at
      the section and the section's length in input-mesh periods (an integer bound and the
      exact value).
    - `reports_per_mesh`: whether datasets keep a mesh axis (false for a pair's one mesh).
    - `smooth_contact`, `mesh_backlash`: whether every mesh has the smooth dead zone; the
      backlash of each mesh, m.
    - `has_stiffness_jumps`, `stiffness_jump_times(system, n_periods)`: where the mesh
      stiffness jumps, for the step-size control.
    - `parameter(name)`, `with_parameters(parameters, values)`: the sweep parameter at
      `name` (its `name`, `unit`, `value`, `set`, `check`), and the model with several set
      at once.
    - `dataset_attributes()`, `describe()`, `failure_fields()`: what a dataset records
      besides the array leaves, a one-line description, and the fields a solver failure
      names.
    - `forced_family(parameter)`: the model as a family of forced systems in the sweep
      parameter `parameter` (its `ModelFamily`, given here for every model), which
      continuation, harmonic balance and attractor searches take.
    """

    def forced_family(self, parameter: str) -> Any:
        """This model as a family of forced systems in `parameter` (`ModelFamily`).

        **Raises:** `ValueError` for an unknown parameter, or forcing that is not periodic
        at the section."""
        from ._family import ModelFamily

        return ModelFamily(self, parameter)

    @abc.abstractmethod
    def nondimensional(self) -> Any: ...

    @abc.abstractmethod
    def static_equilibrium(self) -> Array: ...

    @abc.abstractmethod
    def checked(self) -> AbstractGearModel: ...

    @abc.abstractmethod
    def state_names(self) -> tuple[str, ...]: ...

    @property
    @abc.abstractmethod
    def n_states(self) -> int: ...

    @property
    @abc.abstractmethod
    def n_meshes(self) -> int: ...

    @property
    @abc.abstractmethod
    def mesh_period(self) -> Array: ...

    @property
    @abc.abstractmethod
    def mesh_frequencies(self) -> Array: ...

    @property
    @abc.abstractmethod
    def forcing_periodic(self) -> bool: ...

    @property
    @abc.abstractmethod
    def section_mesh_periods(self) -> int: ...

    @property
    @abc.abstractmethod
    def mesh_periods_per_section(self) -> float: ...

    @property
    @abc.abstractmethod
    def reports_per_mesh(self) -> bool: ...

    @property
    @abc.abstractmethod
    def smooth_contact(self) -> bool: ...

    @property
    @abc.abstractmethod
    def mesh_backlash(self) -> Array: ...

    @property
    @abc.abstractmethod
    def has_stiffness_jumps(self) -> bool: ...

    @abc.abstractmethod
    def stiffness_jump_times(self, system: Any, n_periods: int) -> Array | None: ...

    @abc.abstractmethod
    def parameter(self, name: str) -> Any: ...

    @abc.abstractmethod
    def with_parameters(self, parameters, values) -> AbstractGearModel: ...

    @abc.abstractmethod
    def dataset_attributes(self) -> dict: ...

    @abc.abstractmethod
    def describe(self) -> str: ...

    @abc.abstractmethod
    def failure_fields(self) -> dict: ...
