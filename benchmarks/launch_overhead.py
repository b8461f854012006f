"""Host time per kernel launch and per tiny render, for each way of filling a Warp launch.

    python benchmarks/launch_overhead.py                       # the device torch sees (CUDA if present)
    python benchmarks/launch_overhead.py --device cpu --record benchmarks/results/

Kernel launches, each call with fresh descriptors of the same torch tensors (a render's buffers are new
every call), of a 4-argument and a 20-argument kernel over 64 threads (wsplat's projection takes 22):

  wp.launch        wp.launch(...) with wp.from_torch arrays
  recorded         Warp's public recorded launch: cmd = wp.launch(..., record_cmd=True) once, then per call
                   cmd.set_param_at_index(i, wp.from_torch(t, return_ctype=True)) for the arrays and the
                   scalars, and cmd.launch()
  public           wsplat.launcher.launch on its public path (wp.from_torch(return_ctype=True) descriptors,
                   cmd.set_param_at_index_from_ctype, the descriptors let go after the launch)
  packed           wsplat.launcher.launch on its packed path (wsplat/warp_internals.py: descriptors
                   struct-packed, argument slots written directly)

Each shortcut of the packed path against its public counterpart, alone: one descriptor (an [64, 3] tensor
as wp.vec3), the 20-argument kernel's argument slots, letting go of its 14 array slots, one sort input.

Renders (20 Gaussians, 32 x 32: the renderer's host cost, not its kernels): a forward under no_grad and a
forward + backward, on the launcher's public and packed paths (wsplat.configure(launch=...)).

Host time is time.perf_counter around `--iterations` back-to-back calls, the device synchronised only
before and after (the mean per call), repeated `--repeats` times with the ways alternated; each row is the
median over the repeats. On CUDA a render is also timed end to end by CUDA events (the GPU time from the
host issuing it to its last kernel). On the CPU the kernels run on the host, so host time includes them.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from pathlib import Path

import torch
import warp as wp

sys.path.insert(0, str(Path(__file__).resolve().parent))
import wsplat  # noqa: E402
from toolkit.recording import add_record_option, write_if_asked  # noqa: E402
from toolkit.scenes import make_case  # noqa: E402
from toolkit.timing import measure, per_call_us  # noqa: E402
from wsplat import launcher  # noqa: E402

THREADS = 64


@wp.kernel(enable_backward=False)
def narrow_kernel(x: wp.array(dtype=wp.vec3), scale: float, count: int, out: wp.array(dtype=float)):
    i = wp.tid()
    if i < count:
        out[i] = scale * x[i][0]


@wp.kernel(enable_backward=False)
def wide_kernel(a0: wp.array(dtype=wp.vec3), a1: wp.array(dtype=wp.vec3), a2: wp.array(dtype=wp.vec4),
                a3: wp.array(dtype=float), a4: wp.array(dtype=float), a5: wp.array(dtype=wp.mat44),
                a6: wp.array(dtype=wp.vec4), count: int, flag: int, width: int, height: int, near: float,
                far: float, o0: wp.array(dtype=wp.vec2), o1: wp.array(dtype=wp.vec3), o2: wp.array(dtype=float),
                o3: wp.array(dtype=int), o4: wp.array(dtype=int), o5: wp.array(dtype=float),
                o6: wp.array(dtype=int)):
    i = wp.tid()
    if i < count:
        o2[i] = a3[i] * near + a4[i] * far + float(flag + width + height)


def kernel_case(name: str, device: torch.device) -> tuple:
    """(kernel, arguments): each argument a (tensor, Warp dtype) pair for an array, or a Python scalar."""
    n = THREADS

    def t(*shape, dtype=torch.float32):
        return torch.zeros(n, *shape, dtype=dtype, device=device)

    if name == "narrow":
        return narrow_kernel, [(t(3), wp.vec3), 2.0, n, (t(), wp.float32)]
    i32 = torch.int32
    return wide_kernel, [
        (t(3), wp.vec3), (t(3), wp.vec3), (t(4), wp.vec4), (t(), wp.float32), (t(), wp.float32),
        (t(4, 4), wp.mat44), (t(4), wp.vec4), n, 1, 32, 32, 0.01, 1e4,
        (t(2), wp.vec2), (t(3), wp.vec3), (t(), wp.float32), (t(dtype=i32), wp.int32), (t(dtype=i32), wp.int32),
        (t(), wp.float32), (t(dtype=i32), wp.int32)]


def launch_ways(kernel, arguments: list, device: torch.device) -> dict:
    """The ways of launching `kernel` with `arguments` once: name -> a function of no arguments."""
    wp_device = launcher.warp_device(device)
    stream = launcher.thread_cuda_stream(wp_device) if device.type == "cuda" else None
    arrays = [(i, a) for i, a in enumerate(arguments) if isinstance(a, tuple)]
    scalars = [(i, a) for i, a in enumerate(arguments) if not isinstance(a, tuple)]

    def from_torch(pair, **kwargs):
        return wp.from_torch(pair[0], dtype=pair[1], requires_grad=False, **kwargs)

    def plain():
        wp.launch(kernel, dim=THREADS, inputs=[from_torch(a) if isinstance(a, tuple) else a for a in arguments],
                  device=wp_device, stream=stream)

    command = wp.launch(kernel, dim=THREADS, device=wp_device, record_cmd=True,
                        inputs=[from_torch(a) if isinstance(a, tuple) else a for a in arguments])

    def recorded():
        for index, pair in arrays:
            command.set_param_at_index(index, from_torch(pair, return_ctype=True))
        for index, value in scalars:
            command.set_param_at_index(index, value)
        command.launch(stream)

    def through_launcher():
        launcher.launch(kernel, (THREADS,), [launcher.array_view(*a) if isinstance(a, tuple) else a
                                             for a in arguments], [], wp_device)

    return {"wp.launch": plain, "recorded": recorded, "public": through_launcher, "packed": through_launcher}


def piece_ways(device: torch.device) -> dict:
    """Each packed-path shortcut and its public counterpart: case -> {"public": fn, "packed": fn}."""
    internals = launcher._internals
    wp_device = launcher.warp_device(device)
    kernel, arguments = kernel_case("wide", device)
    views = [launcher.array_view(*a) if isinstance(a, tuple) else a for a in arguments]
    command = wp.launch(kernel, dim=THREADS, inputs=views, device=wp_device, record_cmd=True)
    internals.forget_recorded_args(command)
    array_slots = [(i, 1) for i, a in enumerate(arguments) if isinstance(a, tuple)]
    tensor, keys = torch.zeros(THREADS, 3, device=device), torch.zeros(2 * THREADS, dtype=torch.int32, device=device)
    return {
        "piece: one descriptor": {
            "public": lambda: wp.from_torch(tensor, dtype=wp.vec3, requires_grad=False, return_ctype=True),
            "packed": lambda: internals.packed_descriptor(tensor, wp.vec3)},
        f"piece: {len(arguments)} argument slots": {
            "public": lambda: launcher._set_args_public(command, views),
            "packed": lambda: internals.set_args(command, views)},
        f"piece: release {len(array_slots)} array slots": {
            "public": lambda: [command.set_param_at_index_from_ctype(i, launcher._NULL_DESCRIPTOR)
                               for i, _ in array_slots],
            "packed": lambda: internals.release_arrays(command, array_slots)},
        "piece: one sort input": {
            "public": lambda: wp.from_torch(keys, requires_grad=False),
            "packed": lambda: internals.SortBuffer(keys, wp_device, wp.int32)},
    }


def render_ways(device: torch.device) -> dict:
    """The tiny render's forward (no grad) and forward + backward: name -> function."""
    params, view, K, cot = make_case(20, 32, 32, 0, device)

    def forward():
        return wsplat.render(params["means"], params["opacities"], params["colors"], view, K, 32, 32,
                             radii=params["radii"])

    def forward_no_grad():
        with torch.no_grad():
            forward()

    def forward_backward():
        out = forward()
        ((out.color * cot["color"]).sum() + (out.depth * cot["depth"]).sum()).backward()

    return {"forward": forward_no_grad, "forward+backward": forward_backward}


