"""The launch sequence of one render and of its backward: projection, binning, sort, compositing.

Buffers come from a BufferArena (buffers.py), which says which are forward-only and which the backward
keeps; which compositing kernels run comes from the variant policy (variants.py) and the settings
(settings.py). The only host read is the intersection count that sizes the sort buffers.
"""

from __future__ import annotations

import torch
import warp as wp

from . import launcher, settings
from .buffers import FORWARD_ONLY, RENDER, BufferArena, carve
from .cpu_parts import run_in_parts
from .kernels.binning import emit_intersections, find_tile_ranges, gather_tile_counts
from .kernels.channels import channel_vector
from .kernels.composite import composite_tiles_kernel
from .kernels.composite_backward import composite_tiles_backward_kernel
from .kernels.composite_batched import composite_tiles_culled_kernel, composite_tiles_culled_backward_kernel
from .kernels.constants import PIXELS_PER_TILE
from .kernels.projection import project_gaussians, project_gaussians_backward_kernel
from .kernels.splat_records import (GRAD_CHANNELS, GRAD_CONIC, GRAD_DEPTH, GRAD_MEAN, GRAD_OPACITY, SplatRecord,
                                    gather_splat_records_kernel)
from .kernels.visibility import visibility_tiles_kernel
from .scene import Images, Scene, SceneGradients
from .sorting import radix_sort_pairs
from .variants import CompositePlan, backward_min_blocks, cpu_tile_parts, plan_composite

__all__ = ["Rasterization", "Scene", "Images", "SceneGradients"]

CUDA_REDUCTION_BLOCK = 256
"""Threads per block of the projection backward on CUDA (CPU tile blocks are one thread wide)."""

MAX_INTERSECTIONS = 2**31 - 1
"""Tile-Gaussian intersections are counted and indexed in int32."""


