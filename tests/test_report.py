"""report.html (issue 27): a study's run as one self-contained page, its tables the CSVs' own cells,
rebuilt by ``tasnsc report DIR``; and the page in a real browser (headless Chromium).

The study here is reproduce's on two synthetic scenes (its tasks, table and learnability, without
SUMO); the SUMO studies' reports are checked where their tests run them (tests/test_pipeline.py),
robustness, realism and bench datasets in their command tests.
"""

import json
import os
import re
import shutil
import subprocess
import types

import pytest

from experiments.cli import main
from experiments.outputs import MANIFEST
from experiments.report import REPORT
from tasnsc import save_scene
from tasnsc.data.synthetic import make_intersection
from tests.report_page import check_tables_equal_csvs, page_tables, read_csv, shown_number_matches


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    """A finished reproduce folder (manifest, table.csv, learnability, config, a picture, report.html)
    from kNN and constant velocity on two small synthetic scenes, run as reproduce runs them."""
    from experiments.decision_table import TAUS
    from experiments.figures import prediction_figures
    from experiments.io import write_text_atomic
    from experiments.outputs import output_dir
    from experiments.pipeline import study_tasks, table_rows
    from experiments.report import write_report
    from experiments.study import Study, write_learnability

    out = tmp_path_factory.mktemp("report") / "study"
    with output_dir(out, "reproduce") as out:
        scenes = {}
        for k, (angle, seed) in {"A": (90.0, 1), "B": (60.0, 2)}.items():
            save_scene(make_intersection(angle, 40, seed=seed), out / "scenes" / k)
            scenes[k] = str(out / "scenes" / k)
        st = Study(out, ("knn", "cv"))
        rows = study_tasks(st, scenes)
        st.run(desc="report test", workers=1, progress=False)
        write_text_atomic(out / "table.csv", table_rows(rows, TAUS).to_csv(index=False))
        prediction_figures(out, scenes, models=st.models)
        write_learnability(out, {"A": scenes["A"]})  # one scene's: its classifier is the slow part
        st.write_config("reproduce", seed=0)
        write_report(out, "reproduce")
    return out


def test_the_report_holds_the_csv_the_run_record_and_every_picture(study):
    text = (study / REPORT).read_text()
    check_tables_equal_csvs(text, study, ["table.csv"])
    # the headline view: each cell the CSV's cell (a value and its interval), shown to the digits it shows
    csv_rows = read_csv(study / "table.csv")
    rows = [dict(zip(csv_rows[0], r)) for r in csv_rows[1:]]
    view = next(t for t in page_tables(text) if t.source == "table.csv" and t.view == "headline")
    cols = [h["title"].split(", ") for h in view.header]
    assert ["dec2_d_man", "dec2_d_man_lo", "dec2_d_man_hi"] in cols and ["dec2_n"] in cols
    assert ["accuracy", "accuracy_ci_lo", "accuracy_ci_hi"] in cols and ["n_samples"] in cols
    assert len(view.rows) == len(rows)
    for page_row, row in zip(view.rows, rows):
        for c, cell in zip(cols, page_row):
            assert cell["data-v"] == row[c[0]], c
            if len(c) == 3:
                assert (cell["data-lo"], cell["data-hi"]) == (row[c[1]], row[c[2]]), c
            if row[c[0]] and re.fullmatch(r"-?[\d.]+(e-?\d+)?", row[c[0]]):
                assert shown_number_matches(cell["text"], row[c[0]]), (c, cell["text"], row[c[0]])
    # learnability beside the table it qualifies
    section = text.split('<section class="results" data-file="table.csv">')[1].split("</section>")[0]
    assert "<aside>" in section and "learnability.md" in section
    # the run's record at the top: config, seeds, versions, wall time
    cfg = json.loads((study / "config.json").read_text())
    run = text.split('<section id="results">')[0]
    assert f"{cfg['wall_s']:.1f} s" in run and cfg["started_utc"] in run and cfg["versions"]["tasnsc"] in run
    assert "Seeds" in run and "<th>seed</th>" in run
    # every picture, embedded; nothing fetched
    pngs = sorted(str(p.relative_to(study)) for p in study.rglob("*.png"))
    assert pngs and sorted(re.findall(r'<figure data-file="([^"]+)"', text)) == sorted(p.split("/")[-1] for p in pngs)
    assert not re.findall(r'(?:src|href)="(?!data:)', text)
    assert "Content-Security-Policy" in text and "default-src &#x27;none&#x27;" in text


