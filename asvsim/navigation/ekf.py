"""Navigation EKF fusing GNSS position, attitude-sensor heading (and yaw rate) and a thrust model.

State ``x = [north_m, east_m, psi_rad, u_mps, v_mps, r_radps]``: position of the vessel
reference point in the local NED plane, heading (yaw, clockwise from north, wrapped to
[-pi, pi)) and body velocities (surge, sway, yaw rate). Process model::

    n_dot = u cos psi - v sin psi + w_n        u_dot = a_u(nu, tau) + w_u
    e_dot = u sin psi + v cos psi + w_e        v_dot = a_v(nu, tau) + w_v
    psi_dot = r + w_psi                        r_dot = a_r(nu, tau) + w_r

with ``a = accel_fn(nu, tau)`` injected by the caller (the vessel's thrust and hydrodynamic
model; the filter knows nothing of the vessel package) and continuous white noises ``w`` of
power spectral densities (PSD) ``accel_noise_psd`` (on u, v, r) and
``position_noise_psd_m2_per_s`` / ``heading_noise_psd_rad2_per_s`` (unmodelled current and
heading drift). The velocity is the one the model sees: with an unknown water current the
position noise must absorb the current's drift.

Filtering is done by :class:`filterpy.kalman.ExtendedKalmanFilter`: its ``predict`` propagates
the covariance with our Jacobian and its ``update`` applies each measurement (Joseph form),
with a wrapped heading residual. This module holds the filter and its measurement models
(GNSS antenna, heading, yaw rate); the process model and integrators are in
:mod:`asvsim.navigation.process`, the compiled transition, noise and Joseph update in
:mod:`asvsim.navigation.algebra`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
from filterpy.kalman import ExtendedKalmanFilter
from numpy.typing import ArrayLike, NDArray

from asvsim.config import as_scalar
from asvsim.errors import ConfigError
from asvsim.frames import wrap
from asvsim.navigation.algebra import joseph_update, transition_and_noise
from asvsim.navigation.process import (
    IDX_E,
    IDX_N,
    IDX_PSI,
    IDX_R,
    IDX_U,
    INTEGRATORS,
    N_STATE,
    AccelFn,
    JacFn,
    derivative,
    finite_difference_jacobian,
)

#: The wrap's Python form for the per-epoch scalar calls from Python: calling the compiled
#: kernel from Python costs a numba dispatch (~6 us) for a one-line formula (~1 us).
_wrap = wrap.py_func


class _Core(ExtendedKalmanFilter):
    """filterpy EKF whose mean propagation is the nonlinear integrator."""

    def __init__(self) -> None:
        super().__init__(dim_x=N_STATE, dim_z=2)
        self.next_x: NDArray[np.float64] | None = None

    def predict_x(self, u: Any = 0) -> None:  # noqa: ARG002 - filterpy hook
        self.x = self.next_x

    def update(
        self,
        z: Any,
        HJacobian: Callable[..., NDArray],
        Hx: Callable[..., NDArray],
        R: Any = None,
        args: Any = (),
        hx_args: Any = (),
        residual: Callable[[NDArray, NDArray], NDArray] = np.subtract,
    ) -> None:
        """filterpy's EKF update (Joseph form, same attributes set), without its overheads.

        The base class inverts S with scipy.linalg.inv and deep-copies z on every call, which
        costs more than the arithmetic for these 2-4 dimensional measurements; the algebra is
        :func:`joseph_update`. Same result to rounding (tested against the base class).
        ``z=None`` or a scalar ``R`` defer to it.
        """
        if z is None or R is None or np.isscalar(R):
            super().update(z, HJacobian, Hx, R, args, hx_args, residual)
            return
        if not isinstance(args, tuple):
            args = (args,)
        if not isinstance(hx_args, tuple):
            hx_args = (hx_args,)
        H = HJacobian(self.x, *args)
        y = residual(z, Hx(self.x, *hx_args))
        self.x, self.P, self.S, self.SI, self.K = joseph_update(self.x, self.P, y, H, R)
        self.y, self.z = y, z
        self._log_likelihood = self._likelihood = self._mahalanobis = None
        self.x_post = self.x
        self.P_post = self.P


def _wrapped_residual(index: int) -> Callable[[NDArray, NDArray], NDArray]:
    """Residual ``a - b`` with component ``index`` (a heading) wrapped to [-pi, pi)."""

    def residual(a: NDArray, b: NDArray) -> NDArray:
        y = np.subtract(a, b)
        y[index] = _wrap(y[index])
        return y

    return residual


_heading_residual = _wrapped_residual(0)
_gnss_heading_residual = _wrapped_residual(2)


class NavigationEKF:
    """Extended Kalman filter for the ASV's planar pose and body velocities.

    Parameters
    ----------
    accel_fn : callable
        ``accel_fn(nu (3,), tau (3,)) -> nu_dot (3,)``: body accelerations (m/s^2, m/s^2,
        rad/s^2) from body velocities and the generalised force ``tau`` (surge N, sway N,
        yaw N m). Usually the vessel model with the thruster forces.
    dt_s : float
        Default prediction step, s.
    x0 : array_like, shape (6,)
        Initial state ``[north_m, east_m, psi_rad, u_mps, v_mps, r_radps]``.
    P0 : array_like, shape (6,) or (6, 6)
        Initial covariance (a vector is the diagonal), in the squared state units.
    jac_fn : callable, optional
        ``jac_fn(nu, tau) -> d nu_dot / d nu (3, 3)``; default: forward finite differences
        (3 extra ``accel_fn`` calls per prediction).
    accel_noise_psd : array_like, shape (3,)
        PSD of the white acceleration noise on u, v, r: m^2/s^3, m^2/s^3, rad^2/s^3
        (std of the velocity change over dt is ``sqrt(psd * dt)``).
    position_noise_psd_m2_per_s : float
        PSD of a white velocity noise on north and east (unmodelled current), m^2/s.
    heading_noise_psd_rad2_per_s : float
        PSD of a white yaw-rate noise on psi, rad^2/s.
    gnss_std_m : array_like, shape (2,)
        GNSS north and east measurement std, m.
    heading_std_rad : float
        Heading measurement std, rad.
    yaw_rate_std_radps : float
        Yaw-rate measurement std, rad/s.
    antenna_offset_m : array_like, shape (3,)
        GNSS antenna position in body FRD relative to the reference point, m; the GNSS
        measurement model is ``p + Rz(psi) [x_a, y_a]``.
    integrator : {"heun", "rk4", "euler"}
        Scheme for the mean propagation over one step (see :data:`INTEGRATORS`).
    """

    def __init__(
        self,
        accel_fn: AccelFn,
        dt_s: float,
        x0: ArrayLike,
        P0: ArrayLike,
        *,
        jac_fn: JacFn | None = None,
        accel_noise_psd: ArrayLike = (1e-3, 1e-3, 1e-4),
        position_noise_psd_m2_per_s: float = 0.0,
        heading_noise_psd_rad2_per_s: float = 0.0,
        gnss_std_m: ArrayLike = (0.5, 0.5),
        heading_std_rad: float = math.radians(0.05),
        yaw_rate_std_radps: float = math.radians(0.05),
        antenna_offset_m: ArrayLike = (0.0, 0.0, 0.0),
        integrator: str = "heun",
    ) -> None:
        dt_s = as_scalar(dt_s, "dt_s", lo_open=True)
        if integrator not in INTEGRATORS:
            raise ConfigError(f"integrator {integrator!r} unknown; choose one of {list(INTEGRATORS)}")
        self._accel_fn = accel_fn
        self._jac_fn = jac_fn
        self._step = INTEGRATORS[integrator]
        self.dt_s = float(dt_s)
        q = np.asarray(accel_noise_psd, float).reshape(3)
        qc = np.zeros((N_STATE, N_STATE))
        qc[IDX_N, IDX_N] = qc[IDX_E, IDX_E] = float(position_noise_psd_m2_per_s)
        qc[IDX_PSI, IDX_PSI] = float(heading_noise_psd_rad2_per_s)
        qc[IDX_U:, IDX_U:] = np.diag(q)
        if np.any(np.diag(qc) < 0.0) or not np.all(np.isfinite(qc)):
            raise ConfigError("process-noise PSDs must be finite and >= 0")
        self._qc_diag = np.diag(qc).copy()
        off = np.asarray(antenna_offset_m, float).reshape(3)
        self._ant_x, self._ant_y = float(off[0]), float(off[1])
        g = np.asarray(gnss_std_m, float).reshape(2)
        self._R_gnss = np.diag(g**2)
        self._R_psi = np.array([[float(heading_std_rad) ** 2]])
        self._R_psi_r = np.diag([float(heading_std_rad) ** 2, float(yaw_rate_std_radps) ** 2])
        self._H_psi = np.zeros((1, N_STATE))
        self._H_psi[0, IDX_PSI] = 1.0
        self._H_psi_r = np.zeros((2, N_STATE))
        self._H_psi_r[0, IDX_PSI] = self._H_psi_r[1, IDX_R] = 1.0
        self._H_gnss = np.zeros((2, N_STATE))
        self._H_gnss[0, IDX_N] = self._H_gnss[1, IDX_E] = 1.0
        # joint GNSS + heading (+ yaw rate) updates
        self._H_joint = {3: np.zeros((3, N_STATE)), 4: np.zeros((4, N_STATE))}
        for H in self._H_joint.values():
            H[0, IDX_N] = H[1, IDX_E] = H[2, IDX_PSI] = 1.0
        self._H_joint[4][3, IDX_R] = 1.0
        r_all = np.concatenate([g**2, [float(heading_std_rad) ** 2, float(yaw_rate_std_radps) ** 2]])
        self._R_joint = {3: np.diag(r_all[:3]), 4: np.diag(r_all)}

        self._kf = _Core()
        x = np.asarray(x0, float).reshape(N_STATE).copy()
        x[IDX_PSI] = _wrap(x[IDX_PSI])
        self._kf.x = x
        P = np.asarray(P0, float)
        self._kf.P = np.diag(P) if P.shape == (N_STATE,) else P.reshape(N_STATE, N_STATE).copy()
        self._last_nis = math.nan

    # -------------------------------------------------------------- state access
    @property
    def x(self) -> NDArray[np.float64]:
        """Current state estimate (6,) (a copy)."""
        return self._kf.x.copy()

    @property
    def P(self) -> NDArray[np.float64]:
        """Current state covariance (6, 6) (a copy)."""
        return self._kf.P.copy()

    @property
    def filter(self) -> ExtendedKalmanFilter:
        """The underlying filterpy object (read its ``y``, ``S``, ``K`` of the last update)."""
        return self._kf

    @property
    def last_nis(self) -> float:
        """Normalised innovation squared of the last update (NaN before any)."""
        return self._last_nis

    def nees(self, x_true: ArrayLike) -> float:
        """Normalised estimation error squared ``e^T P^-1 e`` (heading error wrapped).

        Parameters
        ----------
        x_true : array_like, shape (6,)
            True state in the filter's units.

        Returns
        -------
        float
            Chi-square distributed with 6 degrees of freedom for a consistent filter.
        """
        e = self._kf.x - np.asarray(x_true, float)
        e[IDX_PSI] = _wrap(e[IDX_PSI])
        return float(e @ np.linalg.solve(self._kf.P, e))

    # -------------------------------------------------------------- prediction
    def predict(self, tau: ArrayLike, dt_s: float | None = None) -> None:
        """Propagate mean and covariance over one step with the force ``tau`` held constant.

        Parameters
        ----------
        tau : array_like, shape (3,)
            Generalised force over the step (surge N, sway N, yaw N m).
        dt_s : float, optional
            Step length, s (default: the constructor's ``dt_s``).
        """
        dt = self.dt_s if dt_s is None else float(dt_s)
        kf = self._kf
        x = kf.x
        tau = np.asarray(tau, float)
        nu = x[IDX_U:]
        a0 = self._accel_fn(nu, tau)
        J = (
            finite_difference_jacobian(self._accel_fn, nu, tau, a0)
            if self._jac_fn is None
            else self._jac_fn(nu, tau)
        )
        kf.F, kf.Q = transition_and_noise(x, np.asarray(J, float), self._qc_diag, dt)
        x_next = self._step(x, derivative(x, tau, self._accel_fn, a0), tau, dt, self._accel_fn)
        x_next[IDX_PSI] = _wrap(x_next[IDX_PSI])
        kf.next_x = x_next
        kf.predict()

    # -------------------------------------------------------------- updates
    def _gnss_H(self, x: NDArray) -> NDArray:
        c, s = math.cos(x[IDX_PSI]), math.sin(x[IDX_PSI])
        H = self._H_gnss
        H[0, IDX_PSI] = -s * self._ant_x - c * self._ant_y
        H[1, IDX_PSI] = c * self._ant_x - s * self._ant_y
        return H

    def _gnss_hx(self, x: NDArray) -> NDArray:
        c, s = math.cos(x[IDX_PSI]), math.sin(x[IDX_PSI])
        return np.array(
            (
                x[IDX_N] + c * self._ant_x - s * self._ant_y,
                x[IDX_E] + s * self._ant_x + c * self._ant_y,
            )
        )

    def _finish_update(self) -> None:
        kf = self._kf
        kf.x[IDX_PSI] = _wrap(kf.x[IDX_PSI])
        y = kf.y
        self._last_nis = float(y @ kf.SI @ y)

    def update_gnss(self, north_m: float, east_m: float) -> bool:
        """Fuse one GNSS fix of the antenna (local north/east, m); NaN fixes are skipped.

        Returns
        -------
        bool
            Whether the fix was used.
        """
        if not (math.isfinite(north_m) and math.isfinite(east_m)):
            return False
        self._kf.update(np.array((north_m, east_m)), self._gnss_H, self._gnss_hx, R=self._R_gnss)
        self._finish_update()
        return True

    def update_gnss_attitude(
        self,
        north_m: float,
        east_m: float,
        psi_meas_rad: float,
        r_meas_radps: float | None = None,
    ) -> bool:
        """Fuse a GNSS fix and a heading (and yaw rate) taken at the same epoch in ONE update.

        Equivalent to :meth:`update_gnss` followed by :meth:`update_attitude` (the noises are
        independent) at about half the cost. A NaN fix or heading falls back to the other.

        Returns
        -------
        bool
            Whether any measurement was used.
        """
        gnss_ok = math.isfinite(north_m) and math.isfinite(east_m)
        if not (gnss_ok and math.isfinite(psi_meas_rad)):
            used_gnss = self.update_gnss(north_m, east_m)
            return self.update_attitude(psi_meas_rad, r_meas_radps) or used_gnss
        with_r = r_meas_radps is not None and math.isfinite(r_meas_radps)
        n = 4 if with_r else 3
        H, R = self._H_joint[n], self._R_joint[n]
        z = (north_m, east_m, psi_meas_rad, r_meas_radps) if with_r else (north_m, east_m, psi_meas_rad)

        def jac(x: NDArray) -> NDArray:
            H[:2] = self._gnss_H(x)
            return H

        ax, ay = self._ant_x, self._ant_y

        def hx(x: NDArray) -> NDArray:
            c, s = math.cos(x[IDX_PSI]), math.sin(x[IDX_PSI])
            out = (x[IDX_N] + c * ax - s * ay, x[IDX_E] + s * ax + c * ay, x[IDX_PSI], x[IDX_R])
            return np.array(out[:n])

        self._kf.update(np.array(z), jac, hx, R=R, residual=_gnss_heading_residual)
        self._finish_update()
        return True

    def update_attitude(self, psi_meas_rad: float, r_meas_radps: float | None = None) -> bool:
        """Fuse a heading (and optionally a yaw-rate) measurement; the heading residual is wrapped.

        Parameters
        ----------
        psi_meas_rad : float
            Measured heading (yaw), rad, any branch.
        r_meas_radps : float, optional
            Measured yaw rate, rad/s.

        Returns
        -------
        bool
            Whether a measurement was used (NaN heading is skipped).
        """
        if not math.isfinite(psi_meas_rad):
            return False
        kf = self._kf
        if r_meas_radps is None or not math.isfinite(r_meas_radps):
            H, R, z = self._H_psi, self._R_psi, np.array((psi_meas_rad,))
        else:
            H, R, z = self._H_psi_r, self._R_psi_r, np.array((psi_meas_rad, r_meas_radps))
        kf.update(z, lambda _x: H, lambda x: H @ x, R=R, residual=_heading_residual)
        self._finish_update()
        return True


__all__ = [
    "INTEGRATORS",
    "NavigationEKF",
    "finite_difference_jacobian",
    "joseph_update",
    "transition_and_noise",
]