class Rasterization:
    """One render: runs the forward launches and, on demand, the backward's.

    The backward is wsplat's own: hand-written adjoint kernels (every kernel is compiled with
    enable_backward=False, so Warp generates no adjoints and no wp.Tape is involved), launched by
    `backward` when torch's autograd calls RenderFunction.backward (torch_bridge.py)."""

    def __init__(self, scene: Scene, *, visibility_only: bool = False, for_backward: bool = True):
        self.scene = scene
        #: Only the per-Gaussian visibility and radii (forward_visibility): no records, no images.
        self.visibility_only = visibility_only
        #: Whether a backward may follow: without one (no input needs a gradient) forward() records nothing
        #: for it, and backward() refuses.
        self.for_backward = for_backward and not visibility_only
        self.device = scene.means.device
        self._backward_pending = False
        self.arena = BufferArena(self.device)
        self.settings = settings.current()
        cuda = self.device.type == "cuda"
        self.plan = (CompositePlan(None) if visibility_only
                     else plan_composite(self.settings.composite, cuda, scene.num_channels))
        self._channel_type = channel_vector(scene.num_channels)
        self._wp_device = launcher.warp_device(self.device)
        self.num_intersections = 0

    def _view(self, t: torch.Tensor, dtype=None):
        return self.arena.view(t, dtype)

    # ----------------------------------------------------------------------------------------------
    # forward
    def forward(self) -> Images:
        """Projects, bins, sorts and composites; returns the flattened images."""
        s = self.scene
        cn = s.num_cameras * s.num_gaussians
        # The projection is launched first, with only what it needs: every buffer made before it is host
        # time during which the GPU idles (a timed render starts on an idle GPU), while everything made
        # after it overlaps the projection and the depth sort.
        self.views = self._scene_views()
        gaussian_records = self._allocate_projection()
        depth_order = self._project(gaussian_records) if cn > 0 else None
        images = self._allocate_images()
        if depth_order is not None:
            self._bin_and_sort(*depth_order, gaussian_records)
        if self.num_intersections == 0:  # a scene that reaches nothing composites empty lists
            self.sorted_ids = self.arena.zeros(RENDER, 0, dtype=torch.int32)
            self.records = self.arena.empty(RENDER, 0, 8)
            self.record_channels = self.arena.empty(RENDER, 0, s.num_channels)
        self._composite(images)
        self.images = images
        # The forward-only buffers (sort keys, scan scratch, per-Gaussian records) go with this call's
        # locals: only what the backward reads stays alive while it is pending.
        self.arena.end_forward()
        self._backward_pending = self.for_backward
        return images

    def forward_visibility(self) -> tuple[torch.Tensor, torch.Tensor]:
        """Projects, bins and sorts as forward() does, then only the visibility walk (kernels/visibility.py).

        Returns:
            (visibility [C*N] float32, each Gaussian's largest blend weight per camera; radii_px [C*N] int32).
        """
        s = self.scene
        self.views = self._scene_views()
        gaussian_records = self._allocate_projection()
        depth_order = self._project(gaussian_records) if s.num_cameras * s.num_gaussians > 0 else None
        visibility = self._allocate_ranges_and_visibility()
        if depth_order is not None:
            self._bin_and_sort(*depth_order, gaussian_records)
        if self.num_intersections > 0:
            self._simple_launch_into_visibility(
                visibility_tiles_kernel,
                [self._view(self.ranges), self._view(self.sorted_ids), self._view(self.means2d, dtype=wp.vec2),
                 self._view(self.conics, dtype=wp.vec3), self.views["opacities"], s.num_gaussians, s.width, s.height,
                 s.tiles_x, s.tiles_per_camera],
                [], visibility)
        self.arena.end_forward()
        return visibility, self.radii_px

    def _allocate_projection(self) -> torch.Tensor:
        """The projection's outputs, uninitialised (project_gaussians writes every element of them);
        returns the forward-only per-Gaussian records [C*N, 8], written where a Gaussian touches a tile."""
        cn = self.scene.num_cameras * self.scene.num_gaussians
        # One allocation for the three that live until the backward (host time per allocation counts);
        # means2d first, so that its 8-byte rows stay 8-byte aligned.
        self.means2d, self.conics, self.depths = carve(self.arena.empty(RENDER, 6 * cn), [(cn, 2), (cn, 3), (cn,)])
        self.radii_px = self.arena.empty(RENDER, cn, dtype=torch.int32)
        self.tile_counts = self.arena.empty(RENDER, cn, dtype=torch.int32)  # the projection backward reads it
        return self.arena.empty(FORWARD_ONLY, cn, 8)

    def _allocate_ranges_and_visibility(self) -> torch.Tensor:
        """The tile ranges (zeroed: a tile no Gaussian reaches keeps an empty range) and the per-Gaussian
        visibility [C*N] (zeroed: a running max); returns the visibility."""
        s = self.scene
        cn = s.num_cameras * s.num_gaussians
        # One spare row past the last tile: the key of emission slots left unfilled (see binning.py).
        # The ranges and the visibility share one zero-filled block (zero bits are 0.0 too): one fill.
        range_rows = s.num_cameras * s.tiles_per_camera + 1
        zeroed = self.arena.zeros(RENDER, 2 * range_rows + cn, dtype=torch.int32)
        self.ranges = zeroed[:2 * range_rows].view(range_rows, 2)
        return zeroed[2 * range_rows:].view(torch.float32)

    def _allocate_images(self) -> Images:
        """The output images and per-pixel state, and the tile ranges and visibility."""
        s = self.scene
        pixels = s.num_cameras * s.height * s.width
        visibility = self._allocate_ranges_and_visibility()
        per_pixel = self.arena.empty(RENDER, 2 * pixels, dtype=torch.int32)  # the backward reads both
        self.final_transmittance = per_pixel[:pixels].view(torch.float32)
        self.last_index = per_pixel[pixels:]
        return Images(
            channels=self.arena.empty(RENDER, pixels, s.num_channels),
            depth=self.arena.empty(RENDER, pixels),
            alpha=self.arena.empty(RENDER, pixels),
            visibility=visibility,
            radii_px=self.radii_px,
        )

    def _scene_views(self) -> dict[str, wp.array]:
        s = self.scene
        arena = self.arena
        return dict(
            means=arena.view(s.means, dtype=wp.vec3),
            radii=arena.optional_view(s.radii, s.means, 1, wp.float32),
            scales=arena.optional_view(s.scales, s.means, 3, wp.vec3),
            quats=arena.optional_view(s.quats, s.means, 4, wp.vec4),
            opacities=arena.view(s.opacities),
            channels=arena.view(s.channels, dtype=self._channel_type),
            camera_from_world=arena.view(s.camera_from_world, dtype=wp.mat44),
            intrinsics=arena.view(s.intrinsics, dtype=wp.vec4),
            background=arena.view(s.background.reshape(1, -1), dtype=self._channel_type),
        )

    def _project(self, gaussian_records: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Projects every (camera, Gaussian); returns the forward-only depth keys and ids for the depth sort
        ([2 C*N] each: the radix sort needs room for twice the count)."""
        s = self.scene
        v = self.views
        cn = s.num_cameras * s.num_gaussians
        sort_buffers = self.arena.empty(FORWARD_ONLY, 4 * cn, dtype=torch.int32)  # both: one allocation
        depth_keys = sort_buffers[:2 * cn].view(torch.float32)
        depth_ids = sort_buffers[2 * cn:]
        launcher.launch(
            project_gaussians,
            (s.num_cameras, s.num_gaussians),
            [
                v["means"], v["radii"], v["scales"], v["quats"], v["opacities"],
                self._view(s.channels), v["camera_from_world"], v["intrinsics"],
                s.num_gaussians, int(s.isotropic), s.width, s.height, s.near, s.far,
            ],
            [
                self._view(self.means2d, dtype=wp.vec2), self._view(self.conics, dtype=wp.vec3),
                self._view(self.depths), self._view(self.radii_px), self._view(self.tile_counts),
                self._view(depth_keys), self._view(depth_ids), self._view(gaussian_records, SplatRecord),
            ],
            self._wp_device,
        )
        return depth_keys, depth_ids

    def _bin_and_sort(self, depth_keys: torch.Tensor, depth_ids: torch.Tensor, gaussian_records: torch.Tensor) -> None:
        """Sorts by depth, emits one (tile, Gaussian) key per touched tile, sorts those by tile, and finds
        each tile's range (gathering the records into tile order for the batched kernels)."""
        s = self.scene
        cn = s.num_cameras * s.num_gaussians
        radix_sort_pairs(depth_keys, depth_ids, cn, self._wp_device)
        depth_order = self._view(depth_ids[:cn])
        sorted_counts, offsets = carve(self.arena.empty(FORWARD_ONLY, 2 * cn, dtype=torch.int32), [(cn,), (cn,)])
        launcher.launch(gather_tile_counts, (cn,), [depth_order, self._view(self.tile_counts)],
                        [self._view(sorted_counts)], self._wp_device)
        # torch's scan: stream-ordered through its caching allocator (Warp's allocates a temporary per call).
        # Issued before the host read below, so the GPU scans while the host waits.
        torch.cumsum(sorted_counts, 0, dtype=torch.int32, out=offsets)
        # The one host read of a render: the intersection count that sizes the sort buffers, summed in
        # int64 so that an overflowing int32 scan is caught rather than wrapped.
        total = int(self.tile_counts.sum(dtype=torch.int64).item())
        if total >= MAX_INTERSECTIONS:
            raise ValueError(f"{total} tile-Gaussian intersections exceed the renderer's limit of {MAX_INTERSECTIONS}; "
                             "render fewer or smaller Gaussians, or a smaller image")
        self.num_intersections = total
        if total == 0:
            return
        keys = self.arena.empty(FORWARD_ONLY, 2 * total, dtype=torch.int32)
        values = self.arena.empty(RENDER, 2 * total, dtype=torch.int32)  # the sorted ids, read by the backward
        launcher.launch(
            emit_intersections,
            (cn,),
            [depth_order, self._view(offsets), self._view(self.means2d, dtype=wp.vec2),
             self._view(self.conics, dtype=wp.vec3), self.views["opacities"], s.num_gaussians,
             s.width, s.height, s.tiles_x, s.tiles_per_camera, s.num_cameras * s.tiles_per_camera],
            [self._view(keys), self._view(values)],
            self._wp_device,
        )
        key_bits = max(1, int(s.num_cameras * s.tiles_per_camera).bit_length())  # spare key included
        radix_sort_pairs(keys, values, total, self._wp_device, key_bits)
        self.sorted_ids = values[:total]
        if self.plan.batched:
            self._gather_records(keys, gaussian_records, total)  # finds the tile ranges too
        else:
            launcher.launch(find_tile_ranges, (total,), [self._view(keys), total], [self._view(self.ranges)],
                            self._wp_device)

    def _gather_records(self, sorted_keys: torch.Tensor, gaussian_records: torch.Tensor, total: int) -> None:
        s = self.scene
        self.records = self.arena.empty(RENDER, total, 8)
        self.record_channels = self.arena.empty(RENDER, total, s.num_channels)
        launcher.launch(
            gather_splat_records_kernel(s.num_channels),
            (total,),
            [self._view(sorted_keys), self._view(self.sorted_ids), self._view(gaussian_records, SplatRecord),
             self.views["channels"], s.num_gaussians, total],
            [self._view(self.records, SplatRecord), self._view(self.record_channels, self._channel_type),
             self._view(self.ranges)],
            self._wp_device,
        )

    # ----------------------------------------------------------------------------------------------
    # compositing launches
    def _geometry_views(self) -> list:
        """The simple kernels' inputs: per-(camera, Gaussian) geometry read through the sorted ids."""
        return [
            self._view(self.ranges), self._view(self.sorted_ids),
            self._view(self.means2d, dtype=wp.vec2), self._view(self.conics, dtype=wp.vec3),
            self._view(self.depths), self.views["opacities"], self.views["channels"], self.views["background"],
        ]

    def _batched_views(self) -> list:
        """The batched kernels' inputs: the records in tile order."""
        return [self._view(self.ranges), self._view(self.records, SplatRecord),
                self._view(self.record_channels, self._channel_type), self.views["background"]]

    def _tiled_launch(self, kernel, inputs: list, outputs: list) -> None:
        """A batched kernel over every tile: 256 / block_threads blocks a tile (on the CPU, one-thread
        blocks, one per pixel)."""
        s = self.scene
        threads = self.plan.block_threads
        blocks = s.num_cameras * s.tiles_per_camera * (PIXELS_PER_TILE // threads)
        launcher.launch(kernel, (blocks,), inputs, outputs, self._wp_device, block_dim=threads, tiled=True)

    def _tile_parts(self) -> int:
        """How many launches share the tiles of a simple-kernel composite: one on CUDA, on the CPU as
        variants.cpu_tile_parts says."""
        if self.device.type == "cuda":
            return 1
        s = self.scene
        return cpu_tile_parts(self.num_intersections, s.num_cameras * s.tiles_per_camera,
                              self.settings.resolved_cpu_threads)

    def _simple_launch(self, kernel, inputs: list, outputs_of_part) -> None:
        """Launches a simple compositing kernel over the tiles, split among CPU threads: part p takes
        every parts-th tile from p, with outputs_of_part(p) (each part accumulates into its own buffers)."""
        s = self.scene
        tiles = s.num_cameras * s.tiles_per_camera
        parts = self._tile_parts()
        outputs = [outputs_of_part(part) for part in range(parts)]  # views made here, not on the workers

        def launch(part: int) -> None:
            launcher.launch(kernel, ((tiles - part + parts - 1) // parts, PIXELS_PER_TILE), [*inputs, part, parts],
                            outputs[part], self._wp_device, slot=part)

        run_in_parts(kernel, self._wp_device, parts, launch)

    def _simple_launch_into_visibility(self, kernel, inputs: list, outputs: list, visibility: torch.Tensor) -> None:
        """_simple_launch of a kernel whose last output is the visibility running max: parts past the first
        keep their own zeroed visibility (CPU threads must not race on it), maxed into `visibility` after."""
        parts = [visibility] + [torch.zeros_like(visibility) for _ in range(self._tile_parts() - 1)]
        self._simple_launch(kernel, inputs, lambda part: [*outputs, self._view(parts[part])])
        for extra in parts[1:]:
            torch.maximum(visibility, extra, out=visibility)

    def _composite(self, images: Images) -> None:
        s = self.scene
        plan = self.plan
        outputs = [
            self._view(images.channels, self._channel_type), self._view(images.depth), self._view(images.alpha),
            self._view(self.final_transmittance), self._view(self.last_index), self._view(images.visibility),
        ]
        if plan.batched_forward:
            variant = plan.variant
            kernel = composite_tiles_culled_kernel(s.num_channels, plan.batch, variant.forward_min_blocks_per_sm,
                                                   plan.block_threads, variant.compact_warps)
            self._tiled_launch(kernel, [*self._batched_views(), s.width, s.height, s.tiles_x, s.tiles_per_camera],
                               outputs)
            return
        self._simple_launch_into_visibility(
            composite_tiles_kernel(s.num_channels),
            [*self._geometry_views(), s.num_gaussians, s.width, s.height, s.tiles_x, s.tiles_per_camera],
            outputs[:-1], images.visibility)

    # ----------------------------------------------------------------------------------------------
    # backward
    def backward(self, adj_channels: torch.Tensor, adj_depth: torch.Tensor, adj_alpha: torch.Tensor, *,
                 geometry: bool = True, camera: bool = True, appearance: bool = True) -> SceneGradients:
        """Gradients of the inputs given those of the flattened images ([C*H*W, Ch], [C*H*W], [C*H*W]).

        What is not asked for may be returned as zeros: with geometry=False the Gaussians' means, radii,
        scales and quaternions, with camera=False camera_from_world (the projection backward then skips
        its block-wide camera reduction), with both False the projection backward is skipped. With
        appearance=False (only the geometry or the camera needs gradients, as in tracking) the opacity and
        channel gradients, which saves the compositing backward a third of its reductions.
        """
        if not self.for_backward:
            raise RuntimeError("this render was made without a backward (for_backward=False)")
        if not self._backward_pending:
            raise RuntimeError("backward needs a forward() before it, and runs once per forward")
        self._backward_pending = False
        self.adj_images = (adj_channels.contiguous(), adj_depth.contiguous(), adj_alpha.contiguous())
        self.need_geometry = geometry
        self.need_camera = camera
        self.need_appearance = appearance
        # The forward's launches in reverse: compositing's adjoint gives the image-space gradients the
        # projection's adjoint chains to the Gaussians and the camera.
        self._backward_composite()
        self._backward_projection()
        return self.gradients

    def _backward_composite(self) -> None:
        s = self.scene
        # One gradient row per (camera, Gaussian), the adjoint of its record (splat_records.GRAD_*).
        rows = self.arena.zeros(RENDER, s.num_cameras * s.num_gaussians, GRAD_CHANNELS + s.num_channels)
        self.adj_means2d = rows[:, GRAD_MEAN:GRAD_MEAN + 2]
        self.adj_conics = rows[:, GRAD_CONIC:GRAD_CONIC + 3]
        self.adj_depths = rows[:, GRAD_DEPTH]
        self._launch_composite_backward(rows)
        # Opacity and channels are shared by the cameras: their gradient is the sum over cameras.
        per_camera = rows.view(s.num_cameras, s.num_gaussians, rows.shape[1])
        self.adj_opacities = per_camera[0, :, GRAD_OPACITY] if s.num_cameras == 1 else per_camera[..., GRAD_OPACITY].sum(0)
        self.adj_channels = (per_camera[0, :, GRAD_CHANNELS:] if s.num_cameras == 1
                             else per_camera[..., GRAD_CHANNELS:].sum(0))

    def _launch_composite_backward(self, rows: torch.Tensor) -> None:
        s = self.scene
        plan = self.plan
        adj_c, adj_d, adj_a = self.adj_images
        pixel_adjoints = [self._view(self.final_transmittance), self._view(self.last_index),
                          self._view(adj_c, self._channel_type), self._view(adj_d), self._view(adj_a)]
        tiling = [s.width, s.height, s.tiles_x, s.tiles_per_camera]
        if plan.batched:
            variant = plan.variant
            kernel = composite_tiles_culled_backward_kernel(s.num_channels, plan.batch, self.need_appearance,
                                                          backward_min_blocks(variant, s.num_channels),
                                                          plan.block_threads, variant.compact_warps)
            self._tiled_launch(kernel, [*self._batched_views(), *pixel_adjoints, *tiling], [self._view(rows)])
            return
        # Parts past the first add into rows of their own, summed after: CPU atomics are plain adds.
        part_rows = [rows] + [torch.zeros_like(rows) for _ in range(self._tile_parts() - 1)]
        self._simple_launch(composite_tiles_backward_kernel(s.num_channels),
                            [*self._geometry_views(), *pixel_adjoints, s.num_gaussians, *tiling],
                            lambda part: [self._view(part_rows[part])])
        for extra in part_rows[1:]:
            rows += extra

    def _backward_projection(self) -> None:
        s = self.scene
        dev = self.device
        n = s.num_gaussians
        geometry = self.arena.zeros_parts(RENDER, dict(
            means=(n, 3),
            radii=(n,) if s.radii is not None else None,
            scales=(n, 3) if s.scales is not None else None,
            quats=(n, 4) if s.quats is not None else None,
            camera_from_world=(s.num_cameras, 4, 4),
        ))
        grads = SceneGradients(opacities=self.adj_opacities, channels=self.adj_channels, **geometry)
        self.gradients = grads
        if n == 0 or not (self.need_geometry or self.need_camera):
            return
        block = CUDA_REDUCTION_BLOCK if dev.type == "cuda" else 1
        v = self.views
        launcher.launch(
            project_gaussians_backward_kernel(self.need_camera, self.need_geometry),
            (s.num_cameras, (n + block - 1) // block),
            [
                v["means"], v["radii"], v["scales"], v["quats"], v["camera_from_world"], v["intrinsics"],
                self._view(self.tile_counts), self._view(self.conics, dtype=wp.vec3),
                self._view(self.adj_means2d, dtype=wp.vec2), self._view(self.adj_conics, dtype=wp.vec3),
                self._view(self.adj_depths), n, int(s.isotropic), s.width, s.height,
            ],
            [
                self._view(grads.means, dtype=wp.vec3), self.arena.optional_view(grads.radii, grads.means, 1, wp.float32),
                self.arena.optional_view(grads.scales, grads.means, 3, wp.vec3), self.arena.optional_view(grads.quats, grads.means, 4, wp.vec4),
                self._view(grads.camera_from_world, dtype=wp.mat44),
            ],
            self._wp_device,
            block_dim=block,
            tiled=True,
        )
