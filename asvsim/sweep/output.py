"""sweep.csv and sweep.json: rows as text, atomic rewrites, and the finished rows a rerun keeps."""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

from asvsim.errors import SweepError
from asvsim.io import atomic_open
from asvsim.sweep.missions import metric_names
from asvsim.sweep.plan import SEED_COLUMN, Run, SweepPlan

SWEEP_CSV = "sweep.csv"
MANIFEST = "sweep.json"


def read_rows(path: Path) -> tuple[list[str], list[dict[str, str]]]:
    """Header and rows (text) of an existing sweep.csv."""
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        return list(reader.fieldnames or []), list(reader)


def write_rows(path: Path, columns: list[str], rows: list[dict[str, str]]) -> None:
    """Write sweep.csv atomically."""
    with atomic_open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=columns, lineterminator="\n")
        w.writeheader()
        w.writerows(rows)


def row_text(plan: SweepPlan, run: Run, result: dict[str, Any]) -> dict[str, str]:
    """The sweep.csv row of ``run`` with ``result`` (metrics by repr, so rows round-trip)."""
    row = dict(zip(plan.keys, plan.labels[run.point], strict=True))
    row[SEED_COLUMN] = str(run.seed)
    for name in metric_names():
        v = result.get(name, "" if name == "navigation" else float("nan"))
        row[name] = repr(float(v)) if isinstance(v, float) else str(v)
    row["completed"] = "true" if result.get("completed") else "false"
    row["error"] = result.get("error", "")
    return row


def existing_rows(plan: SweepPlan, out: Path, navigation: str) -> dict[tuple[str, ...], dict[str, str]]:
    """Finished rows already in ``out`` (SweepError when it holds another sweep)."""
    csv_path, man_path = out / SWEEP_CSV, out / MANIFEST
    if not csv_path.exists():
        return {}
    if man_path.exists():
        man = json.loads(man_path.read_text())
        if man.get("scenario_sha256") != plan.fingerprint():
            raise SweepError(
                f"{out}: holds a sweep of a different scenario ({man.get('scenario')}); "
                "use another --out or remove it"
            )
        if man.get("navigation", navigation) != navigation:
            raise SweepError(
                f"{out}: holds a sweep run with --navigation {man.get('navigation')}; "
                "use the same mode, another --out, or remove it"
            )
    cols, rows = read_rows(csv_path)
    if cols != plan.columns:
        raise SweepError(
            f"{csv_path}: columns {cols[: len(plan.keys)]} differ from this sweep's "
            f"{list(plan.keys)}; use another --out"
        )
    return {(*(r[k] for k in plan.keys), r[SEED_COLUMN]): r for r in rows}
