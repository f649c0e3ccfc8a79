"""The reproduction report names its run folder so that it reads the same on any machine."""

from __future__ import annotations

import os
from pathlib import Path

from deeptrack_cli.reproduce.report import header_section


def test_the_report_names_its_run_folder_by_name_not_by_the_machines_path(tmp_path):
    root = tmp_path / "runs" / "paper"
    root.mkdir(parents=True)
    header = "\n".join(header_section(root))
    assert "Run folder `paper`" in header
    assert str(tmp_path) not in header and "runs/paper" not in header


def test_a_relative_or_dotted_run_folder_is_named_too(tmp_path, monkeypatch):
    root = tmp_path / "quick"
    root.mkdir()
    monkeypatch.chdir(root)
    assert "Run folder `quick`" in "\n".join(header_section(Path(".")))
    monkeypatch.chdir(tmp_path)
    assert "Run folder `quick`" in "\n".join(header_section(Path("quick") / ".." / "quick"))
    assert os.sep + "quick`" not in "\n".join(header_section(Path("quick")))
