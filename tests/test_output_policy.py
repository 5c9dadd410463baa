"""The output policy (issue 26): every command that writes refuses an output holding anything it
did not write, unless ``--force``; never writes through a symbolic link; a study resumes into its
own folder. The table lists every subcommand of the parser, so a new command cannot skip it."""

import argparse
import json

import pytest

from experiments.cli import build_parser, main
from experiments.outputs import MANIFEST, check_out_dir, output_dir
from tasnsc.data.io import OutputExistsError


def subcommands(parser=None, prefix=()):
    """Every leaf subcommand of the ``tasnsc`` parser, e.g. ``evaluate`` or ``bench datasets``."""
    parser = parser or build_parser()
    out = []
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sp in action.choices.items():
                out += subcommands(sp, (*prefix, name)) or [" ".join((*prefix, name))]
    return out


#: command -> (kind, a file name it writes, cheap arguments; OUT is the output path)
WRITERS = {
    "train": ("file", None, lambda s: ["--scene", s / "scene", "--model", "cv", "--out", "OUT"]),
    "calibrate": ("file", None, lambda s: ["--model", s / "tasnsc.npz", "--scene", s / "scene", "--out", "OUT"]),
    "evaluate": ("dir", "metrics.json", lambda s: ["--model", s / "cv.npz", "--scene", s / "scene", "--out", "OUT"]),
    "tune": ("file", None, lambda s: ["--scene", s / "scene", "--out", "OUT"]),
    "plot-model": ("dir", "primitives.png", lambda s: [s / "tasnsc.npz", "--out", "OUT"]),
    "reproduce": ("dir", "table.md", lambda s: ["--out", "OUT", "--quick"]),
    "sweep": ("dir", "sweep.csv", lambda s: ["--out", "OUT", "--quick"]),
    "robustness": ("dir", "robustness.csv", lambda s: ["--model", s / "cv.npz", "--scene", s / "scene",
                                                       "--out", "OUT"]),
    "planner-study": ("dir", "planners.md", lambda s: ["--out", "OUT", "--episodes", "1"]),
    "bench datasets": ("file", None, lambda s: ["--no-synthetic", "--scene", f"x={s / 'scene'}", "--out", "OUT"]),
    "simulate": ("dir", "scene.json", lambda s: ["--scenario", "orthogonal", "--duration", "5", "--out", "OUT"]),
    "learnability": ("file", None, lambda s: [s / "scene", "--json", "OUT"]),
    "realism": ("dir", "realism.md", lambda s: ["--sim", s / "scene", "--real", s / "scene", "--out", "OUT"]),
    "plot-scene": ("file", None, lambda s: [s / "scene", "--out", "OUT"]),
    "import-sind": ("dir", "scene.json", lambda s: ["--src", s / "nowhere", "--out", "OUT"]),
    "import-csv": ("dir", "scene.json", lambda s: ["--tracks", s / "no.csv", "--corners", s / "no.json",
                                                   "--out", "OUT"]),
    "corners": ("file", None, lambda s: ["--scene", s / "scene", "--out", "OUT"]),
    "synth": ("dir", "scene.json", lambda s: ["--tracks", "12", "--out", "OUT"]),
    "fidelity": ("dir", "fidelity.json", lambda s: ["--sim", s / "scene", "--real", s / "scene", "--models", "cv",
                                                    "--folds", "2", "--out", "OUT"]),
    "report": ("dir", "report.html", lambda s: ["OUT"]),  # rewrites report.html of a finished study (test_report)
}
#: commands that write nothing but their report on the screen
NOT_WRITING = {"models", "check-predictor", "scenarios", "bench predict", "bench sim", "bench env", "bench memory",
               "bench transfer", "bench quality"}
SUFFIX = {"train": ".npz", "calibrate": ".npz", "tune": ".json", "learnability": ".json", "plot-scene": ".png",
          "bench datasets": ".md", "corners": ".json"}


def test_every_command_is_in_the_table():
    names = subcommands()
    assert len(names) == len(set(names)) and len(names) > 20
    assert not set(WRITERS) & NOT_WRITING
    assert set(names) == set(WRITERS) | NOT_WRITING, "classify each new command as a writer (with a test) or not"


def snapshot(root):
    return {str(p.relative_to(root)): (p.read_bytes() if p.is_file() and not p.is_symlink() else "dir")
            for p in sorted(root.rglob("*"))}


def run(command, args, out):
    argv = [*command.split(), *[str(out) if a == "OUT" else str(a) for a in args]]
    try:
        return main(argv)
    except SystemExit as e:
        return e.code


def _out_holding_users_files(tmp_path, command):
    kind, own, _ = WRITERS[command]
    if kind == "file":
        out = tmp_path / f"result{SUFFIX[command]}"
        out.write_bytes(b"the user's")
        return out
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("the user's")
    (out / own).write_text("the user's")  # a file of the command's own name, but not written by it
    return out


@pytest.mark.parametrize("command", sorted(WRITERS))
def test_writer_refuses_an_output_holding_the_users_files(command, small, tmp_path, capsys):
    out = _out_holding_users_files(tmp_path, command)
    before = snapshot(tmp_path)
    rc = run(command, WRITERS[command][2](small), out)
    err = capsys.readouterr().err
    assert rc == 2, err
    assert str(out) in err and "--force" in err and "Traceback" not in err, err
    assert snapshot(tmp_path) == before  # nothing written, renamed or removed