def _copy(study, tmp_path):
    dest = tmp_path / "run"
    shutil.copytree(study, dest, symlinks=True)
    return dest


def test_report_command_rewrites_only_the_report(study, tmp_path, capsys):
    run = _copy(study, tmp_path)
    (run / REPORT).unlink()
    before = {p: (p.stat().st_mtime_ns, p.read_bytes()) for p in run.rglob("*") if p.is_file() and p.name != MANIFEST}
    assert main(["report", str(run)]) == 0
    rebuilt = (run / REPORT).read_text()
    assert str(run) in rebuilt and check_tables_equal_csvs(rebuilt, run) == ["table.csv"]
    assert rebuilt.count("<figure ") == (study / REPORT).read_text().count("<figure ") > 0
    assert {p: (p.stat().st_mtime_ns, p.read_bytes()) for p in before} == before
    assert REPORT in json.loads((run / MANIFEST).read_text())["files"]
    assert main(["report", str(run)]) == 0  # its own report: rewritten
    assert not [p for p in run.iterdir() if p.name.startswith(".report")]  # no temporary left
    capsys.readouterr()


def test_report_command_refuses_what_is_not_a_finished_run(study, tmp_path, capsys):
    nowhere = tmp_path / "nowhere"
    assert main(["report", str(nowhere)]) == 2
    assert f"{nowhere}: no such folder; expected the output folder of a finished study" in capsys.readouterr().err
    run = _copy(study, tmp_path)
    (run / "table.csv").rename(run / "table.kept")
    assert main(["report", str(run)]) == 2
    err = capsys.readouterr().err
    assert f"{run}: the 'reproduce' run there is unfinished: no table.csv" in err
    (run / "table.kept").rename(run / "table.csv")
    assert main(["report", str(run / "scenes")]) == 2
    assert "no tasnsc manifest" in capsys.readouterr().err
    # a report.html tasnsc did not write is kept unless --force; never through a link
    man = json.loads((run / MANIFEST).read_text())
    man["files"].remove(REPORT)
    (run / MANIFEST).write_text(json.dumps(man))
    (run / REPORT).write_text("mine")
    assert main(["report", str(run)]) == 2
    assert "was not written by tasnsc" in capsys.readouterr().err and (run / REPORT).read_text() == "mine"
    assert main(["report", str(run), "--force"]) == 0 and (run / REPORT).read_text().startswith("<!DOCTYPE html>")
    (run / REPORT).unlink()
    (run / REPORT).symlink_to(tmp_path / "elsewhere.html")
    assert main(["report", str(run), "--force"]) == 2
    assert "symbolic link" in capsys.readouterr().err and not (tmp_path / "elsewhere.html").exists()


def test_planner_study_writes_its_report(tmp_path, monkeypatch):
    """planner-study's tables and picture as its report holds them (the episodes canned: no SUMO)."""
    import gymnasium

    import experiments.planners as planners

    env = types.SimpleNamespace(layout=types.SimpleNamespace(path_points=10), close=lambda: None)
    env.unwrapped = env
    monkeypatch.setattr(gymnasium, "make", lambda *a, **k: env)

    def episode(env, planner, seed):
        return {"seed": seed, "collision": seed == 1, "contacts_while_stopped": 0, "near_miss": False,
                "min_distance_m": 3.5 + seed, "cleared": seed != 0,
                "time_to_clear_s": 9.0 + seed if seed else float("nan"),
                "time_on_crosswalk_s": 1.5, "time_stopped_on_crosswalk_s": 0.0, "return": 1.0, "steps": 90,
                "median_prediction_latency_ms": 0.25, "prediction_ade_m": 0.5}

    monkeypatch.setattr(planners, "run_episode", episode)
    out = tmp_path / "ps"
    planners.planner_study(out, episodes=2, model=tmp_path / "unused.npz", progress=False)
    text = (out / REPORT).read_text()
    assert check_tables_equal_csvs(text, out) == ["episodes.csv", "planners.csv"]
    section = text.split('<section class="results" data-file="planners.csv">')[1].split("</section>")[0]
    assert 'data-file="planners.png"' in section  # the picture beside its table
    assert "wall time" in text and json.loads((out / "config.json").read_text())["wall_s"] >= 0


