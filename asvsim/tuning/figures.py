"""Figures of a tuning result (matplotlib, imported when drawn: :mod:`asvsim.figure`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from asvsim.figure import new_figure, save_figure
from asvsim.sweep.missions import mission_metrics
from asvsim.tuning.objective import INVALID_OBJECTIVE, simulate_candidates
from asvsim.tuning.search import TuningResult


def tuning_figures(result: TuningResult, fig_dir: Path) -> list[Path]:
    """objective_vs_parameters.png, tracks_before_after.png and heading_design.png."""
    import matplotlib.ticker

    from asvsim.control.analysis import analyse
    from asvsim.control.figures import analysis_figure

    space, hist = result.space, result.history
    n = len(space)
    fig = new_figure(figsize=(3.3 * n, 3.2))
    axes = fig.subplots(1, n, squeeze=False)
    obj = np.array([e.objective for e in hist])
    finite = obj < INVALID_OBJECTIVE
    for ax, p in zip(axes[0], space, strict=True):
        x = np.array([e.params[p.key] for e in hist])
        ax.scatter(x[finite], obj[finite], c=np.arange(len(hist))[finite], cmap="viridis", s=12)
        marks = (
            ("default", result.default_params, "s"),
            ("designed", result.designed_params, "^"),
            ("tuned", result.tuned_params, "*"),
        )
        for lbl, params, marker in marks:
            val = {
                "default": result.default_objective,
                "designed": result.designed_objective,
                "tuned": result.tuned_objective,
            }[lbl]
            ax.scatter([params[p.key]], [val], marker=marker, s=70, edgecolor="k", label=lbl, zorder=3)
        ax.set_xscale("log")
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.set_xlabel(p.key, fontsize=8)
        ax.grid(alpha=0.3)
    axes[0, 0].set_ylabel(f"{result.objective} (mean of {len(result.seeds)} seeds)")
    axes[0, 0].legend(fontsize=7)
    fig.suptitle("every evaluation (colour: order)", fontsize=9)
    paths = [save_figure(fig, fig_dir / "objective_vs_parameters.png")]
    sc = result.scenario
    settings = [result.default_params, result.designed_params, result.tuned_params]
    runs = [
        (tr, [mission_metrics(t) for t in tr])
        for tr in simulate_candidates(sc, result.seeds[:1], settings, result.evaluator.navigation)
    ]
    fig = new_figure(figsize=(13, 5.5))
    a1, a2 = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1, 1.3]})
    wp = runs[0][0][0].waypoints
    a1.plot(wp[:, 1], wp[:, 0], "o--", color="0.55", ms=3, lw=1, label="plan")
    for (tracks, metrics), lbl in zip(runs, ("default", "designed", "tuned"), strict=True):
        c = tracks[0].columns
        m = metrics[0].get("cross_track_rmse_m", float("nan"))
        a1.plot(c["east"], c["north"], lw=1, label=f"{lbl} (cross-track RMSE {m:.2f} m)")
        a2.plot(c["t"], c["cross_track"], lw=0.8, label=lbl)
    a1.set_aspect("equal", adjustable="datalim")
    a1.set_xlabel("east [m]")
    a1.set_ylabel("north [m]")
    a1.legend(fontsize=7)
    a2.set_xlabel("time [s]")
    a2.set_ylabel("cross-track error [m]")
    a2.legend(fontsize=7)
    for a in (a1, a2):
        a.grid(alpha=0.3)
    fig.suptitle(f"{sc.name}, seed {result.seeds[0]}: before and after tuning", fontsize=9)
    paths.append(save_figure(fig, fig_dir / "tracks_before_after.png"))
    an = analyse(
        result.nomoto,
        result.gains.heading_gains(),
        sc.vessel_params(),
        control_cfg=sc.cfg["control"],
        control_period_s=sc.cfg["scenario"]["dt_s"],
    )
    analysis_figure(an, fig_dir / "heading_design.png")
    paths.append(fig_dir / "heading_design.png")
    return paths
