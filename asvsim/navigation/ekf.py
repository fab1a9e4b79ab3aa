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
with a wrapped heading residual. The filter runs once per GNSS epoch (10 Hz, some 37 000 times
for a one-hour survey), so the small fixed-size algebra around filterpy (the transition matrix
and process noise of :func:`transition_and_noise`, the Joseph update of :func:`joseph_update`)
is compiled with numba: in numpy its per-call overhead was most of the survey's run time. The
update is tested against filterpy's own ``update``, the transition and noise against the
exact (Van Loan) discretisation.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
from filterpy.kalman import ExtendedKalmanFilter
from numba import njit
from numpy.typing import ArrayLike, NDArray

from asvsim.errors import ConfigError
from asvsim.frames import wrap_angle

AccelFn = Callable[[NDArray[np.float64], NDArray[np.float64]], NDArray[np.float64]]
JacFn = Callable[[NDArray[np.float64], NDArray[np.float64]], NDArray[np.float64]]

N_STATE = 6
IDX_N, IDX_E, IDX_PSI, IDX_U, IDX_V, IDX_R = range(N_STATE)
FD_STEP = 1e-7  # finite-difference step for the acceleration Jacobian, relative to max(|nu|, 1)


def _deriv(
    x: NDArray[np.float64], tau: NDArray[np.float64], accel_fn: AccelFn, a: ArrayLike | None = None
) -> NDArray:
    """State derivative; ``a`` is ``accel_fn(nu, tau)`` when already known."""
    c, s = math.cos(x[IDX_PSI]), math.sin(x[IDX_PSI])
    u, v, r = x[IDX_U], x[IDX_V], x[IDX_R]
    if a is None:
        a = accel_fn(x[IDX_U:], tau)
    return np.array((u * c - v * s, u * s + v * c, r, a[0], a[1], a[2]))


def _step_euler(x: NDArray, k1: NDArray, tau: NDArray, dt: float, fn: AccelFn) -> NDArray:
    return x + dt * k1


def _step_heun(x: NDArray, k1: NDArray, tau: NDArray, dt: float, fn: AccelFn) -> NDArray:
    k2 = _deriv(x + dt * k1, tau, fn)
    return x + (0.5 * dt) * (k1 + k2)


def _step_rk4(x: NDArray, k1: NDArray, tau: NDArray, dt: float, fn: AccelFn) -> NDArray:
    k2 = _deriv(x + (0.5 * dt) * k1, tau, fn)
    k3 = _deriv(x + (0.5 * dt) * k2, tau, fn)
    k4 = _deriv(x + dt * k3, tau, fn)
    return x + (dt / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)


#: Mean-state integrators by name: ``step(x, k1, tau, dt, accel_fn)`` advances ``x`` by one
#: step of length ``dt`` with ``tau`` held constant, ``k1`` being the derivative at ``x``.
INTEGRATORS: dict[str, Callable[[NDArray, NDArray, NDArray, float, AccelFn], NDArray]] = {
    "euler": _step_euler,
    "heun": _step_heun,
    "rk4": _step_rk4,
}


def finite_difference_jacobian(
    accel_fn: AccelFn,
    nu: NDArray[np.float64],
    tau: NDArray[np.float64],
    a0: ArrayLike | None = None,
) -> NDArray[np.float64]:
    """Jacobian d accel / d nu (3, 3) by forward differences.

    Parameters
    ----------
    accel_fn : callable
        ``accel_fn(nu, tau) -> nu_dot``.
    nu : ndarray, shape (3,)
        Body velocities (m/s, m/s, rad/s).
    tau : ndarray, shape (3,)
        Generalised force (N, N, N m).
    a0 : array_like, shape (3,), optional
        ``accel_fn(nu, tau)`` if already computed (saves one call).

    Returns
    -------
    ndarray, shape (3, 3)
    """
    a0 = np.asarray(accel_fn(nu, tau) if a0 is None else a0, float)
    J = np.empty((3, 3))
    nup = np.array(nu, dtype=float)
    for j in range(3):
        h = FD_STEP * max(abs(float(nu[j])), 1.0)
        nup[j] = nu[j] + h
        J[:, j] = (np.asarray(accel_fn(nup, tau), float) - a0) / h
        nup[j] = nu[j]
    return J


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


# Small dense products written as a loop: numba's ``@`` goes through BLAS, whose call overhead
# dominates at these sizes (6 x 6 and below).
@njit(cache=True, inline="always")
def _mm(A: NDArray, B: NDArray) -> NDArray:
    """``A @ B``."""
    n, k = A.shape
    m = B.shape[1]
    out = np.zeros((n, m))
    for i in range(n):
        for p in range(k):
            a = A[i, p]
            if a != 0.0:
                for j in range(m):
                    out[i, j] += a * B[p, j]
    return out


@njit(cache=True, inline="always")
def _spd_inverse(S: NDArray) -> NDArray:
    """Inverse of a symmetric positive-definite matrix by Cholesky (``S = L L^T``)."""
    m = S.shape[0]
    L = np.zeros((m, m))
    for j in range(m):
        d = S[j, j]
        for p in range(j):
            d -= L[j, p] * L[j, p]
        if not d > 0.0:
            raise np.linalg.LinAlgError("innovation covariance is not positive definite")
        L[j, j] = math.sqrt(d)
        for i in range(j + 1, m):
            acc = S[i, j]
            for p in range(j):
                acc -= L[i, p] * L[j, p]
            L[i, j] = acc / L[j, j]
    Li = np.zeros((m, m))  # L^-1, lower triangular
    for i in range(m):
        Li[i, i] = 1.0 / L[i, i]
        for j in range(i):
            acc = 0.0
            for p in range(j, i):
                acc -= L[i, p] * Li[p, j]
            Li[i, j] = acc / L[i, i]
    out = np.empty((m, m))  # S^-1 = L^-T L^-1
    for i in range(m):
        for j in range(i, m):
            acc = 0.0
            for p in range(j, m):
                acc += Li[p, i] * Li[p, j]
            out[i, j] = out[j, i] = acc
    return out


