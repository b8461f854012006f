"""The 3DGS PLY layout: what the reference 3D Gaussian Splatting code, SuperSplat and most splat viewers read.

One `vertex` element, binary little endian, float32 properties in this order:

    x y z  nx ny nz  f_dc_0 f_dc_1 f_dc_2  opacity  scale_0 scale_1 scale_2  rot_0 rot_1 rot_2 rot_3

with `opacity` a logit, `scale_i` the natural log of the standard deviation in metres, `rot` a wxyz
quaternion (w first, not necessarily unit) and the colour as degree-0 spherical harmonics,
c = 0.5 + 0.28209479 f_dc. Normals are written as zeros (the layout carries them; nothing reads them).
A map with semantics adds `semantic_label` (int32) and `feature_0 .. feature_{D-1}` (float32) after
these; viewers ignore properties they do not know.

`read_ply` accepts any PLY with the required properties, in any order and of any numeric type, in binary
little or big endian or ASCII, with other elements after `vertex`. Higher-order SH (`f_rest_*`) is ignored
with a warning: the renderer draws view-independent colour.
"""

from __future__ import annotations

import io
import os
import re
import warnings
from pathlib import Path

import numpy as np
import torch

from neds_slam.export.atomic import write_bytes_atomic
from neds_slam.export.errors import ExportError, PlyError
from neds_slam.export.splats import SH_C0, GaussianSplats, as_splats

POSITION = ("x", "y", "z")
NORMAL = ("nx", "ny", "nz")
SH_DC = ("f_dc_0", "f_dc_1", "f_dc_2")
OPACITY = ("opacity",)
SCALE = ("scale_0", "scale_1", "scale_2")
ROTATION = ("rot_0", "rot_1", "rot_2", "rot_3")
REQUIRED = POSITION + SH_DC + OPACITY + SCALE + ROTATION
LABEL = "semantic_label"
FEATURE_PREFIX = "feature_"

_PLY_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1", "short": "i2", "int16": "i2",
    "ushort": "u2", "uint16": "u2", "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}
_FORMATS = {"binary_little_endian": "<", "binary_big_endian": ">", "ascii": None}
_MAX_HEADER_BYTES = 1 << 20


def write_ply(map_or_splats, path: str | os.PathLike, *, include_semantics: bool = True) -> Path:
    """Write a map in the 3DGS PLY layout (binary little endian), atomically.

    Args:
        map_or_splats: a `GaussianMap` (isotropic radius r written as three scales log r) or `GaussianSplats`.
        path: destination `.ply`; its folder must exist. An existing file is replaced only on success.
        include_semantics: also write `semantic_label` and `feature_*` when the map has them.

    Returns:
        `path` as a Path.

    Raises:
        ExportError: a quantity holds NaN or infinity (the message names it), or `path` cannot be written.
    """
    splats = as_splats(map_or_splats)
    columns: dict[str, np.ndarray] = {}
    n = splats.num_gaussians
    means = _numpy(splats.means, np.float32)
    columns.update(zip(POSITION, means.T))
    columns.update(zip(NORMAL, np.zeros((3, n), np.float32)))
    columns.update(zip(SH_DC, ((_numpy(splats.colors, np.float32) - 0.5) / np.float32(SH_C0)).T))
    columns["opacity"] = _numpy(splats.opacity_logits, np.float32)
    columns.update(zip(SCALE, _numpy(splats.log_scales, np.float32).T))
    columns.update(zip(ROTATION, _numpy(splats.quats, np.float32).T))
    if include_semantics and splats.labels is not None:
        columns[LABEL] = _numpy(splats.labels, np.int32)
    if include_semantics and splats.features is not None:
        features = _numpy(splats.features, np.float32)
        columns.update((f"{FEATURE_PREFIX}{i}", features[:, i]) for i in range(features.shape[1]))
    for name, values in columns.items():
        if values.dtype.kind == "f" and not np.isfinite(values).all():
            index = int(np.flatnonzero(~np.isfinite(values))[0])
            raise ExportError(f"{path}: property '{name}' is not finite at Gaussian {index} ({values[index]})")
    return write_bytes_atomic(path, _encode(columns, n))


