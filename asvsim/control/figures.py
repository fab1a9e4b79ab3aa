"""Figures of the heading design (matplotlib, imported only when a figure is drawn).

Nothing here selects a backend: a figure is a :class:`matplotlib.figure.Figure` (or the
caller's axes), saved as PNG only when a path is given.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from asvsim.figure import new_figure, save_figure

if TYPE_CHECKING:
    from asvsim.control.analysis import Analysis

FIG_DPI = 110


def analysis_figure(analysis: Analysis, path: str | Path | None = None, title: str = "", ax=None):
    """Predicted (Nomoto + PD) against simulated (nonlinear 3-DOF) heading step.

    Parameters
    ----------
    analysis : Analysis
        From :func:`asvsim.control.analysis.analyse`.
    path : path, optional
        When given, the figure is written there as PNG (atomically).
    title : str
        Title of the heading panel (default: the margins and bandwidth).
    ax : pair of matplotlib Axes, optional
        (heading panel, yaw-moment panel) to draw on; default: a new figure of two panels.

    Returns
    -------
    matplotlib.figure.Figure
    """
    if ax is None:
        fig = new_figure(figsize=(8, 6))
        a1, a2 = fig.subplots(2, 1, sharex=True)
    else:
        a1, a2 = ax
        fig = a1.figure
    a1.plot(
        analysis.predicted_t_s, analysis.predicted_psi_deg, label="predicted (Nomoto + PD, python-control)"
    )
    if analysis.simulated_psi_deg is not None:
        a1.plot(analysis.simulated_t_s, analysis.simulated_psi_deg, "--", label="simulated (3-DOF nonlinear)")
        a2.plot(analysis.simulated_t_s, analysis.simulated_moment_Nm, color="C1")
    a1.axhline(analysis.step_deg, color="0.6", lw=0.8)
    a1.set_ylabel("heading [deg]")
    a1.set_title(
        title
        or f"heading step {analysis.step_deg:g} deg: GM {analysis.gain_margin_dB:.1f} dB, "
        f"PM {analysis.phase_margin_deg:.1f} deg, bandwidth {analysis.bandwidth_radps:.2f} rad/s"
    )
    a1.legend(fontsize=8)
    a2.set_ylabel("yaw moment command [N m]")
    a2.set_xlabel("time [s]")
    for a in (a1, a2):
        a.grid(alpha=0.3)
    if path is not None:
        save_figure(fig, path, dpi=FIG_DPI)
    return fig
