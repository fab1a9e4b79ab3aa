"""Rotations and frame helpers.

Conventions (docs/architecture.md): navigation frame NED, body frame FRD, attitude as ZYX Euler
angles (roll phi, pitch theta, yaw psi) with ``R_nb = Rz(psi) @ Ry(theta) @ Rx(phi)`` mapping
body vectors to NED. All angles are radians. Functions accept scalars or arrays and
broadcast over leading axes; rotation matrices have shape ``(..., 3, 3)``.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from asvsim.jit import kernel

#: 2 pi, the period of :func:`wrap`.
TWO_PI = 2.0 * math.pi


@kernel(inline="always")
def wrap(a: float) -> float:
    """Wrap an angle to [-pi, pi): ``a - 2 pi floor((a + pi) / (2 pi))``, the one copy of the wrap.

    A numba kernel (inlined into the guidance and control laws that call it); the same Python
    function runs vectorised under numpy in :func:`wrap_angle`, so both give the same result
    (to the rounding of the fused multiply-add the kernel may use). Written with floor rather
    than the float ``%``, which numba compiles to a call of the C ``fmod`` (about a tenth of the
    controller's time in the environments' step); an angle already in [-pi, pi) comes back
    unchanged. The one rounding case: an angle within an ulp below +pi gives ``a + pi``
    rounding to 2 pi, hence ``a - 2 pi``, one ulp below -pi.
    """
    return a - TWO_PI * np.floor((a + math.pi) / TWO_PI)


def wrap_angle(angle: ArrayLike) -> NDArray[np.float64] | float:
    """Wrap angles to the half-open interval [-pi, pi) (:func:`wrap`, vectorised).

    Parameters
    ----------
    angle : array_like
        Angles in radians.

    Returns
    -------
    ndarray or float
        The same angles wrapped to [-pi, pi).
    """
    a = wrap.py_func(np.asarray(angle, dtype=float))
    return float(a) if a.ndim == 0 else a


def rot_x(phi: ArrayLike) -> NDArray[np.float64]:
    """Elementary rotation about x by ``phi`` radians, shape ``(..., 3, 3)``."""
    c, s = np.cos(phi), np.sin(phi)
    o, z = np.ones_like(c), np.zeros_like(c)
    return np.stack([np.stack([o, z, z], -1), np.stack([z, c, -s], -1), np.stack([z, s, c], -1)], -2)


def rot_y(theta: ArrayLike) -> NDArray[np.float64]:
    """Elementary rotation about y by ``theta`` radians, shape ``(..., 3, 3)``."""
    c, s = np.cos(theta), np.sin(theta)
    o, z = np.ones_like(c), np.zeros_like(c)
    return np.stack([np.stack([c, z, s], -1), np.stack([z, o, z], -1), np.stack([-s, z, c], -1)], -2)


def rot_z(psi: ArrayLike) -> NDArray[np.float64]:
    """Elementary rotation about z by ``psi`` radians, shape ``(..., 3, 3)``."""
    c, s = np.cos(psi), np.sin(psi)
    o, z = np.ones_like(c), np.zeros_like(c)
    return np.stack([np.stack([c, -s, z], -1), np.stack([s, c, z], -1), np.stack([z, z, o], -1)], -2)


def euler_to_dcm(roll: ArrayLike, pitch: ArrayLike, yaw: ArrayLike) -> NDArray[np.float64]:
    """Body-to-NED rotation ``R_nb = Rz(yaw) Ry(pitch) Rx(roll)`` from ZYX Euler angles.

    Parameters
    ----------
    roll, pitch, yaw : array_like
        Euler angles in radians, broadcast against each other.

    Returns
    -------
    ndarray, shape (..., 3, 3)
        ``R_nb``; ``R_nb @ v_body`` gives the vector in NED.
    """
    roll, pitch, yaw = np.broadcast_arrays(
        np.asarray(roll, float), np.asarray(pitch, float), np.asarray(yaw, float)
    )
    return rot_z(yaw) @ rot_y(pitch) @ rot_x(roll)


def dcm_to_euler(R: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """ZYX Euler angles (roll, pitch, yaw) in radians from ``R_nb`` of shape ``(..., 3, 3)``.

    Pitch is in [-pi/2, pi/2]; yaw and roll in (-pi, pi].
    """
    R = np.asarray(R, float)
    roll = np.arctan2(R[..., 2, 1], R[..., 2, 2])
    pitch = -np.arcsin(np.clip(R[..., 2, 0], -1.0, 1.0))
    yaw = np.arctan2(R[..., 1, 0], R[..., 0, 0])
    return roll, pitch, yaw


def body_to_ned(R_nb: ArrayLike, v_body: ArrayLike) -> NDArray[np.float64]:
    """Rotate body-frame (FRD) vectors ``(..., 3)`` into NED with ``R_nb`` ``(..., 3, 3)``."""
    return np.einsum("...ij,...j->...i", np.asarray(R_nb, float), np.asarray(v_body, float))


def ned_to_body(R_nb: ArrayLike, v_ned: ArrayLike) -> NDArray[np.float64]:
    """Rotate NED vectors ``(..., 3)`` into the body frame: ``R_nb^T v``."""
    return np.einsum("...ji,...j->...i", np.asarray(R_nb, float), np.asarray(v_ned, float))


def skew(w: ArrayLike) -> NDArray[np.float64]:
    """Skew-symmetric cross-product matrix ``S(w)`` with ``S(w) v = w x v``."""
    w = np.asarray(w, float)
    z = np.zeros_like(w[..., 0])
    return np.stack(
        [
            np.stack([z, -w[..., 2], w[..., 1]], -1),
            np.stack([w[..., 2], z, -w[..., 0]], -1),
            np.stack([-w[..., 1], w[..., 0], z], -1),
        ],
        -2,
    )


def rotation_from_vector(rotvec: ArrayLike) -> NDArray[np.float64]:
    """Rotation matrix from a rotation vector (axis times angle, radians), Rodrigues' formula."""
    rv = np.asarray(rotvec, float)
    angle = np.linalg.norm(rv, axis=-1)[..., None, None]
    K = skew(rv)
    small = angle < 1e-12
    safe = np.where(small, 1.0, angle)
    eye = np.broadcast_to(np.eye(3), K.shape)
    return (
        eye
        + np.sin(safe) / safe * K
        + (1.0 - np.cos(safe)) / safe**2 * (K @ K) * ~small
        + (0.5 * (K @ K) * small)
    )


