"""Progress display during a run, and the end-of-run report: trajectories, metrics, figures, map, table.

It reads the loop's records (`FrameReport`, `Timers`, `RunResult`), never the `Slam` object.
"""

from __future__ import annotations

import math

import numpy as np
import torch
from tqdm import tqdm

import wsplat
from neds_slam.run import checkpoint
from neds_slam.run import plots
from neds_slam.common import files
from neds_slam.run import folder as run_folder
from neds_slam.configs import RunConfig
from neds_slam.evaluation import image as image_metrics
from neds_slam.evaluation import trajectory as trajectory_metrics
from neds_slam.evaluation import trajectory_io
from neds_slam.slam.map.gaussian_map import GaussianMap
from neds_slam.common.poses import invert_rigid
from neds_slam.run.result import FrameReport, RunResult
from neds_slam.semantics.evaluation import SemanticEvaluation
from neds_slam.semantics.palette import label_colors
from neds_slam.common.timing import Timers

METRIC_KEYS = ("ate_rmse_cm", "ate_mean_cm", "ate_splatam_mean_cm", "psnr", "ssim", "depth_l1_cm", "lpips", "miou", "miou_head",
               "tracking_ms_per_iter",
               "tracking_ms_per_iter_median", "mapping_ms_per_iter", "mapping_ms_per_iter_median", "fps", "num_gaussians", "map_mb", "gpu_peak_mb", "frames")


class Progress:
    """A tqdm bar showing frame, tracking loss, Gaussians and FPS; divergences are printed above it."""

    def __init__(self, total: int, initial: int = 0, *, enabled: bool = True):
        self._bar = tqdm(total=total, initial=initial, unit="frame", disable=not enabled, dynamic_ncols=True)

    def update(self, frame: FrameReport, timers: Timers) -> None:
        if frame.skipped:
            tqdm.write(f"frame {frame.position}: skipped ({frame.skipped})")
        if frame.diverged:
            tqdm.write(f"frame {frame.position}: tracking diverged ({frame.diverged}); using the motion-model pose")
        fps = timers.frames / timers.loop_s if timers.loop_s > 0 else 0.0
        loss = "-" if math.isnan(frame.tracking_loss) else f"{frame.tracking_loss:.4g}"
        self._bar.set_postfix_str(f"frame {frame.position} loss {loss} gaussians {frame.num_gaussians} fps {fps:.2f}")
        self._bar.update(1)

    def close(self) -> None:
        self._bar.close()


def estimated_world_from_camera(run: RunResult) -> np.ndarray:
    """[N, 4, 4] float64 estimated world_from_camera of every processed frame."""
    return invert_rigid(torch.stack(run.camera_from_world).double()).cpu().numpy()


def trajectory_summary(estimated: np.ndarray, gt: np.ndarray | None, *, same_world: bool = True) -> dict:
    """ATE metrics (cm) of the estimate against the ground truth over frames with a valid GT pose and an
    estimate (skipped frames have none).

    `ate_mean_cm` is the mean of the aligned camera-centre errors; `ate_splatam_mean_cm` is SplaTAM's
    variant (see evaluation.trajectory), which depends on the world frame: it is None unless the estimate
    lives in the ground truth's world (`same_world`, i.e. the first pose came from the ground truth).
    """
    if gt is None:
        return {"ate_rmse_cm": None, "ate_mean_cm": None, "per_frame_cm": None, "ate_frames": 0}
    valid = np.isfinite(gt).all(axis=(1, 2)) & np.isfinite(estimated).all(axis=(1, 2))
    if valid.sum() < 3:
        return {"ate_rmse_cm": None, "ate_mean_cm": None, "per_frame_cm": None, "ate_frames": int(valid.sum())}
    result = trajectory_metrics.ate(estimated[valid], gt[valid])
    per_frame = np.full(len(gt), np.nan)
    per_frame[valid] = np.asarray(result.per_frame_cm)
    return {"ate_rmse_cm": float(result.rmse_cm), "ate_mean_cm": float(result.centre_mean_cm),
            "ate_splatam_mean_cm": float(result.mean_cm) if same_world else None, "per_frame_cm": per_frame,
            "ate_frames": int(valid.sum()), "alignment": result.alignment}