@pytest.mark.parametrize("command", sorted(WRITERS))
def test_writer_never_writes_through_a_link(command, small, tmp_path, capsys):
    kind = WRITERS[command][0]
    users = tmp_path / "users"
    users.mkdir()
    target = users if kind == "dir" else users / f"f{SUFFIX[command]}"
    if kind == "file":
        target.write_bytes(b"the user's")
    link = tmp_path / (f"link{SUFFIX[command]}" if kind == "file" else "link")
    link.symlink_to(target)
    before = snapshot(tmp_path)
    rc = run(command, [*WRITERS[command][2](small), "--force"], link)
    err = capsys.readouterr().err
    assert rc == 2 and "symbolic link" in err.replace(str(link), "") and "Traceback" not in err, err
    assert snapshot(tmp_path) == before


def test_evaluate_reruns_into_its_own_folder_and_force_keeps_other_files(small, tmp_path, capsys):
    args = WRITERS["evaluate"][2](small)
    out = tmp_path / "ev"
    assert run("evaluate", args, out) == 0
    assert json.loads((out / MANIFEST).read_text())["files"] == ["metrics.json", "split.json"]
    assert run("evaluate", args, out) == 0  # its own files are replaced
    (out / "notes.txt").write_text("mine")
    assert run("evaluate", args, out) == 2
    assert "notes.txt" in capsys.readouterr().err
    assert run("evaluate", [*args, "--force"], out) == 0
    assert (out / "notes.txt").read_text() == "mine"
    # a folder another command wrote is not evaluate's
    assert run("plot-model", [small / "tasnsc.npz", "--out", "OUT"], tmp_path / "pm") == 0
    assert run("evaluate", args, tmp_path / "pm") == 2
    assert "holds the output of 'tasnsc plot-model'" in capsys.readouterr().err


def test_a_killed_study_resumes_into_its_own_folder(tmp_path):
    """A study killed outright (no clean-up ran) left its files and temporaries: the names it
    writes were recorded when it started, so a rerun accepts them; a user's file still is refused."""
    out = tmp_path / "study"
    with output_dir(out, "reproduce"):
        (out / "models").mkdir()
        (out / "models" / "a.npz").write_text("x")
    # as if killed: files of its own names written after the manifest, a temporary of a write
    (out / "table.md").write_text("half")
    (out / ".table.csv.k3j2x.csv").write_text("tmp")
    (out / "predictions-A.png").write_text("png")
    assert check_out_dir(out, "reproduce") == out
    (out / "table.md.bak").write_text("mine")
    with pytest.raises(OutputExistsError, match="table.md.bak"):
        check_out_dir(out, "reproduce")


def test_plot_scene_replaces_a_scene_folders_own_picture(small, tmp_path):
    import shutil

    scene = tmp_path / "scene"
    shutil.copytree(small / "scene", scene)
    assert main(["plot-scene", str(scene)]) == 0
    assert main(["plot-scene", str(scene)]) == 0  # DIR/scene.png of a scene folder tasnsc wrote
    png = tmp_path / "s.png"
    assert main(["plot-scene", str(scene), "--out", str(png)]) == 0
    assert main(["plot-scene", str(scene), "--out", str(png)]) == 2
    assert main(["plot-scene", str(scene), "--out", str(png), "--force"]) == 0


def test_a_study_folder_from_before_manifests_resumes(tmp_path):
    out = tmp_path / "old-run"
    (out / "models").mkdir(parents=True)
    (out / "config.json").write_text(json.dumps({"command": "reproduce --real"}))
    (out / "table.md").write_text("old table")
    assert check_out_dir(out, "reproduce") == out
    with pytest.raises(OutputExistsError, match="sweep"):
        check_out_dir(out, "sweep")


def test_bench_datasets_checks_its_csv_too(small, tmp_path, capsys):
    (tmp_path / "t.csv").write_text("the user's")
    rc = run("bench datasets", WRITERS["bench datasets"][2](small), tmp_path / "t.md")
    assert rc == 2 and "t.csv: exists" in capsys.readouterr().err
    assert (tmp_path / "t.csv").read_text() == "the user's" and not (tmp_path / "t.md").exists()


def test_learnability_json_folder_for_several_scenes(small, tmp_path, capsys):
    out = tmp_path / "learn"
    out.mkdir()
    (out / "scene.json").write_text("the user's")  # a name it would write, in a folder it did not make
    argv = ["learnability", str(small / "scene"), str(small / "scene"), "--json", str(out)]
    assert main(argv) == 2
    assert "--force" in capsys.readouterr().err and (out / "scene.json").read_text() == "the user's"
    new = tmp_path / "learn2"
    assert main(argv[:-1] + [str(new)]) == 0 and main(argv[:-1] + [str(new)]) == 0  # reruns into its own
    assert json.loads((new / "scene.json").read_text())["n_events"] >= 0


def test_a_link_inside_the_output_folder_is_refused_even_with_force(small, tmp_path, capsys):
    args = WRITERS["evaluate"][2](small)
    out = tmp_path / "ev"
    assert run("evaluate", args, out) == 0
    users = tmp_path / "users.json"
    users.write_text("the user's")
    (out / "metrics.json").unlink()
    (out / "metrics.json").symlink_to(users)  # its own name, now a link to the user's file
    assert run("evaluate", [*args, "--force"], out) == 2
    assert "symbolic links (metrics.json)" in capsys.readouterr().err
    assert users.read_text() == "the user's" and (out / "metrics.json").is_symlink()
