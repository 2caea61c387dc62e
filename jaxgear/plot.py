"""Figures of jaxgear (matplotlib). Imported on its own, `import jaxgear.plot`, so that
the numerical core never imports matplotlib."""

from ._plot._continuation import (
    plot_branch as plot_branch,
    plot_flip_curves as plot_flip_curves,
    plot_fold_curves as plot_fold_curves,
)
from ._plot._design import (
    design_figure as design_figure,
    response_comparison as response_comparison,
)
from ._plot._multistability import (
    plot_attractor_diagram as plot_attractor_diagram,
    plot_basins as plot_basins,
)
from ._plot._planetary import plot_planetary_modes as plot_planetary_modes
from ._plot._response import campbell_figure as campbell_figure, response_figure as response_figure
from ._plot._runup import plot_runup as plot_runup
from ._plot._ste import plot_transmission_error as plot_transmission_error
from ._plot._stiffness import (
    faulty_tvms_figure as faulty_tvms_figure,
    plot_mesh_stiffness as plot_mesh_stiffness,
    plot_stiffness_parts as plot_stiffness_parts,
)
from ._plot._sweep import (
    plot_bifurcation as plot_bifurcation,
    plot_map as plot_map,
    plot_sweep as plot_sweep,
)
