"""The README as a user meets it: its tested python snippets run as pasted, its links land on a
heading or a file, and its example commands write under ``runs/`` (the only folder git ignores)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
#: the marker on the line before a python fence that this test runs
SNIPPET = re.compile(r"<!-- snippet-test -->\n```python\n(?P<code>.*?)```", re.S)
FENCE = re.compile(r"^```.*?^```", re.S | re.M)


def snippets() -> list[tuple[str, str]]:
    return [(p.name, m["code"]) for p in PAGES for m in SNIPPET.finditer(p.read_text())]


def anchor(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped, spaces to hyphens."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def anchors(page: Path) -> set[str]:
    text = FENCE.sub("", page.read_text())  # a '# comment' in a code block is no heading
    return {anchor(m[1]) for m in re.finditer(r"^#{1,6} (.+)$", text, re.M)}


def test_the_readme_has_a_tested_snippet_that_loads_a_scene():
    found = snippets()
    assert found, "no <!-- snippet-test --> python block in README.md or docs/*.md"
    assert any("tasnsc.load_scene(" in code for _page, code in found)


@pytest.mark.sumo
@pytest.mark.parametrize("page,code", snippets(), ids=lambda v: v if v.endswith(".md") else "")
def test_snippet_runs_as_pasted(page, code, tmp_path, monkeypatch, capsys, scene90):
    """Run from a folder where the quickstart's scene would be: ``runs/quick/scenes/A`` holds the
    small synthetic scene of ``tests/conftest.py`` (``scene90``) instead of the 22-minute SUMO
    scene, so the snippet runs unchanged in a few seconds."""
    from tasnsc import save_scene

    for scene_dir in set(re.findall(r"load_scene\(\"([^\"]+)\"\)", code)):
        save_scene(scene90, tmp_path / scene_dir)
    monkeypatch.chdir(tmp_path)
    exec(compile(code, f"{page} snippet", "exec"), {"__name__": "__snippet__"})
    out = capsys.readouterr().out
    assert "cleared:" in out and "collisions:" in out


def test_links_land_on_a_heading_or_a_file():
    broken = []
    for page in PAGES:
        for target in re.findall(r"\]\(([^)\s]+)\)", FENCE.sub("", page.read_text())):
            if target.startswith(("http://", "https://", "mailto:")):
                continue
            path, _, frag = target.partition("#")
            dest = (page.parent / path).resolve() if path else page
            if not dest.exists():
                broken.append(f"{page.name}: {target} (no file {path})")
            elif frag and dest.suffix == ".md" and frag not in anchors(dest):
                broken.append(f"{page.name}: {target} (no heading #{frag} in {dest.name})")
    assert not broken, "\n".join(broken)


#: placeholders of the commands table and prose (``--out DIR``), not paths
PLACEHOLDER = re.compile(r"^(DIR|FILE|JSON|PNG|CSV|OUT|FILE\.md|FILE\.npz)$")


def test_example_commands_write_under_runs():
    outside = []
    for page in PAGES:
        for m in re.finditer(r"--out\s+([^\s`|\])]+)", page.read_text()):
            target = m[1]
            if not (target.startswith("runs/") or PLACEHOLDER.match(target)):
                outside.append(f"{page.name}: --out {target}")
    assert not outside, "example outputs outside runs/ (only runs/ is git-ignored):\n" + "\n".join(outside)
