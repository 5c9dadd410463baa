"""``report.html``: a finished run as one page to read in a browser or mail to a colleague.

Every study writes it beside its tables when it ends (``reproduce``, ``reproduce --real``,
``sweep``, ``robustness``, ``planner-study``, ``realism``, ``fidelity``; ``bench datasets --out FILE.md`` writes
``FILE.html``), and ``tasnsc report DIR`` rebuilds it from a finished run folder (it rewrites only
``report.html`` there). The page is self-contained (:mod:`experiments.report_html`: inline CSS and
JS, pictures as data URIs, a content security policy that forbids any fetch). At the top: the run's
command, configuration, seeds, versions and wall time, as its ``config.json`` (or ``realism.json``)
records them. Then the result tables, each the cells of its CSV (a headline view of the wide ones,
and every column under "all columns"), sortable by a click on a header; beside each, the pictures
and the learnability or realism tables that qualify it. Last, every other picture of the run.

Built with the standard library rather than Jinja2; why: :mod:`experiments.report_html`.
"""

from __future__ import annotations

import csv
import json
import os
from pathlib import Path

from . import report_html as h
from .io import write_text_atomic

#: the report's file name in a run folder
REPORT = "report.html"

#: per command: the files of a finished run (the last ones a study writes)
FINISHED: dict[str, tuple[str, ...]] = {
    "reproduce": ("table.csv", "config.json"),
    "sweep": ("sweep.csv", "config.json"),
    "robustness": ("robustness_summary.csv", "config.json"),
    "planner-study": ("planners.csv", "config.json"),
    "realism": ("realism.json",),
    "fidelity": ("fidelity.json", "config.json"),
}

#: per command: each results table (a CSV, or a markdown file tasnsc wrote) with what goes beside it
LAYOUT: dict[str, list[tuple[str, tuple[str, ...]]]] = {
    "reproduce": [("table.csv", ("learnability.md",))],
    "sweep": [("sweep.csv", ("sweep.png", "learnability.md")), ("sweep_per_seed.csv", ())],
    "robustness": [("robustness_summary.csv", ("robustness.png",)), ("robustness_corners.csv", ()),
                   ("robustness.csv", ())],
    "planner-study": [("planners.csv", ("planners.png",)), ("episodes.csv", ())],
    "realism": [("realism.md", ("realism.png",))],
    "fidelity": [("fidelity.md", ("fidelity.png",))],
}

#: a CSV wider than this gets a headline view (its full width stays under "all columns")
WIDE = 20
#: the headline view's columns, those the CSV has: (label, [column]) or (label, [value, lo, hi]);
#: ``{d}`` is the headline decision block (``dec2_`` where there is one)
HEADLINE = [
    ("algorithm", ["algorithm"]), ("model", ["model"]), ("tr", ["tr"]), ("train", ["train"]), ("test", ["test"]),
    ("train angle", ["train_angle"]), ("test angle", ["test_angle"]), ("protocol", ["protocol"]),
    ("seeds", ["seeds"]), ("planner", ["planner"]), ("dataset", ["dataset"]), ("kind", ["kind"]),
    ("error", ["error"]), ("unit", ["unit"]), ("draw", ["draw"]), ("seed", ["seed"]),
    ("decisions: n", ["{d}n"]), ("manoeuvre %", ["{d}man"]),
    ("vs CV, points [95% CI]", ["{d}d_man", "{d}d_man_lo", "{d}d_man_hi"]),
    ("minFDE6 m", ["{d}min_fde6"]), ("vs CV, m [95% CI]", ["{d}d_min_fde6", "{d}d_min_fde6_lo", "{d}d_min_fde6_hi"]),
    ("corner events: n", ["n_samples"]), ("accuracy % [95% CI]", ["accuracy", "accuracy_ci_lo", "accuracy_ci_hi"]),
    ("MHD m [95% CI]", ["mhd", "mhd_ci_lo", "mhd_ci_hi"]), ("MHD m", ["mhd"]), ("FDE m", ["fde"]),
    ("windows: n", ["win_n"]), ("windows: n", ["n_windows"]), ("tracks", ["n_tracks"]),
    ("windows: accuracy % [95% CI]", ["win_accuracy", "win_accuracy_ci_lo", "win_accuracy_ci_hi"]),
    ("windows: accuracy %", ["win_accuracy"]),
    ("windows: FDE m [95% CI]", ["win_fde", "win_fde_ci_lo", "win_fde_ci_hi"]),
    ("windows: FDE m", ["win_fde"]),
]


