"""The two matplotlib helpers every figure module uses: a new Figure and an atomic PNG save.

Figures are :class:`matplotlib.figure.Figure` objects made without pyplot, so drawing needs no
backend switch (``matplotlib.use`` is never called), keeps no global state and works headless
or in a notebook alike. matplotlib is imported when a figure is made, not when this module is.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from asvsim.io import atomic_path

#: Resolution of saved PNG figures, dots per inch.
DPI = 110


def new_figure(**kwargs: Any):
    """A new matplotlib Figure, not registered with pyplot (``kwargs``: figsize, ...)."""
    from matplotlib.figure import Figure

    return Figure(**kwargs)


def save_figure(fig, path: str | Path, dpi: int = DPI, tight: bool = True) -> Path:
    """Save ``fig`` as PNG at ``path`` atomically (parent folders created); a pyplot figure is
    closed afterwards so it does not accumulate."""
    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi, format="png", bbox_inches="tight" if tight else None)
    if getattr(fig, "number", None) is not None:
        import matplotlib.pyplot as plt

        plt.close(fig)
    return path
