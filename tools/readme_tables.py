"""README tables against the code: rerun the commands that made them and show the drift.

The README and the pages of ``docs/`` (``docs/results.md``) mark each table (or text) a command
writes::

    <!-- generated: quick table.md -->
    ...the file's text, as the command wrote it...
    <!-- end generated -->

``quick`` names a study (:data:`STUDIES`: the command that writes its run folder), ``table.md``
the file in that folder. ``python tools/readme_tables.py`` scans ``README.md`` and ``docs/*.md``
(or the ``--file`` pages given), runs every study they name once, into a temporary folder (or
reads ``--run quick=DIR``, a finished run), compares each block with the file and prints a unified
diff per block that moved (timing columns, headed "... ms", are not compared: no two runs share
them); the exit status is 1 when any did (0 when none). ``--write`` puts the new text into the
pages (atomically: a temporary file, then a rename). ``--only STUDY`` limits both to one study's
blocks; ``--list`` prints the blocks found, page by page, and runs nothing. Run it before a
release, so that drift shows before users see it.
"""

from __future__ import annotations

import argparse
import difflib
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

#: the project's folder
ROOT = Path(__file__).resolve().parents[1]
#: study -> the command that writes its run folder (``{out}``: the folder)
STUDIES = {
    "quick": ["tasnsc", "reproduce", "--quick", "--out", "{out}"],
    "planners": ["tasnsc", "planner-study", "--episodes", "20", "--out", "{out}"],
}
BLOCK = re.compile(r"(<!-- generated: (?P<study>[\w-]+) (?P<file>[^\s>]+) -->\n)(?P<body>.*?)(<!-- end generated -->)",
                   re.S)


def masked(body: str) -> str:
    """``body`` with the cells of timing columns (a header ending in "ms": latencies, which no
    two runs share) blanked, so that only the results are compared."""
    out, timing = [], set()
    for line in body.splitlines(keepends=True):
        if not line.startswith("|"):
            timing = set()
            out.append(line)
            continue
        cells = line.rstrip("\n").split("|")
        if not timing and not set(line) <= set("|-: \n"):
            timing = {i for i, c in enumerate(cells) if c.strip().endswith(" ms") or c.strip() == "ms"} or {-1}
        out.append("|".join("" if i in timing else c for i, c in enumerate(cells)) + "\n")
    return "".join(out)


def blocks(text: str) -> list[tuple[str, str, str]]:
    """(study, file, body) of every generated block of ``text``, in order."""
    return [(m["study"], m["file"], m["body"]) for m in BLOCK.finditer(text)]


def run_study(study: str, out: Path) -> Path:
    """Run ``study``'s command into ``out`` (its output shown as it comes); the folder."""
    if study not in STUDIES:
        raise SystemExit(f"README: unknown study {study!r} in a generated block; known: {sorted(STUDIES)}")
    cmd = [a.format(out=out) for a in STUDIES[study]]
    print("$ " + " ".join(cmd), file=sys.stderr, flush=True)
    subprocess.run(cmd, check=True)
    return out


def refreshed(text: str, runs: dict[str, Path], page: str = "README.md") -> tuple[str, list[str]]:
    """``text`` (of ``page``) with every block of a study in ``runs`` (study -> folder) replaced by
    its file, and a unified diff per block that moved."""
    diffs: list[str] = []

    def swap(m: re.Match) -> str:
        if m["study"] not in runs:
            return m.group(0)
        path = runs[m["study"]] / m["file"]
        if not path.exists():
            raise SystemExit(f"{path}: no such file ({page} block 'generated: {m['study']} {m['file']}')")
        new = path.read_text()
        if not new.endswith("\n"):
            new += "\n"
        if masked(new) != masked(m["body"]):
            diffs.append("".join(difflib.unified_diff(m["body"].splitlines(True), new.splitlines(True),
                                                      f"{page} [{m['study']} {m['file']}]", str(path))))
        return m.group(1) + new + m.group(5)

    return BLOCK.sub(swap, text), diffs


def default_pages(root: Path = ROOT) -> list[Path]:
    """The pages that may hold generated blocks: ``README.md`` and ``docs/*.md`` of the project."""
    return [p for p in [root / "README.md", *sorted((root / "docs").glob("*.md"))] if p.is_file()]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0],
                                 epilog="Pages scanned by default: README.md and docs/*.md of the project.")
    ap.add_argument("--file", "--readme", dest="files", action="append", type=Path, default=[], metavar="PAGE",
                    help="a page to scan (repeatable); default: README.md and docs/*.md")
    ap.add_argument("--run", action="append", default=[], metavar="STUDY=DIR",
                    help="read a finished run of STUDY from DIR instead of running it")
    ap.add_argument("--only", action="append", default=[], metavar="STUDY",
                    help="check (or write) only STUDY's blocks; the others are left as they are")
    ap.add_argument("--write", action="store_true", help="write the new text into the pages")
    ap.add_argument("--list", action="store_true", help="print the generated blocks found, page by page; run nothing")
    args = ap.parse_args(argv)
    pages = args.files or default_pages()
    texts = {p: p.read_text() for p in pages}
    found = {p: [b for b in blocks(t) if not args.only or b[0] in args.only] for p, t in texts.items()}
    n_found = sum(map(len, found.values()))
    if args.list:
        for p, bs in found.items():
            for study, file, _body in bs:
                print(f"{_name(p)}: {study} {file}", flush=True)
        print(f"{n_found} generated blocks in {sum(1 for bs in found.values() if bs)} of {len(pages)} pages",
              file=sys.stderr)
        return 0
    if not n_found:
        print(f"{', '.join(map(str, pages))}: no generated blocks", file=sys.stderr)
        return 0
    given = {}
    for item in args.run:
        study, sep, folder = item.partition("=")
        if not sep or not Path(folder).is_dir():
            raise SystemExit(f"--run {item!r}: expected STUDY=DIR with an existing folder")
        given[study] = Path(folder)
    studies = dict.fromkeys(b[0] for bs in found.values() for b in bs)
    with tempfile.TemporaryDirectory() as tmp:
        runs = {s: given.get(s) or run_study(s, Path(tmp) / s) for s in studies}
        new: dict[Path, str] = {}
        diffs: list[str] = []
        for p, text in texts.items():
            if not found[p]:
                continue
            new[p], moved = refreshed(text, {s: runs[s] for s in {b[0] for b in found[p]}}, _name(p))
            diffs += moved
    for d in diffs:
        print(d)
    print(f"{n_found} generated blocks in {sum(1 for bs in found.values() if bs)} pages, {len(diffs)} moved",
          file=sys.stderr)
    if args.write and diffs:
        for p, text in new.items():
            if text == texts[p]:
                continue
            part = p.with_name(p.name + ".tmp")
            part.write_text(text)
            os.replace(part, p)
            print(f"-> {p}", file=sys.stderr)
    return 1 if diffs and not args.write else 0


def _name(page: Path) -> str:
    """``page`` relative to the project (``docs/results.md``), or as given when outside it."""
    try:
        return str(page.resolve().relative_to(ROOT))
    except ValueError:
        return str(page)


if __name__ == "__main__":
    sys.exit(main())
