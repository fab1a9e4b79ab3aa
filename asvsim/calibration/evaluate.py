"""Calibration accuracy against a known truth (simulated surveys).

Field errors compare the calibrated NED field with ``truth.csv`` sample by sample. With the
true distortion (``truth.json`` "magnetometer": ``soft_iron`` S, ``misalignment_rotvec_rad``,
``hard_iron_nT`` b, ``current_coeffs_nT_per_A`` c) the parameters are compared too: the true
composite is ``A = S C`` (C the misalignment rotation), the perfect calibration
``W = A^-1``, ``k = -A^-1 b``, so the residual distortion of an estimate is ``E = W A - I``.

What the motion cannot observe is removed before the matrix error is reported: along a
reading-space direction u that the survey never excited (a weak direction of the fit), the
column ``E A^T u`` acts only on a constant and is absorbed by the offset; ``matrix_error``
is therefore ``||E Q||_F`` with ``Q`` the projector onto the complement of the excited
directions' images ``A^T u``. The polar split ``W A = U P`` is reported too:
``matrix_rotation_error_deg`` (the angle of U: a misalignment left over, which an
attitude-free method cannot see) and ``matrix_shape_error`` (``||P - I||_F``).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from asvsim.calibration.base import CalibratedLog
from asvsim.errors import LogFormatError
from asvsim.frames import field_elements, rotation_from_vector, wrap_angle

#: Sample times of calibrated and truth rows must agree to this, s (a tenth of the
#: sample interval at 100 Hz; loose enough for CSV rounding).
TIME_MATCH_TOL_S = 1e-3
TRUTH_VECTOR = ("mag_n_nT", "mag_e_nT", "mag_d_nT")


def _rms(x: NDArray) -> float:
    return float(np.sqrt(np.mean(np.square(x))))


def _columns_view(calibrated: Mapping[str, Any]) -> tuple[NDArray, NDArray | None]:
    missing = [c for c in TRUTH_VECTOR if c not in calibrated]
    if missing:
        raise LogFormatError(f"calibrated columns: missing {', '.join(missing)}")
    ned = np.column_stack([np.asarray(calibrated[c], float) for c in TRUTH_VECTOR])
    t = calibrated.get("time_s")
    return ned, None if t is None else np.asarray(t, float)


def evaluate(
    calibrated: CalibratedLog | Mapping[str, Any],
    truth: Mapping[str, Any],
    truth_params: Mapping[str, Any] | None = None,
    params: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """Errors of a calibration against the truth.

    Parameters
    ----------
    calibrated : CalibratedLog or mapping of columns
        The calibrated log, or its columns (``mag_n_nT``, ``mag_e_nT``, ``mag_d_nT``,
        optional ``time_s``) as written to calibrated.csv.
    truth : mapping of columns
        ``truth.csv`` columns: ``mag_n_nT``, ``mag_e_nT``, ``mag_d_nT`` (NED, nT), optional
        ``time_s``; same rows as the log.
    truth_params : mapping or None
        ``truth.json``'s "magnetometer" dict, for parameter recovery.
    params : mapping or None
        The estimate's ``W``, ``k_nT`` and optional ``current_coeffs_nT_per_A`` (as in
        calibration.json) when ``calibrated`` is a column mapping.

    Returns
    -------
    dict
        ``F_rmse_nT``, ``F_mean_error_nT``, ``F_rmse_offset_removed_nT`` (the F error
        without its mean: what remains once the site-wide offset no survey can observe is
        removed), ``vector_rmse_nT``, ``north_rmse_nT``,
        ``east_rmse_nT``, ``down_rmse_nT``, ``D_rmse_deg``, ``I_rmse_deg``, ``n_samples``;
        with parameters: ``hard_iron_error_nT`` ({x, y, z}), ``hard_iron_error_norm_nT``,
        ``matrix_error`` (observable part), ``matrix_error_full``,
        ``matrix_shape_error``, ``matrix_rotation_error_deg``, and
        ``current_coeffs_rmse_nT_per_A`` when both sides have current terms.

    Raises
    ------
    LogFormatError
        Missing truth columns, different row counts or sample times.
    """
    weak = np.zeros((0, 3))
    if isinstance(calibrated, CalibratedLog):
        ned, t_cal = calibrated.mag_ned_nT, calibrated.time_s
        est = {
            "W": calibrated.W,
            "k_nT": calibrated.k,
            "current_coeffs_nT_per_A": calibrated.current_coeffs_nT_per_A,
        }
        weak = calibrated.weak_directions_body
    else:
        ned, t_cal = _columns_view(calibrated)
        est = params
        if params is not None and "weak_directions_body" in params:
            weak = np.asarray(params["weak_directions_body"], float).reshape(-1, 3)
    missing = [c for c in TRUTH_VECTOR if c not in truth]
    if missing:
        raise LogFormatError(f"truth: missing column(s) {', '.join(missing)}")
    true = np.column_stack([np.asarray(truth[c], float) for c in TRUTH_VECTOR])
    if true.shape != ned.shape:
        raise LogFormatError(f"truth has {len(true)} rows, the calibrated log {len(ned)}")
    if not np.all(np.isfinite(true)):
        raise LogFormatError("truth: NaN in the true field")
    if t_cal is not None and "time_s" in truth:
        dt = np.abs(np.asarray(truth["time_s"], float) - t_cal)
        if np.any(dt > TIME_MATCH_TOL_S):
            j = int(np.argmax(dt > TIME_MATCH_TOL_S))
            raise LogFormatError(f"truth: time_s differs from the log's at row {j + 2}")
    el, tl = field_elements(ned), field_elements(true)
    err = ned - true
    out: dict[str, Any] = {
        "n_samples": int(len(true)),
        "F_rmse_nT": _rms(el["F"] - tl["F"]),
        "F_mean_error_nT": float(np.mean(el["F"] - tl["F"])),
        "F_rmse_offset_removed_nT": float(np.std(el["F"] - tl["F"])),
        "vector_rmse_nT": float(np.sqrt(np.mean(np.sum(err**2, axis=1)))),
        "north_rmse_nT": _rms(err[:, 0]),
        "east_rmse_nT": _rms(err[:, 1]),
        "down_rmse_nT": _rms(err[:, 2]),
        "D_rmse_deg": float(np.rad2deg(_rms(wrap_angle(el["D"] - tl["D"])))),
        "I_rmse_deg": float(np.rad2deg(_rms(el["I"] - tl["I"]))),
    }
    if truth_params is not None and est is not None:
        out.update(parameter_errors(est, truth_params, weak))
    return out


def true_composite(truth_params: Mapping[str, Any]) -> tuple[NDArray, NDArray, NDArray]:
    """(A, b, c) of a truth.json "magnetometer" dict: ``A = S C``, hard iron b (nT), field
    per ampere c (3xK, nT/A; 3x0 when absent)."""
    try:
        S = np.asarray(truth_params["soft_iron"], float).reshape(3, 3)
        C = rotation_from_vector(np.asarray(truth_params["misalignment_rotvec_rad"], float).reshape(3))
        b = np.asarray(truth_params["hard_iron_nT"], float).reshape(3)
    except (KeyError, ValueError, TypeError) as exc:
        raise LogFormatError(f"truth magnetometer parameters: bad or missing entry ({exc})") from None
    c = np.asarray(truth_params.get("current_coeffs_nT_per_A", np.zeros((3, 0))), float)
    c = c.reshape(3, -1) if c.size else np.zeros((3, 0))
    return S @ C, b, c


def parameter_errors(
    est: Mapping[str, Any], truth_params: Mapping[str, Any], weak_body: NDArray
) -> dict[str, Any]:
    """Parameter-recovery errors of an estimate (``W``, ``k_nT``, optional
    ``current_coeffs_nT_per_A``) against the true distortion (see the module docstring)."""
    A, b, c = true_composite(truth_params)
    W = np.asarray(est["W"], float).reshape(3, 3)
    k = np.asarray(est["k_nT"], float).reshape(3)
    b_est = -np.linalg.solve(W, k)
    E = W @ A - np.eye(3)
    Q = np.eye(3)
    if len(weak_body):
        basis, _ = np.linalg.qr(A.T @ np.asarray(weak_body, float).T)
        Q = Q - basis @ basis.T
    U, s, Vt = np.linalg.svd(W @ A)
    rot = U @ Vt
    P = Vt.T @ np.diag(s) @ Vt
    angle = np.arccos(np.clip((np.trace(rot) - 1.0) / 2.0, -1.0, 1.0))
    hie = b_est - b
    out: dict[str, Any] = {
        "hard_iron_error_nT": {"x": float(hie[0]), "y": float(hie[1]), "z": float(hie[2])},
        "hard_iron_error_norm_nT": float(np.linalg.norm(hie)),
        "matrix_error": float(np.linalg.norm(E @ Q)),
        "matrix_error_full": float(np.linalg.norm(E)),
        "matrix_shape_error": float(np.linalg.norm(P - np.eye(3))),
        "matrix_rotation_error_deg": float(np.rad2deg(angle)),
        "unobserved_directions": int(len(weak_body)),
    }
    c_est = np.asarray(est.get("current_coeffs_nT_per_A", np.zeros((3, 0))), float)
    c_est = c_est.reshape(3, -1) if c_est.size else np.zeros((3, 0))
    if c.shape[1] and c_est.shape == c.shape:
        out["current_coeffs_rmse_nT_per_A"] = _rms(c_est - c)
    return out
