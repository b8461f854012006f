"""The SLAM configuration as a tree of frozen dataclasses; each part of the system receives its own node.

Defaults are SplaTAM's Replica settings where the NEDS-SLAM paper is silent; the presets in this folder
(`replica.yaml`, ...) state every value the paper gives. Nothing mutates a config at run time.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

from neds_slam.configs.loader import ConfigError
from neds_slam.configs.ranges import check_ranges
from neds_slam.datasets import DatasetConfig


class DepthErrorMode(enum.Enum):
    """How densification's depth-error threshold T_d is read."""

    #: T_d = threshold x the median absolute depth error over valid pixels (SplaTAM's rule).
    MEDIAN_MULTIPLE = "median_multiple"
    #: T_d = threshold, in metres.
    ABSOLUTE = "absolute"


@dataclass(frozen=True)
class MapConfig:
    """The Gaussian map and its initialisation from the first frame."""

    #: Size D of the optional per-Gaussian feature vector (SCFF's semantic codes); 0 for none.
    feature_dim: int = 0
    #: Keep a per-Gaussian semantic label.
    with_labels: bool = False
    #: One Gaussian per `init_pixel_stride`-th pixel (both axes) of the first frame's valid depth.
    init_pixel_stride: int = 1
    #: Opacity of a new Gaussian.
    initial_opacity: float = 0.5
    #: New radius = radius_scale x depth / focal (one pixel's footprint at that depth).
    radius_scale: float = 1.0
    #: No new Gaussian at a pixel whose depth differs from a valid 3 x 3 neighbour's by more than this
    #: fraction of its own (a depth edge): a sensor whose colour and depth are registered imperfectly
    #: (Kinect v1) gives edge pixels the colour of the other side, floaters in the map. 0 keeps them all.
    depth_edge_threshold: float = 0.0


@dataclass(frozen=True)
class IcpConfig:
    """Geometric tracking before the photometric refinement (`neds_slam.slam.front_end.icp`): projective point-to-plane
    ICP of the frame's depth against the map's rendered depth, coarse to fine. An accepted ICP pose
    starts the photometric iterations only where its tracking loss is below the motion model's."""

    #: Pyramid levels (factors 1, 2, 4, ...); 0 turns ICP off.
    levels: int = 0
    #: Gauss-Newton steps per level (fixed: no host read between them).
    iterations: int = 6
    #: A match further than this from the frame's point is none (metres at the finest level; doubled per
    #: coarser level, whose start is further off).
    max_distance_m: float = 0.1
    #: ... or whose normal differs from the point's by more than this (degrees).
    max_normal_angle_deg: float = 30.0
    #: Residuals beyond this get Huber's weight huber_m / |r| (metres; a Kinect's noise at 2 m is ~1-2 cm).
    huber_m: float = 0.01
    #: Neighbouring depths further apart than this fraction of the depth are not one surface (no normal there).
    edge_fraction: float = 0.05
    #: The map's rendered depth counts where its silhouette exceeds this.
    alpha_threshold: float = 0.95
    #: Levenberg damping, a fraction of the normal matrix's mean diagonal.
    damping: float = 1.0e-4
    #: The ICP pose is used only when at least this fraction of the frame's pixels with a normal matched;
    #: otherwise the photometric refinement starts from the motion model's guess.
    min_inlier_fraction: float = 0.3