# -- in a real browser ------------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def chromium() -> str:
    """The Chromium executable; the test skips without one (before building its study), except in CI
    (the environment variable CI set), where it fails."""
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if exe is None:
        if os.environ.get("CI"):
            pytest.fail("chromium is not installed and CI is set: the report's browser test must run in CI "
                        "(.ci/run installs it: apt-get install -y chromium)")
        pytest.skip("chromium is not installed (Debian: apt-get install -y chromium); the report's browser test "
                    "needs it (in CI, with CI set, this fails instead)")
    return exe


def run_browser(exe: str, page, tmp_path, *args) -> tuple[str, list[str]]:
    """Headless Chromium on ``page`` (a file): its stdout and the page's console messages."""
    cmd = [exe, "--headless", "--no-sandbox", "--disable-gpu", "--no-first-run", "--disable-extensions",
           "--disable-background-networking", "--enable-logging=stderr", "--v=0",
           f"--user-data-dir={tmp_path / 'chromium-profile'}", *args, page.resolve().as_uri()]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=180)
    assert p.returncode == 0, p.stderr[-2000:]
    return p.stdout, [line for line in p.stderr.splitlines() if "CONSOLE" in line]


def test_the_report_in_a_browser(chromium, study, tmp_path):
    """No console message, a page that is not blank, the numbers read back from the page after its
    script ran, and a click on a header sorts."""
    import matplotlib.image as mpimg
    import numpy as np

    exe = chromium
    shot = tmp_path / "report.png"
    _, console = run_browser(exe, study / REPORT, tmp_path, f"--screenshot={shot}", "--window-size=1280,2000")
    assert console == [], console
    rgb = mpimg.imread(shot)[..., :3]  # a PNG read by matplotlib: floats in [0, 1]
    grey = 255.0 * (rgb @ np.array([0.299, 0.587, 0.114]))  # luma, as an 8-bit greyscale would hold it
    assert grey.shape == (2000, 1280) and grey.std() > 20, "the page looks blank"
    assert (grey < 199.5).sum() > 0.05 * 1280 * 2000, "the page looks blank"  # ink on 5% of it at least

    # the same page, plus a script that clicks the headline table's accuracy header and says so on the console
    probe = tmp_path / "probe.html"
    click = ("<script>var t=document.querySelector('table[data-view=headline]');"
             "var th=Array.prototype.find.call(t.tHead.rows[0].cells,function(h){return h.title==='dec2_man';});"
             "th.click();console.log('tasnsc-probe sorted');</script></body>")
    probe.write_text((study / REPORT).read_text().replace("</body>", click))
    dom, console = run_browser(exe, probe, tmp_path, "--dump-dom")
    assert len(console) == 1 and "tasnsc-probe sorted" in console[0], console  # the console is read, and clean
    assert 'data-ready="1"' in dom  # the page's script ran
    check_tables_equal_csvs(dom, study, ["table.csv"])
    view = next(t for t in page_tables(dom) if t.source == "table.csv" and t.view == "headline")
    col = [h["title"] for h in view.header].index("dec2_man")
    assert view.header[col]["aria-sort"] == "ascending"
    values = [float(r[col]["data-v"]) for r in view.rows if r[col]["data-v"]]
    assert values == sorted(values) and len(values) == len(read_csv(study / "table.csv")) - 1
    for r in view.rows:
        assert shown_number_matches(r[col]["text"], r[col]["data-v"])
