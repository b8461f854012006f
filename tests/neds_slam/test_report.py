"""neds_slam.report: the GPU memory figures of metrics.json and the printed table."""

import torch

from neds_slam.report import device_memory, format_metrics, summarise_cuda_memory


def test_cuda_memory_summary_reads_the_allocator_counters():
    """Hand-made torch.cuda.memory_stats() counters map to MB (10^6 bytes) and counts."""
    stats = {"allocated_bytes.all.peak": 1_500_000_000, "reserved_bytes.all.peak": 2_250_000_000,
             "segment.all.allocated": 42, "num_alloc_retries": 3, "active.all.current": 7}
    assert summarise_cuda_memory(stats) == {"peak_allocated_mb": 1500.0, "peak_reserved_mb": 2250.0,
                                            "cuda_mallocs": 42, "alloc_retries": 3}


def test_cuda_memory_summary_of_a_fresh_process_is_zero():
    assert summarise_cuda_memory({}) == {"peak_allocated_mb": 0.0, "peak_reserved_mb": 0.0, "cuda_mallocs": 0,
                                         "alloc_retries": 0}


def test_device_memory_is_none_off_the_gpu():
    assert device_memory(torch.device("cpu")) is None
    assert device_memory("cpu") is None


def test_metrics_table_prints_the_gpu_peak_or_na():
    missing = [ln for ln in format_metrics({"gpu_peak_mb": None}).splitlines() if ln.startswith("gpu_peak_mb")]
    assert [ln.split()[1:] for ln in missing] == [["n/a"]]
    line = [ln for ln in format_metrics({"gpu_peak_mb": 2250.0}).splitlines() if ln.startswith("gpu_peak_mb")][0]
    assert line.split()[1:] == ["2250", "MB"]
