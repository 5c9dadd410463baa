"""The HTML of ``report.html``: one self-contained page (inline CSS and JS, pictures as data URIs).

Written with the standard library (:func:`html.escape`, f-strings), not Jinja2: the page is a
handful of fixed blocks (a key/value table, sortable tables, figures), so a template engine would
add a dependency (Jinja2 is only a transitive one here, not declared) for no gain, and a page built
by functions is checked by mypy and ruff like the rest of the code. Every value is escaped once, in
:func:`esc`.

A table cell shows a short form of a number (:func:`shown`) and keeps the CSV's own text in its
``data-v`` attribute (and its tooltip): sorting reads ``data-v``, and a test reads the CSV back
from the page. Nothing on the page is computed from the numbers; it only lays out the cells.
"""

from __future__ import annotations

import base64
import html
import math
from pathlib import Path

#: no fetch of any kind: the page's own styles, script and data-URI pictures only
CSP = ("default-src 'none'; img-src data:; style-src 'unsafe-inline'; script-src 'unsafe-inline'; "
       "base-uri 'none'; form-action 'none'")

CSS = """
body{font:14px/1.45 system-ui,-apple-system,"Segoe UI",Roboto,sans-serif;margin:0;color:#1d2330;background:#fff}
header{background:#1f3b5a;color:#fff;padding:14px 24px}
header h1{margin:0;font-size:20px}header p{margin:4px 0 0;opacity:.85}
main{padding:8px 24px 40px}h2{border-bottom:2px solid #dfe4ea;padding-bottom:4px;margin-top:28px}
h3{margin:18px 0 6px;font-size:15px}
.meta{display:flex;flex-wrap:wrap;gap:24px;align-items:flex-start}
.kv{border-collapse:collapse}.kv th{text-align:left;padding:2px 12px 2px 0;color:#555;font-weight:600;
vertical-align:top;white-space:nowrap}.kv td{padding:2px 0;font-family:ui-monospace,Menlo,Consolas,monospace;
font-size:12.5px;word-break:break-word;max-width:70ch}
.pair{display:flex;flex-wrap:wrap;gap:24px;align-items:flex-start}.pair>.main{flex:0 1 auto;min-width:0;max-width:100%}
.pair>aside{flex:0 1 auto;min-width:0;max-width:100%;box-sizing:border-box;background:#f6f8fa;
border:1px solid #e3e7ec;padding:8px 12px;border-radius:6px}
.scroll{overflow-x:auto;max-width:100%}
table.data{border-collapse:collapse;font-size:12.5px;margin:4px 0}
table.data th,table.data td{border:1px solid #dfe4ea;padding:3px 7px;white-space:nowrap}
table.data td.num{text-align:right;font-variant-numeric:tabular-nums}
table.data thead th{background:#eef2f6;position:sticky;top:0}
table.sortable thead th{cursor:pointer;user-select:none}
table.sortable thead th::after{content:" \\2195";color:#9aa5b1;font-size:11px}
table.sortable thead th[aria-sort=ascending]::after{content:" \\25B2";color:#1f3b5a}
table.sortable thead th[aria-sort=descending]::after{content:" \\25BC";color:#1f3b5a}
table.data tbody tr:nth-child(even){background:#fafbfc}table.data tbody tr:hover{background:#fff6d8}
figure{margin:10px 0 18px}figure img{max-width:100%;height:auto;border:1px solid #e3e7ec}
figcaption{font-size:12px;color:#555;font-family:ui-monospace,Menlo,Consolas,monospace}
details{margin:6px 0}summary{cursor:pointer;color:#1f3b5a}
pre{background:#f6f8fa;border:1px solid #e3e7ec;padding:8px;overflow:auto;font-size:12px;max-height:480px}
p.note{color:#555;font-size:12.5px;margin:4px 0}
"""