@njit(cache=True)
def joseph_update(
    x: NDArray[np.float64],
    P: NDArray[np.float64],
    y: NDArray[np.float64],
    H: NDArray[np.float64],
    R: NDArray[np.float64],
) -> tuple[NDArray, NDArray, NDArray, NDArray, NDArray]:
    """Kalman measurement update in Joseph form.

    ``S = H P H^T + R``, ``K = P H^T S^-1``, ``x+ = x + K y``,
    ``P+ = (I - K H) P (I - K H)^T + K R K^T`` (symmetric and positive for any gain).

    Parameters
    ----------
    x : ndarray, shape (n,)
        Prior state.
    P : ndarray, shape (n, n)
        Prior covariance.
    y : ndarray, shape (m,)
        Innovation ``z - h(x)`` (angles already wrapped).
    H : ndarray, shape (m, n)
        Measurement Jacobian at ``x``.
    R : ndarray, shape (m, m)
        Measurement noise covariance.

    Returns
    -------
    x_post, P_post, S, S_inv, K

    Raises
    ------
    numpy.linalg.LinAlgError
        If ``S`` is not positive definite.
    """
    n = x.shape[0]
    PHT = _mm(P, H.T)
    S = _mm(H, PHT) + R
    SI = _spd_inverse(S)
    K = _mm(PHT, SI)
    I_KH = -_mm(K, H)
    for i in range(n):
        I_KH[i, i] += 1.0
    P_post = _mm(_mm(I_KH, P), I_KH.T) + _mm(_mm(K, R), K.T)
    x_post = x.copy()
    for i in range(n):
        for j in range(y.shape[0]):
            x_post[i] += K[i, j] * y[j]
    return x_post, P_post, S, SI, K


@njit(cache=True)
def transition_and_noise(
    x: NDArray[np.float64], J_nu: NDArray[np.float64], qc_diag: NDArray[np.float64], dt: float
) -> tuple[NDArray, NDArray]:
    """Discrete transition matrix and process noise of the navigation model over ``dt``.

    With the continuous Jacobian ``A = d f / d x`` of the process model in the module
    docstring (kinematics in closed form, ``J_nu = d a / d nu`` from the vessel model) and the
    diagonal continuous noise ``Qc``, to second order in ``dt``::

        F = I + A dt + (A dt)^2 / 2
        Q = Qc dt + (A Qc + Qc A^T) dt^2 / 2 + A Qc A^T dt^3 / 3

    Parameters
    ----------
    x : ndarray, shape (6,)
        State at the start of the step.
    J_nu : ndarray, shape (3, 3)
        Acceleration Jacobian with respect to the body velocities.
    qc_diag : ndarray, shape (6,)
        Continuous process-noise PSDs (state units squared per second).
    dt : float
        Step, s.

    Returns
    -------
    F : ndarray, shape (6, 6)
    Q : ndarray, shape (6, 6)
    """
    c, s = math.cos(x[IDX_PSI]), math.sin(x[IDX_PSI])
    u, v = x[IDX_U], x[IDX_V]
    A = np.zeros((N_STATE, N_STATE))
    A[IDX_N, IDX_PSI] = -u * s - v * c
    A[IDX_N, IDX_U] = c
    A[IDX_N, IDX_V] = -s
    A[IDX_E, IDX_PSI] = u * c - v * s
    A[IDX_E, IDX_U] = s
    A[IDX_E, IDX_V] = c
    A[IDX_PSI, IDX_R] = 1.0
    A[IDX_U:, IDX_U:] = J_nu
    Adt = A * dt
    AQ = A * qc_diag  # A @ diag(qc)
    F = Adt + 0.5 * _mm(Adt, Adt)
    Q = (AQ + AQ.T) * (0.5 * dt * dt) + _mm(AQ, A.T) * (dt**3 / 3.0)
    for i in range(N_STATE):
        F[i, i] += 1.0
        Q[i, i] += qc_diag[i] * dt
    return F, Q


def _wrapped_residual(index: int) -> Callable[[NDArray, NDArray], NDArray]:
    """Residual ``a - b`` with component ``index`` (a heading) wrapped to [-pi, pi)."""

    def residual(a: NDArray, b: NDArray) -> NDArray:
        y = np.subtract(a, b)
        y[index] = (y[index] + math.pi) % (2.0 * math.pi) - math.pi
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
        if not (np.isfinite(dt_s) and dt_s > 0.0):
            raise ConfigError(f"dt_s must be finite and > 0, got {dt_s}")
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
        x[IDX_PSI] = wrap_angle(x[IDX_PSI])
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
        e[IDX_PSI] = wrap_angle(e[IDX_PSI])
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
        x_next = self._step(x, _deriv(x, tau, self._accel_fn, a0), tau, dt, self._accel_fn)
        x_next[IDX_PSI] = (x_next[IDX_PSI] + math.pi) % (2.0 * math.pi) - math.pi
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
        kf.x[IDX_PSI] = (kf.x[IDX_PSI] + math.pi) % (2.0 * math.pi) - math.pi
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


__all__ = ["INTEGRATORS", "NavigationEKF", "finite_difference_jacobian"]
