"""neds_slam.run.report: the GPU memory figures of metrics.json and the printed table."""

import torch

from neds_slam.run.report import device_memory, format_metrics, frame_time_medians, summarise_cuda_memory, timings_csv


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


def _frame(position, tracking_s, tracking_iterations, mapping_s, mapping_iterations, gaussians=10):
    return {"position": position, "tracking_s": tracking_s, "tracking_iterations": tracking_iterations,
            "mapping_s": mapping_s, "mapping_iterations": mapping_iterations, "num_gaussians": gaussians}


def test_frame_time_medians_skip_frames_without_the_stage():
    """Hand-computed: tracking 1, 2, 30 ms/iter (median 2); mapping 5 and 7 ms/iter (median 6); the first
    frame is not tracked and the third not mapped, so they do not count as 0 ms."""
    frames = [_frame(0, 0.0, 0, 0.050, 10), _frame(1, 0.010, 10, 0.070, 10), _frame(2, 0.040, 20, 0.0, 0),
              _frame(3, 0.300, 10, 0.0, 0)]
    medians = frame_time_medians(frames)
    assert abs(medians["tracking_ms_per_iter_median"] - 2.0) < 1e-9
    assert abs(medians["mapping_ms_per_iter_median"] - 6.0) < 1e-9
    assert frame_time_medians([]) == {"tracking_ms_per_iter_median": None, "mapping_ms_per_iter_median": None}


def test_timings_csv_has_a_row_per_frame_and_blanks_for_missing_stages():
    lines = timings_csv([_frame(0, 0.0, 0, 0.050, 10, 100), _frame(1, 0.012, 4, 0.0, 0, 120)]).splitlines()
    assert lines[0].split(",")[0] == "frame" and len(lines) == 3
    assert lines[1] == "0,0,,10,5.000,100,,"
    assert lines[2] == "1,4,3.000,0,,120,,"
    with_icp = timings_csv([{**_frame(1, 0.012, 4, 0.0, 0, 120), "icp_inlier_fraction": 0.61234, "icp_accepted": True}])
    assert with_icp.splitlines()[1] == "1,4,3.000,0,,120,0.612,1"