class ReportError(ValueError):
    """A folder that is not a finished run of a study (the message names it and what was expected)."""


def read_csv(path: Path) -> tuple[list[str], list[list[str]]]:
    """The header and rows of a CSV as the texts of its cells (nothing parsed)."""
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return (rows[0], rows[1:]) if rows else ([], [])


def _headline(header: list[str]) -> list[tuple[str, list[str]]]:
    d = "dec2_" if "dec2_n" in header else next((c[:-1] for c in header if c.startswith("dec") and c.endswith("_n")
                                                  and c[3:-2].replace(".", "").isdigit()), "dec_")
    have, used, out = set(header), set(), []
    for label, cols in HEADLINE:
        cols = [c.replace("{d}", d) for c in cols]
        if all(c in have for c in cols) and cols[0] not in used:
            used.add(cols[0])
            out.append((label.replace("decisions:", f"decisions (tau {d[3:-1]} s):") if d != "dec_" else label, cols))
    return out


def csv_block(path: Path) -> str:
    """One CSV as a sortable table: a headline view of a wide one, and all its columns."""
    header, rows = read_csv(path)
    if not header:
        return f'<p class="note">{h.esc(path.name)}: empty</p>'
    full = h.data_table(header, rows, name=path.name)
    n = f"{len(rows)} rows, {len(header)} columns"
    if len(header) <= WIDE:
        if len(rows) <= 60:
            return f'<p class="note">{h.esc(path.name)}: {n}</p>{full}'
        return f"<details><summary>{h.esc(path.name)}: {n}</summary>{full}</details>"
    view = _headline(header)
    dicts = [dict(zip(header, r + [""] * (len(header) - len(r)))) for r in rows]
    note = ("Headline columns; decisions: events tau s before the walker commits; vs CV: the paired difference "
            "to constant velocity on the same events (95% bootstrap by track). Hover a cell for its exact value.")
    return (f'<p class="note">{h.esc(path.name)}: {n}. {note}</p>' + h.view_table(view, dicts, name=path.name)
            + f"<details><summary>all {len(header)} columns of {h.esc(path.name)}</summary>{full}</details>")


def _aside(folder: Path, names) -> tuple[str, set[str]]:
    parts, used = [], set()
    for name in names:
        p = folder / name
        if not p.is_file():
            continue
        used.add(name)
        if name.endswith(".png"):
            parts.append(h.figure(p))
        else:
            title = "Learnability of the scenes" if name.startswith("learnability") else name
            parts.append(f"<h3>{h.esc(title)} <small>({h.esc(name)})</small></h3>"
                         + h.markdown_blocks(p.read_text(), name=name))
    return "".join(parts), used


def results_sections(folder: Path, command: str) -> tuple[str, set[str]]:
    """The results tables of ``command``'s run in ``folder`` (and every other CSV there), each with
    what qualifies it beside it; and the names placed."""
    out, used = [], set()
    layout = list(LAYOUT.get(command, []))
    listed = {name for name, _ in layout}
    layout += [(p.name, ()) for p in sorted(folder.glob("*.csv")) if p.name not in listed]
    for name, beside in layout:
        p = folder / name
        if not p.is_file():
            continue
        used.add(name)
        main = csv_block(p) if name.endswith(".csv") else h.markdown_blocks(p.read_text(), name=name)
        aside, placed = _aside(folder, beside)
        used |= placed
        side = f"<aside>{aside}</aside>" if aside else ""
        out.append(f'<section class="results" data-file="{h.esc(name)}"><h3>{h.esc(name)}</h3>'
                   f'<div class="pair"><div class="main">{main}</div>{side}</div></section>')
    return "".join(out), used


def _flat(obj, prefix: str = ""):
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from _flat(v, f"{prefix}{k}.")
    elif isinstance(obj, list) and obj and all(isinstance(v, dict) for v in obj):
        for i, v in enumerate(obj):
            yield from _flat(v, f"{prefix}{i}.")
    else:
        yield prefix[:-1], obj


