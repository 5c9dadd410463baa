"""One output policy for every ``tasnsc`` command that writes a folder or a file.

- **Nothing of the user's is overwritten unasked.** An existing output path is used only when it
  holds nothing but what the same command wrote there before; anything else is refused, naming it,
  unless ``--force`` (then files of the names the command writes are replaced and the rest kept).
- **What the command wrote is recorded** in the folder's manifest, :data:`MANIFEST` (the command
  and the names it wrote). A folder without one is not the command's, even if its files have the
  command's names (a ``metrics.json`` of the user's is refused). A resumable study (``reproduce``,
  ``sweep``) resumes into its own folder: the names it writes are recorded when it starts, so even
  a run killed outright can be resumed.
- **Never through a link.** A symbolic link as the output, or in the output folder, is refused
  even with ``--force``: tasnsc writes only into folders it made or the user named directly.
- **Atomic files**: every result file is written to a temporary name and then renamed
  (:mod:`tasnsc.data.files`), so a reader never sees half a file.

Scene folders (``simulate``, ``synth``, ``import-*``) follow the same rules through
:func:`tasnsc.data.io.check_output_dir` and are replaced as a whole.
"""

from __future__ import annotations

import fnmatch
import json
import os
from contextlib import contextmanager
from pathlib import Path

from tasnsc.data.io import OutputExistsError

#: the manifest of an output folder: which command wrote it and the names it wrote
MANIFEST = ".tasnsc-outputs.json"

#: per command: the names (glob patterns) it writes at the top of its output folder
OWN_NAMES: dict[str, tuple[str, ...]] = {
    "evaluate": ("metrics.json", "split.json"),
    "robustness": ("robustness.csv", "robustness_summary.csv", "robustness_corners.csv", "robustness.png",
                   "config.json", "report.html"),
    "plot-model": ("primitives.png", "patterns.png", "frames.png"),
    "planner-study": ("train-scene", "tasnsc.npz", "tasnsc.npz.task.json",
                      "episodes.csv", "planners.csv", "planners.md", "planners.png",
                      "config.json", "report.html"),
    "sweep": ("scenes", "models", "results", "failures.json", "sweep.csv", "sweep_per_seed.csv", "sweep.md",
              "sweep.png", "config.json", "learnability.json", "learnability.md", "report.html"),
    "reproduce": ("scenes", "models", "results", "table.csv", "table.md", "decisions.md", "predictions-*.png",
                  "frames-*.png", "learnability.json", "learnability.md", "config.json", "report.html"),
    "fidelity": ("scenes", "models", "results", "fidelity.json", "fidelity.md", "fidelity.png", "config.json",
                 "report.html"),
    "realism": ("realism.json", "realism.md", "realism.png", "report.html"),
    "learnability": ("*.json",),
}


def _owns(command: str, name: str) -> bool:
    """Whether ``name`` (or a temporary of it, ``.NAME.xxxx``, left by a killed write) is one the
    command writes."""
    pats = OWN_NAMES.get(command, ())
    if name.startswith("."):  # .table.md.k3j2.md or .scenes.work-123-x
        return any(fnmatch.fnmatchcase(name[1:], p + ".*") for p in pats)
    return any(fnmatch.fnmatchcase(name, p) for p in pats)


def read_manifest(folder: Path) -> dict | None:
    """The folder's manifest ({command, files}), or None when it has none or it does not parse.

    A study folder written before manifests existed is recognised by its ``config.json`` (whose
    ``command`` names the study): it counts as holding the study's own names only."""
    try:
        m = json.loads((Path(folder) / MANIFEST).read_text())
    except (OSError, ValueError):
        return _legacy_manifest(Path(folder))
    if not isinstance(m, dict) or not isinstance(m.get("files"), list):
        return None
    return m


def _legacy_manifest(folder: Path) -> dict | None:
    """``{command, files: []}`` from an older study folder's ``config.json``, else None."""
    try:
        cfg = json.loads((folder / "config.json").read_text())
    except (OSError, ValueError):
        return None
    command = str(cfg.get("command", "")).split(" ")[0] if isinstance(cfg, dict) else ""
    return {"command": command, "files": []} if command in ("reproduce", "sweep", "robustness") else None


def _stat_key(p: Path):
    st = p.lstat()
    return (st.st_ino, st.st_mtime_ns, st.st_size)


def _shown(names) -> str:
    names = sorted(names)
    return ", ".join(names[:3]) + (f", ... ({len(names)} in all)" if len(names) > 3 else "")


