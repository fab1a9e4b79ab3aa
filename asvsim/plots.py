"""asvsim's figures, in one namespace: every function draws into the Axes (or Figure) it is
given and returns it, making a new :class:`matplotlib.figure.Figure` when given ``None``;
nothing is shown, no backend is switched, and nothing is saved unless asked (:func:`save`).

Each function lives with the data it draws (mission, calibration, mapping, control design);
this module gathers them for users::

    ax = asvsim.plots.trajectory(None, r.run.waypoints, r.track["north_m"], r.track["east_m"])
    fig = asvsim.plots.map_panels(ds)
    asvsim.plots.save(fig, "map.png")
"""

from asvsim.calibration.figures import (
    body_scatter_figure,
    build_figures,
    components_figure,
    ned_scatter_figure,
)
from asvsim.control.figures import analysis_figure
from asvsim.figure import new_figure, save_figure
from asvsim.mapping.figures import map_panels, track_map
from asvsim.mission.figures import (
    body_scatter,
    magnetometer_components,
    raw_ned,
    save,
    tracking_errors,
    trajectory,
)

__all__ = [
    "analysis_figure",
    "body_scatter",
    "body_scatter_figure",
    "build_figures",
    "components_figure",
    "magnetometer_components",
    "map_panels",
    "ned_scatter_figure",
    "new_figure",
    "raw_ned",
    "save",
    "save_figure",
    "track_map",
    "tracking_errors",
    "trajectory",
]
