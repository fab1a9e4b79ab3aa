"""asvsim: a testbed for autonomous surface vehicles that map the geomagnetic field.

The public API, composed in a notebook as the data flows (docs/architecture.md)::

    import asvsim

    r = asvsim.simulate("scenarios/calm_lawnmower.toml")        # MissionResult
    cal = asvsim.calibrate(r.log, method="affine", reference_ned=r.truth.reference_ned_nT)
    out = cal.transform(r.log)                                   # CalibratedLog
    ds = asvsim.grid([out])                                      # xarray.Dataset (F_nT, F_std_nT, ...)

Names (each imported on first use, so ``import asvsim`` stays light):

========================  =====================================================================
``Scenario``              a validated scenario (``Scenario.load(path)``, ``with_overrides``)
``simulate``              run a scenario -> ``MissionResult`` (track, log, truth, metrics, world)
``MissionResult``         what ``simulate`` returns
``Table``                 named numeric columns (``read_csv``, ``to_csv``, ``table["col"]``)
``SurveyLog``             a survey log, simulated or real (``SurveyLog.read_csv(path)``)
``CalibratedLog``         a survey log with the calibrated columns
``Truth``                 the truth of a simulated survey
``reference_field``       the core field (WMM/IGRF) at a place and date, NED nT
``calibrate``             fit a magnetometer calibration -> fitted calibrator
``correct_diurnal``       remove a base station's diurnal variation from a (calibrated) log
``grid``                  grid calibrated logs into F/D/I maps -> ``xarray.Dataset``
``read_grid``             open a map or truth grid (netCDF)
``plots``                 figures: functions taking ``ax=None`` and returning it
``errors``                every exception and warning class
========================  =====================================================================
"""

from __future__ import annotations

import importlib

__version__ = "0.1.0"

#: public name -> (module, attribute); attribute None means the module itself
_EXPORTS = {
    "Scenario": ("asvsim.mission.scenario", "Scenario"),
    "simulate": ("asvsim.mission.runner", "simulate"),
    "MissionResult": ("asvsim.mission.runner", "MissionResult"),
    "Table": ("asvsim.data", "Table"),
    "SurveyLog": ("asvsim.data", "SurveyLog"),
    "CalibratedLog": ("asvsim.data", "CalibratedLog"),
    "Truth": ("asvsim.data", "Truth"),
    "read_grid": ("asvsim.data", "read_grid"),
    "reference_field": ("asvsim.field.reference", "reference_field"),
    "calibrate": ("asvsim.calibration.workflow", "calibrate"),
    "correct_diurnal": ("asvsim.processing.diurnal", "correct_diurnal"),
    "grid": ("asvsim.mapping.workflow", "grid"),
    "plots": ("asvsim.plots", None),
    "errors": ("asvsim.errors", None),
}

__all__ = ["__version__", *_EXPORTS]


def __getattr__(name: str):
    try:
        module, attr = _EXPORTS[name]
    except KeyError:
        raise AttributeError(f"module 'asvsim' has no attribute {name!r}") from None
    value = importlib.import_module(module)
    if attr is not None:
        value = getattr(value, attr)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))
