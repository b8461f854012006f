"""The sweep's result: DIR/summary.csv (one row per run), DIR/summary.md (that table, then per
configuration the mean over datasets, as the papers' tables are) and DIR/summary.png (configurations
compared, one panel per metric)."""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass
from pathlib import Path

from neds_slam.common import files

#: (metrics.json key, column title, format, scale): the columns of the tables, in order.
COLUMNS = (
    ("ate_rmse_cm", "ATE RMSE cm", ".3f", 1.0),
    ("psnr", "PSNR dB", ".2f", 1.0),
    ("ssim", "SSIM", ".4f", 1.0),
    ("depth_l1_cm", "depth L1 cm", ".3f", 1.0),
    ("miou", "mIoU %", ".1f", 100.0),
    ("tracking_ms_per_iter", "tracking ms/iter", ".2f", 1.0),
    ("mapping_ms_per_iter", "mapping ms/iter", ".2f", 1.0),
    ("fps", "FPS", ".2f", 1.0),
    ("map_mb", "map MB", ".2f", 1.0),
)
PLOTTED = ("ate_rmse_cm", "psnr", "ssim", "miou", "fps", "map_mb")


@dataclass(frozen=True)
class RunRow:
    """One run of the summary: its configuration and dataset, status, error of a failed run, metrics."""

    config: str
    dataset: str
    status: str
    error: str | None
    metrics: dict | None
    folder: str


def _value(row: RunRow, key: str, scale: float) -> float | None:
    value = (row.metrics or {}).get(key)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        return None
    return float(value) * scale


def _cell(value: float | None, fmt: str) -> str:
    return "n/a" if value is None else format(value, fmt)


def csv_text(rows: list[RunRow]) -> str:
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(["config", "dataset", "status", *(key for key, *_ in COLUMNS), "folder", "error"])
    for row in rows:
        values = [_value(row, key, 1.0) for key, *_ in COLUMNS]  # unscaled: the metrics.json units
        writer.writerow([row.config, row.dataset, row.status, *("" if v is None else repr(v) for v in values),
                         row.folder, row.error or ""])
    return out.getvalue()


def _means(rows: list[RunRow]) -> dict[str, tuple[list[float | None], int]]:
    """Per configuration (in the spec's order): the mean of each column over its finished runs, and how
    many finished. A mean over a subset of datasets would mislead, so a column is n/a unless every dataset
    of the configuration finished with a value."""
    by_config: dict[str, list[RunRow]] = {}
    for row in rows:
        by_config.setdefault(row.config, []).append(row)
    result = {}
    for config, group in by_config.items():
        done = [r for r in group if r.status == "done"]
        means = []
        for key, _, _, scale in COLUMNS:
            values = [_value(r, key, scale) for r in group]
            complete = len(done) == len(group) and all(v is not None for v in values)
            means.append(sum(values) / len(values) if complete and values else None)
        result[config] = (means, len(done))
    return result


def markdown_text(rows: list[RunRow], title: str) -> str:
    head = "| " + " | ".join(title for _, title, _, _ in COLUMNS) + " |"
    rule = "|" + "---:|" * len(COLUMNS)
    lines = [f"# {title}", "", "## Mean over datasets, per configuration", "",
             "| configuration | runs done " + head, "|---|---:" + rule]
    for config, (means, done) in _means(rows).items():
        total = sum(r.config == config for r in rows)
        lines.append(f"| {config} | {done}/{total} | " + " | ".join(_cell(m, fmt) for m, (_, _, fmt, _) in zip(means, COLUMNS)) + " |")
    lines += ["", "A mean is n/a unless every dataset of the configuration finished with that metric.", "",
              "## Every run", "", "| configuration | dataset | status " + head, "|---|---|---" + rule]
    for row in rows:
        cells = [_cell(_value(row, key, scale), fmt) for key, _, fmt, scale in COLUMNS]
        lines.append(f"| {row.config} | {row.dataset} | {row.status} | " + " | ".join(cells) + " |")
    failed = [row for row in rows if row.status == "failed"]
    if failed:
        lines += ["", "## Failed runs", ""] + [f"- {row.config}/{row.dataset}: {row.error}" for row in failed]
    return "\n".join(lines) + "\n"


def plot(rows: list[RunRow], path: Path) -> Path | None:
    """Configurations compared: one bar panel per metric of PLOTTED, a bar per configuration (the mean over
    datasets) with each dataset's value as a dot. None when no run finished."""
    if not any(row.status == "done" for row in rows):
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    configs = list(dict.fromkeys(row.config for row in rows))
    columns = [c for c in COLUMNS if c[0] in PLOTTED]
    figure, axes = plt.subplots(1, len(columns), figsize=(3.2 * len(columns), 3.4 + 0.12 * len(configs)))
    means = _means(rows)
    for axis, (key, title, _, scale) in zip(axes, columns):
        index = [k for k, *_ in COLUMNS].index(key)
        heights = [means[c][0][index] for c in configs]
        axis.bar(range(len(configs)), [h if h is not None else 0.0 for h in heights], color="#7aa6c2")
        for x, config in enumerate(configs):
            points = [_value(r, key, scale) for r in rows if r.config == config]
            axis.scatter([x] * sum(p is not None for p in points), [p for p in points if p is not None],
                         color="#1b3b52", s=10, zorder=3)
        axis.set_title(title, fontsize=9)
        axis.set_xticks(range(len(configs)))
        axis.set_xticklabels(configs, rotation=60, ha="right", fontsize=7)
    figure.tight_layout()
    try:
        return files.save_figure(path, figure)
    finally:
        plt.close(figure)


def write_summary(out: Path, rows: list[RunRow], title: str) -> list[Path]:
    """Writes summary.csv, summary.md and (when a run finished) summary.png into `out`; returns the paths."""
    paths = [files.write_text(out / "summary.csv", csv_text(rows)),
             files.write_text(out / "summary.md", markdown_text(rows, title))]
    figure = plot(rows, out / "summary.png")
    return paths + ([figure] if figure is not None else [])
