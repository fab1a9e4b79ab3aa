"""GeoTIFF deliverables of a map: one north-up, single-band GeoTIFF per map variable.

A map grid (``map.nc`` of ``asvsim map``, read with :func:`asvsim.data.read_grid`) is on dims
``(northing_m, easting_m)`` with 1-D UTM cell-centre coordinates ascending, a ``crs`` variable
(pyproj ``CRS.to_cf()`` attributes) and an int8 ``mask`` (1 = mapped). Each exported variable
becomes ``NAME.tif``:

* rows from north to south (the grid's rows reversed), columns from west to east;
* the affine geotransform of the cell *edges*: the upper-left corner is
  ``(easting[0] - dx / 2, northing[-1] + dy / 2)``, so the centre of pixel (row 0, col 0) is
  ``(easting[0], northing[-1])`` and of pixel (r, c) is ``(easting[0] + c dx, northing[-1] - r dy)``;
* the CRS of the grid (the EPSG code of its UTM zone, 326zz / 327zz);
* float64 values, equal to the netCDF's; cells outside the mask or not finite hold
  :data:`NODATA`, declared as the band's nodata value;
* tags ``units``, ``long_name`` and ``variable`` and the band description ``NAME``.

rasterio (the optional extra ``io``: ``pip install 'asvsim[io]'``) is imported on first use.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from asvsim.errors import ExportError
from asvsim.geo import GRID_DIMS
from asvsim.io import atomic_path

#: Value of cells outside the mapped area: outside every value a map holds (fields within
#: +-MAX_FIELD_NT = 2e5 nT, see asvsim.data.table; angles within +-360 degrees).
NODATA = -999999.0
#: Map variables exported by default (those present): F with its standard deviation, the
#: anomaly, D and I with theirs (asvsim.mapping.product.MAP_VARIABLES).
GEOTIFF_VARIABLES = ("F_nT", "F_std_nT", "anomaly_nT", "D_deg", "D_std_deg", "I_deg", "I_std_deg")
#: Relative tolerance on the cell size along an axis: a grid whose coordinate steps differ by
#: more has no affine geotransform.
SPACING_RTOL = 1e-6


def _rasterio():
    try:
        import rasterio
    except ImportError:  # pragma: no cover - the io extra is installed in development
        raise ExportError("GeoTIFF output needs rasterio: pip install 'asvsim[io]'") from None
    return rasterio


def grid_crs(ds):
    """The pyproj CRS of a grid: its ``crs`` variable (CF grid mapping), else an ``epsg`` attribute.

    Raises
    ------
    ExportError
        The grid records no CRS.
    """
    from pyproj import CRS

    if "crs" in ds.variables:
        try:
            return CRS.from_cf(dict(ds["crs"].attrs))
        except Exception:  # noqa: BLE001 - fall back to the epsg attribute
            pass
    epsg = ds.attrs.get("epsg")
    if epsg:
        return CRS.from_epsg(int(epsg))
    raise ExportError("the grid records no CRS (no crs variable, no epsg attribute)")


def _step(coord: NDArray, name: str, fallback: float | None) -> float:
    if coord.size < 2:
        if fallback is None or not np.isfinite(fallback) or fallback <= 0:
            raise ExportError(f"{name}: one cell and no resolution_m attribute; the cell size is unknown")
        return float(fallback)
    d = np.diff(coord)
    step = float(np.median(d))
    if step <= 0 or np.max(np.abs(d - step)) > SPACING_RTOL * step:
        raise ExportError(f"{name} is not evenly spaced ascending (steps {d.min():g} to {d.max():g} m)")
    return step


def grid_transform(ds) -> tuple[float, float, float, float]:
    """(west_m, north_m, dx_m, dy_m): the upper-left cell corner and the cell size of a grid.

    ``west = easting[0] - dx/2`` and ``north = northing[-1] + dy/2`` (cell centres ascending).
    """
    e = np.asarray(ds["easting_m"].values, float)
    n = np.asarray(ds["northing_m"].values, float)
    res = ds.attrs.get("resolution_m")
    dx = _step(e, "easting_m", res)
    dy = _step(n, "northing_m", res)
    return float(e[0] - 0.5 * dx), float(n[-1] + 0.5 * dy), dx, dy


def north_up(ds, name: str) -> NDArray:
    """Variable ``name`` as a north-up float64 array (row 0 = northernmost), :data:`NODATA`
    outside ``mask == 1`` (when the grid has a mask) and where not finite."""
    if name not in ds.data_vars:
        raise ExportError(f"the grid has no variable {name!r} (has {', '.join(map(str, ds.data_vars))})")
    v = ds[name]
    if set(v.dims) != set(GRID_DIMS):
        raise ExportError(f"{name}: dims {v.dims}, expected {GRID_DIMS}")
    a = np.asarray(v.transpose(*GRID_DIMS).values, float)
    valid = np.isfinite(a)
    if "mask" in ds.variables:
        valid &= np.asarray(ds["mask"].transpose(*GRID_DIMS).values) == 1
    return np.where(valid, a, NODATA)[::-1]


def write_geotiff(ds, name: str, path: str | os.PathLike) -> Path:
    """Write map variable ``name`` of grid ``ds`` as a GeoTIFF (see the module docstring), atomically.

    Parameters
    ----------
    ds : xarray.Dataset
        A map grid on ``(northing_m, easting_m)`` (:func:`asvsim.data.read_grid`).
    name : str
        The variable (``F_nT``, ``D_deg``, ...).
    path : path-like
        The .tif file.
    """
    rasterio = _rasterio()
    from rasterio.crs import CRS as RioCRS
    from rasterio.transform import Affine

    crs = grid_crs(ds)
    epsg = crs.to_epsg()
    rio_crs = RioCRS.from_epsg(epsg) if epsg else RioCRS.from_wkt(crs.to_wkt())
    west, north, dx, dy = grid_transform(ds)
    data = north_up(ds, name)
    attrs = ds[name].attrs
    with atomic_path(path) as tmp:
        with rasterio.open(
            tmp,
            "w",
            driver="GTiff",
            height=data.shape[0],
            width=data.shape[1],
            count=1,
            dtype="float64",
            crs=rio_crs,
            transform=Affine(dx, 0.0, west, 0.0, -dy, north),  # upper-left corner, north-up rows
            nodata=NODATA,
            compress="deflate",
        ) as dst:
            dst.write(data, 1)
            dst.set_band_description(1, name)
            dst.update_tags(
                variable=name, units=str(attrs.get("units", "")), long_name=str(attrs.get("long_name", ""))
            )
    return Path(path)


def write_geotiffs(ds, folder: str | os.PathLike, variables: tuple[str, ...] | None = None) -> list[Path]:
    """Write ``folder/NAME.tif`` for each variable (default: those of :data:`GEOTIFF_VARIABLES`
    the grid has). Returns the paths written."""
    names = check_geotiffs(ds, variables)
    return [write_geotiff(ds, n, Path(folder) / f"{n}.tif") for n in names]


def check_geotiffs(ds, variables: tuple[str, ...] | None = None) -> list[str]:
    """The variables :func:`write_geotiffs` would write, after checking every one of them, the
    CRS and the geotransform (ExportError before any file is written)."""
    names = [v for v in GEOTIFF_VARIABLES if v in ds.data_vars] if variables is None else list(variables)
    if not names:
        raise ExportError(f"the grid has none of the map variables {', '.join(GEOTIFF_VARIABLES)}")
    for n in names:
        north_up(ds, n)
    grid_crs(ds)
    grid_transform(ds)
    return names