@dataclass(frozen=True)
class TrackingConfig:
    """Per-frame pose optimisation against the fixed map."""

    iterations: int = 40
    #: Adam learning rate of the (unnormalised) quaternion of camera_from_world.
    lr_rotation: float = 0.0004
    #: Adam learning rate of the translation of camera_from_world (metres).
    lr_translation: float = 0.002
    #: The learning rates decay geometrically to this fraction of themselves over the iterations
    #: (coarse steps to reach the pose, fine steps to settle on it); 1 keeps them constant.
    lr_final_fraction: float = 1.0
    #: Pixels count in the loss where silhouette > this and depth is valid (the mask M of Eq. 10).
    silhouette_threshold: float = 0.99
    color_weight: float = 0.5
    depth_weight: float = 1.0
    #: Compare depth / silhouette (the blend's mean depth) with the measured depth instead of the raw sum
    #: z w (Eq. 3). Under the mask the two differ by < 1 - silhouette_threshold relative, but that bias is
    #: systematic (the map looks nearer than it is) and pulls the camera forward by about (1 - alpha) z.
    normalise_depth: bool = True
    #: Divide the loss by the number of masked pixels (a mean, not Eq. 10's sum). The mask depends on the
    #: pose, so a summed loss is lower for a pose that sees less of the map, and the lowest-loss pose kept
    #: is biased towards it; Adam's steps are nearly unchanged (it is scale-invariant), the choice is not.
    normalise_loss: bool = False
    #: Weigh each pixel's depth residual by (median depth / its depth)^2, for a sensor whose depth noise
    #: grows as depth squared (Kinect v1, RealSense); `neds_slam.slam.losses.depth_noise_weights`.
    depth_noise_weighting: bool = False
    #: Fit a per-frame affine brightness (gain and offset, one each) of the render to the frame along with
    #: the pose, as MonoGS does for auto-exposure; the map's colours never see it.
    exposure_compensation: bool = False
    #: Adam learning rate of the log gain and of the offset.
    lr_exposure: float = 0.01
    #: Optimise the pose as an increment in the camera's own frame (rotation steps about the camera's
    #: centre) instead of camera_from_world's own quaternion and translation (rotation steps about the
    #: world origin, coupled with a translation of the camera by its distance from the origin).
    camera_frame_steps: bool = False
    #: Use the constant-velocity motion model for the initial pose (otherwise the previous pose).
    constant_velocity: bool = True
    #: A result further than this from its start (the motion-model pose; metres) counts as divergence.
    #: The limits are per frame of the sequence: a run on every n-th frame (`dataset.stride`) allows n times
    #: as much.
    divergence_translation_m: float = 0.25
    #: ... or rotated further than this from it (degrees).
    divergence_rotation_deg: float = 25.0
    #: When a frame diverges, track it again for this many iterations from the previous frame's pose (a
    #: hand-held camera that stops or turns back leaves the constant-velocity guess behind) before falling
    #: back to the motion model; 0 falls back at once. Costs nothing on frames that track.
    recovery_iterations: int = 100
    #: Stop a frame's tracking early once its pose has converged: when over the last `converge_window`
    #: iterations its steps no longer add up (see converge_fraction), read back once per window, never
    #: per iteration; 0 runs every iteration.
    converge_window: int = 0
    #: Converged: over the window the pose moved less than this fraction of what `converge_window` full
    #: steps would move it (window x lr_translation metres, window x 2 lr_rotation radians). Adam's steps
    #: stay near the learning rate at the optimum, where they go back and forth instead of adding up.
    converge_fraction: float = 0.1
    #: Coarse-to-fine: run this many iterations first on the frame downsampled by `coarse_factor` (about
    #: 1 / coarse_factor^2 of a full-resolution iteration's cost; `neds_slam.slam.front_end.pyramid.coarse_frame`), then
    #: `iterations` at full resolution from its best pose. Also in a divergence's recovery. 0: none.
    coarse_iterations: int = 0
    #: The coarse level's integer downsampling factor (>= 2).
    coarse_factor: int = 2
    #: Geometric tracking first (off unless icp.levels > 0).
    icp: IcpConfig = field(default_factory=IcpConfig)
    #: Read the loss back to the host every this many iterations into TrackingResult.loss_history, a
    #: diagnostic for code that calls tracking.track_frame (a run does not show it; 0 = none).
    log_every: int = 0


@dataclass(frozen=True)
class LearningRates:
    """Adam learning rates of the map's quantities during mapping."""

    means: float = 0.0001
    log_radii: float = 0.001
    opacity_logits: float = 0.05
    colors: float = 0.0025
    features: float = 0.0025

    def as_dict(self) -> dict[str, float]:
        return {"means": self.means, "log_radii": self.log_radii, "opacity_logits": self.opacity_logits,
                "colors": self.colors, "features": self.features}


@dataclass(frozen=True)
class WindowPosesConfig:
    """Mapping moves the window's poses too: the current frame's and every keyframe's of the window but the
    run's first keyframe (which fixes the world), each by a small se(3) step on its own Adam."""

    enabled: bool = False
    #: Adam learning rate of each pose's rotation step (radians, about the camera's own axes). 1e-3 is the
    #: rate measured on redkitchen-dev (docs/benchmarks.md, "The back end"); 3e-3 did worse there.
    lr_rotation: float = 0.001
    #: Adam learning rate of each pose's translation step (metres, in the camera's frame).
    lr_translation: float = 0.001


