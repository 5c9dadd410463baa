"""Hints that name only options the command accepts.

Library errors advise options by name (``--bad-tracks split``, ``--time-scale 0.001``); the same
error can reach a command that has no such option (``corners --scene`` loads a scene, and once
``import-sind`` advised ``--bad-tracks split``, which it did not take). :func:`checked_hints`
leaves a message alone when every option it names belongs to the command (or follows another
command's name, as in ``tasnsc import-csv --time-scale``) and otherwise says which commands take it.
"""

from __future__ import annotations

import argparse
import re

_OPTION = re.compile(r"(?<![\w-])--[a-z][a-z0-9-]*")


def _all_options(parser: argparse.ArgumentParser) -> set[str]:
    """A parser's option strings, with those of its own subcommands (``bench predict --batch``)."""
    out: set[str] = set()
    for a in parser._actions:
        if isinstance(a, argparse._SubParsersAction):
            for sp in a.choices.values():
                out |= _all_options(sp)
        else:
            out.update(a.option_strings)
    return out


def command_options(parser: argparse.ArgumentParser) -> dict[str, set[str]]:
    """Each subcommand's option strings (a command group's: all of its subcommands')."""
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return {name: _all_options(sp) for name, sp in sub.choices.items()}


def _names_another_command(msg: str, option: str, commands) -> bool:
    """Whether ``option`` appears after ``tasnsc OTHER`` in ``msg`` (a hint for that command)."""
    names = "|".join(re.escape(c) for c in sorted(commands, key=len, reverse=True))
    return re.search(rf"tasnsc (?:{names})\b[^;()]*?{re.escape(option)}(?![\w-])", msg) is not None


def checked_hints(parser: argparse.ArgumentParser, command: str, msg: str) -> str:
    """``msg`` with a note for each option it names that ``command`` does not accept: which
    commands take it (so a hint never sends the user to an option that does not exist here)."""
    opts = command_options(parser)
    own = opts.get(command, set())
    foreign = [o for o in dict.fromkeys(_OPTION.findall(msg))
               if o not in own and not _names_another_command(msg, o, opts)]
    notes = []
    for o in foreign:
        takers = sorted(name for name, s in opts.items() if o in s)
        where = f"it is an option of {', '.join(takers)}" if takers else "no command takes it"
        notes.append(f"'tasnsc {command}' has no {o}: {where}")
    return f"{msg} [{'; '.join(notes)}]" if notes else msg
