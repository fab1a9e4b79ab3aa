"""Crossover levelling: a least-squares correction per file or per line from the crossovers.

Every sample belongs to units (its file; for the line models also its line) and gets the
correction ``c(s) = sum_j p_j phi_j(s)`` over the coefficients of its units; the levelled value
is ``F - c(s)``. At a crossover of the samples s_a and s_b the levelled values should agree:

    c(s_a) - c(s_b) = F(s_a) - F(s_b) = d          (one equation per crossover)

The models, after GMT x2sys_solve's (Wessel 2010, "Tools for analyzing intersecting tracks: the
x2sys package", Computers & Geosciences 36, 348-354):

=================== ============== ================================================= ===========
model               units          phi(s)                                            x2sys_solve
=================== ============== ================================================= ===========
``files``           file           1                                                 -Ec
``lines``           file + line    1 per file, 1 per line (prior ``line``)           -Ec per line
``drift``           file           1, tau = (t - t_mid) / t_half (t in [-1, 1])      -Ed
``heading``         file           1, cos H, sin H, cos 2H, sin 2H (H the heading)   -Eh
``heading-lines``   file + line    the heading terms, plus 1 per line
``heading-current`` file           the heading terms, plus one per thruster current
=================== ============== ================================================= ===========

The coefficients are the weighted least-squares solution with

* the **gauge** fixed: the file constants have zero mean over each connected group of files
  (files joined by crossovers); levelling cannot see the common level of the survey, which
  stays that of the inputs;
* a **ridge** prior (coefficient / prior std, ``PRIOR_STD_NT``) on every coefficient, so a
  unit with few crossovers (or a heading harmonic its headings cannot separate, e.g. sin 2H on
  lines at 0, 90, 180 and 270 degrees) is well posed and stays near zero;
* **robust** reweighting: crossovers whose residual exceeds ``OUTLIER_SIGMA`` robust standard
  deviations (1.4826 MAD) are dropped and the system solved again (``ROBUST_PASSES`` times).

Samples that lie on no line (turns) get the line terms interpolated in time between the lines
of their file. :func:`level_survey` runs the chain (segmentation,
crossovers, levelling, optional decorrugation) and reports the crossover statistics after
each step; :func:`level` is the least-squares step alone.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from asvsim.errors import LevellingError
from asvsim.processing.crossovers import Crossovers, find_crossovers

#: The levelling models (module doc) and "none".
MODELS = ("files", "lines", "drift", "heading", "heading-lines", "heading-current")
LEVELS = ("none", *MODELS)
#: What the commands offer: the levels and "auto" (:func:`choose_model`), their default.
CHOICES = ("auto", *LEVELS)
DEFAULT = "auto"


#: Crossovers ``auto`` asks for per free coefficient of a model (the coefficients per file times
#: the files, less the gauge): below that the model fits the crossovers' noise (one crossover
#: between two files would be "levelled" to 0 nT by any model with a heading term).
MIN_CROSSOVERS_PER_COEFFICIENT = 2
#: Coefficients per file of the models ``auto`` chooses from (heading-current adds one per
#: thruster current), and the simpler model it falls back to.
AUTO_COEFFICIENTS = {"heading-current": 5, "heading": 5, "files": 1}
AUTO_FALLBACK = {"heading-current": "heading", "heading": "files", "files": "none"}


def choose_model(
    level: str, has_currents: bool, n_crossovers: int | None = None, n_files: int = 1, n_currents: int = 2
) -> str:
    """The model ``auto`` stands for: heading-current with thruster currents, else heading
    (the measurement of docs/processing.md), stepping down to files, then none, while the
    crossovers are fewer than :data:`MIN_CROSSOVERS_PER_COEFFICIENT` per free coefficient
    (when ``n_crossovers`` is given); any other level unchanged (an explicit choice is kept)."""
    if level != "auto":
        return level
    model = "heading-current" if has_currents else "heading"
    if n_crossovers is None:
        return model
    while model != "none":
        k = AUTO_COEFFICIENTS[model] + (n_currents if model == "heading-current" else 0)
        if n_crossovers >= MIN_CROSSOVERS_PER_COEFFICIENT * (k * n_files - 1):
            return model
        model = AUTO_FALLBACK[model]
    return model


#: Prior standard deviation of each coefficient (nT): weak against crossover noise of a nT,
#: strong enough to pin what no crossover sees. Constants: any plausible calibration offset;
#: drift over a file and heading harmonics: tens of nT at most for a calibrated fluxgate.
#: Thruster-current terms: nT per A (a calibration's current coefficients are of order 1 nT/A).
#: Line constants on top of their file's model: a few nT (what a file's model leaves on a line).
PRIOR_STD_NT = {"constant": 1000.0, "drift": 100.0, "harmonic": 50.0, "current": 10.0, "line": 10.0}
#: Robust reweighting: residual cut (robust standard deviations) and number of passes.
OUTLIER_SIGMA = 4.0
ROBUST_PASSES = 2
#: Robust standard deviation of a normal sample: 1.4826 x median absolute deviation.
MAD_TO_STD = 1.4826
#: Weight of the gauge rows relative to the data (a soft equality constraint).
GAUGE_WEIGHT = 1e6


def robust_std(x: ArrayLike) -> float:
    """``MAD_TO_STD`` x median absolute deviation from the median (0 for no values)."""
    x = np.asarray(x, float)
    if x.size == 0:
        return 0.0
    return float(MAD_TO_STD * np.median(np.abs(x - np.median(x))))


@dataclass(frozen=True)
class _Block:
    """One group of coefficients: ``basis`` (n, P) times the coefficients of the sample's unit."""

    unit_name: str
    unit: NDArray
    terms: list
    basis: NDArray
    prior: list


