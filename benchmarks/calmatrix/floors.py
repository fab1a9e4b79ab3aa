"""Noise floors of the calibration matrix: the error a PERFECT calibration keeps on a survey,
from attitude noise and sensor noise (derivation in benchmarks/calibration_matrix.py)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from asvsim.frames import euler_to_dcm, ned_to_body
from asvsim.mission.survey import Survey

#: Central-difference step for the attitude Jacobian, rad.
JACOBIAN_STEP_RAD = 1e-6


def attitude_error_ms(euler_rad: NDArray, B_ned: NDArray, noise_rad: Sequence[float]) -> NDArray:
    """Per-sample mean-square NED error (nT^2) that white Euler-angle noise of std
    ``noise_rad`` (roll, pitch, yaw) causes in ``B_ned`` when a perfect body-frame reading is
    rotated with the noisy attitude: ``sum_j sigma_j^2 |d(R(e) R(e0)^T B)/de_j|^2``.

    Parameters
    ----------
    euler_rad : (n, 3) true roll, pitch, yaw (ZYX), rad.
    B_ned : (n, 3) true field, NED, nT.
    noise_rad : three white-noise stds, rad.
    """
    e = np.asarray(euler_rad, float)
    B = np.asarray(B_ned, float)
    body = ned_to_body(euler_to_dcm(e[:, 0], e[:, 1], e[:, 2]), B)
    out = np.zeros(len(e))
    for j, s in enumerate(noise_rad):
        if s == 0:
            continue
        step = np.zeros(3)
        step[j] = JACOBIAN_STEP_RAD
        hi, lo = e + step, e - step
        Rh = euler_to_dcm(hi[:, 0], hi[:, 1], hi[:, 2])
        Rl = euler_to_dcm(lo[:, 0], lo[:, 1], lo[:, 2])
        J = (np.einsum("nij,nj->ni", Rh, body) - np.einsum("nij,nj->ni", Rl, body)) / (2 * JACOBIAN_STEP_RAD)
        out += s**2 * np.sum(J**2, axis=1)
    return out


def noise_floors(survey: Survey) -> dict[str, float]:
    """Floors of a perfect calibration on ``survey``: vector RMSE from attitude noise and
    sensor noise, F RMSE from sensor noise (projected on the field direction), nT."""
    tp = survey.truth_params
    mag = tp["magnetometer"]
    sigma_m = float(mag["noise_density_nT_rtHz"]) * math.sqrt(float(mag["rate_Hz"]) / 2.0)
    W = np.asarray(tp["calibration_truth"]["W"], float)
    att = np.deg2rad(np.asarray(tp["attitude"]["noise_deg"], float))
    e = np.deg2rad(np.column_stack([survey.truth[c] for c in ("roll_deg", "pitch_deg", "yaw_deg")]))
    B = np.column_stack([survey.truth[c] for c in ("mag_n_nT", "mag_e_nT", "mag_d_nT")])
    att_ms = float(np.mean(attitude_error_ms(e, B, att)))
    sensor_ms = sigma_m**2 * float(np.sum(W**2))
    body_dir = ned_to_body(
        euler_to_dcm(e[:, 0], e[:, 1], e[:, 2]), B / np.linalg.norm(B, axis=1, keepdims=True)
    )
    F_ms = sigma_m**2 * float(np.mean(np.sum((body_dir @ W) ** 2, axis=1)))
    return {
        "sensor_noise_nT": sigma_m,
        "attitude_floor_nT": math.sqrt(att_ms),
        "vector_floor_nT": math.sqrt(att_ms + sensor_ms),
        "F_floor_nT": math.sqrt(F_ms),
    }
