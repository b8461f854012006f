"""Whole-or-nothing writes name the user's file when they fail, never their temporary file."""

from __future__ import annotations

import pytest

from neds_slam.common import files


def test_a_failed_rename_names_the_destination_not_the_temporary_file(tmp_path):
    """os.replace onto a folder failed naming '.x.json.abc.tmp' (what the one-line error printed); now the
    error names the destination, and no temporary file is left."""
    target = tmp_path / "summary.json"
    target.mkdir()
    with pytest.raises(OSError) as error:
        files.write_text(target, "{}")
    assert error.value.filename == str(target) and ".tmp" not in str(error.value)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["summary.json"]