def read_ply(path: str | os.PathLike, *, device: torch.device | str = "cpu") -> GaussianSplats:
    """Read a 3DGS PLY into renderable `GaussianSplats`.

    Args:
        path: the `.ply` file.
        device: where the returned tensors live.

    Returns:
        The splats, with `labels` / `features` when the file has `semantic_label` / `feature_*`.

    Raises:
        PlyError: the file is missing, not a PLY, truncated, lacks a required property, or holds NaN or
            infinity in one (each message names the file and, where it applies, the property).
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as error:
        raise PlyError(f"{path}: cannot read: {error.strerror or error}") from error
    fmt, elements, body_start = _parse_header(path, data)
    vertex = _read_vertices(path, fmt, elements, data, body_start)
    names = vertex.dtype.names
    missing = [name for name in REQUIRED if name not in names]
    if missing:
        raise PlyError(f"{path}: element 'vertex' lacks required properties {', '.join(missing)} "
                       f"(the 3DGS layout needs {' '.join(REQUIRED)})")
    rest = [name for name in names if name.startswith("f_rest_")]
    if rest:
        warnings.warn(f"{path}: {len(rest)} higher-order spherical-harmonic properties (f_rest_*) ignored; "
                      "colors use the degree-0 term only", stacklevel=2)

    def stack(props: tuple[str, ...]) -> np.ndarray:
        for name in props:
            column = vertex[name]
            if column.dtype.kind == "f" and not np.isfinite(column).all():
                index = int(np.flatnonzero(~np.isfinite(column))[0])
                raise PlyError(f"{path}: property '{name}' is not finite at vertex {index} ({column[index]})")
        return np.stack([vertex[name].astype(np.float32) for name in props], axis=-1)

    to_torch = lambda a: torch.from_numpy(np.ascontiguousarray(a)).to(device)  # noqa: E731
    colors = np.float32(0.5) + np.float32(SH_C0) * stack(SH_DC)
    feature_names = sorted((n for n in names if re.fullmatch(rf"{FEATURE_PREFIX}\d+", n)),
                           key=lambda n: int(n[len(FEATURE_PREFIX):]))
    features = to_torch(stack(tuple(feature_names))) if feature_names else None
    labels = to_torch(vertex[LABEL].astype(np.int64)) if LABEL in names else None
    return GaussianSplats(means=to_torch(stack(POSITION)), log_scales=to_torch(stack(SCALE)),
                          quats=to_torch(stack(ROTATION)), opacity_logits=to_torch(stack(OPACITY)[:, 0]),
                          colors=to_torch(colors), features=features, labels=labels)


def _numpy(tensor: torch.Tensor, dtype) -> np.ndarray:
    return np.ascontiguousarray(tensor.detach().cpu().numpy().astype(dtype, copy=False))


def _encode(columns: dict[str, np.ndarray], n: int) -> bytes:
    dtype = np.dtype([(name, values.dtype.newbyteorder("<")) for name, values in columns.items()])
    records = np.empty(n, dtype=dtype)
    for name, values in columns.items():
        records[name] = values
    ply_type = {"f4": "float", "i4": "int"}
    header = ["ply", "format binary_little_endian 1.0", "comment written by neds_slam.export",
              f"element vertex {n}"]
    header += [f"property {ply_type[values.dtype.str[1:]]} {name}" for name, values in columns.items()]
    header.append("end_header")
    return ("\n".join(header) + "\n").encode("ascii") + records.tobytes()


def _parse_header(path: Path, data: bytes) -> tuple[str, list[tuple[str, int, list[tuple[str, str]]]], int]:
    """(format, [(element name, count, [(property, numpy type)])], offset of the first body byte)."""
    if not data.startswith(b"ply"):
        raise PlyError(f"{path}: not a PLY file (it does not start with 'ply')")
    match = re.search(rb"end_header[ \t]*\r?\n", data[:_MAX_HEADER_BYTES])
    if match is None:
        raise PlyError(f"{path}: truncated or corrupt PLY header (no 'end_header' line)")
    fmt = None
    elements: list[tuple[str, int, list[tuple[str, str]]]] = []
    for number, raw in enumerate(data[:match.start()].decode("ascii", "replace").splitlines()[1:], start=2):
        words = raw.split()
        if not words or words[0] in ("comment", "obj_info"):
            continue
        try:
            if words[0] == "format":
                fmt = words[1]
                if fmt not in _FORMATS:
                    raise PlyError(f"{path}: unsupported PLY format '{fmt}'")
            elif words[0] == "element":
                elements.append((words[1], int(words[2]), []))
            elif words[0] == "property":
                if not elements:
                    raise PlyError(f"{path}: header line {number}: property before any element")
                if words[1] == "list":
                    elements[-1][2].append((words[4], "list"))
                elif words[1] in _PLY_TYPES:
                    elements[-1][2].append((words[2], _PLY_TYPES[words[1]]))
                else:
                    raise PlyError(f"{path}: header line {number}: property '{words[2]}' has unknown type "
                                   f"'{words[1]}'")
            else:
                raise PlyError(f"{path}: header line {number}: unknown keyword '{words[0]}'")
        except (IndexError, ValueError) as error:
            if isinstance(error, PlyError):
                raise
            raise PlyError(f"{path}: header line {number} is malformed: {raw.strip()!r}") from error
    if fmt is None:
        raise PlyError(f"{path}: the PLY header has no 'format' line")
    return fmt, elements, match.end()


def _read_vertices(path: Path, fmt: str, elements, data: bytes, start: int) -> np.ndarray:
    """The `vertex` element as a numpy structured array (elements after it are never read)."""
    offset = start
    for name, count, props in elements:
        if any(kind == "list" for _, kind in props):
            if name == "vertex":
                raise PlyError(f"{path}: element 'vertex' has list properties, which the 3DGS layout never has")
            raise PlyError(f"{path}: element '{name}' with list properties precedes 'vertex'")
        dtype = np.dtype([(prop, kind) for prop, kind in props])
        if fmt == "ascii":
            if name != "vertex":
                raise PlyError(f"{path}: ASCII PLY with element '{name}' before 'vertex' is not supported")
            try:
                values = np.loadtxt(io.BytesIO(data[start:]), dtype=np.float64, max_rows=count, ndmin=2)
            except ValueError as error:
                raise PlyError(f"{path}: malformed ASCII vertex data: {error}") from error
            if values.shape != (count, len(props)):
                raise PlyError(f"{path}: truncated: element 'vertex' declares {count} vertices of "
                               f"{len(props)} values, found {values.shape[0]} rows")
            records = np.empty(count, dtype=dtype)
            for i, (prop, _) in enumerate(props):
                records[prop] = values[:, i]
            return records
        dtype = dtype.newbyteorder(_FORMATS[fmt])
        size = count * dtype.itemsize
        if name == "vertex":
            if len(data) - offset < size:
                raise PlyError(f"{path}: truncated: element 'vertex' declares {count} vertices of "
                               f"{dtype.itemsize} bytes ({size} bytes) but only {len(data) - offset} bytes follow")
            return np.frombuffer(data, dtype=dtype, count=count, offset=offset)
        offset += size
    raise PlyError(f"{path}: no 'vertex' element")