HEADING_TERMS = ["constant_nT", "cos_h_nT", "sin_h_nT", "cos_2h_nT", "sin_2h_nT"]


def _blocks(
    model: str,
    file_index: NDArray,
    line_id: NDArray | None,
    time_s: NDArray | None,
    heading_deg: NDArray | None,
    currents_A: NDArray | None,
) -> list[_Block]:
    """The coefficient blocks of a model (module doc)."""
    n = file_index.size
    one = np.ones((n, 1))
    const = PRIOR_STD_NT["constant"]
    if model == "files":
        return [_Block("file", file_index, ["constant_nT"], one, [const])]
    if model == "lines":
        if line_id is None:
            raise LevellingError("the lines model needs line_id")
        return [
            _Block("file", file_index, ["constant_nT"], one, [const]),
            _Block("line", line_id, ["line_constant_nT"], one, [PRIOR_STD_NT["line"]]),
        ]
    if model == "drift":
        if time_s is None:
            raise LevellingError("the drift model needs time_s")
        tau = np.zeros(n)
        for u in np.unique(file_index):
            m = file_index == u
            lo, hi = time_s[m].min(), time_s[m].max()
            half = 0.5 * (hi - lo)
            tau[m] = (time_s[m] - 0.5 * (lo + hi)) / half if half > 0 else 0.0
        basis = np.column_stack([one, tau])
        return [
            _Block("file", file_index, ["constant_nT", "drift_nT"], basis, [const, PRIOR_STD_NT["drift"]])
        ]
    if heading_deg is None:
        raise LevellingError("the heading model needs a heading (yaw_deg or the course over ground)")
    h = np.deg2rad(heading_deg)
    cols = [one[:, 0], np.cos(h), np.sin(h), np.cos(2 * h), np.sin(2 * h)]
    prior = [const] + [PRIOR_STD_NT["harmonic"]] * 4
    terms = list(HEADING_TERMS)
    if model == "heading-current":
        if currents_A is None:
            raise LevellingError("the heading-current model needs thruster currents (current_*_A columns)")
        cols += list(currents_A.T)
        prior += [PRIOR_STD_NT["current"]] * currents_A.shape[1]
        terms += [f"current_{j}_nT_per_A" for j in range(currents_A.shape[1])]
    blocks = [_Block("file", file_index, terms, np.column_stack(cols), prior)]
    if model == "heading-lines":
        if line_id is None:
            raise LevellingError("the heading-lines model needs line_id")
        blocks.append(_Block("line", line_id, ["line_constant_nT"], one, [PRIOR_STD_NT["line"]]))
    return blocks