@dataclass(frozen=True)
class MappingConfig:
    """Map optimisation over the keyframe window."""

    iterations: int = 60
    #: Start every mapping call with fresh Adam moments (SplaTAM's new optimiser per call) instead of
    #: carrying them from the previous call.
    reset_adam_per_call: bool = False
    #: Map every this many frames (the first frame is always mapped).
    every: int = 1
    lr: LearningRates = field(default_factory=LearningRates)
    #: lambda_c: weight of the color term.
    color_weight: float = 0.5
    #: lambda_d: weight of the depth L1 term.
    depth_weight: float = 1.0
    #: Weigh each pixel's depth residual by (median depth / its depth)^2 (as `tracking.depth_noise_weighting`).
    depth_noise_weighting: bool = False
    #: The weight of the L1 inside the colour term, despite its name (kept so that configs and run folders
    #: written before still read): color term = ssim_lambda L1 + (1 - ssim_lambda)(1 - SSIM). 0.8 puts 0.2 on
    #: D-SSIM, as 3DGS's lambda = 0.2 (which weights the D-SSIM) does.
    ssim_lambda: float = 0.8
    #: Prune (see PruningConfig) every this many mapping iterations and after the last one; 0 = only after.
    prune_every: int = 0
    #: Iterations for the first frame's map (a better first map steadies the early tracking); 0 = `iterations`.
    first_frame_iterations: int = 0
    #: The window's poses optimised with the map (bundle adjustment over the keyframe window).
    poses: WindowPosesConfig = field(default_factory=WindowPosesConfig)
    #: After the last frame, this many more iterations over all keyframes (poses fixed), as MonoGS's final
    #: refinement; 0 (the paper's system) skips it.
    final_iterations: int = 0


class KeyframeMode(enum.Enum):
    """How frames become keyframes."""

    #: Every `keyframes.every`-th frame (the paper's and SplaTAM's clock).
    INTERVAL = "interval"
    #: When the frame shares too little with the last keyframe (`min_overlap`), or after `max_gap` frames.
    COVISIBILITY = "covisibility"


@dataclass(frozen=True)
class KeyframeConfig:
    """Keyframe selection and the overlap-based mapping window."""

    mode: KeyframeMode = KeyframeMode.INTERVAL
    #: A keyframe every this many frames (the first frame is one), in `interval` mode.
    every: int = 5
    #: In `covisibility` mode: a frame becomes a keyframe when fewer than this fraction of its sampled
    #: depth pixels, back-projected at its tracked pose, land inside the last keyframe's image.
    min_overlap: float = 0.85
    #: In `covisibility` mode: a keyframe at the latest this many frames after the last one.
    max_gap: int = 10
    #: Frames in the mapping window: the current frame, the latest keyframe and the best-overlapping others.
    window_size: int = 24
    #: Keep the keyframes' images in GPU memory (16 bytes a pixel each: 5 GB for Replica's ~400 keyframes at
    #: 1200 x 680). By default they wait in pinned host memory (16.8 MB a keyframe at that size, torch's
    #: pinned allocator rounding 13 MB up to a power of two: ~6.7 GB of host RAM for 400) and only the mapping
    #: window's are copied over (asynchronous); on the CPU the two are the same.
    keep_on_device: bool = False
    #: Pixels of the current frame back-projected to score overlap.
    overlap_samples: int = 1600


@dataclass(frozen=True)
class DensifyConfig:
    """The paper's Eq. 5: new Gaussians where the silhouette is low or the render lies behind the surface."""

    #: T_s: pixels with silhouette below this get a Gaussian.
    silhouette_threshold: float = 0.5
    #: T_d, read according to `depth_error_mode`.
    depth_error_threshold: float = 50.0
    depth_error_mode: DepthErrorMode = DepthErrorMode.MEDIAN_MULTIPLE
    #: Only every `pixel_stride`-th pixel (both axes) is a candidate.
    pixel_stride: int = 1


class ViewPruningMethod(enum.Enum):
    """The view-consistency test for outlier Gaussians run when a keyframe is added (docs/vcvp.md)."""

    NONE = "none"
    #: The paper's Virtual Camera View Pruning: each checked keyframe against virtual cameras orbiting
    #: its focal point.
    VCVP = "vcvp"
    #: The paper's baseline (Real Camera View Pruning): each checked keyframe against the window's other
    #: real keyframes.
    RCVP = "rcvp"


