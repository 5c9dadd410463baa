"""Reading a ``report.html`` (or the DOM a browser made of it) back: its tables, cell by cell, and
the CSVs they must equal; shared by the report tests."""

import csv
from html.parser import HTMLParser
from pathlib import Path


class Table:
    """One ``<table class="data">`` of a page: its source file, view, header and cells (attributes and text)."""

    def __init__(self, source: str, view: str):
        self.source, self.view = source, view
        self.header: list[dict] = []
        self.rows: list[list[dict]] = []


class _Parser(HTMLParser):
    def __init__(self):
        super().__init__()
        self.tables: list[Table] = []
        self.cur: Table | None = None
        self.cell: dict | None = None
        self.in_head = False

    def handle_starttag(self, tag, attrs):
        a = {k: (v or "") for k, v in attrs}
        if tag == "table" and "data" in a.get("class", "").split():
            self.cur = Table(a.get("data-source", ""), a.get("data-view", ""))
            self.tables.append(self.cur)
        elif self.cur is None:
            return
        elif tag == "thead":
            self.in_head = True
        elif tag == "tbody":
            self.in_head = False
        elif tag == "tr" and not self.in_head:
            self.cur.rows.append([])
        elif tag in ("th", "td"):
            self.cell = {**a, "text": ""}
            (self.cur.header if self.in_head else self.cur.rows[-1]).append(self.cell)

    def handle_endtag(self, tag):
        if tag == "table":
            self.cur = None
        elif tag in ("th", "td"):
            self.cell = None

    def handle_data(self, data):
        if self.cell is not None:
            self.cell["text"] += data


def page_tables(text: str) -> list[Table]:
    p = _Parser()
    p.feed(text)
    return p.tables


def full_tables(text: str) -> dict[str, list[list[str]]]:
    """The tables of every column (``data-view="all"``) by CSV name: the header, then each row's
    ``data-v`` texts, which are the CSV's own cell texts."""
    return {t.source: [[c["text"] for c in t.header]] + [[c["data-v"] for c in r] for r in t.rows]
            for t in page_tables(text) if t.view == "all"}


def read_csv(path: Path) -> list[list[str]]:
    with open(path, newline="") as f:
        return list(csv.reader(f))


def check_tables_equal_csvs(text: str, folder: Path, names=None) -> list[str]:
    """Assert that the page holds each CSV of ``folder`` (or ``names``) cell for cell; the names checked."""
    tables = full_tables(text)
    names = sorted(p.name for p in Path(folder).glob("*.csv")) if names is None else list(names)
    assert names, f"no CSV in {folder}"
    for name in names:
        assert name in tables, f"{name}: not on the page (tables: {sorted(tables)})"
        assert tables[name] == read_csv(Path(folder) / name), f"{name}: the page's table differs from the CSV"
    return names


def shown_number_matches(text: str, exact: str) -> bool:
    """Whether a number as the page shows it (``61.3``, ``-0.958``, ``1.23e-05``) is ``exact`` (a
    CSV cell) to the digits shown."""
    shown = text.split(" [")[0].strip()
    if shown == "–":
        return exact == ""
    a, b = float(shown), float(exact)
    mant = shown.lower().split("e")[0]
    decimals = len(mant.split(".")[1]) if "." in mant else 0
    scale = 10 ** int(shown.lower().split("e")[1]) if "e" in shown.lower() else 1.0
    return abs(a - b) <= 0.5 * 10 ** -decimals * scale * (1 + 1e-9) + 1e-12
