"""The compiled (numba) algebra of the navigation filter: its discrete transition and
process noise, and the Joseph-form measurement update with a Cholesky inverse.

The filter runs once per GNSS epoch (10 Hz, some 37 000 times for a one-hour survey); in numpy
the per-call overhead of this small fixed-size algebra was most of the survey's run time. The
update is tested against filterpy's own ``update``, the transition and noise against the exact
(Van Loan) discretisation. Compiled with plain ``njit`` (these functions allocate their results).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray

from asvsim.navigation.process import IDX_E, IDX_N, IDX_PSI, IDX_R, IDX_U, IDX_V, N_STATE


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
def spd_inverse(S: NDArray) -> NDArray:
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
    SI = spd_inverse(S)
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