class VirtualViews(enum.Enum):
    """Which virtual cameras VCVP makes per keyframe (the paper's configurations A, B and C)."""

    #: VC1, VC2: +-theta about the camera's vertical axis (the horizontal, xz plane).
    A = "A"
    #: VC3, VC4: +-theta about the camera's horizontal axis (the vertical, yz plane).
    B = "B"
    #: All four.
    C = "C"


@dataclass(frozen=True)
class ViewPruningConfig:
    """Outliers by view consistency: Gaussians the keyframe sees that no checking view sees (docs/vcvp.md)."""

    method: ViewPruningMethod = ViewPruningMethod.NONE
    virtual_views: VirtualViews = VirtualViews.C
    #: Orbit angle of the virtual cameras about the focal point, degrees.
    theta_deg: float = 10.0
    #: Keyframes of the mapping window checked when a keyframe is added (the paper's w5, w10), the new
    #: keyframe first; capped by the window's size.
    keyframes: int = 10
    #: A Gaussian is seen by the real view when its largest blend weight there is at least this.
    visible_weight: float = 0.1
    #: ... and hidden from a checking view when its largest blend weight there is below this fraction of
    #: its weight in the real view (relative: the transmittance left behind a real surface of the map is
    #: ~0.01-0.05, not 0, so a fixed small weight would call a Gaussian behind it visible).
    hidden_fraction: float = 0.1
    #: A checking view judges only Gaussians whose centre projects in front of it and inside its image
    #: shrunk by this fraction of the width on every side (leaving the frame is not being hidden).
    frame_margin: float = 0.02
    #: Outliers' opacity is multiplied by this over the following mapping iterations (evenly per
    #: iteration), so the low-opacity rule removes them at the end of the mapping call; 0 removes them at once.
    fade_to: float = 0.001

    def __post_init__(self) -> None:
        checks = {"theta_deg": 0 < self.theta_deg < 90, "keyframes": self.keyframes >= 1,
                  "visible_weight": 0 < self.visible_weight <= 1, "hidden_fraction": 0 < self.hidden_fraction <= 1,
                  "frame_margin": 0 <= self.frame_margin < 0.5, "fade_to": 0 <= self.fade_to < 1}
        for key, ok in checks.items():
            if not ok:
                raise ConfigError(f"pruning.views.{key}: out of range, got {getattr(self, key)!r} (docs/vcvp.md)")


@dataclass(frozen=True)
class PruningConfig:
    """Removal of Gaussians that no longer explain anything."""

    #: Remove Gaussians with opacity below this.
    min_opacity: float = 0.005
    #: Remove Gaussians with radius above this fraction of the scene radius (half the largest depth of
    #: the frames mapped so far); 0 disables.
    max_radius_scene_fraction: float = 0.1
    #: View-consistency pruning (VCVP or RCVP) when a keyframe is added.
    views: ViewPruningConfig = field(default_factory=ViewPruningConfig)


@dataclass(frozen=True)
class LoopClosureConfig:
    """Loop closure on keyframes: a revisit of a place seen long ago is found by image retrieval (ORB
    features), verified by ICP of the two depth images, added to the keyframe pose graph as an edge, and
    the graph is optimised (gtsam); each Gaussian moves with the keyframe that created it."""

    enabled: bool = False
    #: Keyframes this close to the current one (in keyframes) are the window's business, not a loop's.
    min_separation: int = 10
    #: A candidate needs this many ORB matches passing the ratio test.
    min_matches: int = 40
    #: At most this many best-matching old keyframes are verified per new keyframe.
    candidates: int = 3
    #: ICP's acceptance: the fraction of the new keyframe's pixels with a normal that found a match.
    min_inlier_fraction: float = 0.6
    #: ICP's acceptance: the RMS point-to-plane residual of the matches, metres.
    max_rms_m: float = 0.02
    #: A verified loop is refused when it moves the new keyframe further than this from its tracked pose
    #: (metres): beyond it, it is more likely a look-alike place than drift.
    max_correction_m: float = 0.5
    #: Standard deviations of an odometry edge between consecutive keyframes (rotation rad, translation m).
    odometry_sigma_rotation: float = 0.01
    odometry_sigma_translation: float = 0.01
    #: Standard deviations of a loop edge.
    loop_sigma_rotation: float = 0.005
    loop_sigma_translation: float = 0.005