def _in_path(way: str):
    """The launcher path a way runs on (the ways outside the launcher run on the default one)."""
    return wsplat.settings.overridden(launch=way if way in launcher.PATHS else None)


def host_medians(cases: dict, device, repeats: int, iterations: int) -> dict:
    """{(case, way): median host us per call}, the ways of each case alternated within every repeat."""
    samples: dict = {}
    for _ in range(repeats):
        for case, ways in cases.items():
            for way, fn in ways.items():
                with _in_path(way):
                    samples.setdefault((case, way), []).append(
                        per_call_us(fn, device, warmup=max(2, iterations // 10), iterations=iterations))
    return {key: statistics.median(values) for key, values in samples.items()}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--device", default="cuda" if torch.cuda.is_available() else "cpu")
    parser.add_argument("--repeats", type=int, default=15, help="timed blocks per way (the row is their median)")
    parser.add_argument("--iterations", type=int, default=2000, help="kernel launches per timed block")
    parser.add_argument("--render-iterations", type=int, default=100, help="renders per timed block")
    parser.add_argument("--json", type=Path, default=None,
                        help="also write the rows alone (for a machine without the git checkout a record names)")
    add_record_option(parser)
    args = parser.parse_args(argv)
    device = torch.device(args.device)
    if device.type == "cuda" and device.index is None:
        device = torch.device("cuda", torch.cuda.current_device())  # Warp maps indexed torch devices only
    unavailable = launcher._internals.packed_path_problems()
    if unavailable:
        print("the packed path is not available on this Warp:", "; ".join(unavailable))
    paths = [p for p in launcher.PATHS if not (p == "packed" and unavailable)]

    kernel_cases = {}
    for name in ("narrow", "wide"):
        kernel, arguments = kernel_case(name, device)
        ways = launch_ways(kernel, arguments, device)
        kernel_cases[f"{name} kernel, {len(arguments)} args"] = {w: f for w, f in ways.items()
                                                                  if w not in launcher.PATHS or w in paths}
    if not unavailable:
        kernel_cases.update(piece_ways(device))
    renders = render_ways(device)
    render_cases = {f"render 20 Gaussians 32x32, {name}": {p: fn for p in paths} for name, fn in renders.items()}

    host = host_medians(kernel_cases, device, args.repeats, args.iterations)
    host.update(host_medians(render_cases, device, args.repeats, args.render_iterations))
    gpu = {}
    if device.type == "cuda":
        for case, ways in render_cases.items():
            for way, fn in ways.items():
                with _in_path(way):
                    gpu[(case, way)] = measure(fn, device, warmup=10, repeats=args.repeats * 10).median_ms

    name = torch.cuda.get_device_name(device) if device.type == "cuda" else "CPU"
    print(f"host us per call, {name}, warp-lang {wp.config.version}, median of {args.repeats} blocks")
    print(f"{'case':<42} {'way':<10} {'host us':>9} {'vs packed':>9}" + (f" {'GPU ms':>8}" if gpu else ""))
    rows = []
    for (case, way), us in host.items():
        baseline = host.get((case, "packed"))
        ratio = us / baseline if baseline else None
        row = {"case": case, "way": way, "host_us": round(us, 3),
               "vs_packed": None if ratio is None else round(ratio, 3)}
        line = f"{case:<42} {way:<10} {us:>9.2f} {'' if ratio is None else f'{ratio:.2f}':>9}"
        if (case, way) in gpu:
            row["cuda_events_ms"] = round(gpu[(case, way)], 4)
            line += f" {gpu[(case, way)]:>8.3f}"
        rows.append(row)
        print(line)
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))
    write_if_asked(args.record, "launch_overhead", rows, script=__file__, argv=argv,
                   notes=f"warp-lang {wp.config.version}, torch {torch.__version__}; ways: see the script's docstring")
    return 0


if __name__ == "__main__":
    sys.exit(main())
