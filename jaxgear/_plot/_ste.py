"""Figure of the static transmission error: unloaded and loaded, with and without tooth
modifications.

A leaf of the package: nothing in the numerical core imports this module (or matplotlib).
"""

import math

import jax.numpy as jnp
import matplotlib.pyplot as plt
import numpy as np
from jaxtyping import ArrayLike
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from .._geometry._involute import GearPair
from .._stiffness._modifications import PairModification
from .._stiffness._transmission_error import loaded_contact
from .._stiffness._tvms import Direction


_UNIT = 1e-6  # m per axis unit: micrometres


def plot_transmission_error(
    pair: GearPair,
    torque: ArrayLike,
    *,
    modification: PairModification | None = None,
    periods: float = 3.0,
    samples_per_period: int = 256,
    direction: Direction = "transverse",
    ax: Axes | None = None,
) -> Figure:
    """Plot the static transmission error over `periods` mesh cycles.

    Drawn: the loaded STE under `torque` of the unmodified pair and of the pair with
    `modification`, and the unloaded (kinematic) STE of both (zero for the unmodified pair).
    One mesh cycle is computed, at `samples_per_period` midpoints, and repeated.

    **Arguments:**

    - `pair`: the `GearPair`. `torque`: pinion torque, N m.
    - `modification`: a `PairModification`; `None` draws the unmodified pair only.
    - `periods`: mesh cycles on the x axis (> 0). `samples_per_period`: phases per cycle.
    - `direction`: as for `loaded_contact`.
    - `ax`: matplotlib axes to draw on; a new figure if `None`.

    **Returns:** the matplotlib `Figure`; the STE is drawn in micrometres.

    **Raises:** `ValueError` if `periods` is not positive.
    """
    if not periods > 0:
        raise ValueError(f"periods must be positive, got {periods!r}")
    if ax is None:
        fig, ax = plt.subplots(figsize=(8, 4.5), layout="constrained")
    else:
        fig = ax.figure
    dtype = pair.face_width.dtype
    one = (jnp.arange(samples_per_period, dtype=dtype) + 0.5) / samples_per_period
    repeats = int(math.ceil(periods))
    phase = (np.asarray(one)[None, :] + np.arange(repeats)[:, None]).reshape(-1)
    keep = phase <= periods

    def draw(values, **style):
        ax.plot(phase[keep], np.tile(np.asarray(values), repeats)[keep] / _UNIT, **style)

    plain = loaded_contact(pair, torque, one, direction=direction)
    draw(plain.transmission_error, color="C0", label="loaded, unmodified")
    ax.axhline(0.0, color="C0", lw=0.8, ls=":", label="unloaded, unmodified")
    if modification is not None:
        modified = loaded_contact(pair, torque, one, modification=modification, direction=direction)
        draw(modified.transmission_error, color="C3", label="loaded, modified")
        draw(modified.kinematic_error, color="C3", lw=0.9, ls="--", label="unloaded, modified")
    ax.set_xlim(0, periods)
    ax.set_xlabel("mesh phase (cycles)")
    ax.set_ylabel(f"static transmission error ({direction}, um)")
    ax.set_title(f"Static transmission error at {float(torque):.4g} N m")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize="small")
    return fig