@dataclass(frozen=True)
class RunConfig:
    """Run-loop settings: checkpoints, evaluation, progress."""

    #: Before the first frame, read every frame's files once (decode, channels, sizes; a few seconds for
    #: thousands of frames) so a bad file stops the run at once, and list frames without valid depth.
    check_frames: bool = True
    #: Write a checkpoint every this many keyframes (0 = never).
    checkpoint_every_keyframes: int = 5
    #: Evaluate PSNR/SSIM/depth L1 with the final map on every this-many-th frame.
    eval_stride: int = 1
    #: Frames shown in the render grid.
    grid_frames: int = 4
    progress: bool = True
    #: A local LPIPS (AlexNet) weights file; LPIPS is reported as null without one (nothing is downloaded).
    lpips_weights: str | None = None
    #: Random seed for the window's frame draws.
    seed: int = 0
    #: The real-time mode (`neds-slam run --realtime`): track the next frame in a second thread while
    #: the current one is mapped. Tracking then sees the map with the current frame's Gaussians added but
    #: not yet optimised over its window, so results differ slightly from the sequential mode's;
    #: neds_slam/run/concurrent.py says how the two threads are kept apart.
    concurrent: bool = False
    #: Before the loop, run a few tracking and mapping iterations on a tiny synthetic frame, so that
    #: kernel compilation and library start-up (seconds on a GPU) stay out of the per-iteration times;
    #: its duration is reported as warmup_seconds.
    warmup: bool = True


class SemanticHead(enum.Enum):
    """Where the per-frame class labels S_head that supervise the semantics come from."""

    #: The dataset's own labels (synthetic semantic/, a user's semantic/, ScanNet label-filt/, Replica's
    #: semantic_class/): the paper's main-table setting.
    GT = "gt"
    #: Label PNGs written offline by any 2D model, in semantic_pred/ beside the frames.
    PRED = "pred"
    #: A seeded, view-inconsistent simulation over the GT labels (a stand-in for Mask2Former).
    NOISY = "noisy"


class FeatureSource(enum.Enum):
    """The per-frame semantic feature map F_df."""

    #: DINOv2 ViT-S/14 through transformers, from a local directory or the Hugging Face cache only.
    DINOV2 = "dinov2"
    #: Precomputed per-frame arrays under features/ (any extractor, run offline).
    FILES = "files"
    #: The synthetic room's simulated, view-consistent features (a simulation, labelled so everywhere).
    SIM = "sim"
    NONE = "none"


class SpatialSource(enum.Enum):
    """The per-frame spatial (appearance) feature F_ds: relative depth."""

    #: Depth Anything V2 Small through transformers, from a local directory or the Hugging Face cache only.
    DEPTH_ANYTHING = "depth_anything"
    #: The frame's sensor depth as normalised relative inverse depth, holes filled (offline default).
    SENSOR = "sensor"
    #: No spatial feature: the paper's "SCFF w/o SFE".
    NONE = "none"


class CodeDecoderKind(enum.Enum):
    """How a Gaussian's code becomes class logits (docs/semantics.md, "Issue 27: findings")."""

    #: Fixed (needs the encoder's codes in [0, 1]): class k owns a point of [0, 1]^D (where: CodeBookLayout),
    #: its logit is minus the squared distance to it. Nothing to learn, so a code means the same class from the first
    #: keyframe to the last and every class keeps its region of the code space.
    CODE_BOOK = "code_book"
    #: A learnt MLP D -> hidden -> classes, trained with the encoder and in mapping (the only decoder
    #: of the 32-d features, `encoder: false`).
    MLP = "mlp"


class CodeBookLayout(enum.Enum):
    """Where the code book puts each class's point in [0, 1]^D (docs/semantics.md, "Fusing noisy labels":
    with a noisy head the layout moved the room's Table 6 3-d row by 11 mIoU points; the L1 fusion of
    views that disagree settles on the per-channel median of their points, which depends on the layout)."""

    #: `palette` where its two closest colours are at least half as far apart as the sphere's two closest
    #: points for the same classes (3-d codes, up to 20 classes: the palette's hues crowd beyond), else
    #: `sphere`. semantics.pt and metrics.json record the layout used.
    AUTO = "auto"
    #: The label colours of neds_slam.semantics.palette (class 0 black; Base_S's targets): 3-d codes
    #: only; a rendered code image is the label-colour image.
    PALETTE = "palette"
    #: Unlabeled at the centre of the cube, the labelled classes spread evenly on a sphere of radius 0.4
    #: about it: any code_dim.
    SPHERE = "sphere"


