"""Reading and writing the image files of every layout, with the per-frame checks.

Every reader raises a `DatasetError` naming the file when it is missing, unreadable, truncated or of the
wrong kind, so a bad file never turns into a wrong number later.
"""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path

import cv2
import numpy as np

from neds_slam.datasets.errors import DatasetError, DatasetFileNotFoundError

# A complete PNG ends with its IEND chunk, a complete JPEG with the EOI marker. OpenCV decodes many
# truncated files without complaint (grey or partial rows), so completeness is checked on the bytes.
_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_PNG_END = b"IEND\xaeB`\x82"
_JPEG_START = b"\xff\xd8"
_JPEG_END = b"\xff\xd9"
#: The starts of libjpeg's warnings about damaged data (the decoded pixels are then not the file's
#: content); any other text on stderr during a decode is passed on, not taken as the file's fault.
LIBJPEG_CORRUPTION_WARNINGS = ("Corrupt JPEG data", "Premature end of JPEG file", "Invalid SOS parameters",
                               "Application transferred too few scanlines")


def _read_bytes(path: Path) -> bytes:
    if not path.is_file():
        raise DatasetFileNotFoundError(path, "image file not found")
    data = path.read_bytes()
    if not data:
        raise DatasetError(path, "image file is empty")
    return data


def _check_complete(path: Path, data: bytes) -> None:
    if data.startswith(_PNG_SIGNATURE) and not data.rstrip(b"\x00").endswith(_PNG_END):
        raise DatasetError(path, "PNG file is truncated (no IEND chunk at the end)")
    if data.startswith(_JPEG_START) and not data.rstrip(b"\x00").endswith(_JPEG_END):
        raise DatasetError(path, "JPEG file is truncated (no end-of-image marker)")


def _decode(path: Path) -> np.ndarray:
    data = _read_bytes(path)
    _check_complete(path, data)
    if data.startswith(_JPEG_START):
        # libjpeg decodes corrupt data with only a warning printed to stderr ("Corrupt JPEG data: ...") and
        # garbage pixels; OpenCV reports nothing, so its stderr is read instead.
        image, printed = _decode_reading_stderr(data)
        corrupt = [line for line in printed.splitlines() if line.startswith(LIBJPEG_CORRUPTION_WARNINGS)]
        others = [line for line in printed.splitlines() if line and not line.startswith(LIBJPEG_CORRUPTION_WARNINGS)]
        if others:  # another thread's output caught in the window: hand it on
            print("\n".join(others), file=sys.stderr)
        if corrupt:
            raise DatasetError(path, f"corrupt JPEG data (the decoder says: {corrupt[0]})")
    else:
        image = cv2.imdecode(np.frombuffer(data, dtype=np.uint8), cv2.IMREAD_UNCHANGED)
    if image is None:
        raise DatasetError(path, "not a readable image")
    return image


def _decode_reading_stderr(data: bytes) -> tuple[np.ndarray | None, str]:
    """cv2.imdecode with file descriptor 2 (where C libraries print) redirected into a temporary file:
    (the image or None, what the decoder printed, stripped)."""
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile() as file:
        os.dup2(file.fileno(), 2)
        try:
            image = cv2.imdecode(np.frombuffer(data, dtype=np.uint8), cv2.IMREAD_UNCHANGED)
        finally:
            os.dup2(saved, 2)
            os.close(saved)
        file.seek(0)
        return image, file.read().decode("utf-8", errors="replace").strip()


def read_color(path: str | Path) -> np.ndarray:
    """Read a color image.

    Args:
        path: An 8- or 16-bit RGB(A) image file (any format OpenCV reads; alpha is dropped).

    Returns:
        float32 [H, W, 3] RGB in [0, 1].
    """
    path = Path(path)
    image = _decode(path)
    if image.ndim != 3 or image.shape[2] not in (3, 4):
        raise DatasetError(path, f"color image must have 3 or 4 channels, got shape {image.shape}")
    if image.dtype == np.uint8:
        scale = 255.0
    elif image.dtype == np.uint16:
        scale = 65535.0
    else:
        raise DatasetError(path, f"color image must be 8- or 16-bit, got {image.dtype}")
    rgb = cv2.cvtColor(image[:, :, :3], cv2.COLOR_BGR2RGB)
    return (rgb.astype(np.float32) / np.float32(scale)).clip(0.0, 1.0)


def read_depth_raw(path: str | Path) -> np.ndarray:
    """Read a 16-bit depth image without scaling.

    Args:
        path: A single-channel 16-bit PNG (or other lossless format).

    Returns:
        uint16 [H, W] raw depth units (0 = invalid).
    """
    path = Path(path)
    image = _decode(path)
    if image.ndim != 2:
        raise DatasetError(path, f"depth image must have one channel, got shape {image.shape}")
    if image.dtype != np.uint16:
        raise DatasetError(path, f"depth image must be 16-bit, got {image.dtype}")
    return image


def read_labels(path: str | Path) -> np.ndarray:
    """Read a semantic class-id image.

    Args:
        path: A single-channel 8- or 16-bit PNG whose pixel values are class ids.

    Returns:
        int64 [H, W] class ids (0 = unlabeled by the convention of every layout here).
    """
    path = Path(path)
    image = _decode(path)
    if image.ndim != 2:
        raise DatasetError(path, f"label image must have one channel, got shape {image.shape}")
    if image.dtype not in (np.uint8, np.uint16):
        raise DatasetError(path, f"label image must be 8- or 16-bit, got {image.dtype}")
    return image.astype(np.int64)


