"""Rendering of the environments into numpy rasters (no matplotlib on the rgb_array path).

Maps are drawn north up (row 0 of the image is the northern edge), east to the right,
``PIXELS_PER_CELL`` pixels per map cell, with a blue-white-red colour scale; the vessel
track is drawn as dark pixels and the vessel as a disc with a heading tick. The human mode
shows the same raster in a matplotlib window when an interactive backend is available; on a
headless machine (Agg backend) it draws into an off-screen figure and shows nothing.
"""

from __future__ import annotations

import math

import numpy as np

PIXELS_PER_CELL = 6
PANEL_GAP_PX = 4
TRACK_RGB = (20, 20, 20)
VESSEL_RGB = (0, 160, 0)
LAND_RGB = (150, 120, 80)
WAYPOINT_RGB = (200, 0, 200)
BACKGROUND_RGB = (255, 255, 255)
VESSEL_RADIUS_PX = 3
HEADING_TICK_PX = 8


def colorize(values: np.ndarray, vmin: float, vmax: float) -> np.ndarray:
    """(ny, nx) values -> (ny, nx, 3) uint8 on a blue-white-red scale over [vmin, vmax]."""
    t = np.clip((values - vmin) / max(vmax - vmin, 1e-12), 0.0, 1.0) * 2.0 - 1.0
    r = np.where(t < 0, 1.0 + t, 1.0)
    b = np.where(t > 0, 1.0 - t, 1.0)
    g = 1.0 - np.abs(t)
    return (np.stack([r, g, b], axis=-1) * 255).astype(np.uint8)


def to_image(cells_rgb: np.ndarray, px: int = PIXELS_PER_CELL) -> np.ndarray:
    """Upscale a (ny, nx, 3) cell image by ``px`` and flip it so north is up."""
    return np.repeat(np.repeat(cells_rgb[::-1], px, axis=0), px, axis=1)


def _to_px(points_m: np.ndarray, ny: int, cell_m: float, px: int) -> np.ndarray:
    """(north, east) metres -> (row, col) pixels of a north-up panel."""
    scale = px / cell_m
    return np.column_stack([ny * px - 1 - points_m[:, 0] * scale, points_m[:, 1] * scale])


def draw_polyline(img: np.ndarray, pts_px: np.ndarray, rgb: tuple[int, int, int]) -> None:
    """Draw straight segments between consecutive (row, col) points, in place (clipped)."""
    h, w = img.shape[:2]
    for a, b in zip(pts_px[:-1], pts_px[1:], strict=False):
        n = int(max(abs(b[0] - a[0]), abs(b[1] - a[1]))) + 1
        rr = np.linspace(a[0], b[0], n).round().astype(int)
        cc = np.linspace(a[1], b[1], n).round().astype(int)
        ok = (rr >= 0) & (rr < h) & (cc >= 0) & (cc < w)
        img[rr[ok], cc[ok]] = rgb
    if len(pts_px) == 1:
        draw_disc(img, pts_px[0], 0, rgb)


def draw_disc(img: np.ndarray, center_px: np.ndarray, radius_px: int, rgb: tuple[int, int, int]) -> None:
    """Fill a disc, in place (clipped to the image)."""
    h, w = img.shape[:2]
    r0, c0 = int(round(center_px[0])), int(round(center_px[1]))
    for dr in range(-radius_px, radius_px + 1):
        for dc in range(-radius_px, radius_px + 1):
            if dr * dr + dc * dc <= radius_px * radius_px and 0 <= r0 + dr < h and 0 <= c0 + dc < w:
                img[r0 + dr, c0 + dc] = rgb


def draw_vessel(img: np.ndarray, pos_px: np.ndarray, psi: float) -> None:
    """The vessel: a disc and a tick along its heading (north up, so d_row = -cos psi)."""
    draw_disc(img, pos_px, VESSEL_RADIUS_PX, VESSEL_RGB)
    tip = pos_px + HEADING_TICK_PX * np.array([-math.cos(psi), math.sin(psi)])
    draw_polyline(img, np.array([pos_px, tip]), VESSEL_RGB)


def survey_frame(
    truth: np.ndarray,
    mean: np.ndarray,
    std: np.ndarray,
    water: np.ndarray,
    cell_m: float,
    track_m: np.ndarray,
    psi: float,
    prior_std: float,
) -> np.ndarray:
    """Three panels: true anomaly | map mean | map std, with the track and the vessel."""
    lim = max(float(np.abs(truth[water > 0]).max(initial=0.0)), 1e-9)
    land = water == 0
    panels = []
    for values, vmin, vmax in ((truth, -lim, lim), (mean, -lim, lim), (std, -prior_std, prior_std)):
        rgb = colorize(values, vmin, vmax)
        rgb[land] = LAND_RGB
        img = to_image(rgb)
        if len(track_m):
            pts = _to_px(np.asarray(track_m, float), truth.shape[0], cell_m, PIXELS_PER_CELL)
            draw_polyline(img, pts, TRACK_RGB)
            draw_vessel(img, pts[-1], psi)
        panels.append(img)
    gap = np.full((panels[0].shape[0], PANEL_GAP_PX, 3), 255, np.uint8)
    return np.concatenate([panels[0], gap, panels[1], gap, panels[2]], axis=1)


def tracking_frame(
    waypoints_m: np.ndarray, track_m: np.ndarray, psi: float, size_px: int = 400, margin_m: float = 10.0
) -> np.ndarray:
    """Waypoint plan and track on a white square raster, north up, equal scales."""
    pts = np.vstack([waypoints_m, track_m]) if len(track_m) else waypoints_m
    lo = pts.min(axis=0) - margin_m
    span = float((pts.max(axis=0) + margin_m - lo).max())
    img = np.full((size_px, size_px, 3), BACKGROUND_RGB, np.uint8)

    def px(p: np.ndarray) -> np.ndarray:
        q = (np.asarray(p, float) - lo) / span * (size_px - 1)
        return np.column_stack([size_px - 1 - q[:, 0], q[:, 1]])

    draw_polyline(img, px(waypoints_m), WAYPOINT_RGB)
    for w in px(waypoints_m):
        draw_disc(img, w, 2, WAYPOINT_RGB)
    if len(track_m):
        t = px(track_m)
        draw_polyline(img, t, TRACK_RGB)
        draw_vessel(img, t[-1], psi)
    return img


class HumanViewer:
    """A matplotlib window showing frames (off-screen on a non-interactive backend)."""

    def __init__(self, title: str) -> None:
        import matplotlib.pyplot as plt

        self._plt = plt
        self.fig, self.ax = plt.subplots()
        self.fig.canvas.manager.set_window_title(title) if self.fig.canvas.manager else None
        self.ax.set_axis_off()
        self._im = None

    def show(self, frame: np.ndarray) -> None:
        """Draw ``frame`` and let the GUI event loop run briefly."""
        if self._im is None:
            self._im = self.ax.imshow(frame)
        else:
            self._im.set_data(frame)
        self.fig.canvas.draw_idle()
        self._plt.pause(
            1e-3
        ) if self._plt.isinteractive() or _interactive_backend() else self.fig.canvas.draw()

    def close(self) -> None:
        """Close the window."""
        self._plt.close(self.fig)


def _interactive_backend() -> bool:
    import matplotlib

    return matplotlib.get_backend().lower() not in {"agg", "pdf", "ps", "svg", "cairo", "template"}
