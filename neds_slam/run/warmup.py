"""One-off start-up costs paid before the timed loop, so that per-iteration times measure iterations.

The first call of each Warp kernel module compiles it (or loads it from Warp's cache), and the first
convolution (SSIM) initialises cuDNN; on a GPU each costs from tens of milliseconds to seconds, once per
process. Inside the loop they would land in the first tracked and the first mapped frame and inflate the
per-iteration averages that metrics.json reports. `warm_up` runs a few iterations of the same tracking,
densification, mapping and pruning code on a tiny synthetic frame instead; the run reports how long it
took (`warmup_seconds`), so the cost is disclosed rather than hidden.
"""

from __future__ import annotations

from dataclasses import replace

import torch

from neds_slam.common.timing import synchronized_now
from neds_slam.configs import SlamConfig
from neds_slam.slam.map.densify import initialise_map
from neds_slam.slam.map.gaussian_map import GaussianMap
from neds_slam.slam.view import View
from neds_slam.slam.back_end.mapping import Mapper
from neds_slam.slam.map.pruning import default_rules
from neds_slam.slam.front_end.tracking import track_frame
from neds_slam.slam.map.view_pruning import ViewConsistency

#: The warm-up frame's size in pixels: big enough for several 16 x 16 tiles, small enough to cost
#: milliseconds on the CPU's one-thread kernels.
WARMUP_WIDTH, WARMUP_HEIGHT = 48, 32
WARMUP_ITERATIONS = 2


def warm_up(config: SlamConfig, device: torch.device | str) -> float:
    """Run tracking and mapping briefly on a throwaway map; returns the wall-clock seconds it took.

    Nothing of the run's state is touched: the map, mapper and random generator are local, and the
    global torch random state is not used.

    Args:
        config: the run's configuration (so the same code paths and feature sizes are exercised).
        device: where the run will live.
    """
    device = torch.device(device)
    start = synchronized_now(device)
    color, depth, K = _synthetic_frame(device)
    identity = torch.eye(4, device=device)
    with_codes = config.semantics.enabled
    feature_dim = config.semantics.gaussian_dim if with_codes else config.map.feature_dim
    gmap = GaussianMap(feature_dim, with_labels=config.map.with_labels, device=device)
    labels = torch.ones(depth.shape, dtype=torch.int64, device=device) if config.map.with_labels or with_codes else None
    codes = torch.full((*depth.shape, feature_dim), 0.5, device=device) if feature_dim else None
    initialise_map(gmap, color, depth, K, identity, config.map, labels, codes)
    view = View(frame_index=0, color=color, depth=depth, camera_from_world=identity, labels=labels, codes=codes)
    mapping = replace(config.mapping, iterations=WARMUP_ITERATIONS)
    mapper = Mapper(mapping, config.densify, config.map, default_rules(config.pruning), seed=config.run.seed,
                    semantics=_ZeroSemanticTerm() if with_codes else None,
                    view_consistency=ViewConsistency(config.pruning.views))
    # As a keyframe, so that view-consistency pruning's visibility kernel is loaded here too.
    mapper.map(gmap, [view], K, scene_radius_m=1.0, keyframe=True)
    nudged = identity.clone()
    nudged[0, 3] = 0.01
    track_frame(gmap.render_tensors(), color, depth, K, nudged, replace(config.tracking, iterations=WARMUP_ITERATIONS))
    return synchronized_now(device) - start


class _ZeroSemanticTerm:
    """A semantic term of weight zero: the rendered codes get a (zero) gradient, so the renderer's feature
    backward is compiled as in the run, without the run's networks."""

    def mapping_term(self, rendered: torch.Tensor, labels: torch.Tensor, alpha: torch.Tensor | None = None) -> torch.Tensor:
        return (rendered * 0.0).sum()

    def after_mapping_step(self) -> None:
        pass


def _synthetic_frame(device: torch.device) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """A textured plane 2 m in front of the camera: color [H, W, 3], depth [H, W] metres, K [3, 3]."""
    height, width = WARMUP_HEIGHT, WARMUP_WIDTH
    ys, xs = torch.meshgrid(torch.arange(height, device=device, dtype=torch.float32),
                            torch.arange(width, device=device, dtype=torch.float32), indexing="ij")
    color = torch.stack([0.5 + 0.4 * torch.sin(xs / 3.0), 0.5 + 0.4 * torch.cos(ys / 4.0),
                         0.5 + 0.2 * torch.sin((xs + ys) / 5.0)], dim=-1)
    depth = torch.full((height, width), 2.0, device=device) + 0.01 * xs / width
    focal = float(width)
    K = torch.tensor([[focal, 0.0, (width - 1) / 2], [0.0, focal, (height - 1) / 2], [0.0, 0.0, 1.0]], device=device)
    return color, depth, K

