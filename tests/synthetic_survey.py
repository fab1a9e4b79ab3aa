"""An independent forward model of a magnetometer survey, for the calibration tests.

It does not use asvsim's own rotation code: attitudes go through
``scipy.spatial.transform.Rotation`` (intrinsic ZYX = Rz(yaw) Ry(pitch) Rx(roll)). The
reading is ``m = S C R^T B(p) + b + c i + noise`` (docs/sensors.md), the logged attitude is the
true one plus white noise.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.interpolate import RegularGridInterpolator
from scipy.ndimage import gaussian_filter
from scipy.spatial.transform import Rotation

from asvsim.data import SurveyLog
from asvsim.geo import LocalFrame

#: Reference field near the Jangseong lake (NED, nT): F ~ 50 000 nT, I ~ 52 deg.
B_REF = np.array([30500.0, -4300.0, 39500.0])
LAT0, LON0 = 35.3584, 126.8216
SPEED_MPS = 0.77
TURN_RATE_DPS = 6.0


@dataclass
class Distortion:
    """True magnetometer distortion: soft iron S, misalignment rotation vector, hard iron b
    (nT) and field per ampere c (3xK, nT/A)."""

    soft_iron: np.ndarray = field(default_factory=lambda: np.eye(3))
    rotvec: np.ndarray = field(default_factory=lambda: np.zeros(3))
    hard_iron: np.ndarray = field(default_factory=lambda: np.zeros(3))
    current_coeffs: np.ndarray = field(default_factory=lambda: np.zeros((3, 0)))

    @property
    def A(self) -> np.ndarray:
        return self.soft_iron @ Rotation.from_rotvec(self.rotvec).as_matrix()

    def truth_params(self) -> dict:
        return {
            "soft_iron": self.soft_iron.tolist(),
            "misalignment_rotvec_rad": self.rotvec.tolist(),
            "hard_iron_nT": self.hard_iron.tolist(),
            "current_coeffs_nT_per_A": self.current_coeffs.tolist(),
        }


def typical_distortion(rng: np.random.Generator, n_currents: int = 0) -> Distortion:
    """A distortion of the size docs/sensors.md reports (hard iron ~2 uT, soft iron ~1 %,
    misalignment ~0.03 rad roll/pitch, ~0.08 rad yaw)."""
    E = rng.normal(0.0, 0.01, (3, 3))
    S = np.eye(3) + 0.5 * (E + E.T)
    rotvec = rng.normal(0.0, 1.0, 3) * np.array([0.03, 0.03, 0.08])
    b = rng.normal(0.0, 1.0, 3) * 2000.0
    c = rng.normal(0.0, 4.0, (3, n_currents))
    return Distortion(S, rotvec, b, c)


def _segments(pattern: str, leg_s: float) -> list[tuple[float, float]]:
    """(duration s, yaw rate deg/s) of one repeat of a pattern."""
    w = TURN_RATE_DPS
    if pattern == "full":  # a box whose turns all go right: every heading
        return [(leg_s, 0.0), (90.0 / w, w)]
    if pattern == "half":  # boustrophedon: turns alternate, both pass through east
        return [(leg_s, 0.0), (180.0 / w, w), (leg_s, 0.0), (180.0 / w, -w)]
    if pattern == "single":
        return [(leg_s, 0.0)]
    raise ValueError(pattern)


def yaw_schedule(pattern: str, n: int, dt: float, leg_s: float, yaw0_deg: float = 0.0) -> np.ndarray:
    """True (smooth) yaw in degrees at n samples."""
    seg = _segments(pattern, leg_s)
    rates = []
    while len(rates) < n:
        for dur, rate in seg:
            rates.extend([rate] * int(round(dur / dt)))
    rates = np.array(rates[:n])
    return yaw0_deg + np.concatenate([[0.0], np.cumsum(rates[:-1] * dt)])


@dataclass
class Survey:
    log: SurveyLog
    truth: dict
    distortion: Distortion
    R_true: np.ndarray
    B_true: np.ndarray
    north_m: np.ndarray
    east_m: np.ndarray


def make_survey(
    rng: np.random.Generator,
    n: int = 6000,
    pattern: str = "full",
    tilt_deg: float = 3.0,
    heel_deg: float = 1.0,
    trim_deg: float = -0.5,
    distortion: Distortion | None = None,
    noise_nT: float = 5.0,
    heading_noise_deg: float = 0.05,
    tilt_noise_deg: float = 0.02,
    currents: bool = False,
    anomaly=None,
    dt: float = 0.1,
    leg_s: float = 60.0,
    yaw_wave_deg: float = 0.5,
    reference: np.ndarray = B_REF,
    yaw_deg: np.ndarray | None = None,
    yaw0_deg: float = 0.0,
    start_ne: tuple[float, float] = (0.0, 0.0),
    t0_s: float = 0.0,
) -> Survey:
    """A synthetic survey log with its truth.

    Parameters
    ----------
    pattern : "full", "half" or "single"
        Heading pattern (see :func:`_segments`), unless ``yaw_deg`` gives the yaw directly.
    tilt_deg : float
        Wave roll/pitch amplitude (deg); a few degrees in realistic cases.
    anomaly : callable or None
        ``anomaly(north_m, east_m) -> (n, 3)`` NED anomaly vector in nT.
    """
    distortion = distortion or Distortion()
    t = t0_s + np.arange(n) * dt
    ph = rng.uniform(0, 2 * np.pi, 6)
    yaw = yaw_schedule(pattern, n, dt, leg_s, yaw0_deg) if yaw_deg is None else np.asarray(yaw_deg, float)
    yaw = yaw + yaw_wave_deg * np.sin(2 * np.pi * 0.12 * t + ph[4])
    roll = heel_deg + tilt_deg * (
        0.7 * np.sin(2 * np.pi * 0.25 * t + ph[0]) + 0.3 * np.sin(2 * np.pi * 0.41 * t + ph[1])
    )
    pitch = trim_deg + tilt_deg * (
        0.6 * np.sin(2 * np.pi * 0.33 * t + ph[2]) + 0.4 * np.sin(2 * np.pi * 0.53 * t + ph[3])
    )
    R = Rotation.from_euler("ZYX", np.deg2rad(np.column_stack([yaw, pitch, roll]))).as_matrix()
    yr = np.deg2rad(yaw)
    north = start_ne[0] + np.concatenate([[0.0], np.cumsum(SPEED_MPS * np.cos(yr[:-1]) * dt)])
    east = start_ne[1] + np.concatenate([[0.0], np.cumsum(SPEED_MPS * np.sin(yr[:-1]) * dt)])
    B = np.broadcast_to(reference, (n, 3)).copy()
    if anomaly is not None:
        B = B + anomaly(north, east)
    body = np.einsum("nji,nj->ni", R, B)
    m = body @ distortion.A.T + distortion.hard_iron
    cols: dict[str, np.ndarray] = {}
    K = distortion.current_coeffs.shape[1]
    if currents or K:
        rate = np.gradient(yaw, dt)
        base = 14.0 + 3.0 * np.sin(2 * np.pi * t / 97.0 + ph[5])
        walk = np.cumsum(rng.normal(0.0, 0.15, (n, 2)), axis=0)
        walk -= walk.mean(axis=0)
        diff = 1.2 * rate
        i_port = np.clip(base + diff + walk[:, 0] + rng.normal(0, 0.3, n), 0.0, None)
        i_stbd = np.clip(base - diff + walk[:, 1] + rng.normal(0, 0.3, n), 0.0, None)
        cur = np.column_stack([i_port, i_stbd])
        if K:
            m = m + cur[:, :K] @ distortion.current_coeffs.T
        cols_cur = {"current_port_A": i_port, "current_stbd_A": i_stbd}
    else:
        cols_cur = {}
    m = m + rng.normal(0.0, noise_nT, m.shape)
    lat, lon = LocalFrame(LAT0, LON0).to_geodetic(north, east)
    cols.update(
        {
            "time_s": t,
            "lat_deg": lat,
            "lon_deg": lon,
            "roll_deg": roll + rng.normal(0, tilt_noise_deg, n),
            "pitch_deg": pitch + rng.normal(0, tilt_noise_deg, n),
            "yaw_deg": np.mod(yaw + rng.normal(0, heading_noise_deg, n), 360.0),
            "mag_x_nT": m[:, 0],
            "mag_y_nT": m[:, 1],
            "mag_z_nT": m[:, 2],
        }
    )
    cols.update(cols_cur)
    F = np.linalg.norm(B, axis=1)
    truth = {
        "time_s": t,
        "mag_n_nT": B[:, 0],
        "mag_e_nT": B[:, 1],
        "mag_d_nT": B[:, 2],
        "F_nT": F,
        "D_deg": np.rad2deg(np.arctan2(B[:, 1], B[:, 0])),
        "I_deg": np.rad2deg(np.arctan2(B[:, 2], np.hypot(B[:, 0], B[:, 1]))),
    }
    return Survey(SurveyLog(cols), truth, distortion, R, B, north, east)


def crossing_survey(rng: np.random.Generator, n_lines: int = 8, leg_s: float = 80.0, **kw) -> Survey:
    """Two boustrophedon blocks over one square: north-south lines stepping east (headings
    0..180 deg), then east-west lines stepping south over the northern half only (headings
    90..270 deg). Keyword arguments go to :func:`make_survey` for both blocks."""
    turn_s = 180.0 / TURN_RATE_DPS
    n_a = int(round(n_lines * (leg_s + turn_s) / kw.get("dt", 0.1)))
    L = SPEED_MPS * leg_s
    a = make_survey(rng, n=n_a, pattern="half", leg_s=leg_s, **kw)
    n_b = n_a // 2
    b = make_survey(
        rng, n=n_b, pattern="half", leg_s=leg_s, yaw0_deg=90.0, start_ne=(L, -0.1 * L),
        t0_s=a.log.time_s[-1] + kw.get("dt", 0.1), **kw,
    )  # fmt: skip
    log = SurveyLog.concatenate([a.log, b.log])
    truth = {k: np.concatenate([a.truth[k], b.truth[k]]) for k in a.truth}
    return Survey(
        log, truth, a.distortion, np.concatenate([a.R_true, b.R_true]),
        np.concatenate([a.B_true, b.B_true]), np.concatenate([a.north_m, b.north_m]),
        np.concatenate([a.east_m, b.east_m]),
    )  # fmt: skip


def gaussian_anomaly(north0: float, east0: float, amplitude_nT: float, width_m: float, direction):
    """A smooth anomaly vector field ``amp exp(-d^2 / 2 w^2) u`` (u a unit NED vector)."""
    u = np.asarray(direction, float)
    u = u / np.linalg.norm(u)

    def f(north, east):
        g = amplitude_nT * np.exp(-((north - north0) ** 2 + (east - east0) ** 2) / (2 * width_m**2))
        return g[:, None] * u

    return f


#: mu0 / (4 pi) in nT m^3 / (A m^2).
MU0_OVER_4PI_NT = 100.0


def dipole_anomaly(position_ned_m, peak_nT: float, direction=B_REF, profile_north_m=(-50.0, 200.0)):
    """The anomaly vector field of a point dipole (moment along ``direction``, a potential
    field with its perpendicular part), at the sensor plane (down = 0), scaled so that its
    total-field anomaly ``t . dB`` (t the unit of ``direction``) peaks at ``peak_nT`` on the
    line east = 0 between ``profile_north_m``. Written here from the dipole formula, not
    taken from asvsim."""
    t = np.asarray(direction, float) / np.linalg.norm(direction)
    p0 = np.asarray(position_ned_m, float)

    def unit(north, east):
        d = np.column_stack([north, east, np.zeros_like(north)]) - p0
        r = np.linalg.norm(d, axis=1, keepdims=True)
        u = d / r
        return MU0_OVER_4PI_NT * (3.0 * (u @ t)[:, None] * u - t) / r**3

    n = np.linspace(*profile_north_m, 2001)
    scale = peak_nT / np.max(np.abs(unit(n, np.zeros_like(n)) @ t))
    return lambda north, east: scale * unit(north, east)


class GridSmoother:
    """A small kernel smoother with the gridder interface (fit / predict): values binned on
    a grid, Gaussian-filtered (Nadaraya-Watson), interpolated bilinearly. Cells far from
    data fall back to zero (the prior mean of an anomaly)."""

    def __init__(self, cell_m: float = 4.0, sigma_m: float = 8.0, prior_weight: float = 0.05):
        self.cell_m, self.sigma_m, self.prior_weight = cell_m, sigma_m, prior_weight

    def fit(self, xy: np.ndarray, values: np.ndarray) -> GridSmoother:
        lo = xy.min(axis=0) - 3 * self.sigma_m
        hi = xy.max(axis=0) + 3 * self.sigma_m
        nx, ny = (np.ceil((hi - lo) / self.cell_m).astype(int) + 1).tolist()
        ix = np.clip(((xy - lo) / self.cell_m).round().astype(int), 0, [nx - 1, ny - 1])
        s = np.zeros((nx, ny))
        c = np.zeros((nx, ny))
        np.add.at(s, (ix[:, 0], ix[:, 1]), values)
        np.add.at(c, (ix[:, 0], ix[:, 1]), 1.0)
        sg = self.sigma_m / self.cell_m
        s, c = gaussian_filter(s, sg), gaussian_filter(c, sg)
        grid = s / (c + self.prior_weight * c.max())
        axes = (lo[0] + self.cell_m * np.arange(nx), lo[1] + self.cell_m * np.arange(ny))
        self._interp = RegularGridInterpolator(axes, grid, bounds_error=False, fill_value=0.0)
        return self

    def predict(self, xy: np.ndarray, return_std: bool = False):
        mean = self._interp(xy)
        return (mean, np.zeros_like(mean)) if return_std else mean
