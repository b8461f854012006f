"""Where the semantic path's time goes on a real frame: the head, the 2D features, the spatial feature, the
codes, and a keyframe's SCFF training, each timed (device-synchronised), then a torch profiler table of one
keyframe's `frame_inputs` (top operations by device and by host time).

    python benchmarks/semantic_profile.py DATA [--config replica] [--device cuda] [--repeats 5]

DATA is any dataset folder the run command reads (the synthetic room: `neds-slam synth DATA --width 1200
--height 680`); the config's semantics section is used with `enabled: true` (the synthetic room's
simulated features and GT head unless the config says otherwise).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent))
from neds_slam import datasets  # noqa: E402
from neds_slam.configs import load_config  # noqa: E402
from neds_slam.semantics.fusion import SemanticSystem  # noqa: E402
from toolkit.recording import add_record_option, write_if_asked  # noqa: E402
from toolkit.timing import measure  # noqa: E402

DEFAULT_SEMANTICS = {"enabled": True, "head": "gt", "features": "sim", "spatial": "sensor"}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("data", type=Path)
    parser.add_argument("--config", default="replica")
    parser.add_argument("--device", default="cuda" if torch.cuda.is_available() else "cpu")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--rows", type=int, default=25, help="profiler rows per table")
    add_record_option(parser)
    args = parser.parse_args(argv)
    device = torch.device(args.device)
    config = load_config(args.config, overrides={"semantics": DEFAULT_SEMANTICS})
    dataset = datasets.open(args.data, config.dataset)
    system = SemanticSystem(config.semantics, dataset, device)
    frames = [dataset[i] for i in range(min(4, len(dataset)))]
    frame = frames[0]
    color = torch.from_numpy(frame.color).to(device)
    depth = torch.from_numpy(frame.depth).to(device)
    for f in frames:  # a replay buffer as after a few keyframes
        system.frame_inputs(f, torch.from_numpy(f.color).to(device), torch.from_numpy(f.depth).to(device), keyframe=True)
    rows = [
        ("head labels (to the device)", lambda: torch.from_numpy(system.head.labels(frame)).to(device)),
        ("F_df (features)", lambda: system.features.features(frame, color) if system.features else None),
        ("F_ds (spatial)", lambda: system.spatial.spatial(frame, color, depth) if system.spatial else None),
        ("frame_inputs, not a keyframe", lambda: system.frame_inputs(frame, color, depth, keyframe=False)),
        ("SCFF training of a keyframe", system._train_scff),
        ("frame_inputs of a keyframe", lambda: system.frame_inputs(frame, color, depth, keyframe=True)),
    ]
    print(f"{dataset.width} x {dataset.height}, {device}, scff_iterations {config.semantics.scff_iterations}")
    print("| step | ms |\n|---|---:|")
    recorded = []
    for name, fn in rows:
        timing = measure(fn, device, warmup=1, repeats=args.repeats)
        recorded.append({"step": name, "width": dataset.width, "height": dataset.height, **timing.row()})
        print(f"| {name} | {timing.median_ms:.2f} |")
    activities = [torch.profiler.ProfilerActivity.CPU]
    if device.type == "cuda":
        activities.append(torch.profiler.ProfilerActivity.CUDA)
    with torch.profiler.profile(activities=activities) as profile:
        system.frame_inputs(frame, color, depth, keyframe=True)
        if device.type == "cuda":
            torch.cuda.synchronize(device)
    averages = profile.key_averages()
    if device.type == "cuda":
        print(averages.table(sort_by="cuda_time_total", row_limit=args.rows, max_name_column_width=50))
    print(averages.table(sort_by="self_cpu_time_total", row_limit=args.rows, max_name_column_width=50))
    write_if_asked(args.record, "semantic_profile", recorded, script=__file__, argv=argv)
    return 0


if __name__ == "__main__":
    sys.exit(main())
