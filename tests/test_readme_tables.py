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
    pages = rt.default_pages()
    assert ROOT / "README.md" in pages and ROOT / "docs" / "results.md" in pages
    found = [b for p in pages for b in rt.blocks(p.read_text())]
    assert found, "README.md and docs/*.md have no generated blocks"
    assert {s for s, _f, _b in found} <= set(rt.STUDIES)


def test_blocks_on_several_pages_are_checked_and_mended_each_in_its_page(tmp_path, capsys):
    run = tmp_path / "run"
    run.mkdir()
    (run / "table.md").write_text("new table\n")
    (run / "learnability.md").write_text("same\n")
    readme = _readme(tmp_path, "same table\n")
    readme.write_text(readme.read_text().replace("table.md", "learnability.md").replace("same table", "same"))
    (tmp_path / "docs").mkdir()
    results = tmp_path / "docs" / "results.md"
    results.write_text("# r\n<!-- generated: quick table.md -->\nold table\n<!-- end generated -->\n")
    args = ["--file", str(readme), "--file", str(results), "--run", f"quick={run}"]
    assert rt.main(args) == 1
    out = capsys.readouterr()
    assert "results.md [quick table.md]" in out.out and "-old table" in out.out
    assert "2 generated blocks in 2 pages, 1 moved" in out.err
    before = readme.read_text()
    assert rt.main([*args, "--write"]) == 0
    assert "new table" in results.read_text() and readme.read_text() == before
    assert rt.main(args) == 0


def test_default_pages_are_the_readme_and_docs(tmp_path):
    (tmp_path / "docs").mkdir()
    for name in ("README.md", "docs/b.md", "docs/a.md", "docs/p.png"):
        (tmp_path / name).write_text("x\n")
    assert rt.default_pages(tmp_path) == [tmp_path / "README.md", tmp_path / "docs/a.md", tmp_path / "docs/b.md"]


def test_list_names_each_block_and_runs_nothing(tmp_path, capsys, monkeypatch):
    readme = _readme(tmp_path, "x\n")
    monkeypatch.setattr(rt, "run_study", lambda *a: pytest.fail("--list ran a study"))
    assert rt.main(["--file", str(readme), "--list"]) == 0
    out = capsys.readouterr()
    assert f"{readme}: quick table.md" in out.out and "1 generated blocks in 1 of 1 pages" in out.err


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
