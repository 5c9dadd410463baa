"""The ``tasnsc`` command: one entry point with subcommands.

Each subcommand's options are in ``--help`` with their defaults. Bad input ends with a non-zero
exit and a one-line reason naming the file, field or value.
"""

from __future__ import annotations

import argparse
import sys

from experiments import cmd_bench, cmd_data, cmd_fidelity, cmd_models, cmd_studies
from experiments.cliargs import _help_ranges, _HelpFormatter

#: the command groups, in the order ``tasnsc --help`` lists them; each registers its subcommands
GROUPS = (cmd_models, cmd_studies, cmd_fidelity, cmd_bench, cmd_data)


def build_parser() -> argparse.ArgumentParser:
    """The ``tasnsc`` parser: each command group's subcommands, their numeric options' ranges in ``--help``."""
    p = argparse.ArgumentParser(
        prog="tasnsc", formatter_class=_HelpFormatter,
        description="Transferable pedestrian motion prediction at intersections (TASNSC): simulate SUMO scenes, "
                    "import real recordings, train and evaluate predictors, reproduce the paper's table, sweep curb "
                    "angles, and test planners with a predictor in the loop.",
        epilog="Quickstart: tasnsc reproduce --quick --out runs/quick   (each subcommand has --help)")
    sub = p.add_subparsers(dest="command", required=True)
    for group in GROUPS:
        group.register(sub)
    _add_plugin_timeout(sub)
    _help_ranges(p)
    return p


def _add_plugin_timeout(sub) -> None:
    """``--plugin-timeout`` on every command that takes a model (``--model``, ``--models``, ``--plugin``, or
    ``check-predictor``'s argument)."""
    from experiments.cliargs import number
    from tasnsc.evaluation.gate import DEFAULT_TIMEOUT_S

    seconds = number(0, 86_400, unit="s")
    for name, sp in sub.choices.items():
        opts = {o for a in sp._actions for o in a.option_strings}
        takes_model = bool(opts & {"--model", "--models", "--plugin"}) or name == "check-predictor"
        if takes_model and "--plugin-timeout" not in opts:
            sp.add_argument("--plugin-timeout", type=seconds, default=None, metavar="SECONDS",
                            help="the time limit of each call of a plugin predictor (fit, predict_batch); a call "
                                 f"that overruns it stops the command (default {DEFAULT_TIMEOUT_S:g} s; 0: no limit)")


def _set_plugin_timeout(args) -> None:
    """``--plugin-timeout`` into the environment, where plugin calls (and worker processes) read
    it (main() restores the value before it when the command ends)."""
    import math
    import os

    from tasnsc.evaluation.gate import TIMEOUT_ENV

    value = getattr(args, "plugin_timeout", None)
    if value is not None:
        if not math.isfinite(value) or value < 0:
            raise ValueError(f"--plugin-timeout {value:g}: expected a number of seconds >= 0 (0: no limit)")
        os.environ[TIMEOUT_ENV] = repr(float(value))


def _restore_env(name: str, value: str | None) -> None:
    """Set the environment variable ``name`` back to ``value`` (None: unset)."""
    import os

    if value is None:
        os.environ.pop(name, None)
    else:
        os.environ[name] = value


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread so that ``finally`` blocks remove temporary folders."""


def _on_sigterm(signum, frame):  # noqa: ARG001 - signal handler signature
    raise Terminated()


def _plain_warnings(command: str):
    """tasnsc's own data warnings (a track dominating the windows) as one line naming the command;
    returns the formatter it replaced (restored when the command ends)."""
    import warnings

    from tasnsc.evaluation.evaluate import DominantTrackWarning

    default = warnings.formatwarning

    def fmt(message, category, filename, lineno, line=None):
        if issubclass(category, DominantTrackWarning):
            return f"tasnsc {command}: warning: {message}\n"
        return default(message, category, filename, lineno, line)

    warnings.formatwarning = fmt
    return default


def main(argv=None) -> int:
    import os
    import signal
    import threading

    parser = build_parser()
    args = parser.parse_args(argv)
    import warnings

    old_format = _plain_warnings(args.command)
    old = None
    if threading.current_thread() is threading.main_thread():
        old = signal.signal(signal.SIGTERM, _on_sigterm)
    from tasnsc.evaluation.gate import TIMEOUT_ENV, PredictionError

    timeout_before = os.environ.get(TIMEOUT_ENV)
    try:
        _set_plugin_timeout(args)
        return int(args.func(args) or 0)
    except PredictionError as e:  # a predictor broke the contract: a failure, not a usage error
        print(f"tasnsc {args.command}: error: {e}", file=sys.stderr)
        return 1
    except (ValueError, FileNotFoundError, KeyError, RuntimeError) as e:
        from experiments.hints import checked_hints

        msg = e.args[0] if isinstance(e, KeyError) and e.args else e
        print(f"tasnsc {args.command}: error: {checked_hints(parser, args.command, str(msg))}", file=sys.stderr)
        return 2
    except OSError as e:  # unwritable output, full disk, ...: the system's message names the path
        print(f"tasnsc {args.command}: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as e:
        what = "terminated" if isinstance(e, Terminated) else "interrupted"
        print(f"tasnsc {args.command}: {what}; finished results are kept, temporary files removed "
              f"(rerun the same command to resume)", file=sys.stderr)
        return 143 if isinstance(e, Terminated) else 130
    finally:
        warnings.formatwarning = old_format
        _restore_env(TIMEOUT_ENV, timeout_before)
        if old is not None:
            signal.signal(signal.SIGTERM, old)


if __name__ == "__main__":
    sys.exit(main())
