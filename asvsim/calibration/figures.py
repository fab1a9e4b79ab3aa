"""Calibration figures in the spirit of the seed paper (matplotlib, headless Agg).

* body-frame scatter of raw, calibrated and reference readings (3-D and the three
  projections, with the best-fit plane of the raw readings);
* calibrated NED components and F against time with the reference lines;
* NED scatter before (raw readings rotated with the attitude) and after calibration.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from asvsim.calibration.base import CalibratedLog
from asvsim.calibration.geometry import fit_plane
from asvsim.data import SurveyLog
from asvsim.figure import new_figure
from asvsim.frames import body_to_ned, ned_to_body

LEGEND_MARKER_SIZE = 20.0


def _legend(ax, **kw) -> None:
    """A legend whose scatter handles are readable however small the plotted points."""
    leg = ax.legend(**kw)
    for h in leg.legend_handles:
        if hasattr(h, "set_sizes"):
            h.set_sizes([LEGEND_MARKER_SIZE])


#: At most this many points are drawn per scatter (a regular stride of the samples).
MAX_PLOT_POINTS = 4000
FIG_DPI = 110


def _stride(n: int) -> slice:
    return slice(None, None, max(1, int(np.ceil(n / MAX_PLOT_POINTS))))


def _figure(**kw):
    return new_figure(**kw)


SPHERE_MESH = 24  # meridians and parallels of the calibration sphere wireframe


def body_scatter_figure(log: SurveyLog, cal: CalibratedLog):
    """Raw, calibrated and reference (``R_i^T B_ref``) readings in the body frame, µT, with the
    calibration sphere |m| = F_ref that calibrated readings should lie on (wireframe in 3-D,
    its outline circle in each projection). The reference is drawn first, lightly, so the
    calibrated points on top of it stay visible."""
    s = _stride(len(log))
    raw = log.mag_body_nT[s] / 1e3
    calb = cal.mag_cal_nT[s] / 1e3
    ref = ned_to_body(log.R_nb[s], cal.reference_ned_nT) / 1e3
    radius = float(np.linalg.norm(cal.reference_ned_nT)) / 1e3
    fig = _figure(figsize=(11, 9))
    ax = fig.add_subplot(2, 2, 1, projection="3d")
    sets = (
        ("reference", ref, "0.6", 0.3),
        ("raw", raw, "tab:red", 0.5),
        ("calibrated", calb, "tab:blue", 0.5),
    )
    lon, lat = np.meshgrid(
        np.linspace(0, 2 * np.pi, SPHERE_MESH), np.linspace(-np.pi / 2, np.pi / 2, SPHERE_MESH)
    )
    ax.plot_wireframe(radius * np.cos(lat) * np.cos(lon), radius * np.cos(lat) * np.sin(lon),
                      radius * np.sin(lat), color="0.8", lw=0.3, label="calibration sphere")  # fmt: skip
    for label, p, c, alpha in sets:
        ax.scatter(p[:, 0], p[:, 1], p[:, 2], s=1, c=c, label=label, alpha=alpha)
    plane = fit_plane(raw)
    span = 1.2 * plane.spread[0] * np.sqrt(2.0)
    u, v = np.meshgrid(np.linspace(-span, span, 2), np.linspace(-span, span, 2))
    pts = plane.centre + u[..., None] * plane.axes[:, 0] + v[..., None] * plane.axes[:, 1]
    ax.plot_surface(pts[..., 0], pts[..., 1], pts[..., 2], alpha=0.15, color="tab:red")
    ax.set_xlabel("x (µT)")
    ax.set_ylabel("y (µT)")
    ax.set_zlabel("z (µT)")
    ax.set_title("body frame (best-fit plane of the raw readings)")
    _legend(ax, loc="upper left", fontsize=8)
    for k, (i, j) in enumerate(((0, 1), (0, 2), (1, 2)), start=2):
        a = fig.add_subplot(2, 2, k)
        circle = np.linspace(0, 2 * np.pi, 4 * SPHERE_MESH)
        a.plot(radius * np.cos(circle), radius * np.sin(circle), color="0.7", lw=0.8)
        for label, p, c, alpha in sets:
            a.scatter(p[:, i], p[:, j], s=1, c=c, label=label, alpha=alpha)
        a.set_xlabel("xyz"[i] + " (µT)")
        a.set_ylabel("xyz"[j] + " (µT)")
        a.set_aspect("equal", adjustable="datalim")
        a.grid(True, alpha=0.3)
    fig.tight_layout()
    return fig


def components_figure(log: SurveyLog, cal: CalibratedLog):
    """Calibrated N, E, D and F against time with the reference field as lines."""
    t = log.time_s
    ref = cal.reference_ned_nT
    fig = _figure(figsize=(10, 9))
    axes = fig.subplots(4, 1, sharex=True)
    series = [(cal.mag_ned_nT[:, i], ref[i], n) for i, n in enumerate(("N", "E", "D"))]
    series.append((cal.F_nT, cal.F_ref_nT, "F"))
    for ax, (y, r, name) in zip(axes, series, strict=True):
        ax.plot(t, y, lw=0.6, label=f"calibrated {name}")
        ax.axhline(r, color="k", lw=1.0, ls="--", label=f"reference {name}")
        ax.set_ylabel(f"{name} (nT)")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("time (s)")
    fig.tight_layout()
    return fig


def ned_scatter_figure(log: SurveyLog, cal: CalibratedLog):
    """NED field before (raw readings rotated with the attitude) and after calibration."""
    s = _stride(len(log))
    before: NDArray = body_to_ned(log.R_nb[s], log.mag_body_nT[s]) / 1e3
    after = cal.mag_ned_nT[s] / 1e3
    ref = cal.reference_ned_nT / 1e3
    fig = _figure(figsize=(13, 4.5))
    names = ("N", "E", "D")
    for k, (i, j) in enumerate(((0, 1), (0, 2), (1, 2)), start=1):
        a = fig.add_subplot(1, 3, k)
        a.scatter(before[:, i], before[:, j], s=1, c="tab:red", alpha=0.5, label="before")
        a.scatter(after[:, i], after[:, j], s=1, c="tab:blue", alpha=0.5, label="after")
        a.scatter([ref[i]], [ref[j]], marker="+", s=200, c="k", label="reference")
        a.set_xlabel(f"{names[i]} (µT)")
        a.set_ylabel(f"{names[j]} (µT)")
        a.grid(True, alpha=0.3)
        _legend(a, fontsize=8)
    fig.tight_layout()
    return fig


#: File name (under figures/) -> figure builder.
FIGURES = {
    "body_scatter.png": body_scatter_figure,
    "components.png": components_figure,
    "ned_scatter.png": ned_scatter_figure,
}


def build_figures(log: SurveyLog, cal: CalibratedLog) -> dict:
    """Every calibration figure, keyed by file name (not yet written)."""
    return {name: make(log, cal) for name, make in FIGURES.items()}
