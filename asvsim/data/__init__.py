"""The data layer: survey tables, logs and grids in memory and on disk.

Everything above it (calibration, mapping, the simulator, the commands) exchanges data through
these types, and this package imports nothing above ``asvsim.errors``, ``asvsim.frames``,
``asvsim.geo`` and ``asvsim.io`` (a test holds this). So the same classes serve a simulated
run and a real boat's log:

* :class:`Table`: named columns of equal length, read from and written to CSV;
* :class:`SurveyLog`: a magnetometer survey log (the documented columns of docs/data.md);
* :class:`CalibratedLog`: a survey log with the calibrated columns added and the affine map
  that produced them;
* :class:`Truth`: the true field at each sample of a simulated survey and its parameters;
* :func:`read_grid` / :func:`write_grid`: CF-convention netCDF grids (maps and truth grids)
  on dims ``(northing_m, easting_m)`` with the UTM CRS recorded.
"""

from asvsim.data.grids import read_grid, write_grid
from asvsim.data.surveylog import (
    CALIBRATED_COLUMNS,
    LOG_OPTIONAL,
    LOG_REQUIRED,
    TRUTH_COLUMNS,
    CalibratedLog,
    SurveyLog,
    Truth,
)
from asvsim.data.table import Table, read_table, write_table

__all__ = [
    "CALIBRATED_COLUMNS",
    "LOG_OPTIONAL",
    "LOG_REQUIRED",
    "TRUTH_COLUMNS",
    "CalibratedLog",
    "SurveyLog",
    "Table",
    "Truth",
    "read_grid",
    "read_table",
    "write_grid",
    "write_table",
]