#: click a header to sort by its column (numbers as numbers, by their leading number in a cell such
#: as ``52.5%`` or ``+1.2 [-0.3, +2.5]``; empty cells and dashes last); again to reverse
JS = """
(function(){
  function key(td){var v=td.getAttribute('data-v');if(v===null){v=td.textContent.trim();}
    return v==='\u2013'||v==='-'?'':v;}
  function num(v){var m=/^\\s*([-+]?(?:\\d+\\.?\\d*|\\.\\d+)(?:e[-+]?\\d+)?)/i.exec(v);return m?Number(m[1]):NaN;}
  function sortBy(table,col,th){
    var body=table.tBodies[0];var rows=Array.prototype.slice.call(body.rows);
    var asc=th.getAttribute('aria-sort')!=='ascending';
    var nums=rows.every(function(r){var v=key(r.cells[col]);return v===''||!isNaN(num(v));});
    rows.sort(function(a,b){
      var x=key(a.cells[col]),y=key(b.cells[col]);
      if(x===''&&y===''){return 0;}if(x===''){return 1;}if(y===''){return -1;}
      var c=nums?num(x)-num(y):x.localeCompare(y);return asc?c:-c;});
    rows.forEach(function(r){body.appendChild(r);});
    Array.prototype.forEach.call(table.tHead.rows[0].cells,function(h){h.removeAttribute('aria-sort');});
    th.setAttribute('aria-sort',asc?'ascending':'descending');
  }
  document.querySelectorAll('table.sortable').forEach(function(table){
    Array.prototype.forEach.call(table.tHead.rows[0].cells,function(th,i){
      th.addEventListener('click',function(){sortBy(table,i,th);});});
  });
  document.body.setAttribute('data-ready','1');
})();
"""


def esc(value) -> str:
    """``value`` as text safe in HTML content and in quoted attributes."""
    return html.escape(str(value), quote=True)


def _number(text: str) -> float | None:
    try:
        v = float(text)
    except ValueError:
        return None
    return v if math.isfinite(v) else None


def shown(text: str) -> str:
    """How a CSV cell reads on the page: a text or an integer as it is; a decimal number to three
    significant digits (fixed notation from 1e-4 to 1e6, the integer part in full), or as it is when
    that is no shorter; an empty cell as a dash."""
    if text == "":
        return "–"
    v = _number(text)
    if v is None or ("." not in text and "e" not in text.lower()):
        return text
    if v == 0:
        return text
    mag = math.floor(math.log10(abs(v)))
    out = f"{v:.2e}" if mag >= 6 or mag < -4 else f"{v:.{max(0, 2 - mag)}f}"
    return out if len(out) < len(text) else text


def cell(text: str) -> str:
    """A ``<td>`` of one CSV cell: shown short, its exact text in ``data-v`` and the tooltip."""
    num = _number(text) is not None
    cls = ' class="num"' if num else ""
    tip = f' title="{esc(text)}"' if shown(text) != text else ""
    return f'<td{cls} data-v="{esc(text)}"{tip}>{esc(shown(text))}</td>'


def interval_cell(v: str, lo: str, hi: str) -> str:
    """A ``<td>`` of a value and its interval, ``v [lo, hi]``; sorts by the value."""
    if v == "":
        return '<td class="num" data-v="">–</td>'
    rng = f" [{shown(lo)}, {shown(hi)}]" if lo != "" and hi != "" else ""
    return (f'<td class="num" data-v="{esc(v)}" data-lo="{esc(lo)}" data-hi="{esc(hi)}" '
            f'title="{esc(v)} [{esc(lo)}, {esc(hi)}]">{esc(shown(v))}{esc(rng)}</td>')


