"""Magnetometer clock-lag estimation without a reference field (docs/data.md, "Stream import").

The reading of a rigidly mounted magnetometer is ``m_i = A R_i^T b + c (+ G i_i) + noise``
(docs/calibration.md): ``A`` the soft iron and misalignment, ``R_i`` the body-to-NED attitude
at the sample's true time, ``b`` the local field (NED, nearly constant over a survey), ``c`` the
hard iron and ``G i_i`` the thruster-current interference. Since ``R_i^T b`` is linear in the
nine entries of ``R_i``, the reading is an affine function of ``vec(R_i)``::

    m_i = W vec(R_i) + c (+ G i_i),      W = A (b^T kron I_3)  (3 x 9)

which ordinary least squares fits with no reference field and no calibration. Sampling the
attitude at the wrong time (``t_mag - L'`` instead of ``t_mag - L``) rotates ``R_i`` by the
motion in between, which no constant ``W`` can absorb: the RMS residual of the fit is smallest
at the true lag. :func:`estimate_mag_lag` scans candidate lags on a grid, then refines the
best one by a bounded Brent search (:func:`scipy.optimize.minimize_scalar`) between its
neighbours. The sensitivity comes from rotation: a turn at ``r`` rad/s moves the horizontal
field ``H`` by ``r H dL`` per second of lag error (at 6 deg/s and 30 000 nT, 31 nT per
0.01 s), and so do roll and pitch from waves; on a straight, flat line the lag cannot be seen.

The same samples enter every candidate (those inside the attitude stream, outside its gaps,
at every lag of the scan), so the residuals compare like with like.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from asvsim.data.streams import (
    DEFAULT_MAX_GAP_S,
    DEFAULT_MIN_FIX_QUALITY,
    StreamImport,
    bracket,
    check_overlap,
    check_stream,
    gap_mask,
    merge_streams,
    read_stream,
)
from asvsim.data.table import Table
from asvsim.errors import CalibrationError
from asvsim.frames import euler_to_dcm

#: Default half-width of the lag scan, s: clock offsets of serial magnetometers behind an
#: autopilot are tenths of a second (buffering, filtering, the logger's stamp on arrival).
DEFAULT_MAX_LAG_S = 2.0
#: Default step of the coarse scan, s: the residual grows steeply and monotonically within a
#: few tenths of a second of the true lag (a V about its minimum), so the lowest grid point is
#: one next to it and the Brent search between its neighbours finds the minimum.
DEFAULT_LAG_STEP_S = 0.1
#: Brent refinement tolerance on the lag, s (a hundredth of a 100 Hz attitude interval).
LAG_XTOL_S = 1e-4
#: Width of the running mean over the attitude's rotation matrices before the scan, s. Blending
#: two raw noisy samples halves their noise variance half way between them, so the residual
#: dips there and pulls the estimate toward mid-interval (measured: 3 ms at 100 Hz, tests/
#: test_lag.py); after a k-sample mean the dip is k times shallower (0.1 ms with 11 samples).
#: A 0.1 s boxcar leaves a 0.5 Hz wave's amplitude within 0.4 % (sinc(pi f T)) and a steady
#: turn unchanged; an attitude stream slower than 20 Hz is not smoothed.
LAG_SMOOTH_S = 0.1
#: Relative singular-value cut of the 9x9 (11x11) normal equations: columns that vary less
#: than 1e-6 of the strongest (1e-12 in the Gram matrix) carry no information on the lag.
GRAM_RCOND = 1e-12
#: Most magnetometer samples the coarse scan fits (every k-th beyond it; the Brent refinement
#: uses all): the residual's V about the true lag is hundreds of nT deep against tens of nT
#: of noise, which a few thousand samples already resolve (an hour at 10 Hz: every sixth).
SCAN_MAX_SAMPLES = 6000
#: The scan is flat (no rotation to see the lag by) when its residual sums of squares differ by
#: less than this fraction: rounding level for the same fit repeated, far below any motion.
FLAT_SSE_REL = 1e-9
#: Fewest samples that must be usable at every lag of the scan: 10 unknowns per axis (nine
#: entries of W and c) plus two per current column, and enough to average the noise.
MIN_LAG_SAMPLES = 50


@dataclass(frozen=True)
class LagEstimate:
    """What :func:`estimate_mag_lag` returns.

    Attributes
    ----------
    lag_s : float
        The estimated magnetometer lag ``L``, s (true time = ``t_mag - L``).
    residual_nT : float
        RMS residual of the linear fit at ``lag_s``, nT (per component).
    lags_s, residuals_nT : ndarray
        The coarse scan: candidate lags (s) and their RMS residuals (nT; over at most
        :data:`SCAN_MAX_SAMPLES` evenly spaced samples).
    n_samples : int
        Magnetometer samples used.
    """

    lag_s: float
    residual_nT: float
    lags_s: NDArray
    residuals_nT: NDArray
    n_samples: int

    def to_dict(self) -> dict:
        """JSON-ready summary (without the scan)."""
        return {
            "lag_s": self.lag_s,
            "residual_nT": self.residual_nT,
            "n_samples": self.n_samples,
            "scan_lags_s": [float(self.lags_s[0]), float(self.lags_s[-1])],
            "scan_step_s": float(self.lags_s[1] - self.lags_s[0]) if len(self.lags_s) > 1 else 0.0,
        }


class _LagProblem:
    """The fixed samples and regressors shared by every candidate lag.

    The rotation matrices of all attitude samples are made once and smoothed by a centred
    running mean over :data:`LAG_SMOOTH_S`; a candidate lag blends the two
    that bracket each shifted time linearly, entry by entry (the chord of the slerp arc: for
    samples ``d`` rad apart it leaves the arc by at most ``d^2 / 8`` rad, 4e-5 rad for 1 deg
    between samples, a nanotesla at 30 000 nT). The least-squares residual comes from the
    normal equations of the centred regressors (9 or 11 columns), so each candidate costs two
    passes over the samples.
    """

    def __init__(self, att: dict, mag: dict, currents: dict | None, lags: NDArray, max_gap_s: float) -> None:
        t_att = att["time_s"]
        t_mag = mag["time_s"]
        usable = np.ones(len(t_mag), bool)
        for lag in (lags[0], lags[-1]):  # the span test at the two ends covers every lag between
            _, _, inside = bracket(t_att, t_mag - lag)
            usable &= inside
            if currents is not None:
                usable &= bracket(currents["time_s"], t_mag - lag)[2]
        for lag in lags:
            usable &= ~gap_mask(t_att, t_mag - lag, max_gap_s)
        self.usable = usable
        self.t_att = t_att
        from scipy.ndimage import uniform_filter1d

        rad = np.radians
        R = euler_to_dcm(rad(att["roll_deg"]), rad(att["pitch_deg"]), rad(att["yaw_deg"])).reshape(-1, 9)
        width = int(round(LAG_SMOOTH_S / float(np.median(np.diff(t_att))))) | 1  # odd: centred
        self.R = uniform_filter1d(R, size=width, axis=0, mode="nearest") if width > 1 else R
        self.t_all = t_mag[usable]
        self.m_all = np.column_stack([mag[c][usable] for c in ("mag_x_nT", "mag_y_nT", "mag_z_nT")])
        self.currents = currents
        self.use(1)

    def use(self, stride: int) -> None:
        """Fit every ``stride``-th usable sample (1: all of them)."""
        self.t_mag = self.t_all[::stride]
        m = self.m_all[::stride]
        self.m = m - m.mean(axis=0)
        self.mm = float(np.sum(self.m * self.m))

    def design(self, lag: float) -> NDArray:
        """Centred regressors at ``lag``: vec(R) (9) and the currents (the constant is the centring)."""
        t = self.t_mag - lag
        i, f, _ = bracket(self.t_att, t)
        R0 = self.R[i]
        X = R0 + f[:, None] * (self.R[i + 1] - R0)
        if self.currents is not None:
            c = self.currents
            cur = [np.interp(t, c["time_s"], c[k]) for k in ("current_port_A", "current_stbd_A")]
            X = np.hstack([X, np.column_stack(cur)])
        return X - X.mean(axis=0)

    def sse(self, lag: float) -> float:
        """Residual sum of squares (nT^2, all three axes) of the least-squares fit at ``lag``:
        ``|m|^2 - b^T G^+ b`` with ``G = X^T X``, ``b = X^T m`` (``G^+`` the pseudo-inverse, for
        columns that do not vary, such as R_zz with no tilt)."""
        X = self.design(lag)
        G = X.T @ X
        b = X.T @ self.m
        coef = np.linalg.lstsq(G, b, rcond=GRAM_RCOND)[0]
        return max(self.mm - float(np.sum(b * coef)), 0.0)


def estimate_mag_lag(
    attitude: Mapping[str, ArrayLike] | Table,
    mag: Mapping[str, ArrayLike] | Table,
    currents: Mapping[str, ArrayLike] | Table | None = None,
    *,
    max_lag_s: float = DEFAULT_MAX_LAG_S,
    step_s: float = DEFAULT_LAG_STEP_S,
    max_attitude_gap_s: float = DEFAULT_MAX_GAP_S["attitude"],
) -> LagEstimate:
    """Estimate the magnetometer's clock lag behind the attitude stream (module doc).

    Parameters
    ----------
    attitude, mag : Table or mapping
        The attitude stream (time_s, roll_deg, pitch_deg, yaw_deg: ZYX, body FRD in NED) and
        the magnetometer stream (time_s, mag_x_nT, mag_y_nT, mag_z_nT), as
        :func:`asvsim.data.streams.merge_streams` takes them.
    currents : Table or mapping, optional
        Thruster currents (time_s, current_port_A, current_stbd_A), fitted as regressors too.
    max_lag_s : float
        The scan covers lags in ``[-max_lag_s, max_lag_s]``, s.
    step_s : float
        Step of the coarse scan, s.
    max_attitude_gap_s : float
        Samples inside longer attitude gaps are left out (as in ``merge_streams``).

    Returns
    -------
    LagEstimate

    Raises
    ------
    CalibrationError
        Fewer than :data:`MIN_LAG_SAMPLES` samples usable at every lag of the scan, the best
        lag at the edge of the scan (widen ``max_lag_s``), or a residual that does not change
        with the lag (no rotation: the lag cannot be seen).
    """
    if not (np.isfinite(max_lag_s) and max_lag_s > 0):
        raise CalibrationError(f"max_lag_s {max_lag_s!r} must be a positive number of seconds")
    if not (np.isfinite(step_s) and 0 < step_s <= max_lag_s):
        raise CalibrationError(
            f"lag step {step_s!r} s must be positive and at most max_lag_s {max_lag_s:g} s"
        )
    from scipy.optimize import minimize_scalar

    att = check_stream(attitude, "attitude")
    mg = check_stream(mag, "mag")
    cur = None if currents is None else check_stream(currents, "currents")
    n_steps = int(np.ceil(max_lag_s / step_s - 1e-9))
    lags = np.arange(-n_steps, n_steps + 1) * step_s
    prob = _LagProblem(att, mg, cur, lags, max_attitude_gap_s)
    n = int(prob.usable.sum())
    if n < MIN_LAG_SAMPLES:
        raise CalibrationError(
            f"lag estimate: {n} magnetometer samples lie within the attitude stream at every lag in "
            f"+-{max_lag_s:g} s; need at least {MIN_LAG_SAMPLES}"
        )
    stride = max(1, int(np.ceil(n / SCAN_MAX_SAMPLES)))
    prob.use(stride)  # the coarse scan on a subsample; the refinement on every sample
    n_scan = len(prob.t_mag)
    sse = np.array([prob.sse(float(lag)) for lag in lags])
    k = int(np.argmin(sse))
    if sse.max() - sse.min() <= FLAT_SSE_REL * sse.max():
        raise CalibrationError(
            "lag estimate: the fit does not change with the lag (the attitude barely moves)"
        )
    if k in (0, len(lags) - 1):
        raise CalibrationError(
            f"lag estimate: the best lag is at the edge of the scan ({lags[k]:g} s); widen the scan "
            f"(max lag {max_lag_s:g} s) or check the clocks"
        )
    prob.use(1)
    res = minimize_scalar(
        prob.sse, bounds=(lags[k - 1], lags[k + 1]), method="bounded", options={"xatol": LAG_XTOL_S}
    )
    rms = np.sqrt(sse / (3 * n_scan))
    return LagEstimate(float(res.x), float(np.sqrt(res.fun / (3 * n))), lags, rms, n)


def import_streams(
    gnss: str | os.PathLike | Mapping[str, ArrayLike] | Table,
    attitude: str | os.PathLike | Mapping[str, ArrayLike] | Table,
    mag: str | os.PathLike | Mapping[str, ArrayLike] | Table,
    currents: str | os.PathLike | Mapping[str, ArrayLike] | Table | None = None,
    *,
    mag_lag_s: float | None = 0.0,
    max_lag_s: float = DEFAULT_MAX_LAG_S,
    max_gap_s: Mapping[str, float] | None = None,
    min_fix_quality: float = DEFAULT_MIN_FIX_QUALITY,
    sensor_offset_m: ArrayLike | None = None,
) -> StreamImport:
    """Read (when given paths), validate and merge the streams, applying or estimating the lag.

    The library face of ``asvsim import``: each stream is a CSV path (read by
    :func:`asvsim.data.streams.read_stream`), a :class:`~asvsim.data.Table` or a mapping of
    arrays. Every stream is validated, and the streams' time overlap checked, before the lag
    is estimated; then :func:`asvsim.data.streams.merge_streams` builds the survey log.

    Parameters
    ----------
    mag_lag_s : float or None
        The magnetometer clock lag ``L`` (true time = ``t_mag - L``), s; None estimates it with
        :func:`estimate_mag_lag` (over ``+-max_lag_s``, with the currents as regressors when
        given) and records the estimate in ``lag_estimate``.
    max_gap_s, min_fix_quality, sensor_offset_m
        As in :func:`asvsim.data.streams.merge_streams`.

    Returns
    -------
    StreamImport
    """
    given = {"gnss": gnss, "attitude": attitude, "mag": mag}
    if currents is not None:
        given["currents"] = currents
    tables = {}
    for kind, s in given.items():
        if isinstance(s, (str, os.PathLike)):
            tables[kind] = read_stream(s, kind)
        else:
            tables[kind] = Table(check_stream(s, kind), source=getattr(s, "source", "memory"))
    sources = {k: str(t.source) if t.source != "memory" else f"{k} stream" for k, t in tables.items()}
    check_overlap({k: t.columns for k, t in tables.items()}, sources, 0.0 if mag_lag_s is None else mag_lag_s)
    estimate = None
    if mag_lag_s is None:
        gaps = {**DEFAULT_MAX_GAP_S, **dict(max_gap_s or {})}
        estimate = estimate_mag_lag(
            tables["attitude"],
            tables["mag"],
            tables.get("currents"),
            max_lag_s=max_lag_s,
            max_attitude_gap_s=gaps["attitude"],
        )
        mag_lag_s = estimate.lag_s
    result = merge_streams(
        tables["gnss"],
        tables["attitude"],
        tables["mag"],
        tables.get("currents"),
        mag_lag_s=mag_lag_s,
        max_gap_s=max_gap_s,
        min_fix_quality=min_fix_quality,
        sensor_offset_m=sensor_offset_m,
    )
    result.lag_estimate = estimate
    return result


__all__ = ["DEFAULT_LAG_STEP_S", "DEFAULT_MAX_LAG_S", "LagEstimate", "estimate_mag_lag", "import_streams"]