def write_color(path: str | Path, color: np.ndarray, *, jpeg_quality: int = 98) -> None:
    """Write a color image (JPEG if the suffix says so, else lossless).

    Args:
        path: Destination file; its suffix picks the format.
        color: float [H, W, 3] RGB in [0, 1].
        jpeg_quality: JPEG quality 0-100 (written with 4:4:4 chroma sampling).
    """
    if color.ndim != 3 or color.shape[2] != 3:
        raise ValueError(f"color must be [H, W, 3], got {color.shape}")
    bgr = cv2.cvtColor(np.round(np.clip(color, 0.0, 1.0) * 255.0).astype(np.uint8), cv2.COLOR_RGB2BGR)
    # Full-resolution chroma (4:4:4): the default 4:2:0 alone costs ~10 dB PSNR at colored edges, and
    # reconstructions are scored against these files.
    params = [cv2.IMWRITE_JPEG_QUALITY, int(jpeg_quality), cv2.IMWRITE_JPEG_SAMPLING_FACTOR, cv2.IMWRITE_JPEG_SAMPLING_FACTOR_444]
    _encode_to(Path(path), bgr, params)


def write_depth(path: str | Path, depth_m: np.ndarray, depth_scale: float) -> None:
    """Write a depth image as 16-bit PNG.

    Args:
        path: Destination .png file.
        depth_m: float [H, W] depth (camera z) in metres, 0 = invalid.
        depth_scale: Stored units per metre; values beyond 65535 units are stored as 0 (invalid).
    """
    if depth_m.ndim != 2:
        raise ValueError(f"depth_m must be [H, W], got {depth_m.shape}")
    raw = np.round(np.asarray(depth_m, dtype=np.float64) * depth_scale)
    raw[~np.isfinite(raw) | (raw > 65535) | (raw < 0)] = 0
    _encode_to(Path(path), raw.astype(np.uint16), [])


def write_labels(path: str | Path, labels: np.ndarray) -> None:
    """Write a class-id image as 16-bit PNG.

    Args:
        path: Destination .png file.
        labels: int [H, W] class ids in [0, 65535].
    """
    if labels.ndim != 2 or labels.min(initial=0) < 0 or labels.max(initial=0) > 65535:
        raise ValueError("labels must be [H, W] with ids in [0, 65535]")
    _encode_to(Path(path), labels.astype(np.uint16), [])


def _encode_to(path: Path, image: np.ndarray, params: list[int]) -> None:
    ok, buffer = cv2.imencode(path.suffix, image, params)
    if not ok:
        raise ValueError(f"could not encode {path}")
    path.write_bytes(buffer.tobytes())


def resize_area(image: np.ndarray, width: int, height: int) -> np.ndarray:
    """Resize a color image by area averaging (the anti-aliased choice for shrinking).

    Args:
        image: float32 [H, W, 3].
        width: Output width in pixels.
        height: Output height in pixels.

    Returns:
        float32 [height, width, 3].
    """
    if image.shape[1] == width and image.shape[0] == height:
        return image
    return cv2.resize(image, (width, height), interpolation=cv2.INTER_AREA)


def resize_nearest(image: np.ndarray, width: int, height: int) -> np.ndarray:
    """Resize depth or labels by picking the source pixel nearest each output pixel's centre.

    Averaging would blend depths across object edges and invent class ids, so nothing is mixed. The
    mapping uses the pixel-centre convention (u_src + 0.5 = (u_dst + 0.5) * W_src / W_dst), matching the
    intrinsics scaling in `scale_intrinsics`.

    Args:
        image: [H, W] array of any dtype.
        width: Output width in pixels.
        height: Output height in pixels.

    Returns:
        [height, width] array of the same dtype.
    """
    src_h, src_w = image.shape[:2]
    if src_w == width and src_h == height:
        return image
    cols = np.clip(np.floor((np.arange(width) + 0.5) * (src_w / width)).astype(np.int64), 0, src_w - 1)
    rows = np.clip(np.floor((np.arange(height) + 0.5) * (src_h / height)).astype(np.int64), 0, src_h - 1)
    return image[rows[:, None], cols[None, :]]


def scale_intrinsics(K: np.ndarray, src_size: tuple[int, int], dst_size: tuple[int, int]) -> np.ndarray:
    """Intrinsics of an image resized from src_size to dst_size, pixel centres at integers.

    Args:
        K: float [3, 3] pinhole intrinsics at src_size.
        src_size: (width, height) of the original image.
        dst_size: (width, height) of the resized image.

    Returns:
        float64 [3, 3] intrinsics at dst_size.
    """
    sx = dst_size[0] / src_size[0]
    sy = dst_size[1] / src_size[1]
    out = np.array(K, dtype=np.float64, copy=True)
    out[0, 0] *= sx
    out[0, 1] *= sx
    out[1, 1] *= sy
    # Pixel centres sit at integers, so the edge (u = -0.5) is what scales: cx' + 0.5 = (cx + 0.5) * sx.
    out[0, 2] = (K[0, 2] + 0.5) * sx - 0.5
    out[1, 2] = (K[1, 2] + 0.5) * sy - 0.5
    return out


def image_size(path: str | Path) -> tuple[int, int]:
    """(width, height) of an image file, decoding it once (used for the cheap checks at open time)."""
    image = _decode(Path(path))
    return int(image.shape[1]), int(image.shape[0])
