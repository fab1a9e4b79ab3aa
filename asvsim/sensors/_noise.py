"""Noise processes shared by the sensor models (white noise conversions, random walks)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from asvsim.errors import ConfigError


def white_std_from_density(density_per_rtHz: ArrayLike, rate_Hz: float) -> NDArray[np.float64]:
    """Per-sample standard deviation of band-limited white noise.

    Convention: ``density`` is the ONE-SIDED amplitude spectral density (unit/sqrt(Hz)), the
    figure on fluxgate data sheets. Sampled at ``rate_Hz`` the noise occupies the band
    0 .. rate_Hz/2, so ``std = density * sqrt(rate_Hz / 2)``.

    Parameters
    ----------
    density_per_rtHz : array_like
        One-sided amplitude spectral density, unit/sqrt(Hz).
    rate_Hz : float
        Sample rate, Hz.

    Returns
    -------
    ndarray
        Per-sample standard deviation in the unit of the density times sqrt(Hz).
    """
    return np.asarray(density_per_rtHz, float) * np.sqrt(0.5 * float(rate_Hz))


def random_walk(
    time_s: ArrayLike, coeff_per_rts: ArrayLike, dim: int, rng: np.random.Generator
) -> NDArray[np.float64]:
    """A Wiener process (random walk) sampled at ``time_s``, zero at t = 0.

    ``Var[w(t)] = coeff**2 * t`` for each of the ``dim`` independent components; the
    increment between consecutive samples is Gaussian with variance ``coeff**2 * dt``.

    Parameters
    ----------
    time_s : array_like, shape (n,)
        Non-decreasing sample times in seconds, all >= 0.
    coeff_per_rts : array_like, scalar or shape (dim,)
        Random-walk coefficient, unit/sqrt(s) (equivalently unit/sqrt(Hz)). Zero disables.
    dim : int
        Number of independent components.
    rng : numpy.random.Generator
        Random source (``n * dim`` normals are drawn even when the coefficient is zero, so
        enabling the drift does not shift later draws).

    Returns
    -------
    ndarray, shape (n, dim)
        The walk at each sample time.

    Raises
    ------
    ValueError
        If times are negative, not finite or decreasing.
    """
    t = np.asarray(time_s, float).reshape(-1)
    if t.size and (not np.all(np.isfinite(t)) or t[0] < 0.0 or np.any(np.diff(t) < 0.0)):
        raise ConfigError("time_s must be finite, non-negative and non-decreasing")
    dt = np.diff(t, prepend=0.0)
    steps = rng.standard_normal((t.size, dim)) * np.sqrt(dt)[:, None]
    return np.cumsum(steps, axis=0) * np.broadcast_to(np.asarray(coeff_per_rts, float), (dim,))
