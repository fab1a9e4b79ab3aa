"""Closed loop on the navigation estimate: kernel steps interleaved with the EKF.

Each GNSS epoch (10 Hz by default) the kernel advances the vessel by the steps of one epoch
with guidance and control reading ``batch.nav``; then the EKF of :mod:`asvsim.navigation`
predicts with the vessel's own thrust and hydrodynamic model (the commanded thrust at the
estimated speed) and fuses the epoch's GNSS fix of the antenna and the FOG heading and yaw
rate. Measurement errors are drawn per epoch from the sensors' parameters (GNSS noise and
outages, FOG bias and noise), from streams of their own so the magnetometer log is unaffected.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from asvsim.frames import wrap_angle
from asvsim.mission.equipment import navigation_params
from asvsim.mission.kernel import NR, RECORD_NAMES
from asvsim.mission.simulate import Track, advance, build_batch, make_tracks
from asvsim.navigation.params import NavigationParams, build_ekf
from asvsim.rng import stream
from asvsim.sensors.gnss import antenna_position, dropout_mask
from asvsim.vessel.layout import P_YT, X_CP, X_CS, X_E, X_N, X_PSI, X_R, X_U, X_V
from asvsim.vessel.model import body_acceleration, body_acceleration_jacobian
from asvsim.vessel.thrusters import thrust_N

#: the vessel-state entries matching the filter's state [north, east, psi, u, v, r]
TRUTH_INDEX = np.array([X_N, X_E, X_PSI, X_U, X_V, X_R])


@dataclass
class NavigationRecord:
    """Estimate and truth at each epoch, and where the wall time went (seconds)."""

    time_s: np.ndarray
    estimate: np.ndarray
    truth: np.ndarray
    params: NavigationParams
    timing_s: dict


def run_navigated(scenario, seed: int, progress=None) -> tuple[Track, NavigationRecord]:
    """Run one scenario with guidance and control on the EKF estimate.

    Returns
    -------
    (Track, NavigationRecord)
    """
    nav_params, att, gnss = navigation_params(scenario, seed)
    batch = build_batch([scenario], [seed])
    pv = batch.pv[0]
    steps = max(1, round(1.0 / (gnss.rate_Hz * batch.dt)))
    epoch = steps * batch.dt
    n_epochs = batch.max_steps // steps + 1
    t_epoch = (np.arange(n_epochs) + 1) * epoch
    rng = stream(seed, 0, "navigation")
    gnss_err = rng.standard_normal((n_epochs, 2)) * gnss.noise_m
    lost = dropout_mask(gnss, t_epoch, rng)
    head_err = att.bias_rad[2] + rng.standard_normal(n_epochs) * att.noise_rad[2]
    rate_err = rng.standard_normal(n_epochs) * math.radians(nav_params.yaw_rate_std_deg_s)

    def accel(nu: np.ndarray, tau: np.ndarray) -> np.ndarray:
        return np.array(body_acceleration(nu[0], nu[1], nu[2], tau[0], tau[1], tau[2], pv))

    def jac(nu: np.ndarray, tau: np.ndarray) -> np.ndarray:
        return body_acceleration_jacobian(nu[0], nu[1], nu[2], pv)

    x = batch.x[0]
    x0 = np.array(
        [x[X_N] + gnss_err[0, 0], x[X_E] + gnss_err[0, 1], x[X_PSI] + head_err[0], x[X_U], 0.0, 0.0]
    )
    ekf = build_ekf(nav_params, accel, epoch, x0, jac)
    batch.nav[0] = ekf.x
    rec = np.zeros((1, batch.max_steps // batch.record_every + 2, NR))
    n_rec = np.zeros(1, np.int64)
    est, tru, times = [], [], []
    t_dyn = t_filt = 0.0
    for j in range(n_epochs):
        if batch.step >= batch.max_steps:
            break
        t0 = time.perf_counter()
        running = advance(batch, min(steps, batch.max_steps - batch.step), rec, n_rec, use_nav=True)
        t1 = time.perf_counter()
        t_dyn += t1 - t0
        u_est = float(ekf.filter.x[3])
        tp, ts = thrust_N(x[X_CP], u_est, pv), thrust_N(x[X_CS], u_est, pv)
        ekf.predict(np.array([tp + ts, 0.0, pv[P_YT] * (tp - ts)]))
        psi_meas = float(wrap_angle(x[X_PSI] + head_err[j]))
        if lost[j]:
            ekf.update_attitude(psi_meas, x[X_R] + rate_err[j])
        else:
            an, ae = antenna_position(gnss.antenna_offset_m, x[X_N], x[X_E], x[X_PSI])
            an, ae = float(an) + gnss_err[j, 0], float(ae) + gnss_err[j, 1]
            ekf.update_gnss_attitude(an, ae, psi_meas, x[X_R] + rate_err[j])
        x_est = ekf.x  # a copy
        batch.nav[0] = x_est
        t_filt += time.perf_counter() - t1
        times.append(batch.step * batch.dt)
        est.append(x_est)
        tru.append(x[TRUTH_INDEX])
        if progress is not None and j % 500 == 0:
            progress(batch.step, batch.max_steps)
        if running == 0:
            break
    track = make_tracks(batch, rec, n_rec)[0]
    timing = {"dynamics_s": t_dyn, "filter_s": t_filt}
    return track, NavigationRecord(np.asarray(times), np.asarray(est), np.asarray(tru), nav_params, timing)


def navigation_metrics(record: NavigationRecord) -> dict:
    """nav_position_rmse_m and nav_heading_rmse_deg of the estimate against truth."""
    if len(record.time_s) == 0:
        return {"nav_position_rmse_m": float("nan"), "nav_heading_rmse_deg": float("nan")}
    d = record.estimate[:, :2] - record.truth[:, :2]
    dpsi = np.asarray(wrap_angle(record.estimate[:, 2] - record.truth[:, 2]))
    return {
        "nav_position_rmse_m": float(np.sqrt(np.mean(np.sum(d**2, axis=1)))),
        "nav_heading_rmse_deg": float(np.degrees(np.sqrt(np.mean(dpsi**2)))),
    }


__all__ = ["NavigationRecord", "navigation_metrics", "navigation_params", "run_navigated", "RECORD_NAMES"]
