"""The calibration benchmark matrix (run by ``benchmarks/calibration_matrix.py``; its docstring
describes the cases, the floors and the targets).

Modules: :mod:`.cases` (case definitions and the surveys that realise them), :mod:`.floors`
(the error a perfect calibration keeps), :mod:`.runner` (every method on every case),
:mod:`.targets` (the issue-4 targets), :mod:`.tables` (Markdown, CSV and printed tables).
"""

from __future__ import annotations

import sys
from pathlib import Path

#: The repository root (scenarios/, benchmarks/results/), put on sys.path for ``asvsim``.
ROOT = Path(__file__).resolve().parents[2]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))
