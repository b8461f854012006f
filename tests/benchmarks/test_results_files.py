"""Every record under benchmarks/results/ is in the one schema, named after its content, its artefacts present."""

from pathlib import Path

import pytest
from toolkit.results import RESULTS_DIR, file_name_problems, read_record

RECORDS = sorted(RESULTS_DIR.glob("*.json"))


def test_the_results_folder_holds_records():
    """benchmarks/results/ holds records, so the checks below run on something."""
    assert RECORDS, f"no *.json record at the top level of {RESULTS_DIR}"


@pytest.mark.parametrize("path", RECORDS, ids=lambda p: p.name)
def test_record_is_valid_and_named_after_its_content(path: Path):
    """The record validates against the schema and its file name carries its date, machine and benchmark."""
    obj = read_record(path)
    assert file_name_problems(path, obj) == []


@pytest.mark.parametrize("path", RECORDS, ids=lambda p: p.name)
def test_record_artefacts_exist(path: Path):
    """Every raw output a record lists lives in the repository beside it."""
    obj = read_record(path)
    missing = [a for a in obj.get("artefacts", []) if not (RESULTS_DIR / a).exists()]
    assert missing == []


def test_every_raw_output_at_the_top_level_backs_a_record():
    """The top level holds only records and the artefact folders some record lists (no loose raw files)."""
    listed = set()
    for path in RECORDS:
        for artefact in read_record(path).get("artefacts", []):
            listed.add(Path(artefact).parts[0])
    loose = [p.name for p in RESULTS_DIR.iterdir()
             if not (p.is_file() and p.suffix == ".json") and p.name not in listed]
    assert sorted(loose) == []


@pytest.mark.parametrize("doc", ["docs/benchmarks.md", "README.md"])
def test_docs_link_only_records_that_exist_and_validate(doc: str):
    """Every link from the doc into benchmarks/results/ names a record (or artefact) that is there, and a record validates."""
    import re

    root = RESULTS_DIR.parents[1]
    text = (root / doc).read_text(encoding="utf-8")
    links = re.findall(r"\]\(([^)]*benchmarks/results/[^)]+)\)", text)
    base = (root / doc).parent
    missing = [link for link in links if not (base / link).resolve().exists()]
    assert missing == []
    for link in links:
        if link.endswith(".json"):
            read_record((base / link).resolve())