@torch.no_grad()
def render_final_map(gmap: GaussianMap, camera_from_world: torch.Tensor, K: torch.Tensor, width: int, height: int,
                     features: torch.Tensor | None = None):
    """The map rendered at one pose, without gradients (color [H, W, 3], depth [H, W] un-normalised,
    features [H, W, D] when the map has them).

    Args:
        gmap: the map.
        camera_from_world: [4, 4] the camera's pose.
        K: [3, 3] intrinsics in pixels.
        width, height: the image size in pixels.
        features: [N, K] per-Gaussian channels to composite instead of the map's own (a semantic readout).
    """
    g = gmap.render_tensors()
    return wsplat.render(g.means, g.opacities, g.colors, camera_from_world, K, width, height, radii=g.radii,
                         features=g.features if features is None else features)


def render_summary(run: RunResult, dataset, config: RunConfig) -> tuple[dict, dict]:
    """PSNR, SSIM, depth L1 (cm) and LPIPS of the final map at the estimated poses, every `eval_stride` frames.

    Returns:
        (metrics, grid) where grid holds the images of `config.grid_frames` evenly spaced frames.
    """
    # Skipped frames (no valid depth, no pose) are left out; positions index the dataset.
    poses = run.camera_from_world
    finite = torch.isfinite(torch.stack(poses)).all(dim=(1, 2)).tolist() if poses else []  # one host read
    evaluable = [position for position, ok in zip(run.positions, finite) if ok]
    positions = evaluable[::max(1, config.eval_stride)]
    picks = np.linspace(0, len(evaluable) - 1, min(config.grid_frames, len(evaluable))).round().astype(int)
    grid_positions = {evaluable[i] for i in picks.tolist()}
    pose_at = dict(zip(run.positions, poses))
    scores: dict[str, list[float]] = {"psnr": [], "ssim": [], "depth_l1_cm": [], "lpips": [], "psnr_splatam": [],
                                      "ssim_splatam": []}
    grid: dict[str, list] = {"frames": [], "measured_colors": [], "rendered_colors": [], "measured_depths": [],
                             "rendered_depths": [], "semantic_rows": {}}
    semantics = None
    readout_channels = readout_present = None
    if run.semantics is not None:
        semantics = SemanticEvaluation(run.semantics, has_ground_truth=dataset.has_semantics)
        readout_channels, readout_present = run.semantics.readout_channels(run.gmap.render_tensors().features)
    for position in sorted(set(positions) | grid_positions):
        frame = dataset[position]
        color = torch.from_numpy(frame.color).to(run.device)
        depth = torch.from_numpy(frame.depth).to(run.device)
        out = render_final_map(run.gmap, pose_at[position], run.K, dataset.width, dataset.height, readout_channels)
        rendered = out.color.clamp(0.0, 1.0)
        decoded = head = None
        if semantics is not None:  # the head once per frame: the noisy one is a simulation per call
            decoded, head = semantics.decode(out.features, readout_present), run.semantics.head.labels(frame)
        if semantics is not None and position in positions:
            predicted = run.semantics.predicted_labels(frame, color, depth)
            semantics.add(frame, decoded, head, None if predicted is None else predicted.cpu().numpy())
        if position in positions:
            scores["psnr"].append(float(image_metrics.psnr(rendered, color)))
            scores["ssim"].append(float(image_metrics.ssim(rendered, color)))
            if bool((depth > 0).any()):
                scores["depth_l1_cm"].append(float(image_metrics.depth_l1_cm(out.depth, depth)))
            # SplaTAM's way, for comparison with its tables (labelled, like ate_splatam_mean_cm).
            masked_render, masked_color = image_metrics.depth_masked(rendered, depth), image_metrics.depth_masked(color, depth)
            scores["psnr_splatam"].append(float(image_metrics.psnr(masked_render, masked_color)))
            scores["ssim_splatam"].append(float(image_metrics.ssim(masked_render, masked_color)))
            lpips = image_metrics.lpips(rendered, color, weights_path=config.lpips_weights)
            if lpips is not None:
                scores["lpips"].append(float(lpips))
        if position in grid_positions:
            grid["frames"].append(position)
            grid["measured_colors"].append(frame.color)
            grid["rendered_colors"].append(rendered.cpu().numpy())
            grid["measured_depths"].append(frame.depth)
            grid["rendered_depths"].append(out.depth.cpu().numpy())
            if semantics is not None:
                count = run.semantics.num_classes
                rows = grid["semantic_rows"]
                rows.setdefault("head labels", []).append(label_colors(head, count))
                rows.setdefault("decoded map", []).append(label_colors(decoded, count))
                if frame.semantics is not None:
                    rows.setdefault("ground-truth labels", []).append(label_colors(frame.semantics, count))
    metrics = {key: (float(np.mean(values)) if values else None) for key, values in scores.items()}
    metrics["eval_frames"] = len(positions)
    if semantics is not None:
        metrics.update(semantics.metrics())
    return metrics, grid


