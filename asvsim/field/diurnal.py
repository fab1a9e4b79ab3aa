"""Time-varying external field: a smooth daily variation plus random micro-pulsations.

The variation is spatially uniform over a survey (a few km is small against the scale of
the ionospheric and magnetospheric currents that cause it), so it is a function of time
only, the same at the vessel and at a base station:

``dB(t) = amplitude_nT * cos(2 pi t / period_s + phase) * direction_ned
+ sum_j a_j cos(2 pi t / T_j + phi_j) u_j``

The first term is the solar-quiet (Sq) daily variation (tens of nT at mid latitudes,
mostly in the horizontal component); the sum is a set of random sinusoidal
micro-pulsations (Pc3-Pc5 band, periods of tens to hundreds of seconds) with periods
log-uniform in ``[pulsation_min_period_s, pulsation_max_period_s]``, random phases and
random NED directions, scaled so their RMS vector magnitude is ``pulsation_rms_nT``. The
sum of sinusoids is evaluable at any time, so the vessel samples and the base-station
record see exactly the same variation.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from asvsim.config import check_table, get_array, get_float, get_int, show
from asvsim.errors import FieldModelError, ScenarioError

#: One solar day in seconds.
DAY_S = 86400.0


class Diurnal:
    """Daily variation plus micro-pulsations, a function of time (NED nT).

    Parameters
    ----------
    amplitude_nT : float
        Amplitude of the daily cosine (nT), >= 0. Mid-latitude quiet days: 20-50 nT.
    period_s : float
        Period of the smooth variation (s), default one day.
    phase_deg : float
        Phase of the cosine at t = 0 (deg): 0 puts the maximum at the log start.
    direction_ned : array_like, shape (3,)
        Direction of the smooth variation (normalised), default north.
    pulsation_rms_nT : float
        RMS vector magnitude of the micro-pulsations (nT), >= 0; 0 disables them.
    pulsation_min_period_s, pulsation_max_period_s : float
        Period band of the micro-pulsations (s).
    n_pulsations : int
        Number of sinusoids in the pulsation sum.
    seed : int or None
        Seed of the pulsation draw; None draws one from ``rng`` (always recorded).
    rng : numpy.random.Generator or None
        Used only to draw ``seed``.
    """

    KEYS = (
        "amplitude_nT",
        "period_s",
        "phase_deg",
        "direction_ned",
        "pulsation_rms_nT",
        "pulsation_min_period_s",
        "pulsation_max_period_s",
        "n_pulsations",
        "seed",
    )

    def __init__(
        self,
        amplitude_nT: float = 30.0,
        period_s: float = DAY_S,
        phase_deg: float = 0.0,
        direction_ned: ArrayLike = (1.0, 0.0, 0.0),
        pulsation_rms_nT: float = 0.0,
        pulsation_min_period_s: float = 10.0,
        pulsation_max_period_s: float = 600.0,
        n_pulsations: int = 32,
        seed: int | None = None,
        rng: np.random.Generator | None = None,
    ) -> None:
        d = np.asarray(direction_ned, float).reshape(-1)
        if d.shape != (3,) or not np.all(np.isfinite(d)) or not np.linalg.norm(d) > 0:
            raise FieldModelError(
                f"Diurnal direction_ned must be a non-zero 3-vector, got {show(direction_ned)}"
            )
        for name, v in (("amplitude_nT", amplitude_nT), ("pulsation_rms_nT", pulsation_rms_nT)):
            if not (math.isfinite(float(v)) and float(v) >= 0.0):
                raise FieldModelError(f"Diurnal {name} = {show(v)} must be >= 0")
        if not (math.isfinite(float(period_s)) and float(period_s) > 0.0):
            raise FieldModelError(f"Diurnal period_s = {show(period_s)} must be > 0")
        if not 0.0 < float(pulsation_min_period_s) <= float(pulsation_max_period_s):
            raise FieldModelError(
                "Diurnal pulsation periods must satisfy 0 < pulsation_min_period_s <= "
                f"pulsation_max_period_s, got {show(pulsation_min_period_s)}, "
                f"{show(pulsation_max_period_s)}"
            )
        if int(n_pulsations) < 1:
            raise FieldModelError(f"Diurnal n_pulsations = {show(n_pulsations)} must be >= 1")
        self.amplitude_nT = float(amplitude_nT)
        self.period_s = float(period_s)
        self.phase_deg = float(phase_deg)
        self.direction_ned = d / np.linalg.norm(d)
        self.pulsation_rms_nT = float(pulsation_rms_nT)
        self.pulsation_min_period_s = float(pulsation_min_period_s)
        self.pulsation_max_period_s = float(pulsation_max_period_s)
        self.n_pulsations = int(n_pulsations)
        if seed is None:
            rng = rng if rng is not None else np.random.default_rng()
            seed = int(rng.integers(0, 2**63 - 1))
        self.seed = int(seed)
        g = np.random.default_rng(self.seed)
        n = self.n_pulsations
        log_t = np.log([self.pulsation_min_period_s, self.pulsation_max_period_s])
        self._omega = 2.0 * math.pi / np.exp(g.uniform(log_t[0], log_t[1], n))
        self._phi = g.uniform(0.0, 2.0 * math.pi, n)
        u = g.standard_normal((n, 3))
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        amp = g.rayleigh(1.0, n)
        # RMS over time of |sum a_j cos(.) u_j| = sqrt(sum a_j^2 / 2) (distinct frequencies)
        amp *= self.pulsation_rms_nT / math.sqrt(0.5 * float(np.sum(amp**2)))
        self._pulse = amp[:, None] * u

    def field_ned(self, time_s: ArrayLike) -> NDArray[np.float64]:
        """Variation at times (s since the log start): shape (n, 3) NED nT ((3,) for a scalar)."""
        t = np.asarray(time_s, float)
        scalar = t.ndim == 0
        t = np.atleast_1d(t).reshape(-1)
        if not np.all(np.isfinite(t)):
            raise FieldModelError("Diurnal time_s must be finite")
        smooth = self.amplitude_nT * np.cos(2.0 * math.pi * t / self.period_s + math.radians(self.phase_deg))
        out = smooth[:, None] * self.direction_ned
        if self.pulsation_rms_nT > 0.0:
            out += np.cos(np.outer(t, self._omega) + self._phi) @ self._pulse
        return out[0] if scalar else out

    def base_station_record(
        self, time_s: ArrayLike, core_ned: ArrayLike | None = None
    ) -> dict[str, NDArray[np.float64]]:
        """A base-station table: the variation at the given times.

        Parameters
        ----------
        time_s : array_like, shape (n,)
            Sample times (s since the log start), e.g. a 1 Hz grid over the survey.
        core_ned : array_like, shape (3,), optional
            Static field at the base station (core plus local anomaly, NED nT). When
            given, the table also has the total field the station's magnetometer reads.

        Returns
        -------
        dict of str to ndarray
            ``time_s, diurnal_n_nT, diurnal_e_nT, diurnal_d_nT`` and, with ``core_ned``,
            ``mag_n_nT, mag_e_nT, mag_d_nT, F_nT``; write it with
            :func:`asvsim.data.write_table`.
        """
        t = np.atleast_1d(np.asarray(time_s, float)).reshape(-1)
        d = self.field_ned(t).reshape(-1, 3)
        out = {
            "time_s": t,
            "diurnal_n_nT": d[:, 0],
            "diurnal_e_nT": d[:, 1],
            "diurnal_d_nT": d[:, 2],
        }
        if core_ned is not None:
            b = d + np.asarray(core_ned, float).reshape(1, 3)
            out.update(mag_n_nT=b[:, 0], mag_e_nT=b[:, 1], mag_d_nT=b[:, 2], F_nT=np.linalg.norm(b, axis=1))
        return out

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON parameters (with the seed); ``from_config`` rebuilds the same series."""
        return {
            "amplitude_nT": self.amplitude_nT,
            "period_s": self.period_s,
            "phase_deg": self.phase_deg,
            "direction_ned": self.direction_ned.tolist(),
            "pulsation_rms_nT": self.pulsation_rms_nT,
            "pulsation_min_period_s": self.pulsation_min_period_s,
            "pulsation_max_period_s": self.pulsation_max_period_s,
            "n_pulsations": self.n_pulsations,
            "seed": self.seed,
        }

    @classmethod
    def from_config(
        cls, cfg: Mapping, where: str = "diurnal", rng: np.random.Generator | None = None
    ) -> Diurnal:
        """Build from a scenario table (keys as :attr:`KEYS`); errors name ``where.key``."""
        cfg = check_table(cfg, where, cls.KEYS)
        tmin = get_float(cfg, "pulsation_min_period_s", where, 10.0, lo=0.0, hi=1e6, lo_open=True)
        tmax = get_float(cfg, "pulsation_max_period_s", where, max(600.0, tmin), lo=tmin, hi=1e6)
        return cls(
            amplitude_nT=get_float(cfg, "amplitude_nT", where, 30.0, lo=0.0, hi=5000.0),
            period_s=get_float(cfg, "period_s", where, DAY_S, lo=0.0, hi=1e9, lo_open=True),
            phase_deg=get_float(cfg, "phase_deg", where, 0.0, lo=-360.0, hi=360.0),
            direction_ned=_direction(cfg, where),
            pulsation_rms_nT=get_float(cfg, "pulsation_rms_nT", where, 0.0, lo=0.0, hi=1000.0),
            pulsation_min_period_s=tmin,
            pulsation_max_period_s=tmax,
            n_pulsations=get_int(cfg, "n_pulsations", where, 32, lo=1, hi=10_000),
            seed=get_int(cfg, "seed", where, None, lo=0),
            rng=rng,
        )


def _direction(cfg: Mapping, where: str) -> NDArray[np.float64]:
    d = get_array(cfg, "direction_ned", where, (3,), (1.0, 0.0, 0.0))
    if not np.linalg.norm(d) > 0.0:
        raise ScenarioError(f"{where}.direction_ned must not be the zero vector")
    return d