def data_table(header: list[str], rows: list[list[str]], *, name: str, view: str = "all",
               titles: dict[str, str] | None = None) -> str:
    """A sortable table of CSV ``rows`` (lists of cell texts) under ``header``."""
    titles = titles or {}
    head = "".join(f'<th scope="col" title="{esc(titles.get(h, h))}">{esc(h)}</th>' for h in header)
    body = "".join("<tr>" + "".join(cell(c) for c in r) + "</tr>" for r in rows)
    return (f'<div class="scroll"><table class="data sortable" data-source="{esc(name)}" data-view="{esc(view)}">'
            f"<thead><tr>{head}</tr></thead><tbody>{body}</tbody></table></div>")


def view_table(columns: list[tuple[str, list[str]]], rows: list[dict[str, str]], *, name: str) -> str:
    """A sortable table of chosen columns: each ``(label, [col])`` or ``(label, [value, lo, hi])``."""
    head = "".join(f'<th scope="col" title="{esc(", ".join(cols))}">{esc(label)}</th>' for label, cols in columns)
    out = []
    for r in rows:
        tds = [cell(r[cs[0]]) if len(cs) == 1 else interval_cell(r[cs[0]], r[cs[1]], r[cs[2]]) for _, cs in columns]
        out.append("<tr>" + "".join(tds) + "</tr>")
    return (f'<div class="scroll"><table class="data sortable" data-source="{esc(name)}" data-view="headline">'
            f"<thead><tr>{head}</tr></thead><tbody>{''.join(out)}</tbody></table></div>")


def kv_table(pairs: list[tuple[str, str]]) -> str:
    rows = "".join(f"<tr><th>{esc(k)}</th><td>{esc(v)}</td></tr>" for k, v in pairs)
    return f'<table class="kv"><tbody>{rows}</tbody></table>'


def figure(path: Path, caption: str | None = None) -> str:
    """``path`` (a PNG) embedded as a data URI, with its file name as the caption."""
    data = base64.b64encode(Path(path).read_bytes()).decode("ascii")
    cap = esc(caption or Path(path).name)
    return (f'<figure data-file="{esc(Path(path).name)}"><img alt="{cap}" src="data:image/png;base64,{data}">'
            f"<figcaption>{cap}</figcaption></figure>")


def markdown_blocks(text: str, *, name: str) -> str:
    """The tables of a markdown file tasnsc wrote (``| a | b |`` lines) as sortable tables, its other
    lines as paragraphs; headings and pictures are left out (the page has its own)."""
    out: list[str] = []
    table: list[list[str]] = []

    def flush():
        if table:
            head, rows = table[0], [r for r in table[1:] if not all(set(c) <= set("-: ") for c in r)]
            th = "".join(f'<th scope="col">{esc(h)}</th>' for h in head)
            plain = [[c.replace("*", "").replace("`", "") for c in r] for r in rows]  # markdown emphasis, code
            body = "".join("<tr>" + "".join(f"<td>{esc(c)}</td>" for c in r) + "</tr>" for r in plain)
            out.append(f'<div class="scroll"><table class="data sortable" data-source="{esc(name)}">'
                       f"<thead><tr>{th}</tr></thead><tbody>{body}</tbody></table></div>")
            table.clear()

    for line in text.splitlines():
        s = line.strip()
        if s.startswith("|") and s.endswith("|"):
            table.append([c.strip() for c in s[1:-1].split("|")])
            continue
        flush()
        if s and not s.startswith("#") and not s.startswith("!["):
            out.append(f'<p class="note">{esc(s.replace("`", ""))}</p>')
    flush()
    return "".join(out)


def page(title: str, subtitle: str, body: str) -> str:
    """The whole document."""
    return ("<!DOCTYPE html>\n"
            f'<html lang="en"><head><meta charset="utf-8"><meta http-equiv="Content-Security-Policy" '
            f'content="{esc(CSP)}"><meta name="viewport" content="width=device-width, initial-scale=1">'
            f'<link rel="icon" href="data:,"><title>{esc(title)}</title><style>{CSS}</style></head>'
            f"<body><header><h1>{esc(title)}</h1><p>{esc(subtitle)}</p></header><main>{body}</main>"
            f"<script>{JS}</script></body></html>\n")