def ned_to_enu(v_ned: ArrayLike) -> NDArray[np.float64]:
    """Reorder NED components ``(..., 3)`` to ENU (east, north, up)."""
    v = np.asarray(v_ned, float)
    return np.stack([v[..., 1], v[..., 0], -v[..., 2]], -1)


def enu_to_ned(v_enu: ArrayLike) -> NDArray[np.float64]:
    """Reorder ENU components ``(..., 3)`` to NED (north, east, down)."""
    v = np.asarray(v_enu, float)
    return np.stack([v[..., 1], v[..., 0], -v[..., 2]], -1)


def field_elements(b_ned: ArrayLike) -> dict[str, NDArray[np.float64]]:
    """Magnetic elements of NED field vectors ``(..., 3)`` in nT.

    Returns
    -------
    dict
        ``X, Y, Z, H, F`` in nT and ``D, I`` in radians: D = atan2(Y, X) from true north,
        I = atan2(Z, H) positive downward, F = |B|.
    """
    b = np.asarray(b_ned, float)
    x, y, z = b[..., 0], b[..., 1], b[..., 2]
    h = np.hypot(x, y)
    return {
        "X": x,
        "Y": y,
        "Z": z,
        "H": h,
        "F": np.sqrt(h**2 + z**2),
        "D": np.arctan2(y, x),
        "I": np.arctan2(z, h),
    }


