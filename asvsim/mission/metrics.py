"""Tracking metrics of a run (metrics.json)."""

from __future__ import annotations

import numpy as np

from asvsim.frames import wrap_angle
from asvsim.vessel.params import KNOT_MPS


def rms(a: np.ndarray) -> float:
    """Root mean square (NaN for an empty array)."""
    a = np.asarray(a, float)
    return float(np.sqrt(np.mean(a**2))) if a.size else float("nan")


def tracking_metrics(track_cols: dict[str, np.ndarray], waypoints_reached: int, waypoints_total: int) -> dict:
    """Heading and cross-track error statistics, distance, speed and energy of a track.

    Parameters
    ----------
    track_cols : dict
        Recorded kernel columns (``t``, ``north``, ``east``, ``psi_e``, ``cross_track``,
        ``energy_J`` ...; SI units).
    waypoints_reached, waypoints_total : int

    Returns
    -------
    dict
        heading_rmse_deg, cross_track_rmse_m, max_cross_track_m, duration_s, distance_m,
        mean_speed_kn, energy_Wh, waypoints_reached, waypoints_total, and the 95th percentiles.
    """
    t = track_cols["t"]
    psi_e, ct = track_cols["psi_e"], track_cols["cross_track"]
    dist = float(np.sum(np.hypot(np.diff(track_cols["north"]), np.diff(track_cols["east"]))))
    duration = float(t[-1] - t[0]) if len(t) > 1 else 0.0
    return {
        "heading_rmse_deg": float(np.degrees(rms(psi_e))),
        "heading_p95_deg": float(np.degrees(np.percentile(np.abs(psi_e), 95))) if len(t) else float("nan"),
        "cross_track_rmse_m": rms(ct),
        "cross_track_p95_m": float(np.percentile(np.abs(ct), 95)) if len(t) else float("nan"),
        "max_cross_track_m": float(np.max(np.abs(ct))) if len(t) else float("nan"),
        "duration_s": duration,
        "distance_m": dist,
        "mean_speed_kn": dist / duration / KNOT_MPS if duration > 0 else 0.0,
        "energy_Wh": float(track_cols["energy_J"][-1] / 3600.0) if len(t) else 0.0,
        "waypoints_reached": int(waypoints_reached),
        "waypoints_total": int(waypoints_total),
    }


def true_tracking_errors(
    north_m: np.ndarray,
    east_m: np.ndarray,
    psi_rad: np.ndarray,
    psi_d_rad: np.ndarray,
    waypoint_index: np.ndarray,
    waypoints: np.ndarray,
    start: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Heading error and cross-track error of the TRUE pose against the active leg.

    With navigation on an estimate, the controller's own errors are relative to where it
    believes it is; these are relative to where the vessel really is. The leg of a row runs
    from the previous waypoint (or the start point) to the target ``waypoint_index``; the
    cross-track error is the signed distance of docs/guidance.md (positive to starboard).

    Returns
    -------
    (heading_error_rad, cross_track_m) : (n,) arrays
    """
    wp = np.asarray(waypoints, float)
    k = np.clip(np.asarray(waypoint_index, int), 0, len(wp) - 1)
    target = wp[k]
    prev = np.where((k >= 1)[:, None], wp[np.maximum(k - 1, 0)], np.asarray(start, float)[None, :])
    alpha = np.arctan2(target[:, 1] - prev[:, 1], target[:, 0] - prev[:, 0])
    psi_los = np.arctan2(target[:, 1] - east_m, target[:, 0] - north_m)
    dist = np.hypot(target[:, 0] - north_m, target[:, 1] - east_m)
    cross = np.sin(alpha - psi_los) * dist
    heading = wrap_angle(np.asarray(psi_d_rad) - np.asarray(psi_rad))
    return heading, cross
