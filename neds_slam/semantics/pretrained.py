"""Loading the pretrained 2D models (DINOv2, Depth Anything) from local files only; nothing is downloaded.

A model reference is either a directory written by `save_pretrained` (or copied from a machine that has
the weights), or a Hugging Face model id already in the local cache ($HF_HOME, default
~/.cache/huggingface). Both go through transformers' `from_pretrained(..., local_files_only=True)`, so a
missing model is an error that says what to put where, never a download. docs/semantics.md says where to get the weights.
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path

import torch

from neds_slam.configs import ConfigError
from neds_slam.common.text_files import parse_json

#: kind -> (transformers auto class, accepted config.model_type values, what to fetch elsewhere)
MODEL_KINDS = {
    "dinov2": ("AutoModel", ("dinov2", "dinov2_with_registers"), "facebook/dinov2-small"),
    "depth_anything": ("AutoModelForDepthEstimation", ("depth_anything",), "depth-anything/Depth-Anything-V2-Small-hf"),
}


@contextlib.contextmanager
def _hub_offline():
    """HF_HUB_OFFLINE=1 for the duration. huggingface_hub reads it when first imported, so this guards
    only a first import inside the call; `local_files_only` is what keeps every call offline."""
    previous = os.environ.get("HF_HUB_OFFLINE")
    os.environ["HF_HUB_OFFLINE"] = "1"
    try:
        yield
    finally:
        if previous is None:
            os.environ.pop("HF_HUB_OFFLINE", None)
        else:
            os.environ["HF_HUB_OFFLINE"] = previous


def _missing(key: str, reference: str, kind: str, why: str) -> ConfigError:
    hub_id = MODEL_KINDS[kind][2]
    cache = os.environ.get("HF_HOME", str(Path.home() / ".cache" / "huggingface"))
    return ConfigError(
        f"{key}: {reference!r} {why}. Nothing is downloaded at run time: on a machine with internet run "
        f"`huggingface-cli download {hub_id} --local-dir {Path(hub_id).name}`, copy that folder here and set "
        f"{key}: /path/to/{Path(hub_id).name} (or put the model in the Hugging Face cache, {cache})")


def _check_model_type(model_type: str, expected: tuple[str, ...], key: str, reference: str) -> None:
    if model_type not in expected:
        raise ConfigError(f"{key}: {reference!r} holds a {model_type!r} model, expected one of {expected}")


def load_pretrained(kind: str, reference: str, *, key: str, device: torch.device | str = "cpu") -> torch.nn.Module:
    """The model `reference` names, in eval mode on `device` (fp16 on CUDA).

    Args:
        kind: "dinov2" or "depth_anything".
        reference: a local directory, or a model id in the local Hugging Face cache.
        key: the config key the reference came from (named in every error).
        device: where the model runs.

    Raises:
        ConfigError: transformers is missing, the reference is neither a directory nor cached, or it holds
            another kind of model.
    """
    if kind not in MODEL_KINDS:
        raise ValueError(f"kind: expected one of {sorted(MODEL_KINDS)}, got {kind!r}")
    try:
        import transformers
    except ImportError:
        raise ConfigError(f"{key}: the {kind} model needs transformers: pip install 'wsplat-neds-slam[models]'") from None
    auto_name, model_types, _ = MODEL_KINDS[kind]
    path = Path(reference).expanduser()
    looks_like_path = path.is_absolute() or reference.startswith((".", "~")) or path.exists()
    if looks_like_path and not path.is_dir():
        raise _missing(key, reference, kind, "is not a directory")
    if looks_like_path and not (path / "config.json").is_file():
        raise _missing(key, reference, kind, "has no config.json (not a save_pretrained folder)")
    if looks_like_path:
        _check_model_type(parse_json((path / "config.json").read_text()).get("model_type", ""), model_types, key, reference)
    auto = getattr(transformers, auto_name)
    with _hub_offline():
        try:
            model = auto.from_pretrained(str(path) if looks_like_path else reference, local_files_only=True)
        except (OSError, ValueError) as error:
            where = "could not be loaded" if looks_like_path else "is not in the local Hugging Face cache"
            raise _missing(key, reference, kind, f"{where} ({type(error).__name__}: {str(error).splitlines()[0]})") from None
    _check_model_type(getattr(model.config, "model_type", ""), model_types, key, reference)
    device = torch.device(device)
    model = model.to(device, torch.float16 if device.type == "cuda" else torch.float32)
    return model.eval().requires_grad_(False)