def summarise_cuda_memory(stats: dict) -> dict:
    """The figures of `torch.cuda.memory_stats()` a user or a profile needs: peaks (MB, 10^6 bytes) of
    memory held by tensors and reserved by torch's caching allocator (most of what nvidia-smi shows; not
    the CUDA context nor Warp's own allocations, such as scratch space of its radix sort), how many device
    allocations (cudaMalloc) the allocator made, and how often it had to free its cache and retry (each
    one a device-wide synchronisation)."""
    mb = 1e-6
    return {
        "peak_allocated_mb": stats.get("allocated_bytes.all.peak", 0) * mb,
        "peak_reserved_mb": stats.get("reserved_bytes.all.peak", 0) * mb,
        "cuda_mallocs": int(stats.get("segment.all.allocated", 0)),
        "alloc_retries": int(stats.get("num_alloc_retries", 0)),
    }


def device_memory(device: torch.device) -> dict | None:
    """summarise_cuda_memory for a CUDA device since the process started; None elsewhere."""
    device = torch.device(device)
    if device.type != "cuda":
        return None
    return summarise_cuda_memory(torch.cuda.memory_stats(device))


def write_trajectories(run: RunResult, dataset, folder: run_folder.RunFolder) -> tuple[np.ndarray, np.ndarray | None, np.ndarray]:
    """Write trajectory_est.txt, trajectory_keyframes.txt and (with ground truth) trajectory_gt.txt of the
    frames processed so far.

    Returns:
        (estimated world_from_camera [N, 4, 4], ground truth [M, 4, 4] or None, the tracked mask [N]).
    """
    estimated = estimated_world_from_camera(run) if run.camera_from_world else np.zeros((0, 4, 4))
    timestamps = np.asarray(run.timestamps, dtype=np.float64)
    gt = dataset.gt_world_from_camera() if dataset.has_poses else None
    if gt is not None:  # the frames processed (all of them, but for a run stopped early)
        gt = gt[np.asarray(run.positions, dtype=np.int64)]
    tracked = np.isfinite(estimated).all(axis=(1, 2))  # skipped frames have no pose
    _write_tum(folder.trajectory_est, timestamps[tracked], estimated[tracked])
    # The keyframes' poses alone: which poses are keyframes, and with the back end on, the ones it optimised.
    keyframes = set(run.keyframe_positions)
    keyframe_entries = np.array([i for i, position in enumerate(run.positions) if position in keyframes and tracked[i]],
                                dtype=np.int64)
    _write_tum(folder.trajectory_keyframes, timestamps[keyframe_entries], estimated[keyframe_entries])
    if gt is not None:
        valid = np.isfinite(gt).all(axis=(1, 2))
        _write_tum(folder.trajectory_gt, timestamps[valid], gt[valid])
    return estimated, gt, tracked