def _text(v) -> str:
    return v if isinstance(v, str) else json.dumps(v)


def meta_section(cfg: dict, command: str, folder: Path) -> str:
    """The run's command, configuration, seeds, versions and wall time, as its config records them."""
    rec = {k: v for k, v in cfg.items() if k not in ("tasks", "versions", "sumo", "provenance")}
    prov = cfg.get("provenance") or {}
    wall = cfg.get("wall_s", prov.get("wall_s"))
    run = [("command", f"tasnsc {cfg.get('command', command)}"), ("folder", str(folder)),
           ("wall time", f"{wall:.1f} s" if isinstance(wall, (int, float)) else "not recorded (a run of an older "
                                                                              "tasnsc)"),
           ("started (UTC)", str(cfg.get("started_utc", prov.get("started_utc", "–")))),
           ("finished (UTC)", str(cfg.get("finished_utc", prov.get("finished_utc", "–"))))]
    tasks = cfg.get("tasks")
    if isinstance(tasks, list):
        reused = sum(bool(t.get("reused")) for t in tasks if isinstance(t, dict))
        run.append(("tasks", f"{len(tasks)} ({reused} reused from an earlier run, {len(tasks) - reused} computed)"))
    seeds = [(k, v) for k, v in _flat(rec) if "seed" in k.rsplit(".", 1)[-1]]
    settings = [(k, _text(v)) for k, v in rec.items() if k not in ("command", "started_utc", "finished_utc", "wall_s")
                and len(_text(v)) <= 200]
    versions = dict(cfg.get("versions") or prov.get("versions") or {})
    if cfg.get("sumo"):
        versions["SUMO"] = cfg["sumo"]
    ver = h.kv_table([(k, str(v)) for k, v in versions.items() if v]) if versions else \
        '<p class="note">not recorded (a run of an older tasnsc)</p>'
    full = json.dumps({k: v for k, v in cfg.items() if k != "tasks"}, indent=2, default=str)
    return ('<section id="run"><h2>Run</h2><div class="meta">'
            f"<div><h3>Run</h3>{h.kv_table(run)}</div>"
            f"<div><h3>Seeds</h3>{h.kv_table([(k, _text(v)) for k, v in seeds]) if seeds else 'none recorded'}</div>"
            f"<div><h3>Versions</h3>{ver}</div>"
            f"<div><h3>Configuration</h3>{h.kv_table(settings)}</div></div>"
            f"<details><summary>the whole configuration record (without its task list)</summary>"
            f"<pre>{h.esc(full)}</pre></details></section>")


def figures_section(folder: Path, used: set[str]) -> str:
    """Every picture of the run not already beside a table (the folder and its subfolders)."""
    pics = [p for p in sorted(folder.rglob("*.png")) if not any(part.startswith(".") for part in
                                                                 p.relative_to(folder).parts)
            and not p.is_symlink() and str(p.relative_to(folder)) not in used]
    if not pics:
        return ""
    return ('<section id="figures"><h2>Pictures</h2>'
            + "".join(h.figure(p, str(p.relative_to(folder))) for p in pics) + "</section>")


def failures_section(folder: Path) -> str:
    """The tasks that failed (a sweep's ``failures.json``), when there are any."""
    try:
        failed = json.loads((folder / "failures.json").read_text())
    except (OSError, ValueError):
        return ""
    if not isinstance(failed, list) or not failed:
        return ""
    pairs = [(str(f.get("task", "")), str(f.get("error", "")).splitlines()[0] if f.get("error") else "")
             for f in failed if isinstance(f, dict)]
    return (f'<section id="failures"><h2>Failed tasks ({len(pairs)})</h2><p class="note">from failures.json; the '
            f"tables leave their results out</p>{h.kv_table(pairs)}</section>")