def euler_to_quat(roll: ArrayLike, pitch: ArrayLike, yaw: ArrayLike) -> NDArray[np.float64]:
    """Unit quaternions ``(..., 4)``, scalar first ``[w, x, y, z]``, of ZYX Euler angles (radians).

    ``q = q_z(yaw) q_y(pitch) q_x(roll)`` (Hamilton product), the quaternion of
    ``R_nb = Rz(yaw) Ry(pitch) Rx(roll)`` (:func:`euler_to_dcm`); with half angles
    ``c_a = cos(a/2)``, ``s_a = sin(a/2)``::

        w = c_r c_p c_y + s_r s_p s_y        x = s_r c_p c_y - c_r s_p s_y
        y = c_r s_p c_y + s_r c_p s_y        z = c_r c_p s_y - s_r s_p c_y
    """
    r, p, y = np.broadcast_arrays(
        np.asarray(roll, float) / 2.0, np.asarray(pitch, float) / 2.0, np.asarray(yaw, float) / 2.0
    )
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.stack(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ],
        -1,
    )


def quat_to_dcm(q: ArrayLike) -> NDArray[np.float64]:
    """Rotation matrices ``(..., 3, 3)`` of unit quaternions ``(..., 4)`` ``[w, x, y, z]``.

    ``R = (w^2 - |v|^2) I + 2 v v^T + 2 w S(v)`` with ``v = [x, y, z]`` (:func:`skew`); the
    quaternion of :func:`euler_to_quat` gives ``R_nb`` of :func:`euler_to_dcm`. The input is
    normalised first.
    """
    q = np.asarray(q, float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, v = q[..., 0], q[..., 1:]
    eye = np.broadcast_to(np.eye(3), (*q.shape[:-1], 3, 3))
    return (
        (w**2 - np.sum(v * v, axis=-1))[..., None, None] * eye
        + 2.0 * v[..., :, None] * v[..., None, :]
        + 2.0 * w[..., None, None] * skew(v)
    )


def quat_to_euler(q: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """ZYX Euler angles (roll, pitch, yaw) in radians of unit quaternions ``(..., 4)``
    ``[w, x, y, z]``: :func:`dcm_to_euler` of :func:`quat_to_dcm` (same ranges)."""
    return dcm_to_euler(quat_to_dcm(q))


#: Below this arc (rad) :func:`slerp` blends linearly: sin(f W) / sin W = f to 1e-13 there.
SLERP_LINEAR_RAD = 1e-6


def slerp(q0: ArrayLike, q1: ArrayLike, fraction: ArrayLike) -> NDArray[np.float64]:
    """Spherical linear interpolation between unit quaternions ``(..., 4)``.

    ``q(f) = [sin((1 - f) W) q0 + sin(f W) q1'] / sin W`` with ``cos W = |q0 . q1|`` and
    ``q1' = sign(q0 . q1) q1`` (the shorter of the two arcs: ``q`` and ``-q`` are the same
    rotation), so the rotation turns at a constant rate about one axis from ``q0`` (f = 0)
    to ``q1`` (f = 1). For ``W`` below 1e-6 rad the normalised linear blend is used (equal
    to the arc to rounding). Shapes broadcast; ``fraction`` has the leading shape.
    """
    q0 = np.asarray(q0, float)
    q1 = np.asarray(q1, float)
    f = np.asarray(fraction, float)[..., None]
    dot = np.sum(q0 * q1, axis=-1, keepdims=True)
    q1 = np.where(dot < 0.0, -q1, q1)
    dot = np.clip(np.abs(dot), 0.0, 1.0)
    omega = np.arccos(dot)
    small = omega < SLERP_LINEAR_RAD
    s = np.sin(np.where(small, 1.0, omega))
    a = np.where(small, 1.0 - f, np.sin((1.0 - f) * omega) / s)
    b = np.where(small, f, np.sin(f * omega) / s)
    q = a * q0 + b * q1
    return q / np.linalg.norm(q, axis=-1, keepdims=True)
