"""The summary figure of a sweep (matplotlib, imported when drawn: :mod:`asvsim.figure`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from asvsim.figure import new_figure, save_figure
from asvsim.sweep.plan import SEED_COLUMN, SweepPlan

SUMMARY_FIGURE = "figures/sweep_summary.png"
SUMMARY_METRICS = ("cross_track_rmse_m", "heading_rmse_deg", "energy_Wh")


def summary_figure(plan: SweepPlan, rows: list[dict[str, str]], path: Path) -> Path:
    """Mean and spread over seeds of the main metrics against each swept parameter."""
    ok = [r for r in rows if not r["error"]]
    keys = list(plan.keys) or [SEED_COLUMN]
    fig = new_figure(figsize=(4.2 * len(keys), 2.6 * len(SUMMARY_METRICS)))
    axes = fig.subplots(len(SUMMARY_METRICS), len(keys), squeeze=False)
    for j, key in enumerate(keys):
        values = list(dict.fromkeys(r[key] for r in rows))
        numeric = all(_is_number(v) for v in values)
        xs = [float(v) for v in values] if numeric else list(range(len(values)))
        for i, metric in enumerate(SUMMARY_METRICS):
            ax = axes[i, j]
            for x, v in zip(xs, values, strict=True):
                y = np.array([float(r[metric]) for r in ok if r[key] == v])
                y = y[np.isfinite(y)]
                if y.size:
                    ax.scatter(np.full(y.size, x), y, s=8, color="0.6", zorder=1)
                    ax.errorbar(x, y.mean(), yerr=y.std(), fmt="o", color="C0", capsize=3, zorder=2)
                n_bad = sum(1 for r in rows if r[key] == v and r["error"])
                if n_bad:  # failed runs: marked on the axis, they have no metric
                    ax.plot([x], [0.02], "x", color="C3", transform=ax.get_xaxis_transform(), clip_on=False)
                    ax.annotate(
                        f"{n_bad} failed",
                        (x, 0.06),
                        xycoords=("data", "axes fraction"),
                        color="C3",
                        fontsize=7,
                        ha="center",
                    )
            if not numeric:
                ax.set_xticks(xs, values, rotation=30, fontsize=8)
            ax.set_ylabel(metric, fontsize=8)
            ax.grid(alpha=0.3)
            if i == len(SUMMARY_METRICS) - 1:
                ax.set_xlabel(key)
    n_fail = len(rows) - len(ok)
    fig.suptitle(
        f"{plan.base.name}: {len(rows)} runs ({n_fail} failed); mean +- std over seeds, "
        "marginal over the other keys",
        fontsize=9,
    )
    return save_figure(fig, path)


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True