def run_command(folder: Path, command: str | None = None) -> tuple[str, dict]:
    """``(command, config)`` of the finished run of ``command`` (default: the one the folder's
    manifest names) in ``folder``; :class:`ReportError` naming the folder and what was expected
    otherwise."""
    from .outputs import read_manifest

    folder = Path(folder)
    studies = ", ".join(FINISHED)
    if not folder.is_dir():
        raise ReportError(f"{folder}: {'not a folder' if folder.exists() else 'no such folder'}; expected the output "
                          f"folder of a finished study ({studies})")
    if command is None:
        command = str((read_manifest(folder) or {}).get("command", ""))
    if command not in FINISHED:
        what = f"it holds the output of 'tasnsc {command}'" if command else "it has no tasnsc manifest " \
                                                                          "(.tasnsc-outputs.json)"
        raise ReportError(f"{folder}: not the output folder of a study ({what}); expected one of {studies} "
                          "(a report is written only into a finished study's folder, --force or not)")
    missing = [n for n in FINISHED[command] if not (folder / n).is_file()]
    if missing:
        raise ReportError(f"{folder}: the '{command}' run there is unfinished: no {', '.join(missing)} (written when "
                          f"the study ends); rerun 'tasnsc {command}' with the same options to finish it")
    cfg_file = folder / ("realism.json" if command == "realism" else "config.json")
    try:
        cfg = json.loads(cfg_file.read_text())
    except (OSError, ValueError) as e:
        raise ReportError(f"{cfg_file}: cannot read it ({e}); expected the JSON record the study wrote") from None
    if command == "realism":
        cfg = {"command": "realism", "sim": cfg.get("sim"), "real": cfg.get("real"),
               "provenance": cfg.get("provenance")}
    return command, cfg if isinstance(cfg, dict) else {}


def build_report(folder: Path, command: str | None = None) -> str:
    """The HTML of the finished run of ``command`` (default: the manifest's) in ``folder`` (see the module)."""
    folder = Path(folder)
    command, cfg = run_command(folder, command)
    results, used = results_sections(folder, command)
    body = (meta_section(cfg, command, folder) + failures_section(folder) + '<section id="results"><h2>Results</h2>'
            + (results or '<p class="note">no result tables</p>') + "</section>" + figures_section(folder, used))
    from .study import versions

    title = f"tasnsc {cfg.get('command', command)}: {folder.resolve().name}"
    return h.page(title, f"report of {folder.resolve()} (written by tasnsc {versions().get('tasnsc') or ''}); "
                         "every number is a cell of the run's files named above its table", body)


def write_report(folder, command: str | None = None) -> Path:
    """``report.html`` in ``folder``, the finished run of ``command`` (default: the one the folder's
    manifest names), written atomically (a temporary name, then a rename); its path."""
    folder = Path(folder)
    return write_text_atomic(folder / REPORT, build_report(folder, command))


def rebuild_report(folder, *, force: bool = False) -> Path:
    """``tasnsc report DIR``: rewrite ``report.html`` of the finished run in ``folder`` (nothing else
    there), recorded in the folder's manifest; a ``report.html`` the study did not write is kept
    unless ``force``; never written through a link."""
    from .outputs import read_manifest, record_written

    folder = Path(folder)
    dest = folder / REPORT
    if folder.is_symlink() or dest.is_symlink():
        link = folder if folder.is_symlink() else dest
        raise ReportError(f"{link}: is a symbolic link (to {os.readlink(link)}); tasnsc never writes through a link, "
                          "even with --force: give the study folder's own path (nothing was written)")
    run_command(folder)
    man = read_manifest(folder) or {}
    if dest.exists() and REPORT not in man.get("files", []) and not force:
        raise ReportError(f"{dest}: exists and was not written by tasnsc; move it away or pass --force to replace "
                          "it (nothing was written)")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise ReportError(f"{folder}: cannot write in it (permission denied)")
    write_report(folder)
    record_written(folder, REPORT)
    return dest


def write_table_report(path: Path, csv_path: Path, *, title: str, config: dict) -> Path:
    """A report of one table (``bench datasets --out FILE.md``: ``FILE.html`` beside its CSV)."""
    body = (meta_section(config, str(config.get("command", "")), path.parent)
            + f'<section id="results"><h2>Results</h2><section class="results" data-file="{h.esc(csv_path.name)}">'
              f"<h3>{h.esc(csv_path.name)}</h3>{csv_block(csv_path)}</section></section>")
    return write_text_atomic(path, h.page(title, f"report of {csv_path.resolve()}; every number is a cell of it", body))


__all__ = ["REPORT", "ReportError", "build_report", "rebuild_report", "write_report",
           "write_table_report"]