def _components(n_units: int, ua: NDArray, ub: NDArray) -> NDArray:
    parent = np.arange(n_units)

    def find(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for a, b in zip(ua, ub, strict=False):
        ra, rb = find(int(a)), find(int(b))
        if ra != rb:
            parent[rb] = ra
    return np.array([find(i) for i in range(n_units)])


@dataclass
class Levelling:
    """A solved levelling.

    Attributes
    ----------
    model : one of :data:`MODELS`.
    coefficients : list of dict, one per coefficient block: ``unit`` ("file" or "line"),
        ``terms`` and ``values`` (one record per unit: its id and each term's coefficient, nT).
    correction_nT : (n,) per-sample correction; levelled = values - correction.
    crossovers_used : (m,) bool, the crossovers kept by the robust passes.
    before, after : crossover statistics (:meth:`Crossovers.statistics`) before and after.
    """

    model: str
    coefficients: list
    correction_nT: NDArray
    crossovers_used: NDArray
    before: dict
    after: dict

    @property
    def rms_before_nT(self) -> float:
        return self.before["rms_nT"]

    @property
    def rms_after_nT(self) -> float:
        return self.after["rms_nT"]

    def coefficient_array(self, block: int = 0) -> NDArray:
        """(U, P) coefficients of one block, rows in unit order."""
        b = self.coefficients[block]
        return np.array([[rec[t] for t in b["terms"]] for rec in b["values"]])

    def to_dict(self) -> dict:
        """JSON-safe summary (what levelling.json records for this step)."""
        return {
            "model": self.model,
            "coefficients": self.coefficients,
            "crossovers_used": int(self.crossovers_used.sum()),
            "before": self.before,
            "after": self.after,
        }


def level(
    values: ArrayLike,
    crossovers: Crossovers,
    model: str,
    file_index: ArrayLike,
    line_id: ArrayLike | None = None,
    time_s: ArrayLike | None = None,
    heading_deg: ArrayLike | None = None,
    currents_A: ArrayLike | None = None,
) -> Levelling:
    """Solve one levelling model from the crossovers (module doc).

    Parameters
    ----------
    values : (n,) the quantity levelled (F_nT or an anomaly, nT), merged samples in time order
        within each file.
    crossovers : Crossovers found on these samples (:func:`find_crossovers`).
    model : one of :data:`MODELS`.
    file_index : (n,) file of each sample (0..K-1).
    line_id : (n,) line id (-1 on turns), needed by "lines" and "heading-lines".
    time_s : (n,) sample time (s), needed by "drift" (and for the turns of the line models).
    heading_deg : (n,) heading, clockwise from north (degrees), needed by the heading models.
    currents_A : (n, q) thruster currents (A), needed by "heading-current".

    Returns
    -------
    Levelling
    """
    if model not in MODELS:
        raise LevellingError(f"levelling model {model!r} unknown; allowed: {', '.join(MODELS)}")
    v = np.asarray(values, float)
    n = v.size
    f = np.asarray(file_index).astype(int)
    lid = None if line_id is None else np.asarray(line_id).astype(int)
    t = None if time_s is None else np.asarray(time_s, float)
    h = None if heading_deg is None else np.asarray(heading_deg, float)
    cur = None if currents_A is None else np.asarray(currents_A, float).reshape(n, -1)
    for name, a in (("file_index", f), ("line_id", lid), ("time_s", t), ("heading_deg", h)):
        if a is not None and a.shape != (n,):
            raise LevellingError(f"{name} must have one value per sample ({n}), got shape {a.shape}")
    blocks = _blocks(model, f, lid, t, h, cur)
    # the sample design matrix G (n, total coefficients): correction = G @ x
    cols, priors, layout, file_const = [], [], [], None
    start = 0
    for b in blocks:
        ids = np.unique(b.unit[b.unit >= 0])
        row = np.searchsorted(ids, b.unit)
        P = b.basis.shape[1]
        Gb = np.zeros((n, ids.size * P))
        on = b.unit >= 0
        for j in range(P):
            Gb[np.flatnonzero(on), row[on] * P + j] = b.basis[on, j]
        if b.unit_name == "file" and file_const is None:
            file_const = (start, ids, P)
        cols.append(Gb)
        priors += list(np.tile(b.prior, ids.size))
        layout.append((b, ids, start))
        start += ids.size * P
    G = np.hstack(cols)
    before = crossovers.statistics(v)
    x = np.zeros(G.shape[1])
    used = np.ones(crossovers.count, bool)
    if crossovers.count:
        na = np.round(crossovers.index_a).astype(int).clip(0, n - 1)
        nb = np.round(crossovers.index_b).astype(int).clip(0, n - 1)
        A = G[na] - G[nb]
        d = crossovers.differences(v)
        # gauge: zero mean of the file constants over each group of files joined by crossovers
        s0, fids, P0 = file_const
        fa, fb = np.searchsorted(fids, f[na]), np.searchsorted(fids, f[nb])
        comp = _components(fids.size, fa, fb)
        gauge = np.zeros((np.unique(comp).size, G.shape[1]))
        for k, c in enumerate(np.unique(comp)):
            gauge[k, s0 + np.flatnonzero(comp == c) * P0] = 1.0
        ridge = np.diag(1.0 / np.asarray(priors))
        sigma = max(robust_std(d), 1e-6)
        for _ in range(ROBUST_PASSES + 1):
            M = np.vstack([A[used] / sigma, ridge, GAUGE_WEIGHT * gauge])
            y = np.concatenate([d[used] / sigma, np.zeros(ridge.shape[0] + gauge.shape[0])])
            x = np.linalg.lstsq(M, y, rcond=None)[0]
            res = d - A @ x
            sigma = max(robust_std(res[used]), 1e-6)
            new_used = np.abs(res - np.median(res[used])) <= OUTLIER_SIGMA * sigma
            if np.array_equal(new_used, used):
                break
            used = new_used
    corr = np.zeros(n)
    coefficients = []
    for (b, ids, s), Gb in zip(layout, cols, strict=True):
        xb = x[s : s + Gb.shape[1]]
        part = Gb @ xb
        if b.unit_name == "line":
            part = _fill_turns(part, b.unit >= 0, f, t)
        corr += part
        P = b.basis.shape[1]
        values_b = [
            {b.unit_name: int(u), **{term: float(xb[k * P + j]) for j, term in enumerate(b.terms)}}
            for k, u in enumerate(ids)
        ]
        coefficients.append({"unit": b.unit_name, "terms": list(b.terms), "values": values_b})
    after = crossovers.statistics(v - corr)
    return Levelling(model, coefficients, corr, used, before, after)


def _fill_turns(corr: NDArray, on: NDArray, file_index: NDArray, time_s: NDArray | None) -> NDArray:
    """Corrections of samples on no line: linear in time (or sample order) between the lines of
    their file, constant beyond the first and last line."""
    out = corr.copy()
    x = np.arange(corr.size, dtype=float) if time_s is None else time_s
    for k in np.unique(file_index):
        m = file_index == k
        known = m & on
        if known.any():
            out[m & ~on] = np.interp(x[m & ~on], x[known], corr[known])
    return out


@dataclass
class LevellingReport:
    """The levelling chain's result (:func:`level_survey`).

    Attributes
    ----------
    F_levelled_nT : (n,) the levelled values.
    correction_nT : (n,) values - F_levelled_nT (levelling plus decorrugation).
    lines : the segmentation columns used (line_id, is_tie, segment, course_deg).
    crossovers : the Crossovers found.
    steps : one record per step ("input", the model, "decorrugation"), each with the
        crossover statistics after it (``rms_nT``, ...).
    levelling : the Levelling of the model (None for "none").
    decorrugation : its summary dict (None when not run).
    checked : (n,) bool, False on the samples of lines that no crossover reaches (their
        correction is their file model's extrapolation; a per-line model leaves them as they were).
    model : the levelling model used ("auto" resolved).
    """

    F_levelled_nT: NDArray
    correction_nT: NDArray
    lines: dict
    crossovers: Crossovers
    steps: list = field(default_factory=list)
    levelling: Levelling | None = None
    decorrugation: dict | None = None
    checked: NDArray | None = None
    model: str = "none"

    def to_dict(self) -> dict:
        """What ``levelling.json`` holds."""
        return {
            "model": self.levelling.model if self.levelling else "none",
            "crossovers": self.crossovers.count,
            "crossover_rms_nT": [{"step": s["step"], "rms_nT": s["rms_nT"]} for s in self.steps],
            "steps": self.steps,
            "levelling": self.levelling.to_dict() if self.levelling else None,
            "decorrugation": self.decorrugation,
            "n_lines": int(np.unique(self.lines["line_id"][self.lines["line_id"] >= 0]).size),
            "n_ties": int(np.unique(self.lines["line_id"][self.lines["is_tie"] == 1]).size),
            "unchecked_lines": self.unchecked_lines(),
        }

    def unchecked_lines(self) -> list:
        """Ids of the lines no crossover reaches."""
        lid = np.asarray(self.lines["line_id"])
        return sorted(int(k) for k in np.unique(lid[~self.checked]))


def level_survey(
    xy: ArrayLike,
    values: ArrayLike,
    file_index: ArrayLike,
    model: str = "heading",
    time_s: ArrayLike | None = None,
    heading_deg: ArrayLike | None = None,
    lines: dict | None = None,
    currents_A: ArrayLike | None = None,
    decorrugate: bool = False,
    decorrugation_options: dict | None = None,
) -> LevellingReport:
    """The levelling chain on merged samples: lines, crossovers, the model, decorrugation.

    Parameters
    ----------
    xy : (n, 2) easting_m, northing_m (UTM, metres) of the merged samples, in time order
        within each file.
    values : (n,) the quantity to level (nT).
    file_index : (n,) file of each sample.
    model : one of :data:`LEVELS`, or "auto" (:func:`choose_model`, once the crossovers are
        counted; the report's ``model`` names the one used).
    time_s, heading_deg : (n,) optional time (s) and heading (degrees from north; the course
        over ground of the segmentation stands in when None).
    currents_A : (n, q) array, optional
        Thruster currents (A), for the "heading-current" model.
    lines : dict, optional
        Segmentation columns (:func:`asvsim.processing.lines.segment_lines` of these samples
        with ``group=file_index``); computed when None.
    decorrugate : bool
        Also run :func:`asvsim.processing.decorrugation.decorrugate` after the model.
    decorrugation_options : dict, optional
        Keyword arguments of :func:`~asvsim.processing.decorrugation.decorrugate`.

    Returns
    -------
    LevellingReport
        With ``steps`` giving the crossover statistics of the input and after each step.
    """
    from asvsim.processing.lines import segment_lines

    if model not in LEVELS and model != "auto":
        raise LevellingError(f"level {model!r} unknown; allowed: auto, {', '.join(LEVELS)}")
    xy = np.asarray(xy, float)
    v = np.asarray(values, float)
    f = np.asarray(file_index).astype(int)
    if lines is None:
        lines = segment_lines(xy, group=f, time_s=time_s)
    lid = np.asarray(lines["line_id"]).astype(int)
    if heading_deg is None:
        heading_deg = lines["course_deg"]
    x = find_crossovers(xy, lid)
    if model == "auto":  # resolved now that the crossovers are known
        q = 0 if currents_A is None else np.asarray(currents_A).reshape(len(v), -1).shape[1]
        model = choose_model(model, q > 0, x.count, len(np.unique(f)), q)
    steps = [{"step": "input", **dict(x.statistics(v))}]
    corr = np.zeros(v.size)
    lev = None
    if model != "none":
        lev = level(v, x, model, f, lid, time_s, heading_deg, currents_A)
        corr = lev.correction_nT.copy()
        steps.append({"step": model, **dict(lev.after)})
    dec = None
    if decorrugate:
        from asvsim.processing.decorrugation import decorrugate as _decorrugate

        d = _decorrugate(xy, v - corr, lines, **(decorrugation_options or {}))
        corr = corr + d.correction_nT
        dec = d.to_dict()
        steps.append({"step": "decorrugation", **dict(x.statistics(v - corr))})
    crossed = np.unique(np.concatenate([x.line_a, x.line_b]).astype(int))
    checked = (lid < 0) | np.isin(lid, crossed)
    return LevellingReport(v - corr, corr, lines, x, steps, lev, dec, checked, model)
