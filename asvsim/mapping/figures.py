"""Map figures (matplotlib, headless: Figure + Agg canvas, no pyplot state).

:func:`track_map` and :func:`map_panels` draw into the Axes/Figure given (a new one with
``None``) and return it; :func:`track_map_figure` and :func:`map_figure` draw and save (what
``asvsim map`` writes). Positions are UTM metres (easting right, northing up), shown relative
to the grid's south-west corner.
"""

from __future__ import annotations

import os

import numpy as np
import xarray as xr
from numpy.typing import ArrayLike, NDArray

from asvsim.figure import new_figure, save_figure

#: Most samples drawn in a track figure (every k-th beyond).
MAX_TRACK_POINTS = 20000
DPI = 120


def _save(fig, path: str | os.PathLike) -> None:
    save_figure(fig, path, dpi=DPI, tight=False)


def track_map(easting_m: ArrayLike, northing_m: ArrayLike, F_nT: ArrayLike, title: str = "", ax=None):
    """The sparse track map: samples at their UTM positions coloured by F (nT). Returns the Axes."""
    e, n, F = (np.asarray(a, float) for a in (easting_m, northing_m, F_nT))
    k = max(1, int(np.ceil(e.size / MAX_TRACK_POINTS)))
    e0, n0 = np.floor(e.min()), np.floor(n.min())
    if ax is None:
        ax = new_figure(figsize=(6.5, 5.5)).add_subplot()
    sc = ax.scatter(e[::k] - e0, n[::k] - n0, c=F[::k], s=2, cmap="viridis", rasterized=True)
    ax.figure.colorbar(sc, ax=ax, label="F (nT)")
    ax.set_aspect("equal")
    ax.set_xlabel(f"easting - {e0:.0f} (m)")
    ax.set_ylabel(f"northing - {n0:.0f} (m)")
    ax.set_title(title or "track samples coloured by F")
    return ax


def track_map_figure(
    path: str | os.PathLike,
    easting_m: ArrayLike,
    northing_m: ArrayLike,
    F_nT: ArrayLike,
    title: str = "",
) -> None:
    """:func:`track_map`, saved as PNG at ``path``."""
    fig = track_map(easting_m, northing_m, F_nT, title).figure
    fig.tight_layout()
    _save(fig, path)


def _grid_frame(ds: xr.Dataset) -> tuple[float, float, tuple[float, float, float, float]]:
    """(e0, n0, imshow extent) of the map grid, relative to its floored south-west corner."""
    e = ds["easting_m"].values
    n = ds["northing_m"].values
    e0, n0 = float(np.floor(e.min())), float(np.floor(n.min()))
    return e0, n0, (e[0] - e0, e[-1] - e0, n[0] - n0, n[-1] - n0)


def _track_and_axes(ax, e0: float, n0: float, track_xy, color: str, alpha: float) -> None:
    """The track (at most MAX_TRACK_POINTS points) and the equal-aspect axes labels."""
    if track_xy is not None:
        t = np.asarray(track_xy, float)
        s = max(1, int(np.ceil(len(t) / MAX_TRACK_POINTS)))
        ax.plot(t[::s, 0] - e0, t[::s, 1] - n0, ",", color=color, alpha=alpha)
    ax.set_aspect("equal")
    ax.set_xlabel(f"easting - {e0:.0f} (m)")
    ax.set_ylabel(f"northing - {n0:.0f} (m)")


def map_panels(ds: xr.Dataset, track_xy: ArrayLike | None = None, fig=None):
    """The interpolated F map and its posterior std side by side (cells outside the mask
    greyed, the track drawn when given). Returns the Figure."""
    e0, n0, ext = _grid_frame(ds)
    mask = ds["mask"].values.astype(bool)
    fig = new_figure(figsize=(12, 5.2)) if fig is None else fig
    panels = (("F_nT", "F (nT)", "viridis"), ("F_std_nT", "posterior std of F (nT)", "magma"))
    for k, (name, label, cmap) in enumerate(panels):
        ax = fig.add_subplot(1, 2, k + 1)
        v = ds[name].values
        shown = np.where(mask, v, np.nan)
        if not np.any(np.isfinite(shown)):
            ax.text(
                0.5,
                0.5,
                f"{name}: not available for this method",
                ha="center",
                transform=ax.transAxes,
            )
        else:
            im = ax.imshow(shown, origin="lower", extent=ext, cmap=cmap, interpolation="nearest")
            fig.colorbar(im, ax=ax, label=label)
        ax.imshow(
            np.where(mask, np.nan, 1.0),
            origin="lower",
            extent=ext,
            cmap="Greys",
            vmin=0,
            vmax=3,
            interpolation="nearest",
        )
        _track_and_axes(ax, e0, n0, track_xy, "w", 0.5)
        ax.set_title(f"{label}, method {ds.attrs.get('method', '?')}")
    return fig


