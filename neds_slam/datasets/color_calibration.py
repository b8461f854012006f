"""Estimate a colour camera apart from the depth camera from the frames alone, for recordings without a
calibration (Microsoft's 7-Scenes: "the RGB and depth cameras have not been calibrated").

Where the depth jumps (an object's outline) the colour image has an edge too. The estimate is the colour
camera under which the colour image's edges lie on the depth image's jumps: it maximises the correlation of
the depth-jump map with the colour-gradient map sampled through the registration
(`neds_slam.datasets.registration`), over

    u_colour = cx_c + s_x (u - cx) + b / z,    v_colour = cy_c + s_y (v - cy)

(s_x = fx_c / fx, s_y = fy_c / fy; b = fx_c t_x, a horizontal baseline, the Kinect's, whose parallax b / z
is what tells it from a shift of the principal point). A grid over the scale and shift, then over the
baseline, then a coordinate search with halving steps, all within the cameras one RGB-D device can have
(`PLAUSIBLE`). A rotation and a vertical or forward offset are not estimated (they stay 0).

Two choices make the estimate repeat better from one part of a recording to another (docs/datasets.md has the
measurements on 7-Scenes):
- The colour pixels have the depth camera's aspect ratio (s_x = s_y) unless `free_aspect`: the vertical
  scale is fixed by horizontal outlines alone, which a kitchen's counters give in one band of the image,
  and a free s_y wandered by 10 px of fy between the two halves of 250 frames while fx held to 0.7 px.
- The search steps the shift at the outlines' typical depth, u0 = cx_c + b / z (z the outlines' harmonic
  mean depth), instead of cx_c: the score is a narrow ridge along which cx_c and b trade (b / z is a shift
  at any one depth), and a search stepping cx_c and b apart stalls on it wherever it meets it.

Whether the estimate is worth using is judged against the colour as it is, given the same chance to fit:
the best camera within `NEAR_IDENTITY` of the depth camera (a pixel or two, a percent or two). On colour
that is registered already the score has its true peak there; a camera further away can still score
higher on a scene with repeated outlines (walls, furniture rows: the synthetic room at 160 x 120 scored
1.45x under a camera 14 px and 24 cm off), but not by `MIN_SIGNIFICANT_GAIN`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from neds_slam.datasets.base import RGBDDataset
from neds_slam.datasets.errors import DatasetError
from neds_slam.datasets.image_io import scale_intrinsics
from neds_slam.datasets.registration import ColorCameraConfig, sample_bilinear

#: Neighbouring depths that differ by more than this fraction of the depth are a jump (an outline).
DEPTH_JUMP_FRACTION = 0.04
#: Blur of the edge maps, in pixels at 640 px width (scaled with the image), so the score is smooth
#: over a few pixels of misalignment. `box_blur` makes it from boxes at least 3 px wide, so below about
#: 1.4 px (the working width's 0.5 and 1.0 px) it is 1.4 px.
EDGE_BLUR_PX_AT_640 = 2.0
#: The colour image's gradient is taken after a blur this wide (pixels at 640 px width): JPEG noise.
COLOR_BLUR_PX_AT_640 = 1.0
#: Pixels within this margin of the border are left out of the score (the sampled image's clamped edge).
BORDER_FRACTION = 0.05


@dataclass(frozen=True)
class SearchBox:
    """The colour cameras a search may reach, relative to the depth camera.

    Attributes:
        scale: largest |s - 1| of s_x = fx_c / fx and s_y = fy_c / fy.
        aspect: largest |s_x / s_y - 1| (both cameras have near-square pixels).
        shift_fraction: largest principal-point shift, as a fraction of the image width (along x) and
            height (along y), beyond what the scale moves it; at least `shift_px` pixels of the image
            searched.
        baseline_m: largest |t_x| in metres.
    """

    scale: float
    aspect: float
    shift_fraction: float
    baseline_m: float
    shift_px: float = 0.0

    def contains(self, params: tuple[float, ...], K: np.ndarray, size: tuple[int, int]) -> bool:
        """Whether (s_x, s_y, cx_c, cy_c, b) lies in the box for depth intrinsics K at (width, height)."""
        sx, sy, cx_c, cy_c, b = params
        if min(sx, sy) <= 0 or max(abs(sx - 1.0), abs(sy - 1.0)) > self.scale or abs(sx / sy - 1.0) > self.aspect:
            return False
        limit_x, limit_y = (max(self.shift_fraction * n, self.shift_px) for n in size)
        if abs(cx_c - K[0, 2]) > limit_x or abs(cy_c - K[1, 2]) > limit_y:
            return False
        return abs(b / (sx * K[0, 0])) <= self.baseline_m  # b = fx_c t_x

    def shrunk(self, factor: float) -> "SearchBox":
        """The box with every limit multiplied by `factor`."""
        return SearchBox(self.scale * factor, self.aspect * factor, self.shift_fraction * factor,
                         self.baseline_m * factor, self.shift_px * factor)


#: Every camera of one RGB-D device: a field up to 20 % wider or narrower than the depth camera's (a
#: Kinect v1's colour camera is 10 % wider), square pixels to 5 %, the principal point within 5 % of the
#: image of the depth camera's, a baseline up to 10 cm (a Kinect's is 2.5 cm). An unbounded search went
#: to a negative focal length on the 48 x 36 synthetic room, and to a 1.5 m baseline.
PLAUSIBLE = SearchBox(scale=0.2, aspect=0.05, shift_fraction=0.05, baseline_m=0.10)
#: The colour as it is, given room for the pixel-level noise of the score (two pixels of the working
#: frame, 2 % of scale, 1 cm of baseline): the nominal model the estimate is compared with.
NEAR_IDENTITY = SearchBox(scale=0.02, aspect=0.02, shift_fraction=0.0, baseline_m=0.01, shift_px=2.0)
#: The estimate must line the outlines up this many times better than the best camera near the identity
#: to be worth registering (real unregistered Kinect frames: 1.9x; the ray-cast two-camera scene: 2.2x;
#: the registered synthetic room: 1.0-1.5x, the most at 48 x 36 where its score is mostly pixel noise).
MIN_SIGNIFICANT_GAIN = 1.5
#: An estimate outside `PLAUSIBLE` shrunk by this factor lies at its edge: the score still rose towards
#: a limit, so there was no peak to find (the registered synthetic room's 1.4-1.5x at 48 x 36 and 96 x 72
#: were at 1.2x scale and a 9.9 cm baseline); real estimates lie well inside (0.9x scale, 2.3 cm).
EDGE_FACTOR = 0.9


@dataclass(frozen=True)
class ColorCalibration:
    """The estimate and how much better it aligns the edges than colour used as it is.

    Attributes:
        camera: the estimated colour camera (at the depth images' native size: same width and height).
        score: the edge correlation under it (1 = identical maps; about 0.05-0.3 on real frames).
        identity_score: the correlation with colour used as is (colour camera = depth camera).
        nominal_score: the best correlation of a camera within `NEAR_IDENTITY` of the depth camera (the
            colour as it is, allowed the pixel-level fit the estimate is allowed too).
        frames: how many frames were used.
        at_edge: whether the estimate lies at the edge of `PLAUSIBLE` (see `EDGE_FACTOR`).
    """

    camera: ColorCameraConfig
    score: float
    identity_score: float
    nominal_score: float
    frames: int
    at_edge: bool = False

    @property
    def gain(self) -> float:
        """score / nominal_score: how many times better the outlines line up under the estimate than
        near the colour as it is (0 when the estimate does not correlate at all; infinite when only it does)."""
        if self.score <= 0:
            return 0.0
        return self.score / self.nominal_score if self.nominal_score > 0 else float("inf")

    @property
    def significant(self) -> bool:
        """Whether registering with the estimate is worth it: `MIN_SIGNIFICANT_GAIN`, inside the box."""
        return self.gain >= MIN_SIGNIFICANT_GAIN and not self.at_edge


def box_blur(image: np.ndarray, sigma: float) -> np.ndarray:
    """An approximately Gaussian blur of [H, W] by three box filters of matching variance (edges repeat)."""
    # Three passes of width w = 2r + 1 have variance 3 (w^2 - 1) / 12 = r (r + 1): r = sqrt(sigma^2 + 1/4) - 1/2.
    radius = max(1, int(round(np.sqrt(sigma * sigma + 0.25) - 0.5)))
    out = image.astype(np.float64)
    for axis in (0, 1):
        for _ in range(3):
            padded = np.pad(out, [(radius + 1, radius) if a == axis else (0, 0) for a in range(2)], mode="edge")
            sums = np.cumsum(padded, axis=axis)
            hi = np.take(sums, np.arange(2 * radius + 1, sums.shape[axis]), axis=axis)
            lo = np.take(sums, np.arange(0, sums.shape[axis] - 2 * radius - 1), axis=axis)
            out = (hi - lo) / (2 * radius + 1)
    return out


def depth_jumps(depth_m: np.ndarray) -> np.ndarray:
    """float [H, W]: 1 on both pixels of every horizontal or vertical neighbour pair whose depths (both
    valid) differ by > DEPTH_JUMP_FRACTION, else 0. Both, so that the map is centred on the outline
    (between the two pixels) as the colour gradient's central differences are."""
    jumps = np.zeros(depth_m.shape)
    for axis in (0, 1):
        a = np.take(depth_m, np.arange(depth_m.shape[axis] - 1), axis=axis)
        b = np.take(depth_m, np.arange(1, depth_m.shape[axis]), axis=axis)
        jump = (a > 0) & (b > 0) & (np.abs(a - b) > DEPTH_JUMP_FRACTION * np.minimum(a, b))
        if axis == 0:
            jumps[1:, :] += jump
            jumps[:-1, :] += jump
        else:
            jumps[:, 1:] += jump
            jumps[:, :-1] += jump
    return np.minimum(jumps, 1.0)


def foreground_depth(depth_m: np.ndarray, radius: int = 3) -> np.ndarray:
    """The nearest valid depth within `radius` pixels (an outline belongs to the nearer surface), the
    frame's median where none is valid."""
    valid = depth_m > 0
    fill = float(np.median(depth_m[valid])) if valid.any() else 1.0
    far = np.where(valid, depth_m, np.inf)
    out = far.copy()
    for axis in (0, 1):
        padded = np.pad(out, [(radius, radius) if a == axis else (0, 0) for a in range(2)], mode="edge")
        out = np.min(np.stack([np.take(padded, np.arange(k, k + out.shape[axis]), axis=axis)
                               for k in range(2 * radius + 1)]), axis=0)
    return np.where(np.isfinite(out), out, fill)


@dataclass(frozen=True)
class _Frame:
    jumps: np.ndarray  # [H, W] blurred depth-jump map
    gradient: np.ndarray  # [H, W, 1] blurred colour-gradient magnitude
    depth: np.ndarray  # [H, W] foreground depth (metres)


def _prepare(color: np.ndarray, depth_m: np.ndarray) -> _Frame:
    scale = depth_m.shape[1] / 640.0
    gray = color.astype(np.float64).mean(axis=-1)
    smooth = box_blur(gray, COLOR_BLUR_PX_AT_640 * scale)
    gy, gx = np.gradient(smooth)
    gradient = box_blur(np.hypot(gx, gy), EDGE_BLUR_PX_AT_640 * scale)
    jumps = box_blur(depth_jumps(depth_m), EDGE_BLUR_PX_AT_640 * scale)
    return _Frame(jumps, gradient[..., None].astype(np.float32), foreground_depth(depth_m))


class _Objective:
    """The edge correlation of the frames as a function of (s_x, s_y, cx_c, cy_c, b)."""

    def __init__(self, frames: list[_Frame], K_depth: np.ndarray) -> None:
        self.frames = frames
        self.K = K_depth
        height, width = frames[0].jumps.shape
        self.v, self.u = np.mgrid[0:height, 0:width].astype(np.float64)
        margin = int(round(BORDER_FRACTION * min(height, width)))
        self.inner = (slice(margin, height - margin), slice(margin, width - margin))
        self.jumps = [self._normalised(f.jumps[self.inner]) for f in frames]
        # The outlines' mean inverse depth: the baseline b shifts them by b * this on average.
        weights = sum(float(f.jumps[self.inner].sum()) for f in frames)
        self.inverse_depth = (sum(float((f.jumps[self.inner] / f.depth[self.inner]).sum()) for f in frames)
                              / max(weights, 1e-12))

    @staticmethod
    def _normalised(a: np.ndarray) -> np.ndarray:
        a = a - a.mean()
        return a / (np.sqrt((a * a).mean()) + 1e-12)

    def __call__(self, params: tuple[float, float, float, float, float]) -> float:
        sx, sy, cx_c, cy_c, b = params
        total = 0.0
        for frame, jumps in zip(self.frames, self.jumps):
            u = cx_c + sx * (self.u - self.K[0, 2]) + b / frame.depth
            v = cy_c + sy * (self.v - self.K[1, 2])
            sampled = sample_bilinear(frame.gradient, u.astype(np.float32), v.astype(np.float32))[..., 0]
            total += float((self._normalised(sampled[self.inner]) * jumps).mean())
        return total / len(self.frames)


#: The estimate works on frames downsampled to about this width (half of a Kinect's 640): the edge maps
#: are blurred over a few pixels anyway, and every evaluation is 4 times cheaper.
WORKING_WIDTH = 320


def estimate_color_camera(dataset: RGBDDataset, *, frames: int = 40, free_aspect: bool = False) -> ColorCalibration:
    """Estimate the colour camera of `dataset` from up to `frames` of its frames, spread over the sequence.

    The dataset must use its colour as is (no `color_camera` set) and be at its native size (no
    downscale): the estimate is for camera.yaml's `color:` block, at the colour images' native size
    (which must be the depth's). The baseline is the least determined part: the score changes by about 1 %
    over a centimetre of it (its parallax is a pixel or two at typical depths), and on the ray-cast test
    scene it comes out 0.7 cm short of the true 2.5 cm.

    Args:
        dataset: an opened dataset (`neds_slam.datasets.open`).
        frames: how many frames to use (each adds about 5 ms to an evaluation; there are about 600). On
            7-Scenes two interleaved sets of 40 agree within 0.7 px and 0.08 cm; the two halves of 250 frames,
            which see different parts of the room, within 3.4 px (fx) and 0.6 cm (docs/datasets.md).
        free_aspect: estimate fy apart from fx (otherwise the colour pixels have the depth camera's aspect).

    Returns:
        The estimate and its scores.

    Raises:
        DatasetError: for a dataset registered already, not at its native size, or without frames with
            enough valid depth.
    """
    if dataset.color_camera is not None:
        raise DatasetError(dataset.root, f"its colour is registered already (by {dataset.color_camera_source}); "
                                         "estimate from the colour as it is")
    if dataset.config.downscale != 1.0:
        raise DatasetError(dataset.root, "open it at its native size (dataset.downscale 1) to estimate its colour camera")
    factor = max(1, int(round(dataset.width / WORKING_WIDTH)))
    positions = np.unique(np.linspace(0, len(dataset) - 1, num=min(frames, len(dataset))).round().astype(int))
    prepared = []
    for position in positions:
        frame = dataset[int(position)]
        color, depth = _downsampled(frame.color, frame.depth, factor)
        if (depth > 0).mean() > 0.2:
            prepared.append(_prepare(color, depth))
    if not prepared:
        raise DatasetError(dataset.root, f"none of the {len(positions)} frames used has valid depth on more than "
                                         "20 % of its pixels: nothing to estimate the colour camera from")
    # The working frame is the native one cropped to a multiple of the factor (no pixel centre moves), then
    # downsampled by it: exactly 1 / factor, pixel centres at integers at both sizes.
    working_size = prepared[0].jumps.shape[::-1]
    cropped_size = (working_size[0] * factor, working_size[1] * factor)
    K = scale_intrinsics(dataset.K, cropped_size, working_size)
    objective = _Objective(prepared, K)
    identity = (1.0, 1.0, float(K[0, 2]), float(K[1, 2]), 0.0)
    space = _SearchSpace(objective.inverse_depth, free_aspect)
    nominal = _climb(objective, identity, [0.005, 0.5, 0.5, 0.0025 * float(K[0, 0])],
                     lambda p: NEAR_IDENTITY.contains(p, K, working_size), space)
    best = _search(objective, identity, K, space)
    if objective(nominal) > objective(best):  # the estimate is never worse than the colour as it is
        best = nominal
    sx, sy, cx_c, cy_c, b = best
    working_color_K = np.array([[sx * K[0, 0], 0.0, cx_c], [0.0, sy * K[1, 1], cy_c], [0.0, 0.0, 1.0]])
    color_K = scale_intrinsics(working_color_K, working_size, cropped_size)
    # The parallax b = fx_c t_x is in working pixels x metres: t_x is the same at both sizes.
    translation_x = b / working_color_K[0, 0]
    camera = ColorCameraConfig(fx=round(float(color_K[0, 0]), 2), fy=round(float(color_K[1, 1]), 2),
                               cx=round(float(color_K[0, 2]), 2), cy=round(float(color_K[1, 2]), 2),
                               translation_m=(round(float(translation_x), 4), 0.0, 0.0))
    at_edge = not PLAUSIBLE.shrunk(EDGE_FACTOR).contains(best, K, working_size)
    return ColorCalibration(camera, objective(best), objective(identity), objective(nominal), len(prepared), at_edge)


def _downsampled(color: np.ndarray, depth: np.ndarray, factor: int) -> tuple[np.ndarray, np.ndarray]:
    """Colour block means and each block's nearest valid depth (an outline stays an outline)."""
    if factor == 1:
        return color, depth
    height, width = depth.shape[0] - depth.shape[0] % factor, depth.shape[1] - depth.shape[1] % factor
    blocks = color[:height, :width].reshape(height // factor, factor, width // factor, factor, 3)
    far = np.where(depth > 0, depth, np.inf)[:height, :width].reshape(height // factor, factor, width // factor, factor)
    nearest = far.min(axis=(1, 3))
    return blocks.mean(axis=(1, 3)), np.where(np.isfinite(nearest), nearest, 0.0)


def _best_shift(objective: _Objective, scale: float, cx: float, cy: float, limit_px: float) -> tuple[float, float]:
    """The shift (dx, dy) of the colour principal point, within +-limit_px, that best aligns the colour
    gradient scaled by `scale` about (cx, cy) with the depth jumps: the peak of their cross-correlation,
    summed over the frames (by FFT: one evaluation per scale instead of one per shift)."""
    total = None
    for frame in objective.frames:
        u = cx + scale * (objective.u - cx)
        v = cy + scale * (objective.v - cy)
        sampled = sample_bilinear(frame.gradient, u.astype(np.float32), v.astype(np.float32))[..., 0]
        a = sampled - sampled.mean()
        j = frame.jumps - frame.jumps.mean()
        # corr[dy, dx] = sum_p a(p + d) j(p): the gradient at p + d belongs to the outline at p.
        corr = np.real(np.fft.ifft2(np.fft.fft2(a) * np.conj(np.fft.fft2(j))))
        corr /= np.sqrt((a * a).sum() * (j * j).sum()) + 1e-12
        total = corr if total is None else total + corr
    height, width = total.shape
    limit = int(limit_px)
    dys = np.r_[0:limit + 1, -limit:0]
    dxs = np.r_[0:limit + 1, -limit:0]
    window = total[np.ix_(dys % height, dxs % width)]
    row, column = np.unravel_index(np.argmax(window), window.shape)
    # The sample at p + d is colour pixel cx + s (p + d - cx) = (cx + s d) + s (p - cx): a shift d of the
    # sampled image is a shift s d of the colour principal point.
    return scale * float(dxs[column]), scale * float(dys[row])


@dataclass(frozen=True)
class _SearchSpace:
    """The coordinates the coordinate search steps: (s, u0, cy_c, b) with s_x = s_y = s, or with
    `free_aspect` (s_x, s_y, u0, cy_c, b); u0 = cx_c + b * inverse_depth (the shift at the outlines' depth)."""

    inverse_depth: float
    free_aspect: bool

    def coordinates(self, params: tuple[float, ...]) -> list[float]:
        sx, sy, cx_c, cy_c, b = params
        shift = cx_c + b * self.inverse_depth
        return [sx, sy, shift, cy_c, b] if self.free_aspect else [sx, shift, cy_c, b]

    def params(self, coordinates: list[float]) -> tuple[float, ...]:
        if self.free_aspect:
            sx, sy, shift, cy_c, b = coordinates
        else:
            sx, shift, cy_c, b = coordinates
            sy = sx
        return (sx, sy, shift - b * self.inverse_depth, cy_c, b)

    def steps(self, steps: list[float]) -> list[float]:
        """The coordinates' steps from (scale, u0 in pixels, cy_c in pixels, b): `scale` for each scale."""
        scale, shift_x, shift_y, baseline = steps
        return [scale, scale, shift_x, shift_y, baseline] if self.free_aspect else [scale, shift_x, shift_y, baseline]


def _search(objective: _Objective, identity: tuple, K: np.ndarray, space: _SearchSpace) -> tuple[float, ...]:
    """For each scale, the best shift by cross-correlation (no baseline); then a grid over the baseline
    with the shift along x re-fitted (the two trade against each other at the typical depth); then a
    coordinate search with halving steps; every candidate within `PLAUSIBLE`."""
    height, width = objective.u.shape
    px = width / 640.0  # pixel counts below are at 640 px width
    cx, cy = float(K[0, 2]), float(K[1, 2])

    def allowed(params: tuple) -> bool:
        return PLAUSIBLE.contains(params, K, (width, height))

    best, best_score = identity, objective(identity)
    for scale in np.arange(0.8, 1.2001, 0.02):
        dx, dy = _best_shift(objective, float(scale), cx, cy, 32 * px)
        candidate = (float(scale), float(scale), cx + dx, cy + dy, 0.0)
        if not allowed(candidate):
            continue
        score = objective(candidate)
        if score > best_score:
            best, best_score = candidate, score
    base = best
    for b in np.arange(-60.0, 60.01, 10.0) * px:
        for dx in np.arange(-32, 32.01, 2) * px:
            candidate = (base[0], base[1], base[2] + dx, base[3], float(b))
            if not allowed(candidate):
                continue
            score = objective(candidate)
            if score > best_score:
                best, best_score = candidate, score
    climbed = _climb(objective, best, [0.01, 2.0 * px, 2.0 * px, 5.0 * px], allowed, space)
    return _refine(objective, climbed, [0.01, 2.0 * px, 2.0 * px, 5.0 * px], allowed, space)


def _refine(objective: _Objective, start: tuple, steps: list[float], allowed, space: _SearchSpace,
            rounds: int = 2) -> tuple[float, ...]:
    """The peak of a quadratic fitted to the score on a 3^d grid about `start` (steps as `_climb`'s), twice,
    the grid halved the second time. The score's peak is broad and bumpy at the sub-pixel scale, where a
    climb stops on whichever bump it meets first; the fitted quadratic's centre averages the bumps of the
    whole neighbourhood. Measured on 7-Scenes it changes the estimate by under 0.5 px and 0.1 cm and does
    not bring the two halves of a recording closer (docs/datasets.md)."""
    h = np.array(space.steps(steps), dtype=np.float64)
    centre = np.array(space.coordinates(tuple(start)), dtype=np.float64)
    best = tuple(start)
    d = len(centre)
    offsets = np.array(np.meshgrid(*[[-1.0, 0.0, 1.0]] * d, indexing="ij")).reshape(d, -1).T
    for _ in range(rounds):
        points, scores = [], []
        for offset in offsets:
            params = space.params(list(centre + offset * h))
            if allowed(params):
                points.append(offset)
                scores.append(objective(params))
        peak = _quadratic_peak(np.array(points), np.array(scores))
        if peak is not None:
            # Taken even where its own score is a little under the climb's: that bump is the noise.
            candidate = space.params(list(centre + peak * h))
            if allowed(candidate):
                best = candidate
                centre = np.array(space.coordinates(candidate))
        h = h / 2
    return best


def _quadratic_peak(points: np.ndarray, scores: np.ndarray) -> np.ndarray | None:
    """The maximum, within the unit box, of the least-squares quadratic through scores at points [P, d]
    (offsets in grid steps); None when the fit has no maximum (not negative definite) or too few points."""
    d = points.shape[1]
    pairs = [(i, j) for i in range(d) for j in range(i, d)]
    design = np.column_stack([np.ones(len(points)), points] + [points[:, i] * points[:, j] for i, j in pairs])
    if len(points) < design.shape[1]:
        return None
    coefficients = np.linalg.lstsq(design, scores, rcond=None)[0]
    gradient = coefficients[1:d + 1]
    hessian = np.zeros((d, d))
    for (i, j), c in zip(pairs, coefficients[d + 1:]):
        hessian[i, j] += c if i != j else 2.0 * c
        hessian[j, i] = hessian[i, j]
    if np.linalg.eigvalsh(hessian).max() >= 0:
        return None
    peak = np.linalg.solve(hessian, -gradient)
    return np.clip(peak, -1.0, 1.0)


def _climb(objective: _Objective, start: tuple, steps: list[float], allowed, space: _SearchSpace) -> tuple[float, ...]:
    """A coordinate search from `start` (s_x, s_y, cx_c, cy_c, b) over `space`'s coordinates: each stepped
    both ways while the score improves, then the steps halved, five times; only to candidates
    `allowed(params)`. `steps` are (scale, u0 in pixels, cy_c in pixels, b)."""
    steps = space.steps(steps)
    best = space.coordinates(tuple(start))
    best_score = objective(space.params(best))
    for _ in range(5):
        improved = True
        while improved:
            improved = False
            for k in range(len(best)):
                for sign in (-1.0, 1.0):
                    candidate = list(best)
                    candidate[k] += sign * steps[k]
                    params = space.params(candidate)
                    if not allowed(params):
                        continue
                    score = objective(params)
                    if score > best_score:
                        best, best_score, improved = candidate, score, True
        steps = [s / 2 for s in steps]
    return space.params(best)
