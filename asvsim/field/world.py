"""The true magnetic world of a simulated survey: core + anomaly + diurnal variation.

``B(p, t) = B_core(p) + B_anomaly(p) + dB_diurnal(t)`` in NED nT at local NED points
``p`` (metres from the mission origin, down positive) and times ``t`` (s since the log
start).

* Core: the reference model (WMM/IGRF) at the origin plus its first-order gradient, from
  central finite differences of :func:`~asvsim.field.reference_field` evaluated once at
  construction (the models are pure Python, far too slow per sample). The core vector at a
  point is the model's vector in the point's own NED frame (the finite differences carry
  the turning of north and down with position), to first order.
* Anomaly: a :class:`~asvsim.field.sources.SourceSet` in the origin's tangent-plane axes.
* Diurnal: an optional :class:`~asvsim.field.diurnal.Diurnal` time series.

Truncation of the first-order core: the neglected second-order term is about
``|d2B/dx2| L^2 / 2`` with ``|d2B/dx2| ~ 12 F / R_E^2`` (dipole scaling, R_E = 6371 km),
about 0.7 nT at L = 10 km for F = 50 000 nT (0.03 nT at 2 km); tests check it against the
full model at 10 km offsets.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from asvsim.config import check_table, get_array, get_bool, get_choice, get_list, show
from asvsim.errors import FieldModelError, ModelValidityError, ScenarioError
from asvsim.field.diurnal import Diurnal
from asvsim.field.kernels import as_points
from asvsim.field.reference import AUTO, MODEL_CHOICES, check_date, reference_field, resolve_model
from asvsim.field.sources import Dipole, Prism, RandomField, SourceSet
from asvsim.frames import field_elements
from asvsim.geo import GRID_DIMS, LocalFrame, UTMProjection, cf_crs_variable, cf_grid_coords
from asvsim.io import write_netcdf

#: Horizontal step (m) of the central differences that give the core gradient.
GRADIENT_STEP_H_M = 1000.0
#: Vertical step (m) of the central differences that give the core gradient.
GRADIENT_STEP_V_M = 100.0

#: Keys of the scenario's [world] table.
WORLD_KEYS = (
    "date",
    "model",
    "allow_extrapolation",
    "core_ned_nT",
    "dipoles",
    "prisms",
    "random_field",
    "diurnal",
)


class MagneticWorld:
    """True field of a simulated survey area.

    Parameters
    ----------
    frame : asvsim.geo.LocalFrame
        Mission origin and its tangent-plane NED frame.
    date : datetime.date, datetime.datetime, float or str
        Survey epoch (see :func:`asvsim.field.reference.decimal_year`).
    model : str
        Core-field model: ``"auto"`` (default; the WMM release valid at ``date``, IGRF14
        outside every WMM) or one of :data:`asvsim.field.MODELS`.
    sources : SourceSet or iterable of Source, optional
        Anomaly sources in the local frame.
    diurnal : Diurnal, optional
        Time-varying external field.
    allow_extrapolation : bool
        Allow a date outside the model's validity.
    core_ned_nT : array_like, shape (3,), optional
        Use this constant core vector (NED nT) instead of the model (zero gradient), e.g.
        a measured site reference.

    Attributes
    ----------
    core_ned : ndarray, shape (3,)
        Core field at the origin, NED nT.
    core_gradient : ndarray, shape (3, 3)
        ``core_gradient[i, j] = d B_i / d x_j`` in nT/m, x = (north, east, down).
    year : float
        Decimal year of ``date``.
    model : str
        The model used: what ``model`` resolved to on ``date`` (``"auto"`` in 2018 is
        ``"WMM2015"``, ``"IGRF"`` is ``"IGRF14"``).
    model_requested : str
        ``model`` as given.
    """

    def __init__(
        self,
        frame: LocalFrame,
        date,
        model: str = AUTO,
        sources: SourceSet | Any = None,
        diurnal: Diurnal | None = None,
        allow_extrapolation: bool = False,
        core_ned_nT: ArrayLike | None = None,
    ) -> None:
        self.frame = frame
        self.model_requested = str(model)
        self.allow_extrapolation = bool(allow_extrapolation)
        self.year = check_date(self.model_requested, date, self.allow_extrapolation)
        self.model = resolve_model(self.model_requested, self.year)
        if sources is None:
            sources = SourceSet()
        elif not isinstance(sources, SourceSet):
            sources = SourceSet(sources)
        self.sources = sources
        self.diurnal = diurnal
        if core_ned_nT is not None:
            c = np.asarray(core_ned_nT, float).reshape(-1)
            if c.shape != (3,) or not np.all(np.isfinite(c)):
                raise FieldModelError(f"core_ned_nT must be 3 finite numbers, got {show(core_ned_nT)}")
            self.core_ned = c
            self.core_gradient = np.zeros((3, 3))
            self.core_from_model = False
        else:
            self.core_ned, self.core_gradient = self._core_expansion()
            self.core_from_model = True

    def _core_expansion(self) -> tuple[NDArray, NDArray]:
        """Model field at the origin and its gradient by central differences (7 model calls)."""
        steps = np.array([GRADIENT_STEP_H_M, GRADIENT_STEP_H_M, GRADIENT_STEP_V_M])
        offsets = np.zeros((7, 3))
        for j in range(3):
            offsets[1 + 2 * j, j] = steps[j]
            offsets[2 + 2 * j, j] = -steps[j]
        lat, lon = self.frame.to_geodetic(offsets[:, 0], offsets[:, 1], offsets[:, 2])
        alt = self.frame.h0_m - offsets[:, 2]
        b = reference_field(lat, lon, alt, self.year, self.model, self.allow_extrapolation)
        grad = np.empty((3, 3))
        for j in range(3):
            grad[:, j] = (b[1 + 2 * j] - b[2 + 2 * j]) / (2.0 * steps[j])
        return b[0].copy(), grad

    # ------------------------------------------------------------------ evaluation
    def core_field_ned(self, points_m: ArrayLike) -> NDArray[np.float64]:
        """First-order core field (n, 3) NED nT at local points (n, 3) m."""
        p = as_points(points_m)
        return self.core_ned + p @ self.core_gradient.T

    def anomaly_ned(self, points_m: ArrayLike) -> NDArray[np.float64]:
        """Anomaly field of the sources (n, 3) NED nT at local points (n, 3) m."""
        return self.sources.field_ned(points_m)

    def diurnal_ned(self, time_s: ArrayLike) -> NDArray[np.float64]:
        """External variation (n, 3) NED nT at times (n,) s; zeros without a diurnal model."""
        t = np.atleast_1d(np.asarray(time_s, float)).reshape(-1)
        if self.diurnal is None:
            return np.zeros((t.size, 3))
        return self.diurnal.field_ned(t).reshape(-1, 3)

    def field_ned(self, points_m: ArrayLike, time_s: ArrayLike | None = None) -> NDArray[np.float64]:
        """Total true field at points and times.

        Parameters
        ----------
        points_m : array_like, shape (n, 3)
            Local NED positions in metres (down positive).
        time_s : array_like, shape (n,) or scalar, optional
            Times (s since the log start) of each point; None leaves out the diurnal term.

        Returns
        -------
        ndarray, shape (n, 3)
            ``core + anomaly (+ diurnal)`` in NED nT.
        """
        p = as_points(points_m)
        out = self.core_field_ned(p) + self.anomaly_ned(p)
        if time_s is not None and self.diurnal is not None:
            t = np.asarray(time_s, float).reshape(-1)
            if t.size not in (1, p.shape[0]):
                raise FieldModelError(f"time_s has {t.size} values for {p.shape[0]} points")
            out += self.diurnal_ned(t)
        return out

    def base_station_record(
        self, time_s: ArrayLike, position_m: ArrayLike = (0.0, 0.0, 0.0)
    ) -> dict[str, NDArray[np.float64]]:
        """Table a fixed base-station magnetometer at ``position_m`` would record.

        Columns ``time_s, diurnal_n_nT, diurnal_e_nT, diurnal_d_nT, mag_n_nT, mag_e_nT,
        mag_d_nT, F_nT`` (the variation is zero without a diurnal model). Write it beside
        the log with :func:`asvsim.data.write_table` (e.g. ``base_station.csv``).
        """
        static = self.field_ned(np.asarray(position_m, float).reshape(1, 3))[0]
        diurnal = self.diurnal if self.diurnal is not None else Diurnal(0.0, seed=0)
        return diurnal.base_station_record(time_s, static)

    # ------------------------------------------------------------------ truth grid
    def truth_grid(
        self,
        easting_m: ArrayLike,
        northing_m: ArrayLike,
        utm: UTMProjection,
        depth_m: float,
    ):
        """Static truth maps over a UTM grid at a sensor depth.

        Parameters
        ----------
        easting_m, northing_m : array_like, 1-D
            Grid coordinates (m) in the UTM zone ``utm``.
        utm : asvsim.geo.UTMProjection
            Zone of the grid.
        depth_m : float
            Depth of the grid below the origin plane (m, positive down), e.g. the sensor's.

        Returns
        -------
        xarray.Dataset
            On dims ``(northing_m, easting_m)``: ``F_nT``, ``D_deg``, ``I_deg`` of the total
            static field (core + anomaly, no diurnal), ``anomaly_nT`` = F(total) - F(core),
            the scalar anomaly a survey sees, and the vector ``mag_n_nT``, ``mag_e_nT``,
            ``mag_d_nT``; 2-D ``lat_deg``/``lon_deg`` coordinates (degrees, as in maps); a
            ``crs`` variable with the UTM CRS in CF form, referenced by every data variable's
            ``grid_mapping``.
        """
        import xarray as xr

        e = np.asarray(easting_m, float).reshape(-1)
        n = np.asarray(northing_m, float).reshape(-1)
        if e.size == 0 or n.size == 0 or not (np.all(np.isfinite(e)) and np.all(np.isfinite(n))):
            raise FieldModelError("truth grid easting_m and northing_m must be finite and non-empty")
        if not math.isfinite(float(depth_m)):
            raise FieldModelError(f"truth grid depth_m must be finite, got {show(depth_m)}")
        ee, nn = np.meshgrid(e, n)
        lat, lon = utm.inverse(ee.ravel(), nn.ravel())
        north, east = self.frame.to_ned(lat, lon, self.frame.h0_m - float(depth_m))
        pts = np.stack([north, east, np.full(north.shape, float(depth_m))], -1)
        total = self.field_ned(pts)
        core = self.core_field_ned(pts)
        el = field_elements(total)
        anomaly = el["F"] - np.linalg.norm(core, axis=1)
        shape = nn.shape
        dims = GRID_DIMS

        def var(values, units, long_name, standard_name=None):
            attrs = {"units": units, "long_name": long_name, "grid_mapping": "crs"}
            if standard_name:
                attrs["standard_name"] = standard_name
            return xr.Variable(dims, np.asarray(values, float).reshape(shape), attrs)

        ds = xr.Dataset(
            {
                "F_nT": var(el["F"], "nT", "total magnetic field intensity"),
                "D_deg": var(np.degrees(el["D"]), "degree", "magnetic declination, east of true north"),
                "I_deg": var(np.degrees(el["I"]), "degree", "magnetic inclination, positive down"),
                "anomaly_nT": var(anomaly, "nT", "total-field anomaly: F(core + anomaly) - F(core)"),
                "mag_n_nT": var(total[:, 0], "nT", "magnetic field, north component (X)"),
                "mag_e_nT": var(total[:, 1], "nT", "magnetic field, east component (Y)"),
                "mag_d_nT": var(total[:, 2], "nT", "magnetic field, down component (Z)"),
                "crs": cf_crs_variable(utm),
            },
            coords={
                **cf_grid_coords(e, n),
                "lat_deg": (
                    dims,
                    lat.reshape(shape),
                    {"units": "degrees_north", "standard_name": "latitude"},
                ),
                "lon_deg": (
                    dims,
                    lon.reshape(shape),
                    {"units": "degrees_east", "standard_name": "longitude"},
                ),
            },
            attrs={
                "Conventions": "CF-1.8",
                "title": "asvsim truth grid (static field: core + anomaly, no diurnal)",
                "source": "asvsim.field.MagneticWorld",
                "core_model": self.model if self.core_from_model else "core_ned_nT (fixed)",
                "date_decimal_year": self.year,
                "depth_m": float(depth_m),
                "origin_lat_deg": self.frame.lat0_deg,
                "origin_lon_deg": self.frame.lon0_deg,
                "utm_zone": f"{utm.zone}{'N' if utm.north else 'S'}",
            },
        )
        return ds

    # ------------------------------------------------------------------ config
    def to_dict(self) -> dict[str, Any]:
        """JSON description for truth.json: ``config`` rebuilds the world with
        :meth:`from_config`; the rest records the core expansion and its elements."""
        el = field_elements(self.core_ned)
        # config.model is the model used, so the config rebuilds this very world whatever
        # the defaults become; core_model_requested keeps what the scenario asked for.
        cfg: dict[str, Any] = {"date": self.year, "model": self.model}
        if self.allow_extrapolation:
            cfg["allow_extrapolation"] = True
        if not self.core_from_model:
            cfg["core_ned_nT"] = self.core_ned.tolist()
        items = self.sources.to_dict()
        for key, kind in (
            ("dipoles", Dipole.kind),
            ("prisms", Prism.kind),
            ("random_field", RandomField.kind),
        ):
            chosen = [{k: v for k, v in it.items() if k != "type"} for it in items if it["type"] == kind]
            if chosen:
                cfg[key] = chosen
        if self.diurnal is not None:
            cfg["diurnal"] = self.diurnal.to_dict()
        return {
            "config": cfg,
            "origin": {
                "lat_deg": self.frame.lat0_deg,
                "lon_deg": self.frame.lon0_deg,
                "h_m": self.frame.h0_m,
            },
            "core_model": self.model if self.core_from_model else "core_ned_nT (fixed)",
            "core_model_requested": self.model_requested,
            "core_ned_nT": self.core_ned.tolist(),
            "core_gradient_nT_per_m": self.core_gradient.tolist(),
            "core_F_nT": float(el["F"]),
            "core_D_deg": math.degrees(float(el["D"])),
            "core_I_deg": math.degrees(float(el["I"])),
        }

    @classmethod
    def from_config(
        cls,
        cfg: Mapping,
        frame: LocalFrame,
        rng: np.random.Generator | None = None,
        where: str = "world",
    ) -> MagneticWorld:
        """Build from a scenario's [world] table (keys in docs/field.md).

        Parameters
        ----------
        cfg : mapping
            The table: ``date`` (required), ``model``, ``allow_extrapolation``,
            ``core_ned_nT``, ``dipoles`` (list), ``prisms`` (list), ``random_field`` (table or
            list of tables), ``diurnal`` (table).
        frame : LocalFrame
            Mission origin.
        rng : numpy.random.Generator, optional
            Draws the seeds of random parts that give none (random field first, diurnal
            next), so a scenario seed fixes the world.
        where : str
            Name of the table in error messages.

        Raises
        ------
        ScenarioError
            Unknown key, missing date, bad value; the message names ``where.key``.
        """
        cfg = check_table(cfg, where, WORLD_KEYS, ("date",))
        model = get_choice(cfg, "model", where, AUTO, MODEL_CHOICES)
        extrap = get_bool(cfg, "allow_extrapolation", where, False)
        try:
            year = check_date(model, cfg["date"], extrap)
        except ModelValidityError as exc:
            raise ScenarioError(
                f"{where}.date: {exc.problem}; set {where}.model to a model that covers it "
                f'("auto" covers 1900-2030) or {where}.allow_extrapolation = true'
            ) from None
        except FieldModelError as exc:
            raise ScenarioError(f"{where}.date: {exc}") from None
        core = get_array(cfg, "core_ned_nT", where, (3,)) if "core_ned_nT" in cfg else None
        rng = rng if rng is not None else np.random.default_rng()
        sources: list = []
        for i, item in enumerate(get_list(cfg, "dipoles", where)):
            sources.append(Dipole.from_config(item, f"{where}.dipoles[{i}]"))
        for i, item in enumerate(get_list(cfg, "prisms", where)):
            sources.append(Prism.from_config(item, f"{where}.prisms[{i}]"))
        world = cls(frame, year, model, SourceSet(sources), None, extrap, core)
        rf = cfg.get("random_field")
        if rf is not None:
            el = field_elements(world.core_ned)
            induced = (math.degrees(float(el["I"])), math.degrees(float(el["D"])))
            tables = rf if isinstance(rf, (list, tuple)) else [rf]
            for i, item in enumerate(tables):
                w = f"{where}.random_field" + (f"[{i}]" if isinstance(rf, (list, tuple)) else "")
                sources.append(RandomField.from_config(item, w, rng=rng, default_direction_deg=induced))
            world.sources = SourceSet(sources)
        if cfg.get("diurnal") is not None:
            world.diurnal = Diurnal.from_config(cfg["diurnal"], f"{where}.diurnal", rng=rng)
        return world


def write_truth_grid(ds, path) -> None:
    """Write a truth-grid Dataset as netCDF3 (scipy engine) atomically (temp name + rename)."""
    write_netcdf(ds, path)
