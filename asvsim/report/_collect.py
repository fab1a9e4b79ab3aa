"""Reading the folders a report is made of: runs (with their calibrations) and maps.

A run folder is what ``asvsim run`` writes, optionally with ``calibration/<method>/``
sub-folders as ``asvsim calibrate`` writes them (``refused.json`` where a method refused the
log); a map folder is what ``asvsim map`` writes. Every problem is one ReportError line.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path

from asvsim.errors import ReportError


@dataclass
class RunEntry:
    """One run folder and what was found in it."""

    name: str
    path: Path
    metrics: dict
    calibrations: dict = field(default_factory=dict)  # method -> (calibration.json, metrics.json or {}, path)
    refused: dict = field(default_factory=dict)  # method -> the reason the method refused the log


def read_json(path: Path) -> dict:
    """The JSON object in ``path`` ({} when absent); ReportError, one line, when it is not one."""
    if not path.is_file():
        return {}
    try:
        data = json.loads(path.read_bytes().decode("utf-8"))
    except UnicodeDecodeError:
        raise ReportError(f"{path}: not UTF-8 text (binary data?), expected JSON") from None
    except json.JSONDecodeError as exc:
        raise ReportError(f"{path}: line {exc.lineno}: not valid JSON ({exc.msg})") from None
    if not isinstance(data, dict):
        raise ReportError(f"{path}: expected a JSON object, found a {type(data).__name__}")
    return data


def _folder(d: str | os.PathLike, kind: str) -> Path:
    p = Path(d)
    if not p.exists():
        raise ReportError(f"{p}: no such folder; pass folders written by asvsim {kind}")
    if not p.is_dir():
        raise ReportError(f"{p}: is a file, expected a folder written by asvsim {kind}")
    return p


def collect(run_dirs: list[str | os.PathLike]) -> list[RunEntry]:
    """Read every run folder (ReportError for one that is not an ``asvsim run`` output)."""
    runs = []
    for d in run_dirs:
        p = _folder(d, "run")
        if not (p / "metrics.json").is_file():
            raise ReportError(f"{p}: not a run folder (no metrics.json); pass folders written by asvsim run")
        entry = RunEntry(p.name, p, read_json(p / "metrics.json"))
        cal_root = p / "calibration"
        if cal_root.is_dir():
            for m in sorted(cal_root.iterdir()):
                if (m / "calibration.json").is_file():
                    entry.calibrations[m.name] = (
                        read_json(m / "calibration.json"),
                        read_json(m / "metrics.json"),
                        m,
                    )
                elif (m / "refused.json").is_file():
                    entry.refused[m.name] = str(read_json(m / "refused.json").get("reason", "refused"))
        runs.append(entry)
    return runs


def collect_maps(map_dirs: list[str | os.PathLike]) -> list[Path]:
    """The map folders, checked (ReportError for one that is not an ``asvsim map`` output)."""
    maps = [_folder(m, "map") for m in map_dirs]
    for m in maps:
        if not (m / "map_metrics.json").is_file():
            raise ReportError(
                f"{m}: not a map folder (no map_metrics.json); pass folders written by asvsim map"
            )
        read_json(m / "map_metrics.json")  # a corrupt file is named now, not as a traceback later
    return maps


def collect_qc(qc_dirs: list[str | os.PathLike]) -> list[tuple[str, dict]]:
    """(folder name, qc.json) of each folder written by ``asvsim qc`` (ReportError else)."""
    out = []
    for d in qc_dirs:
        p = _folder(d, "qc")
        if not (p / "qc.json").is_file():
            raise ReportError(f"{p}: not a QC folder (no qc.json); pass folders written by asvsim qc")
        out.append((p.name, read_json(p / "qc.json")))
    return out
