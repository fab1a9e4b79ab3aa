"""Process model of the navigation filter: the state layout, the state derivative with an
injected vessel acceleration model, the mean-state integrators and the acceleration Jacobian.

State ``x = [north_m, east_m, psi_rad, u_mps, v_mps, r_radps]`` (see :mod:`asvsim.navigation.ekf`
for the model equations); ``accel_fn(nu, tau) -> nu_dot`` is the caller's vessel model.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray

AccelFn = Callable[[NDArray[np.float64], NDArray[np.float64]], NDArray[np.float64]]
JacFn = Callable[[NDArray[np.float64], NDArray[np.float64]], NDArray[np.float64]]

N_STATE = 6
IDX_N, IDX_E, IDX_PSI, IDX_U, IDX_V, IDX_R = range(N_STATE)
FD_STEP = 1e-7  # finite-difference step for the acceleration Jacobian, relative to max(|nu|, 1)


def derivative(
    x: NDArray[np.float64], tau: NDArray[np.float64], accel_fn: AccelFn, a: ArrayLike | None = None
) -> NDArray:
    """State derivative (6,) at ``x`` under ``tau``; ``a`` is ``accel_fn(nu, tau)`` when already known."""
    c, s = math.cos(x[IDX_PSI]), math.sin(x[IDX_PSI])
    u, v, r = x[IDX_U], x[IDX_V], x[IDX_R]
    if a is None:
        a = accel_fn(x[IDX_U:], tau)
    return np.array((u * c - v * s, u * s + v * c, r, a[0], a[1], a[2]))


def _step_euler(x: NDArray, k1: NDArray, tau: NDArray, dt: float, fn: AccelFn) -> NDArray:
    return x + dt * k1


def _step_heun(x: NDArray, k1: NDArray, tau: NDArray, dt: float, fn: AccelFn) -> NDArray:
    k2 = derivative(x + dt * k1, tau, fn)
    return x + (0.5 * dt) * (k1 + k2)


def _step_rk4(x: NDArray, k1: NDArray, tau: NDArray, dt: float, fn: AccelFn) -> NDArray:
    k2 = derivative(x + (0.5 * dt) * k1, tau, fn)
    k3 = derivative(x + (0.5 * dt) * k2, tau, fn)
    k4 = derivative(x + dt * k3, tau, fn)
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
