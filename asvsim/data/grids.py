"""Grids on disk: CF-convention netCDF maps and truth grids.

Every grid asvsim writes (a map, a truth grid) has dims ``(northing_m, easting_m)`` with 1-D
UTM coordinates in metres (``asvsim.geo.GRID_DIMS``), 2-D ``lat_deg`` / ``lon_deg`` cell-centre
coordinates or variables, a scalar ``crs`` variable carrying pyproj's ``CRS.to_cf()``
attributes and ``grid_mapping = "crs"`` on every data variable. :func:`read_grid` also opens
grids written by other tools, finding the coordinates by name or CF standard name.
"""

from __future__ import annotations

import os

from asvsim.errors import MappingError
from asvsim.io import write_netcdf

_X_NAMES = ("easting_m", "easting", "x", "x_m", "E", "e")
_Y_NAMES = ("northing_m", "northing", "y", "y_m", "N", "n")


def write_grid(ds, path: str | os.PathLike) -> None:
    """Write a grid Dataset as netCDF3 (64-bit offsets, xarray's scipy engine), atomically."""
    write_netcdf(ds, path)


def read_grid(path: str | os.PathLike):
    """Open a grid (truth or map) with coordinates renamed to easting_m / northing_m.

    Coordinates are found by name (easting_m, easting, x, ...) or by the CF standard names
    projection_x_coordinate / projection_y_coordinate.

    Returns
    -------
    xarray.Dataset
        Loaded into memory (the file is closed), sorted by northing then easting.

    Raises
    ------
    MappingError
        Missing file, unreadable file or no recognisable easting/northing coordinates.
    """
    import xarray as xr

    if not os.path.isfile(path):
        raise MappingError(f"{path}: no such grid file")
    try:
        ds = xr.open_dataset(path, engine="scipy").load()
    except Exception:  # noqa: BLE001 - fall back to whatever backend xarray has
        try:
            ds = xr.open_dataset(path).load()
        except Exception as exc:  # noqa: BLE001
            raise MappingError(f"{path}: cannot read as netCDF ({type(exc).__name__})") from None
    ds.close()
    ren = {}
    for target, names, std in (
        ("easting_m", _X_NAMES, "projection_x_coordinate"),
        ("northing_m", _Y_NAMES, "projection_y_coordinate"),
    ):
        found = [c for c in ds.coords if ds[c].attrs.get("standard_name") == std and ds[c].ndim == 1]
        found += [c for c in names if c in ds.dims or c in ds.coords]
        if not found:
            raise MappingError(f"{path}: no {target} coordinate (looked for {', '.join(names)})")
        if found[0] != target:
            ren[found[0]] = target
    if ren:
        ds = ds.rename(ren)
    return ds.sortby(["northing_m", "easting_m"])
