"""Figures of a mission and of its raw survey (matplotlib); public as :mod:`asvsim.plots`.

Each plotting function draws into the Axes (or Figure) it is given and returns it; with
``ax=None`` it makes a new :class:`matplotlib.figure.Figure` (no pyplot state, so nothing is
shown or kept alive, and the backend is never switched: use this module in a notebook or
headless alike). Nothing is saved unless asked: :func:`save` writes a figure atomically, and
the ``*_figures`` functions, used by the writers of ``asvsim run``, draw and save the standard
set into a folder. matplotlib itself is imported on first use, not at import.

Coordinates are local NED metres (north up, east right); angles in degrees.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from asvsim.figure import new_figure, save_figure

#: At most this many points are drawn per scatter (a regular stride of the samples).
MAX_SCATTER_POINTS = 4000


def _axes(ax, **fig_kw):
    return new_figure(**fig_kw).add_subplot() if ax is None else ax


def save(fig, path: str | Path) -> Path:
    """Save ``fig`` as PNG at ``path`` (:func:`asvsim.figure.save_figure`)."""
    return save_figure(fig, path)


def trajectory(ax=None, waypoints=None, north=None, east=None, title: str = ""):
    """Plan (waypoints, (K, 2) north/east m) and actual track on east/north axes, metres.

    Returns
    -------
    matplotlib.axes.Axes
    """
    ax = _axes(ax, figsize=(7, 6))
    ax.plot(waypoints[:, 1], waypoints[:, 0], "o--", color="0.55", ms=3, lw=1, label="plan")
    ax.plot(east, north, "-", color="C0", lw=1.2, label="track")
    ax.plot(east[:1], north[:1], "g^", label="start")
    ax.set_xlabel("east [m]")
    ax.set_ylabel("north [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    ax.set_title(title)
    return ax


def tracking_errors(track, metrics: dict | None = None, axes=None):
    """Heading and cross-track error against time (track.csv columns), waypoint switches
    marked. ``axes``: two Axes sharing x, or None for a new figure.

    Returns
    -------
    numpy array of two matplotlib Axes
    """
    if axes is None:
        axes = new_figure(figsize=(9, 5.5)).subplots(2, 1, sharex=True)
    a1, a2 = axes
    t = track["time_s"]
    a1.plot(t, track["heading_error_deg"], lw=0.8)
    a1.set_ylabel("heading error [deg]")
    if metrics is not None:
        a1.set_title(
            f"heading RMSE {metrics['heading_rmse_deg']:.2f} deg, "
            f"cross-track RMSE {metrics['cross_track_rmse_m']:.2f} m"
        )
    a2.plot(t, track["cross_track_m"], lw=0.8, color="C1")
    a2.set_ylabel("cross-track error [m]")
    a2.set_xlabel("time [s]")
    switches = t[np.flatnonzero(np.diff(track["waypoint_index"]))]
    for a in (a1, a2):
        a.grid(alpha=0.3)
        for s in switches:
            a.axvline(s, color="0.8", lw=0.5, zorder=0)
    return axes


def magnetometer_components(log, axes=None):
    """Raw magnetometer components (body axes) against time; three Axes sharing x."""
    if axes is None:
        axes = new_figure(figsize=(9, 6.5)).subplots(3, 1, sharex=True)
    t = log["time_s"]
    for ax, name in zip(axes, "xyz", strict=True):
        ax.plot(t, log[f"mag_{name}_nT"], lw=0.6)
        ax.set_ylabel(f"raw {name} [nT]")
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time [s]")
    axes[0].set_title("raw magnetometer components (body axes)")
    return axes


def body_scatter(log, fig=None):
    """Raw readings in the sensor's body axes: a 3-D scatter and the three projections,
    coloured by time. Returns the Figure."""
    fig = new_figure(figsize=(11, 8)) if fig is None else fig
    t = log["time_s"]
    step = max(1, len(t) // MAX_SCATTER_POINTS)
    s = np.column_stack([log["mag_x_nT"], log["mag_y_nT"], log["mag_z_nT"]])[::step]
    ax3 = fig.add_subplot(2, 2, 1, projection="3d")
    ax3.scatter(s[:, 0], s[:, 1], s[:, 2], s=1, c=t[::step], cmap="viridis")
    ax3.set_xlabel("x [nT]")
    ax3.set_ylabel("y [nT]")
    ax3.set_zlabel("z [nT]")
    for pos, (i, j) in zip((2, 3, 4), ((0, 1), (0, 2), (1, 2)), strict=True):
        ax = fig.add_subplot(2, 2, pos)
        ax.scatter(s[:, i], s[:, j], s=1, c=t[::step], cmap="viridis")
        ax.set_xlabel(f"{'xyz'[i]} [nT]")
        ax.set_ylabel(f"{'xyz'[j]} [nT]")
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
    fig.suptitle("raw readings in the body frame")
    return fig


def raw_ned(log, reference_ned_nT, axes=None):
    """The raw readings rotated into NED with the logged attitude (no calibration), each
    component against the reference field, to show the frame conversion; three Axes."""
    from asvsim.frames import euler_to_dcm

    if axes is None:
        axes = new_figure(figsize=(9, 6.5)).subplots(3, 1, sharex=True)
    t = log["time_s"]
    R = euler_to_dcm(*np.radians([log["roll_deg"], log["pitch_deg"], log["yaw_deg"]]))
    raw = np.column_stack([log["mag_x_nT"], log["mag_y_nT"], log["mag_z_nT"]])
    ned = np.einsum("nij,nj->ni", R, raw)
    for k, (ax, name) in enumerate(zip(axes, ("north", "east", "down"), strict=True)):
        ax.plot(t, ned[:, k], lw=0.6, label="raw, rotated to NED")
        ax.axhline(reference_ned_nT[k], color="k", ls="--", lw=1, label="reference")
        ax.set_ylabel(f"{name} [nT]")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("time [s]")
    axes[0].set_title("uncalibrated readings in NED: the distortion turns with the heading")
    return axes


# -- the standard sets, drawn and saved by the writers of `asvsim run` ----------------------
def mission_figures(result, fig_dir: Path) -> list[Path]:
    """trajectory.png and tracking_errors.png of a :class:`~asvsim.mission.runner.MissionResult`."""
    t, m = result.track, result.metrics
    title = f"{result.scenario.name}: {m['distance_m']:.0f} m, {m['duration_s']:.0f} s"
    ax = trajectory(None, result.run.waypoints, t["north_m"], t["east_m"], title)
    paths = [save(ax.figure, Path(fig_dir) / "trajectory.png")]
    axes = tracking_errors(t, m)
    paths.append(save(axes[0].figure, Path(fig_dir) / "tracking_errors.png"))
    return paths


def magnetometer_figures(log, fig_dir: Path) -> list[Path]:
    """mag_components.png and mag_body_scatter.png of a survey log."""
    axes = magnetometer_components(log)
    paths = [save(axes[0].figure, Path(fig_dir) / "mag_components.png")]
    paths.append(save(body_scatter(log), Path(fig_dir) / "mag_body_scatter.png"))
    return paths


def raw_ned_figure(log, reference_ned_nT, fig_dir: Path) -> Path:
    """mag_ned_raw.png: :func:`raw_ned`, saved."""
    return save(raw_ned(log, reference_ned_nT)[0].figure, Path(fig_dir) / "mag_ned_raw.png")
