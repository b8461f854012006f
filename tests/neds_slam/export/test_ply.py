"""3DGS PLY: round trips, a reference-layout file packed by hand, and bad input."""

import os
import struct

import numpy as np
import pytest
import torch

from neds_slam.export import ExportError, GaussianSplats, PlyError, read_ply, write_ply
from neds_slam.export.splats import SH_C0

from tests.neds_slam.export.export_fixtures import make_map

LAYOUT = ["x", "y", "z", "nx", "ny", "nz", "f_dc_0", "f_dc_1", "f_dc_2", "opacity",
          "scale_0", "scale_1", "scale_2", "rot_0", "rot_1", "rot_2", "rot_3"]


def _reference_ply(path, rows, *, rest: int = 0, fmt: str = "<", drop: str | None = None) -> None:
    """Write a 3DGS PLY with explicit struct packing: the layout plus `rest` f_rest_* after f_dc (as 3DGS does)."""
    names = LAYOUT[:9] + [f"f_rest_{i}" for i in range(rest)] + LAYOUT[9:]
    names = [n for n in names if n != drop]
    endian = {"<": "binary_little_endian", ">": "binary_big_endian"}[fmt]
    header = ["ply", f"format {endian} 1.0", f"element vertex {len(rows)}"]
    header += [f"property float {n}" for n in names] + ["end_header"]
    body = b"".join(struct.pack(f"{fmt}{len(names)}f", *[row.get(n, 0.25) for n in names]) for row in rows)
    path.write_bytes(("\n".join(header) + "\n").encode() + body)


def _reference_rows():
    return [
        {"x": 1.0, "y": -2.0, "z": 3.0, "f_dc_0": 0.0, "f_dc_1": 1.0, "f_dc_2": -1.0, "opacity": 2.0,
         "scale_0": np.log(0.1), "scale_1": np.log(0.2), "scale_2": np.log(0.05),
         "rot_0": 0.9, "rot_1": 0.1, "rot_2": -0.3, "rot_3": 0.2},
        {"x": 0.5, "y": 0.25, "z": -4.0, "f_dc_0": 0.5, "f_dc_1": -0.5, "f_dc_2": 2.0, "opacity": -1.0,
         "scale_0": -3.0, "scale_1": -3.0, "scale_2": -2.0, "rot_0": 1.0, "rot_1": 0.0, "rot_2": 0.0, "rot_3": 0.0},
    ]


def _check_reference(splats: GaussianSplats) -> None:
    rows = _reference_rows()
    f32 = lambda v: np.float32(v)  # noqa: E731
    for i, row in enumerate(rows):
        assert splats.means[i].tolist() == [f32(row["x"]), f32(row["y"]), f32(row["z"])]
        assert splats.log_scales[i].tolist() == [f32(row[f"scale_{k}"]) for k in range(3)]
        assert splats.quats[i].tolist() == [f32(row[f"rot_{k}"]) for k in range(4)]  # w first
        assert splats.opacity_logits[i].item() == f32(row["opacity"])
        expected_color = [0.5 + SH_C0 * row[f"f_dc_{k}"] for k in range(3)]
        np.testing.assert_allclose(splats.colors[i].numpy(), expected_color, rtol=1e-6)
    torch.testing.assert_close(splats.opacities, torch.sigmoid(torch.tensor([2.0, -1.0])))
    torch.testing.assert_close(splats.scales[0], torch.tensor([0.1, 0.2, 0.05]))
    assert not splats.is_isotropic()


def test_map_ply_map_round_trip(tmp_path, small_map):
    """map -> PLY -> map gives back every quantity to float32 precision, labels and features included."""
    path = write_ply(small_map, tmp_path / "map.ply")
    back = read_ply(path).to_map()
    assert back.num_gaussians == small_map.num_gaussians
    assert torch.equal(back.means, small_map.means)
    torch.testing.assert_close(back.radii, small_map.radii, rtol=1e-6, atol=0)
    torch.testing.assert_close(back.opacities, small_map.opacities, rtol=1e-6, atol=1e-7)
    torch.testing.assert_close(back.colors, small_map.colors, rtol=0, atol=2e-7)
    assert torch.equal(back.features, small_map.features) and torch.equal(back.labels, small_map.labels)


