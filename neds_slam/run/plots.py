"""Figures of a run: trajectory top view, per-frame trajectory error, rendered vs measured grid (PNG)."""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402 - after choosing the headless backend
import numpy as np  # noqa: E402

from neds_slam.common import files  # noqa: E402


def _top_view_axes(points: np.ndarray) -> tuple[int, int]:
    """The two world axes along which the camera centres spread most (a top view for any up axis)."""
    spread = np.ptp(points, axis=0) if len(points) else np.ones(3)
    first, second = sorted(np.argsort(spread)[-2:])
    return int(first), int(second)


def plot_trajectory(path: str | Path, estimated_centres: np.ndarray, gt_centres: np.ndarray | None) -> Path:
    """Top view of the camera centres [N, 3] (metres, world frame), estimate vs ground truth."""
    reference = gt_centres if gt_centres is not None and np.isfinite(gt_centres).all() else estimated_centres
    a, b = _top_view_axes(reference)
    figure, axes = plt.subplots(figsize=(5, 5))
    if gt_centres is not None:
        axes.plot(gt_centres[:, a], gt_centres[:, b], "-", color="0.3", lw=2, label="ground truth")
    axes.plot(estimated_centres[:, a], estimated_centres[:, b], "--", color="tab:red", lw=1.5, label="estimate")
    axes.plot(estimated_centres[:1, a], estimated_centres[:1, b], "o", color="tab:red")
    axes.set_xlabel(f"{'xyz'[a]} [m]")
    axes.set_ylabel(f"{'xyz'[b]} [m]")
    axes.set_aspect("equal", adjustable="datalim")
    axes.legend()
    axes.set_title("Camera trajectory (top view)")
    try:
        return files.save_figure(path, figure)
    finally:
        plt.close(figure)


def plot_errors(path: str | Path, per_frame_cm: np.ndarray, frame_numbers: Sequence[int] | None = None) -> Path:
    """Per-frame camera-centre error in cm after alignment."""
    x = np.arange(len(per_frame_cm)) if frame_numbers is None else np.asarray(frame_numbers)
    figure, axes = plt.subplots(figsize=(7, 3))
    axes.plot(x, per_frame_cm, color="tab:blue")
    axes.set_xlabel("frame")
    axes.set_ylabel("ATE [cm]")
    axes.set_title(f"Per-frame trajectory error (RMSE {np.sqrt(np.mean(np.square(per_frame_cm))):.2f} cm)")
    axes.grid(alpha=0.3)
    try:
        return files.save_figure(path, figure)
    finally:
        plt.close(figure)


def plot_render_grid(path: str | Path, frames: Sequence[int], measured_colors: Sequence[np.ndarray],
                     rendered_colors: Sequence[np.ndarray], measured_depths: Sequence[np.ndarray],
                     rendered_depths: Sequence[np.ndarray], *,
                     extra_rows: dict[str, Sequence[np.ndarray]] | None = None) -> Path:
    """Columns of frames; rows: measured color, rendered color, measured depth, rendered depth, then one
    row per `extra_rows` entry (title -> an [H, W, 3] image per frame: the semantic label colours).

    Colors are [H, W, 3] in [0, 1]; depths [H, W] metres, shown on one shared scale per column.
    """
    count = len(frames)
    extra_rows = extra_rows or {}
    rows_total = 4 + len(extra_rows)
    figure, axes = plt.subplots(rows_total, count, figsize=(3.2 * count, 2.4 * rows_total), squeeze=False)
    titles = ("measured color", "rendered color", "measured depth", "rendered depth", *extra_rows)
    for column, frame in enumerate(frames):
        valid = measured_depths[column][measured_depths[column] > 0]
        vmax = float(valid.max()) if valid.size else 1.0
        images = (np.clip(measured_colors[column], 0, 1), np.clip(rendered_colors[column], 0, 1),
                  measured_depths[column], rendered_depths[column], *(row[column] for row in extra_rows.values()))
        for row, image in enumerate(images):
            ax = axes[row, column]
            is_depth = row in (2, 3)
            ax.imshow(image, cmap="viridis" if is_depth else None, vmin=0 if is_depth else None,
                      vmax=vmax if is_depth else None)
            ax.set_xticks([])
            ax.set_yticks([])
            if column == 0:
                ax.set_ylabel(titles[row])
        axes[0, column].set_title(f"frame {frame}")
    figure.tight_layout()
    try:
        return files.save_figure(path, figure)
    finally:
        plt.close(figure)
