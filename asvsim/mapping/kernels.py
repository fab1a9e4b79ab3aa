"""Covariance kernels of the GP gridder: SE and Matern correlation families, their
derivatives with respect to the log length scale, and sums of components.

See :mod:`asvsim.mapping.gp` for the model these kernels enter.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

#: Diagonal jitter relative to the signal variance.
JITTER = 1e-10
#: Kernel correlations below this are exactly zero (avoids subnormal arithmetic).
KERNEL_FLOOR = 1e-150


class KernelFamily(NamedTuple):
    """A correlation family: ``corr(sqdist, ell)`` (unit variance) and ``dlogell(k, sqdist,
    ell)``, the derivative of a component ``k = s2 corr`` with respect to ``log ell`` written
    through ``k`` itself (no second exponential per likelihood evaluation)."""

    corr: Callable[[NDArray, float], NDArray]
    dlogell: Callable[[NDArray, NDArray, float], NDArray]


def _se_corr(d2: NDArray, ell: float) -> NDArray:
    return np.exp(-0.5 / ell**2 * d2)


def _se_dlogell(k: NDArray, d2: NDArray, ell: float) -> NDArray:
    return k * (d2 * (1.0 / ell**2))


def _m32_corr(d2: NDArray, ell: float) -> NDArray:
    a = np.sqrt(3.0 * d2) / ell
    return (1.0 + a) * np.exp(-a)


def _m32_dlogell(k: NDArray, d2: NDArray, ell: float) -> NDArray:
    a = np.sqrt(3.0 * d2) / ell
    return k * (a * a / (1.0 + a))


def _m52_corr(d2: NDArray, ell: float) -> NDArray:
    a = np.sqrt(5.0 * d2) / ell
    return (1.0 + a + a * a / 3.0) * np.exp(-a)


def _m52_dlogell(k: NDArray, d2: NDArray, ell: float) -> NDArray:
    a = np.sqrt(5.0 * d2) / ell
    a2 = a * a / 3.0
    return k * (a2 * (1.0 + a) / (1.0 + a + a2))


#: The correlation families by name: SE ``exp(-d^2 / (2 ell^2))`` (derivative ``k d^2 / ell^2``);
#: Matern 3/2 ``(1 + a) e^-a`` (``k a^2 / (1 + a)``); Matern 5/2 ``(1 + a + a^2/3) e^-a``
#: (``k (a^2/3)(1 + a) / (1 + a + a^2/3)``), with ``a = sqrt(3 or 5) d / ell``.
KERNEL_FAMILIES: dict[str, KernelFamily] = {
    "se": KernelFamily(_se_corr, _se_dlogell),
    "matern32": KernelFamily(_m32_corr, _m32_dlogell),
    "matern52": KernelFamily(_m52_corr, _m52_dlogell),
}
KERNELS = tuple(KERNEL_FAMILIES)
#: Families compared by marginal likelihood when the kernel is "auto" (and a length scale or
#: signal std is learned; otherwise "auto" is ``AUTO_FALLBACK``).
AUTO_KERNELS = ("se", "matern32")
AUTO_FALLBACK = "se"


def _corr(sqdist: NDArray, ell: float, kind: str) -> NDArray:
    """Unit-variance correlation of one component at squared distances ``sqdist``."""
    return KERNEL_FAMILIES[kind].corr(sqdist, ell)


def _dk_dlogell(k: NDArray, sqdist: NDArray, ell: float, kind: str) -> NDArray:
    """Derivative with respect to ``log ell`` of a component ``k = s2 corr(d; ell)`` (from
    :func:`_component`), through ``k`` itself (see :data:`KERNEL_FAMILIES`)."""
    return KERNEL_FAMILIES[kind].dlogell(k, sqdist, ell)


def _component(sqdist: NDArray, s2: float, ell: float, kind: str = "se") -> NDArray:
    """One kernel component ``s2 * corr(d)``; values below ``KERNEL_FLOOR`` are set to zero
    so no subnormal numbers reach BLAS (they slow a Cholesky down a hundredfold)."""
    k = _corr(sqdist, ell, kind)
    k[k < KERNEL_FLOOR] = 0.0
    k *= s2
    return k


def _kernel(sqdist: NDArray, s2s: tuple[float, ...], ells: tuple[float, ...], kind: str = "se") -> NDArray:
    """Sum of components ``sum_k s2s[k] corr_kind(d; ells[k])`` (exactly :func:`_component` for one)."""
    k = _component(sqdist, s2s[0], ells[0], kind)
    for s2, ell in zip(s2s[1:], ells[1:], strict=True):
        k += _component(sqdist, s2, ell, kind)
    return k


def _effects_cov(H: NDArray | None, col_var: NDArray | None) -> NDArray | float:
    """Covariance ``H diag(col_var) H^T`` of the random effects (0 without effects); a
    square ``col_var`` is a full coefficient covariance, ``H col_var H^T``."""
    if H is None or H.shape[1] == 0:
        return 0.0
    if np.ndim(col_var) == 2:
        return H @ col_var @ H.T
    return (H * col_var) @ H.T