def map_figure(path: str | os.PathLike, ds: xr.Dataset, track_xy: ArrayLike | None = None) -> None:
    """:func:`map_panels`, saved as PNG at ``path``."""
    fig = map_panels(ds, track_xy)
    fig.tight_layout()
    _save(fig, path)


#: Percentile of |anomaly| that sets the symmetric colour range of an anomaly map (robust to a
#: few extreme cells at the mask's edge).
ANOMALY_COLOUR_PERCENTILE = 99.0


def _diverging(ds: xr.Dataset, values: NDArray, label: str, title: str, track_xy, ax):
    """``values`` on the map grid on a diverging, zero-centred colour scale (range: the
    :data:`ANOMALY_COLOUR_PERCENTILE` of |values| in the mask), cells outside the mask blank."""
    e0, n0, ext = _grid_frame(ds)
    if ax is None:
        ax = new_figure(figsize=(6.5, 5.5)).add_subplot()
    shown = np.where(ds["mask"].values.astype(bool), values, np.nan)
    finite = np.abs(shown[np.isfinite(shown)])
    lim = float(np.percentile(finite, ANOMALY_COLOUR_PERCENTILE)) if finite.size else 1.0
    im = ax.imshow(
        shown, origin="lower", extent=ext, cmap="RdBu_r", vmin=-lim, vmax=lim, interpolation="nearest"
    )
    ax.figure.colorbar(im, ax=ax, label=label)
    _track_and_axes(ax, e0, n0, track_xy, "k", 0.3)
    ax.set_title(title, fontsize=9)
    return ax


def anomaly_map(ds: xr.Dataset, track_xy: ArrayLike | None = None, ax=None):
    """The gridded total-field anomaly ``anomaly_nT = F - F_ref`` (F minus the core model when
    the calibrated logs carried its per-sample ``F_ref_nT``) on a diverging, zero-centred colour
    scale, cells outside the mask left blank, the track drawn when given. Returns the Axes."""
    ref = ds["anomaly_nT"].attrs.get("long_name", "F minus the reference")
    title = f"anomaly ({ref}), method {ds.attrs.get('method', '?')}"
    return _diverging(ds, ds["anomaly_nT"].values, "anomaly (nT)", title, track_xy, ax)


def error_map(ds: xr.Dataset, truth_F_nT: ArrayLike, track_xy: ArrayLike | None = None, ax=None):
    """The map's F error against the truth, ``F_map - F_true`` on the map grid (nT), on a
    zero-centred diverging scale over the mask, titled with its RMSE and bias. Returns the Axes."""
    err = ds["F_nT"].values - np.asarray(truth_F_nT, float)
    inside = err[ds["mask"].values.astype(bool) & np.isfinite(err)]
    rmse = float(np.sqrt(np.mean(inside**2))) if inside.size else float("nan")
    bias = float(np.mean(inside)) if inside.size else float("nan")
    title = (
        f"F error against truth, method {ds.attrs.get('method', '?')}: RMSE {rmse:.2f} nT, bias {bias:.2f} nT"
    )
    return _diverging(ds, err, "F map - F true (nT)", title, track_xy, ax)


def error_figure(path: str | os.PathLike, ds: xr.Dataset, truth_F_nT: ArrayLike, track_xy=None) -> None:
    """:func:`error_map`, saved as PNG at ``path``."""
    fig = error_map(ds, truth_F_nT, track_xy).figure
    fig.tight_layout()
    _save(fig, path)


def anomaly_figure(path: str | os.PathLike, ds: xr.Dataset, track_xy: ArrayLike | None = None) -> None:
    """:func:`anomaly_map`, saved as PNG at ``path``."""
    fig = anomaly_map(ds, track_xy).figure
    fig.tight_layout()
    _save(fig, path)
