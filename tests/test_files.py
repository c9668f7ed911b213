"""Atomic output files: written whole or not at all, never through a planted link."""

import os

import pandas as pd
import pytest

from evpowertrain import files


def test_write_text_replaces_the_file_whole(tmp_path):
    path = tmp_path / "report.md"
    path.write_text("old")
    files.write_text(path, "new report")
    assert path.read_text() == "new report"
    assert [p.name for p in tmp_path.iterdir()] == ["report.md"]  # no temporary file left


def test_an_error_while_writing_leaves_the_old_file_and_no_temporary(tmp_path):
    path = tmp_path / "fronts.csv"
    path.write_text("old,rows\n")
    with pytest.raises(RuntimeError, match="disk full"), files.atomic_path(path) as tmp:
        tmp.write_text("half a ta")
        raise RuntimeError("disk full")
    assert path.read_text() == "old,rows\n"
    assert [p.name for p in tmp_path.iterdir()] == ["fronts.csv"]


def test_the_temporary_file_is_new_and_beside_the_target(tmp_path):
    path = tmp_path / "table6.csv"
    with files.atomic_path(path) as tmp:
        assert tmp.parent == tmp_path and tmp.name != path.name
        assert tmp.exists() and tmp.stat().st_size == 0 and not tmp.is_symlink()
        tmp.write_text("x")
    assert path.read_text() == "x"


def test_a_link_at_the_target_is_replaced_not_followed(tmp_path):
    victim = tmp_path / "victim.txt"
    victim.write_text("keep me")
    link = tmp_path / "summary.md"
    os.symlink(victim, link)
    files.write_text(link, "summary")
    assert victim.read_text() == "keep me"
    assert not link.is_symlink() and link.read_text() == "summary"


def test_write_csv_matches_pandas_and_has_no_index(tmp_path):
    table = pd.DataFrame({"topology": ["SM-SA", "IWM-SA"], "energy": [16.29, 15.5712345]})
    files.write_csv(tmp_path / "a.csv", table, float_format="%.6g")
    table.to_csv(tmp_path / "b.csv", index=False, float_format="%.6g")
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()


def test_a_missing_folder_is_an_os_error_naming_it(tmp_path):
    with pytest.raises(OSError) as err:
        files.write_text(tmp_path / "no-such-folder" / "x.csv", "x")
    assert "no-such-folder" in str(err.value)
