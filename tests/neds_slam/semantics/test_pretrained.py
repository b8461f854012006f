"""The real model-loading path (local directory or Hugging Face cache, never a download), exercised on
tiny randomly initialised DINOv2 and Depth Anything models saved with save_pretrained."""

import pytest
import torch

transformers = pytest.importorskip("transformers", reason="the models extra (transformers) is not installed")

from neds_slam.configs import ConfigError  # noqa: E402
from neds_slam.semantics.features import DepthAnythingSpatial, Dinov2Features  # noqa: E402
from neds_slam.semantics.pretrained import load_pretrained  # noqa: E402


def _dinov2_config(**extra):
    return transformers.Dinov2Config(hidden_size=32, num_hidden_layers=2, num_attention_heads=2, intermediate_size=64,
                                     patch_size=14, image_size=56, **extra)


@pytest.fixture(scope="module")
def tiny_dinov2(tmp_path_factory):
    """A 32-channel, 2-layer DINOv2 written with save_pretrained."""
    path = tmp_path_factory.mktemp("dinov2")
    torch.manual_seed(0)
    transformers.Dinov2Model(_dinov2_config()).save_pretrained(path)
    return path


@pytest.fixture(scope="module")
def tiny_depth_anything(tmp_path_factory):
    """A tiny Depth Anything (DINOv2 backbone, DPT head) written with save_pretrained."""
    path = tmp_path_factory.mktemp("depth_anything")
    backbone = _dinov2_config(out_features=["stage1", "stage2"], reshape_hidden_states=False)
    config = transformers.DepthAnythingConfig(backbone_config=backbone, reassemble_hidden_size=32,
                                              neck_hidden_sizes=[16, 32], fusion_hidden_size=16, head_hidden_size=8,
                                              reassemble_factors=[2, 1])
    torch.manual_seed(0)
    transformers.AutoModelForDepthEstimation.from_config(config).save_pretrained(path)
    return path


def test_dinov2_features_from_a_local_directory(tiny_dinov2):
    """Patch features come back [C, round(H/14), round(W/14)] without the class token, deterministic."""
    source = Dinov2Features(str(tiny_dinov2), torch.device("cpu"))
    color = torch.rand(60, 90, 3)
    features = source.features(None, color)
    assert source.channels == 32 and features.shape == (32, 4, 6)
    assert torch.isfinite(features).all()
    direct = transformers.AutoModel.from_pretrained(tiny_dinov2)
    assert torch.equal(source.features(None, color), features)
    assert sum(p.numel() for p in direct.parameters()) == sum(p.numel() for p in source.model.parameters())


def test_depth_anything_from_a_local_directory(tiny_depth_anything):
    """Relative depth comes back [1, H, W] at the frame's size, in [0, 1], the same for the same frame."""
    source = DepthAnythingSpatial(str(tiny_depth_anything), torch.device("cpu"))
    color = torch.rand(42, 56, 3)
    out = source.spatial(None, color, torch.ones(42, 56))
    assert out.shape == (1, 42, 56)
    assert float(out.min()) >= 0.0 and float(out.max()) <= 1.0
    assert torch.equal(source.spatial(None, color, torch.ones(42, 56)), out)


def test_missing_directory_names_the_key(tmp_path):
    """A path that is not there is an error naming the config key and what to put where."""
    with pytest.raises(ConfigError, match=r"semantics.dinov2_model: .*is not a directory.*huggingface-cli download"):
        load_pretrained("dinov2", str(tmp_path / "nothing"), key="semantics.dinov2_model")


def test_model_id_not_in_cache_is_an_error_not_a_download(tmp_path, monkeypatch):
    """A hub id absent from an empty cache fails at once (offline), naming the key."""
    monkeypatch.setenv("HF_HOME", str(tmp_path / "hf"))
    monkeypatch.setenv("HF_HUB_CACHE", str(tmp_path / "hf" / "hub"))
    with pytest.raises(ConfigError, match="semantics.depth_anything_model: .*not in the local Hugging Face cache"):
        load_pretrained("depth_anything", "depth-anything/Depth-Anything-V2-Small-hf", key="semantics.depth_anything_model")


def test_a_model_of_another_kind_is_refused(tiny_dinov2):
    """A DINOv2 folder given as Depth Anything is refused, naming both."""
    with pytest.raises(ConfigError, match="holds a 'dinov2' model"):
        load_pretrained("depth_anything", str(tiny_dinov2), key="semantics.depth_anything_model")
