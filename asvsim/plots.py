"""Matplotlib figures (headless, Agg). Each function saves PNGs atomically and returns paths."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from asvsim.io import atomic_path  # noqa: E402

DPI = 110


def save(fig, path: Path) -> Path:
    """Save ``fig`` as PNG at ``path`` atomically and close it."""
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=DPI, format="png", bbox_inches="tight")
    plt.close(fig)
    return path


def trajectory(ax, waypoints: np.ndarray, north: np.ndarray, east: np.ndarray, title: str = "") -> None:
    """Plan (waypoints) and actual track on east/north axes, metres."""
    ax.plot(waypoints[:, 1], waypoints[:, 0], "o--", color="0.55", ms=3, lw=1, label="plan")
    ax.plot(east, north, "-", color="C0", lw=1.2, label="track")
    ax.plot(east[:1], north[:1], "g^", label="start")
    ax.set_xlabel("east [m]")
    ax.set_ylabel("north [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    ax.set_title(title)


def mission_figures(result, fig_dir: Path) -> list[Path]:
    """trajectory.png and tracking_errors.png for a :class:`~asvsim.mission.runner.MissionResult`."""
    t, wp = result.table, result.track.waypoints
    m = result.metrics
    fig, ax = plt.subplots(figsize=(7, 6))
    trajectory(
        ax,
        wp,
        t["north_m"],
        t["east_m"],
        f"{result.scenario.name}: {m['distance_m']:.0f} m, {m['duration_s']:.0f} s",
    )
    paths = [save(fig, fig_dir / "trajectory.png")]
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(9, 5.5), sharex=True)
    a1.plot(t["time_s"], t["heading_error_deg"], lw=0.8)
    a1.set_ylabel("heading error [deg]")
    a1.set_title(
        f"heading RMSE {m['heading_rmse_deg']:.2f} deg, cross-track RMSE {m['cross_track_rmse_m']:.2f} m"
    )
    a2.plot(t["time_s"], t["cross_track_m"], lw=0.8, color="C1")
    a2.set_ylabel("cross-track error [m]")
    a2.set_xlabel("time [s]")
    switches = t["time_s"][np.flatnonzero(np.diff(t["waypoint_index"]))]
    for a in (a1, a2):
        a.grid(alpha=0.3)
        for s in switches:
            a.axvline(s, color="0.8", lw=0.5, zorder=0)
    paths.append(save(fig, fig_dir / "tracking_errors.png"))
    return paths


def magnetometer_figures(log: dict, fig_dir: Path) -> list[Path]:
    """mag_components.png (raw components against time) and mag_body_scatter.png (raw
    readings in the sensor's body axes: 3-D scatter and the three projections)."""
    t = log["time_s"]
    m = np.column_stack([log["mag_x_nT"], log["mag_y_nT"], log["mag_z_nT"]])
    fig, axes = plt.subplots(3, 1, figsize=(9, 6.5), sharex=True)
    for k, (ax, name) in enumerate(zip(axes, "xyz", strict=True)):
        ax.plot(t, m[:, k], lw=0.6)
        ax.set_ylabel(f"raw {name} [nT]")
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time [s]")
    axes[0].set_title("raw magnetometer components (body axes)")
    paths = [save(fig, fig_dir / "mag_components.png")]
    step = max(1, len(t) // 4000)
    s = m[::step]
    fig = plt.figure(figsize=(11, 8))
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
    paths.append(save(fig, fig_dir / "mag_body_scatter.png"))
    return paths


def raw_ned_figure(log: dict, reference_ned_nT, fig_dir: Path) -> Path:
    """mag_ned_raw.png: the raw readings rotated into NED with the logged attitude (no
    calibration), each component against the reference field, to show the frame conversion."""
    from asvsim.frames import euler_to_dcm

    t = log["time_s"]
    R = euler_to_dcm(*np.radians([log["roll_deg"], log["pitch_deg"], log["yaw_deg"]]))
    raw = np.column_stack([log["mag_x_nT"], log["mag_y_nT"], log["mag_z_nT"]])
    ned = np.einsum("nij,nj->ni", R, raw)
    fig, axes = plt.subplots(3, 1, figsize=(9, 6.5), sharex=True)
    for k, (ax, name) in enumerate(zip(axes, ("north", "east", "down"), strict=True)):
        ax.plot(t, ned[:, k], lw=0.6, label="raw, rotated to NED")
        ax.axhline(reference_ned_nT[k], color="k", ls="--", lw=1, label="reference")
        ax.set_ylabel(f"{name} [nT]")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("time [s]")
    axes[0].set_title("uncalibrated readings in NED: the distortion turns with the heading")
    return save(fig, fig_dir / "mag_ned_raw.png")
