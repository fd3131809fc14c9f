"""The core names a bad input by its parameter (``speed_kmh``); the CLI shows the flag that
sets it (``--speed-kmh``). The table is read off the parser, so it cannot drift from it."""
from __future__ import annotations

import argparse
import re

from ..errors import UserInputError, shown


def flag_table(parser: argparse.ArgumentParser) -> dict[str, str]:
    """``{dest: "--flag"}`` over every subcommand of ``parser`` (``lo`` → ``--from``)."""
    table = {}
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub in action.choices.values():
                table.update(flag_table(sub))
        longs = [o for o in action.option_strings if o.startswith("--")]
        if longs and action.dest not in ("help", "version"):
            table.setdefault(action.dest, longs[0])
    return table


def cli_text(text: str, table: dict[str, str]) -> str:
    """``text`` with every ```name``` of a parameter given as its flag (other names kept)."""
    return re.sub(r"`([a-z_][a-z0-9_]*)`", lambda m: table.get(m.group(1), m.group(0)), str(text))


def as_cli(exc: UserInputError, table: dict[str, str]) -> str:
    """``exc``'s one line as the CLI says it: its parameter (``where``, or several joined by
    ``/``; a config file's key as it is) and every ```name``` in its text given as the flag of that name."""
    where = str(exc.where) if getattr(exc, "in_config", False) else "/".join(
        table.get(part, part) for part in str(exc.where).split("/"))
    return f"{where}: got {shown(exc.value)}, expected {cli_text(exc.expected, table)}"
