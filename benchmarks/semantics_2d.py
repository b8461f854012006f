"""The semantic path's 2D networks and per-pixel steps, timed: DINOv2 ViT-S/14 and Depth Anything V2 Small
forwards (random weights in the real architectures: the weights cannot be downloaded here, and the
forward's cost does not depend on their values), SCFF inference over a frame, one SCFF training step on a
window, and the decoder + cross-entropy of one mapping iteration with its backward.

    python benchmarks/semantics_2d.py [--width 1200 --height 680] [--device cuda] [--repeats 20]

Prints one row per step (median ms, with the spread over repeats). Needs transformers (the models extra)
for the two pretrained architectures; without it those rows say so.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from neds_slam.configs import SemanticsConfig  # noqa: E402
from neds_slam.semantics.fusion import SemanticNetworks  # noqa: E402
from neds_slam.semantics.loss import labelled_cross_entropy  # noqa: E402
from toolkit.recording import add_record_option, write_if_asked  # noqa: E402
from toolkit.timing import Timing, measure  # noqa: E402

WARMUP = 3


def pretrained_rows(width: int, height: int, device: torch.device, repeats: int) -> list[tuple[str, Timing | str]]:
    """(label, timing) of the two pretrained architectures' forwards; (label, why) when they cannot run."""
    try:
        import transformers
    except ImportError:
        return [("DINOv2 ViT-S/14, Depth Anything V2 Small", "skipped: transformers is not installed")]
    from neds_slam.semantics.features import _imagenet_input

    dtype = torch.float16 if device.type == "cuda" else torch.float32
    torch.manual_seed(0)
    dino = transformers.Dinov2Model(transformers.Dinov2Config(
        hidden_size=384, num_hidden_layers=12, num_attention_heads=6, intermediate_size=1536, patch_size=14,
        image_size=518)).to(device, dtype).eval()
    depth = transformers.AutoModelForDepthEstimation.from_config(transformers.DepthAnythingConfig(
        backbone_config=transformers.Dinov2Config(hidden_size=384, num_hidden_layers=12, num_attention_heads=6,
                                                  intermediate_size=1536, patch_size=14, image_size=518,
                                                  out_features=["stage3", "stage6", "stage9", "stage12"],
                                                  reshape_hidden_states=False),
        reassemble_hidden_size=384, neck_hidden_sizes=[48, 96, 192, 384], fusion_hidden_size=64, head_hidden_size=32,
        reassemble_factors=[4, 2, 1, 0.5])).to(device, dtype).eval()
    color = torch.rand(height, width, 3, device=device)
    x, gh, gw = _imagenet_input(color, dtype)
    rows = []
    with torch.no_grad():
        for name, model in ((f"DINOv2 ViT-S/14 forward ({gw * 14}x{gh * 14}, {gh * gw} patches, {dtype})", dino),
                            (f"Depth Anything V2 Small forward ({gw * 14}x{gh * 14}, {dtype})", depth)):
            params = sum(p.numel() for p in model.parameters()) / 1e6
            rows.append((f"{name}, {params:.1f}M parameters",
                         measure(lambda: model(pixel_values=x), device, warmup=WARMUP, repeats=repeats)))
    return rows


def network_rows(width: int, height: int, device: torch.device, repeats: int) -> list[tuple[str, Timing]]:
    """(label, timing) of SCFF inference, an SCFF training step and the mapping iteration's decoder + CE."""
    config = SemanticsConfig(enabled=True)
    torch.manual_seed(0)
    nets = SemanticNetworks(config, 384, True, 16).to(device)
    semantic = torch.randn(384, round(height / 14), round(width / 14), device=device)
    spatial = torch.rand(1, height, width, device=device)
    labels = torch.randint(0, 16, (height, width), device=device)
    optimiser = torch.optim.Adam(nets.parameters(), lr=1e-3)
    rows = []
    with torch.no_grad():
        inference = measure(lambda: nets.codes(semantic, spatial, (height, width)), device, warmup=WARMUP,
                            repeats=repeats)
    rows.append((f"SCFF + encoder inference, whole {width}x{height} frame", inference))
    crop = (0, 0, min(height, config.scff_crop_px), min(width, config.scff_crop_px))

    def train_step():
        logits = nets.decoder(nets.codes(semantic, spatial, (height, width), crop))
        loss = labelled_cross_entropy(logits, labels[: crop[2], : crop[3]].reshape(-1), balanced=True)
        optimiser.zero_grad(set_to_none=True)
        loss.backward()
        optimiser.step()
    rows.append((f"SCFF training step ({crop[2]}x{crop[3]} window); x{config.scff_iterations} per keyframe",
                 measure(train_step, device, warmup=WARMUP, repeats=repeats)))
    rendered = torch.rand(height, width, 3, device=device, requires_grad=True)

    def mapping_term():
        logits = nets.decoder(rendered.reshape(-1, 3))
        loss = labelled_cross_entropy(logits, labels.reshape(-1), balanced=True)
        loss.backward()
    rows.append((f"decoder + balanced CE, forward and backward, {width * height} pixels (per mapping iteration)",
                 measure(mapping_term, device, warmup=WARMUP, repeats=repeats)))
    return rows


def cell(value: Timing | str) -> str:
    """A row's printed value: median ms with the spread, or why it was skipped."""
    if isinstance(value, str):
        return value
    return f"{value.median_ms:.2f} ms ({value.min_ms:.2f}-{value.max_ms:.2f})"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--width", type=int, default=1200)
    parser.add_argument("--height", type=int, default=680)
    parser.add_argument("--device", default="cuda" if torch.cuda.is_available() else "cpu")
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument("--skip-pretrained", action="store_true")
    add_record_option(parser)
    args = parser.parse_args(argv)
    device = torch.device(args.device)
    name = torch.cuda.get_device_name(device) if device.type == "cuda" else "CPU"
    rows = network_rows(args.width, args.height, device, args.repeats)
    if not args.skip_pretrained:
        rows += pretrained_rows(args.width, args.height, device, args.repeats)
    width = max(len(r[0]) for r in rows)
    print(f"semantic 2D path on {name}, {args.width}x{args.height}, median of {args.repeats} (min-max)")
    for label, value in rows:
        print(f"{label.ljust(width)}  {cell(value)}")
    write_if_asked(args.record, "semantics_2d", [{"step": label, "width": args.width, "height": args.height,
                                                  **value.row()} for label, value in rows if isinstance(value, Timing)],
                   script=__file__, argv=argv)
    return 0


if __name__ == "__main__":
    sys.exit(main())