class SemanticMappingLoss(enum.Enum):
    """The semantic term of the mapping loss on a rendered view (docs/semantics.md, "Fusing noisy labels")."""

    #: Eq. 8: cross-entropy of decoder(rendered code) against the head's labels. Under views that
    #: disagree, a Gaussian's code settles where the softmax matches the views' shares of each class,
    #: which for a sharp decoder is just beside the boundary between the two classes.
    CROSS_ENTROPY = "cross_entropy"
    #: L1 distance between the rendered code and the code-book point of the head's label (needs
    #: `decoder: code_book`): its optimum is the per-channel median of the views, so the class most views
    #: give wins outright and the code sits on that class's point.
    CODE_BOOK_L1 = "code_book_l1"


class LabelReadout(enum.Enum):
    """How a rendered view becomes a class per pixel (metrics, render grids, `neds-slam render --semantic`)."""

    #: Decode the composited code of each pixel (the paper's Eq. 4, then the decoder). A blend of two
    #: codes at a boundary can decode as a third class.
    RENDERED_CODE = "rendered_code"
    #: Decode each Gaussian's code to its class, composite one-hot classes with the same weights, take the
    #: class of largest weight: a pixel is always one of the classes its Gaussians hold.
    GAUSSIAN_CLASSES = "gaussian_classes"


class SemanticRepresentation(enum.Enum):
    """What each Gaussian stores for semantics."""

    #: SCFF features (3-d encoder codes, or the 32-d fused features without the encoder), rendered and
    #: decoded to class logits by an MLP, trained by cross-entropy (the paper's Eq. 8).
    CODES = "codes"
    #: The head's label as a colour per Gaussian, rendered, L1 to the label colours, decoded by the
    #: nearest palette colour: SGS-SLAM's scheme, the paper's Base_S row.
    LABEL_COLORS = "label_colors"


@dataclass(frozen=True)
class NoisyHeadConfig:
    """The simulated view-inconsistent segmentation head (docs/semantics.md has the model)."""

    seed: int = 0
    #: Per frame, each object instance (or class, without instance maps) takes a confusable class with
    #: this probability.
    object_flip_probability: float = 0.25
    #: Per frame, this many random blobs whose labels flip to a confusable class.
    region_flips: int = 2
    #: Each blob's radius as a fraction of the image diagonal.
    region_radius_fraction: float = 0.08
    #: Labels within this many pixels (at 320 pixels of width; scaled with the image) of a class boundary
    #: come from a copy of the label image shifted by that much in a per-frame random direction.
    boundary_px: float = 3.0


