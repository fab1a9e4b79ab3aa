"""Writing a tuning result: tuned.toml, tuning.csv, summary.json and the figures."""

from __future__ import annotations

import csv
from pathlib import Path

from asvsim.io import atomic_open, write_json
from asvsim.tuning.figures import tuning_figures
from asvsim.tuning.search import TuningResult


def write_tuning(result: TuningResult, out_dir: str | Path, figures: bool = True) -> list[Path]:
    """Write tuned.toml, tuning.csv, summary.json and the figures into ``out_dir``.

    Returns
    -------
    list of Path
        The files written.
    """
    out = Path(out_dir)
    with atomic_open(out / "tuned.toml", "w") as f:
        f.write(
            f"# tuned by asvsim tune: objective {result.objective} = {result.tuned_objective:.6g} "
            f"(default {result.default_objective:.6g}), mean over seeds {result.seeds}\n"
        )
        f.write(result.tuned_scenario().to_toml())
    keys = [p.key for p in result.space]
    metric_cols = sorted({k for e in result.history for k in e.metrics})
    with atomic_open(out / "tuning.csv", "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(["evaluation", "label", *keys, "objective", *metric_cols])
        for e in result.history:
            w.writerow(
                [
                    e.index,
                    e.label,
                    *(repr(float(e.params[k])) for k in keys),
                    repr(float(e.objective)),
                    *(repr(float(e.metrics.get(c, float("nan")))) for c in metric_cols),
                ]
            )
    write_json(out / "summary.json", result.summary())
    paths = [out / "tuned.toml", out / "tuning.csv", out / "summary.json"]
    if figures:
        paths += tuning_figures(result, out / "figures")
    return paths