def finish_run(run: RunResult, dataset, folder: run_folder.RunFolder, config: RunConfig) -> dict:
    """Write trajectories, map, metrics.json and figures into the run folder; returns the metrics."""
    estimated, gt, tracked = write_trajectories(run, dataset, folder)
    run.gmap.save(folder.map)
    if run.semantics is not None:
        files.torch_save(folder.semantics, run.semantics.file_state())
    trajectory = trajectory_summary(estimated, gt, same_world=run.world_is_ground_truth)
    renders, grid = render_summary(run, dataset, config)
    timers = run.timers
    memory = device_memory(run.device)
    metrics = {
        "ate_rmse_cm": trajectory["ate_rmse_cm"], "ate_mean_cm": trajectory["ate_mean_cm"],
        "ate_splatam_mean_cm": trajectory.get("ate_splatam_mean_cm"),
        **{k: renders[k] for k in ("psnr", "ssim", "depth_l1_cm", "lpips", "psnr_splatam", "ssim_splatam")},
        **{k: v for k, v in renders.items() if k.startswith(("miou", "semantic_"))},
        **semantic_timings(run),
        **view_pruning_summary(run),
        # Over the iterations of both levels when tracking is coarse-to-fine (tracking_coarse_iterations).
        "tracking_ms_per_iter": 1e3 * timers.tracking_s / max(timers.tracking_iterations, 1),
        "tracking_coarse_iterations": timers.tracking_coarse_iterations,
        "mapping_ms_per_iter": 1e3 * timers.mapping_s / max(timers.mapping_iterations, 1),
        # The optimisation alone: without the window's selection and copies, densification and the view check.
        "mapping_optimise_ms_per_iter": 1e3 * (timers.mapping_s - timers.window_s - timers.densify_s - timers.view_check_s)
        / max(timers.mapping_iterations, 1),
        "mapping_window_seconds": timers.window_s, "mapping_densify_seconds": timers.densify_s,
        "fps": timers.frames / timers.loop_s if timers.loop_s > 0 else None,
        "num_gaussians": run.gmap.num_gaussians, "map_mb": run.gmap.size_mb(),
        "gpu_peak_mb": memory["peak_reserved_mb"] if memory else None, "gpu_memory": memory,
        "frames": len(run.camera_from_world),
        "eval_frames": renders["eval_frames"], "ate_frames": trajectory["ate_frames"],
        **frame_time_medians(timers.per_frame),
        "loop_seconds": timers.loop_s, "refine_seconds": timers.refine_s, "warmup_seconds": timers.warmup_s,
        "device": str(run.device),
        # Which sequence this is: a resume of the completed run with another --data is refused by it.
        "dataset": checkpoint.dataset_identity(dataset),
        "divergences": [{"frame": position, "reason": reason} for position, reason in run.divergences],
        "tracking_recoveries": [{"frame": position, "first_attempt": reason} for position, reason in run.recoveries],
        "skipped_frames": [{"frame": position, "reason": reason} for position, reason in run.skipped],
        # The back end: how many keyframes, and each loop it closed (loops.enabled).
        "keyframes": len(run.keyframe_positions),
        "loops_closed": list(run.closed_loops), "loop_closure_seconds": timers.loop_closure_s,
        "loop_refusals": list(run.loop_refusals),
    }
    files.write_json(folder.metrics, metrics)
    files.write_text(folder.timings, timings_csv(timers.per_frame))
    centres = estimated[tracked, :3, 3]
    if trajectory.get("alignment") is not None:  # plot the estimate in the ground truth's frame
        centres = centres @ np.asarray(trajectory["alignment"].rotation).T + np.asarray(trajectory["alignment"].translation)
    plots.plot_trajectory(folder.trajectory_plot, centres, gt[:, :3, 3] if gt is not None else None)
    if trajectory["per_frame_cm"] is not None:
        plots.plot_errors(folder.error_plot, trajectory["per_frame_cm"])
    if grid["frames"]:
        plots.plot_render_grid(folder.render_grid, grid["frames"], grid["measured_colors"], grid["rendered_colors"],
                               grid["measured_depths"], grid["rendered_depths"], extra_rows=grid["semantic_rows"])
    return metrics


def view_pruning_summary(run: RunResult) -> dict:
    """VCVP / RCVP: ms of its visibility passes per checked keyframe (inside mapping_ms_per_iter) and the
    outliers it found; nothing when it is off."""
    t = run.timers
    if not run.view_consistency_enabled:
        return {}
    return {"view_check_ms_per_keyframe": 1e3 * t.view_check_s / t.view_checks if t.view_checks else None,
            "view_outliers": t.view_outliers, "view_checks": t.view_checks}


def semantic_timings(run: RunResult) -> dict:
    """The 2D semantic path's cost, kept out of the per-iteration mapping time: ms per mapped frame (head,
    features, codes) and ms of SCFF training per keyframe; nothing without semantics."""
    if run.semantics is None:
        return {}
    t = run.semantics.timers
    scff_ms = 1e3 * t.scff_s / t.keyframes if t.keyframes else None
    per_frame_ms = 1e3 * (t.frame_s - t.scff_s) / t.frames if t.frames else None
    return {"semantic_2d_ms_per_frame": per_frame_ms, "scff_ms_per_keyframe": scff_ms, "semantic_seconds": t.frame_s}