@dataclass(frozen=True)
class SemanticsConfig:
    """The semantic path: head labels, 2D features, SCFF, the per-Gaussian codes and their decoder."""

    enabled: bool = False
    head: SemanticHead = SemanticHead.GT
    features: FeatureSource = FeatureSource.NONE
    spatial: SpatialSource = SpatialSource.SENSOR
    representation: SemanticRepresentation = SemanticRepresentation.CODES
    #: Compress the 32 SCFF channels to `code_dim` by the MLP encoder (the paper); false stores all 32.
    encoder: bool = True
    code_dim: int = 3
    #: The decoder of codes into classes (CodeDecoderKind): the fixed code book (needs the encoder; with
    #: `encoder: false` set `decoder: mlp` and `mapping_loss: cross_entropy`), or the learnt MLP.
    decoder: CodeDecoderKind = CodeDecoderKind.CODE_BOOK
    #: Where the code book's points lie (CodeBookLayout); `palette` needs `code_dim: 3`.
    code_book: CodeBookLayout = CodeBookLayout.AUTO
    #: The semantic term of the mapping loss (SemanticMappingLoss); label colours always use their L1.
    mapping_loss: SemanticMappingLoss = SemanticMappingLoss.CODE_BOOK_L1
    #: How rendered views are read as classes (LabelReadout), for every representation.
    readout: LabelReadout = LabelReadout.GAUSSIAN_CLASSES
    #: lambda_s of Eq. 8: weight of the semantic term in the mapping loss.
    loss_weight: float = 0.05
    #: Adam steps of the SCFF network, encoder and decoder on each keyframe's 2D features (the paper: 50).
    scff_iterations: int = 50
    #: Adam learning rate of the SCFF convolutions in those steps ...
    scff_lr: float = 0.001
    #: ... and of the encoder and decoder MLPs.
    codec_lr: float = 0.01
    #: Weigh the cross-entropy (SCFF's and the mapping term's) by 1 / sqrt(class pixel count), so rare
    #: classes (a lamp's thin pole) are not drowned by walls.
    balanced_classes: bool = True
    #: Label smoothing of both cross-entropies: the loss is minimal at finite logits, so codes are not
    #: driven into the corners of [0, 1]^3 (measured on the room: docs/semantics.md).
    label_smoothing: float = 0.1
    #: Weight of the mean square of the encoder's pre-sigmoid values in SCFF's loss (keeps codes off the
    #: sigmoid's flat ends; 52 % of the code values were within 0.02 of 0 or 1 without it).
    code_penalty: float = 0.01
    #: Each SCFF step trains on a random window of at most this many pixels square of the keyframe
    #: (the whole frame when smaller): the per-pixel layers cost a window, not a 1200 x 680 frame.
    scff_crop_px: int = 128
    #: Adam learning rate of the decoder during mapping (0 freezes it there); its softmax there, as in the
    #: SCFF steps, spares the classes a view lacks (without that the decoder forgot the room's lamp, and
    #: without the mapping steps it never learnt the ceiling, seen at the top of a few frames).
    decoder_lr: float = 0.001
    #: Earlier keyframes whose 2D features are kept and replayed in the SCFF steps (so the networks do not
    #: forget what they learnt on them); 0 trains on the current keyframe only.
    replay_keyframes: int = 8
    decoder_hidden: int = 32
    #: Class ids are 0 .. num_classes - 1 (0 = unlabeled); null takes the dataset's classes.json.
    num_classes: int | None = None
    #: DINOv2: a local directory written by save_pretrained, or a model id already in the Hugging Face
    #: cache (nothing is downloaded).
    dinov2_model: str = "facebook/dinov2-small"
    depth_anything_model: str = "depth-anything/Depth-Anything-V2-Small-hf"
    #: The `sim` features' patch size in pixels (DINOv2's is 14): features are made per patch, as DINOv2's.
    sim_patch_px: int = 14
    noisy: NoisyHeadConfig = field(default_factory=NoisyHeadConfig)

    @property
    def gaussian_dim(self) -> int:
        """Channels each Gaussian stores (0 when semantics are off)."""
        if not self.enabled:
            return 0
        if self.representation is SemanticRepresentation.LABEL_COLORS:
            return 3
        return self.code_dim if self.encoder else 32


@dataclass(frozen=True)
class SlamConfig:
    """The root of the configuration tree."""

    name: str = "run"
    dataset: DatasetConfig = field(default_factory=DatasetConfig)
    map: MapConfig = field(default_factory=MapConfig)
    tracking: TrackingConfig = field(default_factory=TrackingConfig)
    mapping: MappingConfig = field(default_factory=MappingConfig)
    keyframes: KeyframeConfig = field(default_factory=KeyframeConfig)
    loops: LoopClosureConfig = field(default_factory=LoopClosureConfig)
    densify: DensifyConfig = field(default_factory=DensifyConfig)
    pruning: PruningConfig = field(default_factory=PruningConfig)
    semantics: SemanticsConfig = field(default_factory=SemanticsConfig)
    run: RunConfig = field(default_factory=RunConfig)

    def __post_init__(self) -> None:
        check_ranges(self)
        back_end = {"mapping.poses.enabled": self.mapping.poses.enabled, "loops.enabled": self.loops.enabled,
                    "keyframes.mode": self.keyframes.mode is KeyframeMode.COVISIBILITY}
        if self.run.concurrent and any(back_end.values()):
            # Tracking runs ahead of mapping there: from poses the back end would move under it, and it would
            # judge covisibility against whichever keyframe the mapping thread has stored by then.
            key = next(key for key, on in back_end.items() if on)
            raise ConfigError(f"{key}: the back end needs the sequential loop; turn off run.concurrent "
                              "(--realtime) or this key")
