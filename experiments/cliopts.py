"""Option groups several ``tasnsc`` subcommands share: models, model parameters, track splits,
tracks-CSV columns, output replacement, and how a study's tasks run."""

from __future__ import annotations

from experiments.cliargs import SEED, number, number_list


def models_opt(sp, default) -> None:
    """``--models LIST``: the models of a study."""
    sp.add_argument("--models", default=default, metavar="LIST",
                    help="comma-separated models: built-in names, module.path:ClassName, path/to/file.py:ClassName or "
                         "entry points")


def param_opts(sp, note: str = "") -> None:
    """``--param NAME=VALUE`` (repeatable) and ``--params FILE``: model parameters (read by
    :func:`experiments.cliargs.parse_params`); ``note`` says which models get them."""
    sp.add_argument("--param", "--model-param", dest="param", action="append", default=[], metavar="NAME=VALUE",
                    help="model parameter (repeatable), e.g. density_bandwidth=0.3 as printed by 'tasnsc tune'"
                         + (f"; {note}" if note else ""))
    sp.add_argument("--params", default=None, metavar="JSON", help="file of model parameters {name: value}")


def track_columns_opt(sp) -> None:
    """The column options of a tracks CSV (import-csv, corners)."""
    sp.add_argument("--track-col", default="track_id", help="track id column")
    sp.add_argument("--t-col", default="t", help="time column")
    sp.add_argument("--x-col", default="x", help="x column (m)")
    sp.add_argument("--y-col", default="y", help="y column (m)")
    sp.add_argument("--time-scale", type=number(0, 1e6, lo_open=True), default=1.0,
                    help="multiply the time column by this to get s (0.001 for ms)")


#: ``--force`` help by what the command writes (the rules: :mod:`experiments.outputs`)
FORCE_HELP = {
    "scene": "replace --out even if it holds files tasnsc did not write (their contents are lost)",
    "folder": "write into --out even if it holds files this command did not write there (files of the names it "
              "writes are replaced, the others kept); never through a symbolic link",
    "file": "replace the output file if it exists (never through a symbolic link)",
}


def force_opt(sp, kind: str = "scene") -> None:
    """``--force``: let the command use an output that holds something it did not write; ``kind``
    (``scene``, ``folder`` or ``file``) picks the help saying what is then replaced."""
    sp.add_argument("--force", action="store_true", help=FORCE_HELP[kind])


def bad_tracks_opt(sp) -> None:
    """``--bad-tracks``: what loading a scene does with implausible tracks."""
    sp.add_argument("--bad-tracks", choices=("refuse", "split"), default="refuse",
                    help="tracks with a step faster than 10 m/s, a gap longer than 5 dt, or far from every "
                         "corner: refuse the scene (naming them), or cut them there and drop the far ones")


def split_opts(sp, default) -> None:
    """The seeded train/test split by track (and ``--bad-tracks``)."""
    sp.add_argument("--split", choices=("train", "test", "all"), default=default,
                    help="which tracks of each scene to use (seeded split by track)")
    sp.add_argument("--test-frac", type=number(0, 1, lo_open=True, hi_open=True), default=0.15,
                    help="share of tracks in the test split")
    sp.add_argument("--split-seed", type=SEED, default=0, help="seed of the track split")
    bad_tracks_opt(sp)


def exec_opts(sp) -> None:
    """How a study's tasks run: local workers or a Ray cluster, and progress bars."""
    sp.add_argument("--workers", type=number(1, 256, integer=True), default=None,
                    help="local worker processes (default: 2)")
    sp.add_argument("--ray", default=None, metavar="ADDRESS",
                    help="run the tasks on a Ray cluster at ADDRESS ('local' starts one here); needs the ray extra")
    sp.add_argument("--quiet", action="store_true", help="no progress bars")


def tau_opt(sp) -> None:
    """``--tau LIST``: the decision events' times before the decision (s)."""
    sp.add_argument("--tau", type=number_list(0, 60, unit="s"), default="1,2,3", metavar="LIST",
                    help="decision events: comma-separated times (s) before the walker commits at which the "
                         "observation ends; report all, never the best one")


def plugin_opt(sp) -> None:
    """``--plugin SPEC``: the class a plugin's model file must hold (a file names no module to import)."""
    sp.add_argument("--plugin", default=None, metavar="module.path:Class",
                    help="for a --model file that holds a plugin's model: the plugin (module.path:Class, "
                         "path/to/file.py:Class or an entry point name); tasnsc imports no module a model file names")