def _ms_per_iteration(row: dict, stage: str) -> float | None:
    """One frame's ms per `stage` ('tracking' or 'mapping') iteration; None where the stage did not run."""
    iterations = row[f"{stage}_iterations"]
    return 1e3 * row[f"{stage}_s"] / iterations if iterations > 0 else None


def frame_time_medians(per_frame: list[dict]) -> dict:
    """Median over frames of each frame's ms per tracking and per mapping iteration (None without any).

    The means in metrics.json weigh every iteration alike; the medians show a typical frame, so a few slow
    frames (the first mapping's longer fit, an allocator growing its pool) are visible as the gap between
    the two.
    """
    def median_ms(stage: str) -> float | None:
        values = [v for v in (_ms_per_iteration(row, stage) for row in per_frame) if v is not None]
        return float(np.median(values)) if values else None
    return {"tracking_ms_per_iter_median": median_ms("tracking"), "mapping_ms_per_iter_median": median_ms("mapping")}


def timings_csv(per_frame: list[dict]) -> str:
    """timings.csv: one row per frame with its tracking and mapping ms per iteration, iterations and map size,
    and geometric tracking's matched fraction and whether its pose was used (empty when ICP is off)."""
    lines = ["frame,tracking_iterations,tracking_ms_per_iter,mapping_iterations,mapping_ms_per_iter,num_gaussians,"
             "icp_inlier_fraction,icp_accepted"]
    for row in per_frame:
        ms = {stage: _ms_per_iteration(row, stage) for stage in ("tracking", "mapping")}
        cells = {stage: "" if value is None else f"{value:.3f}" for stage, value in ms.items()}
        fraction, accepted = row.get("icp_inlier_fraction"), row.get("icp_accepted")
        icp = f"{'' if fraction is None else f'{fraction:.3f}'},{'' if accepted is None else int(accepted)}"
        lines.append(f"{row['position']},{row['tracking_iterations']},{cells['tracking']},"
                     f"{row['mapping_iterations']},{cells['mapping']},{row['num_gaussians']},{icp}")
    return "\n".join(lines) + "\n"


def _write_tum(path, timestamps: np.ndarray, world_from_camera: np.ndarray) -> None:
    """TUM-format trajectory, written to a temporary name first so the file is never half-written."""
    tmp = path.with_name(f".{path.name}.tmp")
    trajectory_io.write_tum(tmp, timestamps, world_from_camera)
    tmp.replace(path)


def format_metrics(metrics: dict) -> str:
    """The headline metrics as an aligned two-column table."""
    units = {"ate_rmse_cm": "cm", "ate_mean_cm": "cm", "ate_splatam_mean_cm": "cm", "psnr": "dB", "depth_l1_cm": "cm", "tracking_ms_per_iter": "ms",
             "tracking_ms_per_iter_median": "ms", "mapping_ms_per_iter": "ms", "mapping_ms_per_iter_median": "ms", "map_mb": "MB", "gpu_peak_mb": "MB"}
    rows = []
    for key in METRIC_KEYS:
        value = metrics.get(key)
        if value is None:
            rows.append((key, "n/a"))
            continue
        text = f"{value:.4g}" if isinstance(value, float) else str(value)
        rows.append((key, f"{text} {units.get(key, '')}".rstrip()))
    width = max(len(k) for k, _ in rows)
    lines = [f"{'metric'.ljust(width)}  value", f"{'-' * width}  {'-' * 12}"]
    lines += [f"{k.ljust(width)}  {v}" for k, v in rows]
    if metrics.get("divergences"):
        lines.append(f"tracking divergences at frames {[d['frame'] for d in metrics['divergences']]}")
    if metrics.get("tracking_recoveries"):
        lines.append(f"tracking recovered from the previous pose at frames "
                     f"{[r['frame'] for r in metrics['tracking_recoveries']]}")
    return "\n".join(lines)


def print_metrics(metrics: dict) -> None:
    """Print the metrics table to stdout."""
    print(format_metrics(metrics))
