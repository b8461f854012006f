"""The paper's ablation tables (SCFF: Table 6; VCVP: Table 5, and its orbit angle) as rows of config
overrides, run as independent runs, and their tables.

Each table is a list of rows; a row is a name and a nested override merged over the base config (the
same mapping a YAML file holds). Rows run as separate run folders `<out>/<row slug>/`, in parallel worker
processes when asked; a row whose run folder is already complete with the same config is not run again.
The table is written as markdown from the rows' metrics.json.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from neds_slam.common import files
from neds_slam.configs import SlamConfig, load_config
from neds_slam.configs.loader import to_tree
from neds_slam.common.errors import OutputError, UserError
from neds_slam.common.outputs import FolderClaim
from neds_slam.run.folder import NON_RESULT_KEYS, RunFolder


@dataclass(frozen=True)
class AblationRow:
    """One row: its name in the table and the config overrides that make it."""

    name: str
    overrides: dict

    @property
    def slug(self) -> str:
        return re.sub(r"[^a-z0-9]+", "_", self.name.lower()).strip("_")


SWEEP_SPECS = Path(__file__).resolve().parents[1] / "configs" / "sweeps"
"""The shipped sweep specs; each ablation table's rows are the configurations of one of them, so that
`neds-slam ablate TABLE` and `neds-slam sweep TABLE` run the same rows."""


def rows_of_spec(name: str) -> tuple[AblationRow, ...]:
    """The rows of the shipped sweep spec `name` (neds_slam/configs/sweeps/NAME.yaml): each configuration's
    name and its overrides (the spec's shared ones included) as a nested mapping."""
    from neds_slam.sweeps.spec import nested, read_spec

    spec = read_spec(SWEEP_SPECS / f"{name}.yaml")
    return tuple(AblationRow(entry.name, nested(entry.overrides)) for entry in spec.configs)


#: The paper's Table 6 (SCFF ablation, simulated noisy head and features), its Table 5 (VCVP: Base, VCVP on
#: 5 and 10 keyframes with virtual views A, B and C, RCVP), and the orbit angle of VCVP_w10 C.
SCFF_ROWS = rows_of_spec("scff")
VCVP_ROWS = rows_of_spec("vcvp")
VCVP_THETA_ROWS = rows_of_spec("vcvp_theta")

TABLES: dict[str, tuple[AblationRow, ...]] = {"scff": SCFF_ROWS, "vcvp": VCVP_ROWS, "vcvp_theta": VCVP_THETA_ROWS}


def _cell(value: Any, fmt: str) -> str:
    return "n/a" if value is None else format(value, fmt)


def scff_table(results: list[tuple[AblationRow, dict]]) -> str:
    """Markdown of the SCFF table: mIoU, the head's own mIoU, ms per mapping iteration, map MB, ATE."""
    lines = ["| row | mIoU | head mIoU (per frame) | mapping ms/iter | map MB | Gaussians | ATE RMSE cm | PSNR dB |",
             "|---|---:|---:|---:|---:|---:|---:|---:|"]
    for row, m in results:
        miou = None if m.get("miou") is None else 100 * m["miou"]
        head = None if m.get("miou_head_per_frame") is None else 100 * m["miou_head_per_frame"]
        lines.append(f"| {row.name} | {_cell(miou, '.1f')} | {_cell(head, '.1f')} | {_cell(m.get('mapping_ms_per_iter'), '.1f')} "
                     f"| {_cell(m.get('map_mb'), '.2f')} | {m.get('num_gaussians', 'n/a')} | {_cell(m.get('ate_rmse_cm'), '.3f')} "
                     f"| {_cell(m.get('psnr'), '.2f')} |")
    return "\n".join(lines) + "\n"


def vcvp_table(results: list[tuple[AblationRow, dict]]) -> str:
    """Markdown of the VCVP table: the paper's columns (ATE, SSIM, map size, ms per mapping iteration) and
    PSNR, the Gaussian count, the check's own cost per keyframe and the outliers it found."""
    lines = ["| row | ATE RMSE cm | SSIM | PSNR dB | map MB | Gaussians | mapping ms/iter | check ms/keyframe | outliers |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for row, m in results:
        lines.append(f"| {row.name} | {_cell(m.get('ate_rmse_cm'), '.3f')} | {_cell(m.get('ssim'), '.4f')} "
                     f"| {_cell(m.get('psnr'), '.2f')} | {_cell(m.get('map_mb'), '.3f')} | {m.get('num_gaussians', 'n/a')} "
                     f"| {_cell(m.get('mapping_ms_per_iter'), '.1f')} | {_cell(m.get('view_check_ms_per_keyframe'), '.1f')} "
                     f"| {m.get('view_outliers', 'n/a') if m.get('view_checks') else '-'} |")
    return "\n".join(lines) + "\n"


FORMATTERS: dict[str, Callable[[list[tuple[AblationRow, dict]]], str]] = {"scff": scff_table, "vcvp": vcvp_table,
                                                                           "vcvp_theta": vcvp_table}


def row_config(base: str | Path, row: AblationRow, extra: dict | None = None) -> SlamConfig:
    """The base preset or file with the row's overrides (and `extra`, e.g. a frame range) on top."""
    overrides = json.loads(json.dumps(row.overrides))
    for key, value in (extra or {}).items():
        overrides.setdefault(key, {}).update(value)
    return load_config(base, overrides=overrides)


MARKER = ".neds-ablation.json"
"""In an ablation's output folder: the table and the dataset its rows are of, and a digest of the rows'
resolved configs (`settings`, see `settings_digest`)."""


def settings_digest(configs: list[SlamConfig]) -> str:
    """A digest of the rows' resolved configs, less the keys a row's resume may change (`NON_RESULT_KEYS`:
    progress, warm-up, checks, checkpoint period), however the base config was named."""
    trees = []
    for config in configs:
        tree = to_tree(config)
        for key in NON_RESULT_KEYS:
            section, _, name = key.partition(".")
            tree.get(section, {}).pop(name, None)
        trees.append(tree)
    return hashlib.sha256(json.dumps(trees, sort_keys=True, default=str).encode("utf-8")).hexdigest()[:16]


def claim_folder(out: Path, made_from: dict, *, overwrite: bool) -> FolderClaim:
    """Check that an ablation of `made_from` (table and dataset) may write into `out`: empty, this very
    ablation's (its rows continue), or one from before the marker (only run folders and tables in it).

    Raises:
        OutputError: `out` holds another table's or dataset's ablation, or other files, without `overwrite`.
    """
    claim = FolderClaim.of(out, MARKER)
    if claim.own and "settings" not in (claim.saved or {}):  # a marker from before the settings were kept
        made_from = {key: value for key, value in made_from.items() if key != "settings"}
    if claim.own and claim.differences(made_from) and not overwrite:
        raise OutputError(f"{out}: holds an ablation of other rows, data or settings "
                          f"({'; '.join(claim.differences(made_from))}); "
                          "--overwrite runs every row again, or choose another --out")
    legacy = all(RunFolder(out / name).is_run_folder() or re.fullmatch(r"ablation_\w+\.md", name) for name in claim.entries)
    if not legacy:
        claim.refuse_other("an ablation's folder", overwrite)
    return claim


def _run_row(data: str, config: SlamConfig, out: str, device: str, threads: int, overwrite: bool = False) -> dict:
    """One row in a worker process (its own torch and Warp thread counts): a completed row with the same
    config is reused, an unfinished one continued; with `overwrite` every row starts over."""
    import torch

    torch.set_num_threads(threads)
    from neds_slam.run.sequence import run_sequence

    return run_sequence(Path(data), config, Path(out), torch.device(device), resume=not overwrite,
                        overwrite=overwrite)


def run_table(table: str, data: Path, out: Path, *, base: str | Path, device: str, workers: int = 1,
              extra: dict | None = None, overwrite: bool = False) -> tuple[Path, str]:
    """Run every row of `table` (in `workers` processes) and write `<out>/ablation_<table>.md`.

    Returns:
        (the markdown file, its text).
    """
    if table not in TABLES:
        raise ValueError(f"table: expected one of {sorted(TABLES)}, got {table!r}")
    if workers < 1:
        raise UserError(f"--workers: must be >= 1, got {workers}")
    rows = TABLES[table]
    configs = [row_config(base, row, extra) for row in rows]
    from neds_slam import datasets

    datasets.open(data, configs[0].dataset)  # a missing or bad dataset is refused before a folder is made
    # The rows' settings too: a killed ablation restarted with another --config ran its missing rows with the
    # new settings beside finished rows of the old ones, one table of two configurations.
    made_from = {"table": table, "data": str(Path(data).resolve()), "settings": settings_digest(configs)}
    claim = claim_folder(Path(out), made_from, overwrite=overwrite)
    out.mkdir(parents=True, exist_ok=True)
    claim.write_marker(made_from)
    threads = max(1, (os.cpu_count() or 1) // workers)
    jobs = [(str(data), config, str(out / row.slug), device, threads, overwrite) for row, config in zip(rows, configs)]
    if workers == 1:
        metrics = [_run_row(*job) for job in jobs]
    else:
        os.environ.setdefault("WSPLAT_CPU_THREADS", str(threads))  # read by each worker's wsplat import
        from neds_slam.sweeps.processes import worker_pool

        with worker_pool(workers) as pool:  # they die with the ablation, even a SIGKILLed one
            metrics = list(pool.map(_run_row, *zip(*jobs)))
    text = FORMATTERS[table](list(zip(rows, metrics)))
    path = files.write_text(out / f"ablation_{table}.md", text)
    return path, text