def foreign_entries(folder: Path, command: str) -> tuple[list[str], list[str], dict | None]:
    """``(foreign, links, manifest)``: the names in ``folder`` the command did not write, the
    symbolic links among its entries, and its manifest."""
    man = read_manifest(folder)
    same = man is not None and man.get("command") == command
    recorded = set(man["files"]) if same else set()
    foreign, links = [], []
    for p in Path(folder).iterdir():
        if p.name == MANIFEST:
            continue
        if p.is_symlink():
            links.append(p.name)
        elif not same or not (p.name in recorded or _owns(command, p.name)):
            foreign.append(p.name)
    return foreign, links, man


def check_out_dir(path, command: str, *, force: bool = False, what: str = "--out") -> Path:
    """Refuse ``path`` as ``command``'s output folder when writing there could lose something of
    the user's (see the module's rules); checked before any work. Returns the path."""
    path = Path(path)
    if path.is_symlink():
        raise OutputExistsError(f"{what} {path}: is a symbolic link (to {os.readlink(path)}); tasnsc never writes "
                                "through a link, even with --force: give a folder path without links (nothing was "
                                "written)")
    if path.exists() and not path.is_dir():
        raise OutputExistsError(f"{what} {path}: is a file, not a folder; choose another output folder "
                                "(nothing was written)")
    if not path.is_dir():
        from experiments.cliargs import check_out_folder

        check_out_folder(path, what)  # a folder can be made there
        return path
    foreign, links, man = foreign_entries(path, command)
    if links:
        raise OutputExistsError(f"{what} {path}: holds symbolic links ({_shown(links)}); tasnsc never writes "
                                "through a link, even with --force: choose another output folder "
                                "(nothing was written)")
    if foreign and not force:
        whose = ""
        if man is not None and man.get("command") != command:
            whose = f" (it holds the output of 'tasnsc {man.get('command')}')"
        raise OutputExistsError(f"{what} {path}: folder exists and holds files 'tasnsc {command}' did not write "
                                f"({_shown(foreign)}){whose}; choose a new or empty folder, or pass --force to "
                                f"write into it anyway (files of the names it writes are replaced, others kept; "
                                "nothing was written)")
    if not os.access(path, os.W_OK | os.X_OK):
        raise ValueError(f"{what} {path}: cannot write in it (permission denied); choose another output folder")
    return path


def _write_manifest(folder: Path, command: str, files) -> None:
    from experiments.io import write_json_atomic

    write_json_atomic(folder / MANIFEST, {"command": command, "files": sorted(set(files)),
                                          "note": "written by tasnsc: the names this command wrote here; a rerun "
                                                  "of the same command may replace them, nothing else"})


def record_written(folder: Path, name: str) -> None:
    """Add ``name`` to the names the folder's manifest says its command wrote (``tasnsc report``
    rewriting ``report.html`` of a finished run)."""
    man = read_manifest(Path(folder))
    if man is None or not man.get("command"):
        raise ValueError(f"{folder}: no tasnsc manifest ({MANIFEST}) to record {name} in")
    _write_manifest(Path(folder), str(man["command"]), [*man["files"], name])


@contextmanager
def output_dir(path, command: str, *, force: bool = False, what: str = "--out"):
    """``with output_dir(out, "evaluate", force=...) as out:``: check ``out``
    (:func:`check_out_dir`), make it, record in its manifest what the command owns there, and, when
    the block ends (also on an error or interrupt), add every name the block created or replaced.
    A folder it made that is still empty then (the command failed first) is removed."""
    path = check_out_dir(path, command, force=force, what=what)
    created = not path.exists()
    path.mkdir(parents=True, exist_ok=True)
    man = read_manifest(path)
    owned = set(man["files"]) if man is not None and man.get("command") == command else set()
    before = {}
    for p in path.iterdir():
        if p.name != MANIFEST and not p.is_symlink():
            before[p.name] = _stat_key(p)
            if p.name in owned or (man is not None and man.get("command") == command and _owns(command, p.name)):
                owned.add(p.name)
    _write_manifest(path, command, owned)
    try:
        yield path
    finally:
        for p in path.iterdir():
            if p.name == MANIFEST or p.is_symlink() or (p.name.startswith(".") and _owns(command, p.name)):
                continue
            if p.name not in before or _stat_key(p) != before[p.name]:
                owned.add(p.name)
        owned = {n for n in owned if (path / n).exists()}
        if created and not any(p.name != MANIFEST for p in path.iterdir()):
            (path / MANIFEST).unlink()  # it failed before writing anything: leave no trace
            path.rmdir()
        else:
            _write_manifest(path, command, owned)
