"""examples/render_standalone.py runs end to end and writes a non-trivial PNG."""

import importlib.util
from pathlib import Path

import cv2

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "render_standalone.py"


def test_render_standalone_writes_png(tmp_path):
    """The example renders a tiny image whose colour panel is not just background."""
    spec = importlib.util.spec_from_file_location("render_standalone", EXAMPLE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    out = tmp_path / "r.png"
    assert module.main(["--out", str(out), "--width", "48", "--height", "32", "--gaussians", "2000"]) == 0
    image = cv2.imread(str(out))
    assert image.shape == (32, 3 * 48, 3)
    colour = image[:, :48]
    assert (colour.max(axis=2) > 60).mean() > 0.2
