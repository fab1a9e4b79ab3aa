"""Random effects for correlated sample errors: per-track calibration heading error.

A gridder that treats every sample error as independent noise reads correlated errors as
structure of the field and claims too much certainty about it. The commonest correlated
error of a calibrated magnetometer survey is the residual of each track's calibration.
An affine calibration ``m_cal = W m + k`` with small errors ``dW``, ``dk`` leaves the
total-intensity error ``e = u^T (dW b + dk)`` (``b`` the body-frame field, ``u`` its
direction). On a level craft the body-frame field turns with the heading ``h``, so ``e``
is, to first order, a trigonometric polynomial of degree two in ``h``: a constant, the
first harmonic (from ``dk`` and the antisymmetric part of ``dW``) and the second harmonic
(from the symmetric part of ``dW``) — the classic heading error. Each track has its own
calibration and so its own coefficients.

The model adds to every sample ``sum_j H[i, j] beta_j`` with independent coefficients
``beta_j ~ N(0, v_g)``; columns share a variance ``v_g`` by group (here: the constants, the
first harmonics, the second harmonics, over all tracks), learned by maximum marginal
likelihood with the kernel. Where tracks cross at different headings the coefficients are
identified; the common constant of all tracks is not (it is the unobservable level).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from asvsim.errors import MappingError

#: Harmonics of the heading in the calibration-error model (0 = constant per track).
HEADING_HARMONICS = 2


@dataclass(frozen=True)
class Effects:
    """A random-effects design: ``design`` (n, p) rows per sample, ``groups`` (p,) the
    variance group (0..G-1) of each column, ``names`` (G,) the groups' names."""

    design: NDArray
    groups: NDArray
    names: tuple[str, ...]

    def __post_init__(self) -> None:
        H = np.asarray(self.design, float)
        g = np.asarray(self.groups, int)
        if H.ndim != 2 or g.shape != (H.shape[1],):
            raise MappingError(f"effects design {H.shape} does not match {g.shape[0]} column groups")
        if not np.all(np.isfinite(H)):
            raise MappingError("effects design has non-finite entries")
        if g.size and (g.min() < 0 or g.max() >= len(self.names) or np.unique(g).size != len(self.names)):
            raise MappingError("every effects group must have columns, numbered 0..G-1")
        object.__setattr__(self, "design", H)
        object.__setattr__(self, "groups", g)

    @property
    def n_groups(self) -> int:
        """Number of variance groups G."""
        return len(self.names)

    def take(self, idx: ArrayLike) -> Effects:
        """The effects of a subset of samples (same columns)."""
        return Effects(self.design[np.asarray(idx)], self.groups, self.names)


def heading_effects(heading_deg: ArrayLike, track: ArrayLike, harmonics: int = HEADING_HARMONICS) -> Effects:
    """Per-track calibration heading error: columns ``1, cos(m h), sin(m h)``, m = 1..harmonics.

    Parameters
    ----------
    heading_deg : array_like (n,)
        Heading of the craft at each sample (degrees from north; any convention, only
        differences matter).
    track : array_like (n,)
        Track (calibration) id of each sample; each track gets its own coefficients.
    harmonics : int
        Highest heading harmonic (2 covers a first-order affine calibration error).

    Returns
    -------
    Effects
        Groups "constant", "heading_1", ..., one variance each, shared by all tracks.
    """
    h = np.deg2rad(np.asarray(heading_deg, float))
    t = np.asarray(track)
    if h.shape != t.shape or h.ndim != 1:
        raise MappingError("heading_deg and track must be 1-D of one length")
    if not np.all(np.isfinite(h)):
        raise MappingError(f"heading_deg has {int((~np.isfinite(h)).sum())} non-finite value(s)")
    cols, groups = [], []
    for k in np.unique(t):
        m = (t == k).astype(float)
        cols.append(m)
        groups.append(0)
        for j in range(1, harmonics + 1):
            cols += [m * np.cos(j * h), m * np.sin(j * h)]
            groups += [j, j]
    names = ("constant", *(f"heading_{j}" for j in range(1, harmonics + 1)))
    return Effects(np.column_stack(cols), np.asarray(groups, int), names)


def as_effects(effects: Effects | ArrayLike | None, n_samples: int) -> Effects | None:
    """The effects argument of a gridder's ``fit`` as an :class:`Effects` (or None).

    An :class:`Effects` is taken as is; a plain (n, p) design matrix becomes one variance
    group named "effects" (a 1-D array is one column); None or zero columns is no effects.

    Raises
    ------
    MappingError
        When the design does not have one row per sample (or is not finite).
    """
    if effects is None:
        return None
    if not isinstance(effects, Effects):
        H = np.asarray(effects, float)
        if H.ndim == 1:
            H = H[:, None]
        if H.ndim != 2:
            raise MappingError(f"effects must be an Effects or an (n, p) design matrix, got shape {H.shape}")
        effects = Effects(H, np.zeros(H.shape[1], int), ("effects",) if H.shape[1] else ())
    if effects.design.shape[0] != n_samples:
        raise MappingError(f"effects have {effects.design.shape[0]} rows for {n_samples} samples")
    return effects if effects.n_groups else None