def test_written_header_is_the_3dgs_layout(tmp_path):
    """The header lists the 3DGS properties in order as float32, binary little endian, then our extras."""
    path = write_ply(make_map(3, feature_dim=2, labels=True), tmp_path / "m.ply")
    header = path.read_bytes().split(b"end_header\n")[0].decode().splitlines()
    assert header[:2] == ["ply", "format binary_little_endian 1.0"]
    assert "element vertex 3" in header
    props = [line.split()[1:] for line in header if line.startswith("property")]
    assert props[:17] == [["float", n] for n in LAYOUT]
    assert props[17:] == [["int", "semantic_label"], ["float", "feature_0"], ["float", "feature_1"]]
    assert path.stat().st_size == len("\n".join(header)) + len("\nend_header\n") + 3 * (17 * 4 + 4 + 2 * 4)


def test_written_values_follow_the_layout(tmp_path):
    """Raw values are logit opacity, log scale, w-first rotation, f_dc = (c - 0.5) / C0, zero normals."""
    gmap = make_map(2)
    data = write_ply(gmap, tmp_path / "m.ply").read_bytes()
    body = data[data.index(b"end_header\n") + len(b"end_header\n"):]
    row = struct.unpack("<17f", body[:68])
    assert row[:3] == tuple(np.float32(v) for v in gmap.means[0].tolist())
    assert row[3:6] == (0.0, 0.0, 0.0)
    np.testing.assert_allclose(row[6:9], ((gmap.colors[0] - 0.5) / SH_C0).numpy(), rtol=1e-6)
    assert row[9] == np.float32(gmap.opacity_logits[0].item())
    assert row[10:13] == (np.float32(gmap.log_radii[0].item()),) * 3
    assert row[13:17] == (1.0, 0.0, 0.0, 0.0)


def test_reads_reference_ply_with_higher_sh(tmp_path):
    """A hand-packed anisotropic 3DGS PLY with 45 f_rest_* is read exactly; the SH bands are warned about."""
    path = tmp_path / "ref.ply"
    _reference_ply(path, _reference_rows(), rest=45)
    with pytest.warns(UserWarning, match="45 higher-order"):
        splats = read_ply(path)
    _check_reference(splats)
    assert splats.labels is None and splats.features is None


def test_reads_big_endian_and_ascii(tmp_path):
    """Big-endian binary and ASCII PLYs with the same values read the same."""
    _reference_ply(tmp_path / "be.ply", _reference_rows(), fmt=">")
    _check_reference(read_ply(tmp_path / "be.ply"))
    names = LAYOUT
    lines = ["ply", "format ascii 1.0", "comment by hand", "element vertex 2"]
    lines += [f"property float {n}" for n in names] + ["end_header"]
    lines += [" ".join(repr(float(np.float32(row.get(n, 0.25)))) for n in names) for row in _reference_rows()]
    (tmp_path / "a.ply").write_text("\n".join(lines) + "\n")
    _check_reference(read_ply(tmp_path / "a.ply"))


def test_extra_elements_and_double_properties(tmp_path):
    """Properties stored as double and an element after `vertex` are handled."""
    rows = _reference_rows()
    header = ["ply", "format binary_little_endian 1.0", "element vertex 2"]
    header += [f"property double {n}" for n in LAYOUT] + ["element face 1", "property list uchar int vertex_indices",
                                                          "end_header"]
    body = b"".join(struct.pack("<17d", *[row.get(n, 0.0) for n in LAYOUT]) for row in rows)
    path = tmp_path / "d.ply"
    path.write_bytes(("\n".join(header) + "\n").encode() + body + struct.pack("<B3i", 3, 0, 1, 0))
    _check_reference(read_ply(path))


def test_truncated_file_names_file_and_sizes(tmp_path):
    """A PLY cut short raises PlyError naming the file and the missing byte count."""
    path = write_ply(make_map(10), tmp_path / "t.ply")
    path.write_bytes(path.read_bytes()[:-5])
    with pytest.raises(PlyError, match=r"t\.ply: truncated.*10 vertices"):
        read_ply(path)


def test_missing_property_is_named(tmp_path):
    """A PLY without `opacity` raises PlyError naming it."""
    _reference_ply(tmp_path / "m.ply", _reference_rows(), drop="opacity")
    with pytest.raises(PlyError, match=r"m\.ply.*lacks required properties opacity"):
        read_ply(tmp_path / "m.ply")


