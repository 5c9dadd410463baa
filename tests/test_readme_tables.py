"""The README drift check (tools/readme_tables.py): generated blocks against the files of a run."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
spec = importlib.util.spec_from_file_location("readme_tables", ROOT / "tools" / "readme_tables.py")
rt = importlib.util.module_from_spec(spec)
spec.loader.exec_module(rt)


def _readme(tmp_path: Path, body: str) -> Path:
    p = tmp_path / "README.md"
    p.write_text(f"# t\n\ntext\n<!-- generated: quick table.md -->\n{body}<!-- end generated -->\nmore\n")
    return p


def test_drift_shows_and_write_mends_it(tmp_path, capsys):
    run = tmp_path / "run"
    run.mkdir()
    (run / "table.md").write_text("| a | b |\n|---|---|\n| 1 | 3 |\n")
    readme = _readme(tmp_path, "| a | b |\n|---|---|\n| 1 | 2 |\n")
    assert rt.main(["--readme", str(readme), "--run", f"quick={run}"]) == 1
    out = capsys.readouterr().out
    assert "-| 1 | 2 |" in out and "+| 1 | 3 |" in out
    assert rt.main(["--readme", str(readme), "--run", f"quick={run}", "--write"]) == 0
    assert "| 1 | 3 |" in readme.read_text() and readme.read_text().endswith("<!-- end generated -->\nmore\n")
    assert rt.main(["--readme", str(readme), "--run", f"quick={run}"]) == 0


def test_a_missing_file_or_unknown_study_is_named(tmp_path):
    readme = _readme(tmp_path, "x\n")
    with pytest.raises(SystemExit, match="table.md: no such file"):
        rt.main(["--readme", str(readme), "--run", f"quick={tmp_path}"])
    readme.write_text("<!-- generated: nosuch table.md -->\nx\n<!-- end generated -->\n")
    with pytest.raises(SystemExit, match="unknown study 'nosuch'"):
        rt.main(["--readme", str(readme)])


def test_the_readme_blocks_name_known_studies():
    found = rt.blocks((ROOT / "README.md").read_text())
    assert found, "the README has no generated blocks"
    assert {s for s, _f, _b in found} <= set(rt.STUDIES)


def test_only_leaves_the_other_studies_alone(tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    (run / "table.md").write_text("new\n")
    readme = _readme(tmp_path, "old\n")
    readme.write_text(readme.read_text() + "<!-- generated: planners planners.md -->\nkept\n<!-- end generated -->\n")
    assert rt.main(["--readme", str(readme), "--run", f"quick={run}", "--only", "quick", "--write"]) == 0
    text = readme.read_text()
    assert "new\n" in text and "kept\n" in text and "old" not in text


def test_timing_columns_do_not_count_as_drift(tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    (run / "table.md").write_text("| model | acc % | time ms |\n|---|---|---|\n| cv | 50.0 | 0.08 |\n")
    readme = _readme(tmp_path, "| model | acc % | time ms |\n|---|---|---|\n| cv | 50.0 | 0.04 |\n")
    assert rt.main(["--readme", str(readme), "--run", f"quick={run}"]) == 0
    (run / "table.md").write_text("| model | acc % | time ms |\n|---|---|---|\n| cv | 51.0 | 0.04 |\n")
    assert rt.main(["--readme", str(readme), "--run", f"quick={run}"]) == 1