def test_nan_value_is_named(tmp_path):
    """A NaN in `scale_1` raises PlyError naming the property and the vertex."""
    rows = _reference_rows()
    rows[1]["scale_1"] = float("nan")
    _reference_ply(tmp_path / "n.ply", rows)
    with pytest.raises(PlyError, match=r"n\.ply: property 'scale_1' is not finite at vertex 1"):
        read_ply(tmp_path / "n.ply")


@pytest.mark.parametrize("content, message", [(b"", "not a PLY"), (b"hello", "not a PLY"),
                                              (b"ply\nformat binary_little_endian 1.0\nelement vertex 3\n", "end_header"),
                                              (b"ply\nelement vertex 0\nend_header\n", "no 'format'"),
                                              (b"ply\nformat binary_little_endian 1.0\nelement face 0\nend_header\n",
                                               "no 'vertex'"),
                                              (b"ply\nformat binary_little_endian 1.0\nelement vertex 1\n"
                                               b"property quad x\nend_header\n", "unknown type 'quad'")])
def test_unreadable_files(tmp_path, content, message):
    """Empty, non-PLY and malformed-header files raise PlyError naming the file and what is wrong."""
    path = tmp_path / "bad.ply"
    path.write_bytes(content)
    with pytest.raises(PlyError, match=message) as info:
        read_ply(path)
    assert "bad.ply" in str(info.value)


def test_missing_file(tmp_path):
    """A missing file raises PlyError (a ValueError) naming it."""
    with pytest.raises(ValueError, match="absent.ply: cannot read"):
        read_ply(tmp_path / "absent.ply")


def test_write_rejects_nan_and_keeps_the_old_file(tmp_path):
    """A map with a NaN mean is refused (naming the property) and the previous file stays as it was."""
    path = write_ply(make_map(4), tmp_path / "keep.ply")
    before = path.read_bytes()
    bad = make_map(4)
    bad.means[2, 1] = float("nan")
    with pytest.raises(ExportError, match=r"keep\.ply: property 'y' is not finite at Gaussian 2"):
        write_ply(bad, path)
    assert path.read_bytes() == before
    assert sorted(os.listdir(tmp_path)) == ["keep.ply"]


def test_write_to_unwritable_path(tmp_path):
    """A destination in a missing folder raises ExportError naming the path."""
    with pytest.raises(ExportError, match="no_such_dir"):
        write_ply(make_map(2), tmp_path / "no_such_dir" / "m.ply")


def test_failed_write_leaves_no_temporary(tmp_path, monkeypatch):
    """If writing fails midway the old file is intact and no temporary file remains."""
    path = write_ply(make_map(4), tmp_path / "m.ply")
    before = path.read_bytes()

    def fail(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "fsync", fail)
    with pytest.raises(ExportError, match=r"m\.ply: cannot write: No space left on device"):
        write_ply(make_map(8), path)  # named by the user's path, not the temporary one
    assert path.read_bytes() == before and os.listdir(tmp_path) == ["m.ply"]


def test_renders_of_map_and_ply_are_identical(tmp_path, small_map):
    """The map and its PLY (read back as anisotropic-capable splats) render the same images."""
    wsplat = pytest.importorskip("wsplat")
    if not hasattr(wsplat, "render"):
        pytest.skip("wsplat.render has not landed")
    splats = read_ply(write_ply(small_map, tmp_path / "m.ply"))
    K = torch.tensor([[35.0, 0.0, 19.5], [0.0, 36.0, 14.5], [0.0, 0.0, 1.0]])
    camera_from_world = torch.eye(4)
    a = wsplat.render(small_map.means, small_map.opacities, small_map.colors, camera_from_world, K, 40, 30,
                      radii=small_map.radii)
    b = wsplat.render(splats.means, splats.opacities, splats.colors, camera_from_world, K, 40, 30,
                      scales=splats.scales, quats=splats.quats)
    assert a.alpha.max() > 0.5
    for name in ("color", "depth", "alpha"):
        torch.testing.assert_close(getattr(b, name), getattr(a, name), rtol=1e-5, atol=1e-5)
