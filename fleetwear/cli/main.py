"""The fleetwear command line. Each subcommand takes --json and then prints one JSON object
to stdout; progress bars and messages go to stderr. A user's mistake gives one line on stderr
and exit code 2."""
from __future__ import annotations

import argparse
import contextlib
import functools
import os
import re
import signal
import sys
import threading
import warnings

from .. import taichi_runtime
from .._version import __version__
from ..errors import RunFailed, UserInputError, shown
from .flags import as_cli, cli_text, flag_table
from . import decide_commands, fleet_commands, output, tool_commands, wheel_commands

COMMANDS = {c.name: c for c in (*tool_commands.COMMANDS[:1], *wheel_commands.COMMANDS,
                                *tool_commands.COMMANDS[1:], *fleet_commands.COMMANDS,
                                *decide_commands.COMMANDS)}
"""Every subcommand (:class:`~fleetwear.cli.command.Command`), in ``--help`` order."""


TRACEBACK_ENV = "FLEETWEAR_TRACEBACK"
"""Set to show the traceback of an internal error (a bug) instead of its one line."""


JSON_MODE = [False]
"""Whether the command line asked for ``--json`` (read before parsing: an argument error is JSON too)."""


def _json_error(error: str, parameter=None, got=None, expected=None) -> None:
    """With ``--json``: the failure as one JSON object on stdout (``error``, ``parameter``, ``got``,
    ``expected``), besides the line on stderr."""
    if not JSON_MODE[0]:
        return
    import json

    def plain(v):
        try:
            json.dumps(v, allow_nan=False)
            return v
        except (TypeError, ValueError):
            return shown(v)
    obj = {"error": error, "parameter": parameter, "got": plain(got), "expected": expected}
    print(json.dumps(obj), file=output.STDOUT[0] or sys.stdout, flush=True)


_ARGPARSE = (re.compile(r"argument (?P<p>[^:]+): invalid (?P<e>\w+) value: '(?P<g>.*)'"),
             re.compile(r"argument (?P<p>[^:]+): invalid choice: '(?P<g>.*)' \(choose from (?P<e>.*)\)"),
             re.compile(r"argument (?P<p>[^:]+): (?P<e>expected .*)"),
             re.compile(r"the following arguments are required: (?P<p>.*)"),
             re.compile(r"unrecognized arguments: (?P<g>.*)"))


def _argparse_parts(message: str) -> tuple:
    """(parameter, got, expected) of an argparse error message, as far as it says them."""
    for rx in _ARGPARSE:
        m = rx.search(message)
        if m:
            d = m.groupdict()
            if "e" in d and rx is _ARGPARSE[0]:
                d["e"] = f"a value of type {d['e']}"
            if rx is _ARGPARSE[1]:
                d["e"] = f"one of {d['e']}"
            if rx is _ARGPARSE[3]:
                d["e"] = "a value for each"
            if rx is _ARGPARSE[4]:
                d["p"], d["e"] = d["g"].split()[0], "only the options of the command (see --help)"
            return d.get("p"), d.get("g"), d.get("e")
    return None, None, None


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (no usage block) and exit code 2 (and, with ``--json``, the
    error as one JSON object on stdout)."""

    def error(self, message):
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        _json_error(f"{self.prog}: error: {message}", *_argparse_parts(message))
        sys.exit(2)


def _hint(exc) -> str:
    hint = getattr(exc, "fleetwear_hint", None)
    return f"; {hint}" if hint else ""


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="fleetwear", description=__doc__)
    parser.add_argument("--version", action="version", version=f"fleetwear {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for c in COMMANDS.values():
        p = sub.add_parser(c.name, help=c.help, description=c.help)
        p.add_argument("--json", action="store_true", help="print one JSON object to stdout")
        c.add_arguments(p)
    return parser


class Terminated(KeyboardInterrupt):
    """SIGTERM, taken as an interrupt: the run says what it kept and how to resume, as for Ctrl-C."""


def _on_sigterm(signum, frame):
    raise Terminated()


def _check_environment() -> None:
    """The environment variables fleetwear reads, checked as its options are (one line, exit 2)."""
    threads = os.environ.get(taichi_runtime.ENV_THREADS, "").strip()
    if threads and not (threads.isdigit() and 1 <= int(threads) <= taichi_runtime.MAX_THREADS):
        raise UserInputError(taichi_runtime.ENV_THREADS, threads,
                             f"an integer in 1..{taichi_runtime.MAX_THREADS} (CPU threads; more than the CPUs "
                             "run as many as there are), or unset")


def _show_note(message, category, filename, lineno, file=None, line=None, _cmd=[""]):
    """A fleetwear note (a ``UserWarning``) as one line on stderr."""
    sys.stderr.write(f"fleetwear{_cmd[0]}: note: {message}\n")


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    JSON_MODE[0] = "--json" in argv
    try:
        return _main(argv)
    finally:
        JSON_MODE[0] = False


def _main(argv) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    output.STDOUT[0] = sys.stdout
    taichi_runtime.console()   # before the redirect below and before Taichi is imported
    main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, _on_sigterm) if main_thread else None
    try:
        _check_environment()
        with contextlib.redirect_stdout(sys.stderr), warnings.catch_warnings():
            warnings.showwarning = functools.partial(_show_note, _cmd=[f" {args.command}"])
            return int(COMMANDS[args.command].run(args) or 0)
    except UserInputError as exc:
        table = flag_table(parser)
        line = f"fleetwear {args.command}: error: {as_cli(exc, table)}"
        sys.stderr.write(line + "\n")
        where = "/".join(table.get(part, part) for part in str(exc.where).split("/"))
        _json_error(line, where, exc.value, cli_text(exc.expected, table))
        return 2
    except RunFailed as exc:
        line = f"fleetwear {args.command}: error: {cli_text(str(exc), flag_table(parser))}{_hint(exc)}"
        sys.stderr.write(line + "\n")
        _json_error(line)
        return 1
    except KeyboardInterrupt as exc:
        terminated = isinstance(exc, Terminated)
        sys.stderr.write("fleetwear: terminated (SIGTERM)\n" if terminated else "fleetwear: interrupted\n")
        return 143 if terminated else 130
    except OSError as exc:      # the environment's fault: disk full, permissions, a vanished file
        where = f" ({exc.filename})" if getattr(exc, "filename", None) else ""
        line = f"fleetwear {args.command}: error: {exc.strerror or exc}{where}{_hint(exc)}"
        sys.stderr.write(line + "\n")
        _json_error(line, None if exc.filename is None else str(exc.filename), exc.strerror or str(exc),
                    "a file system that lets fleetwear read and write there")
        return 2
    except Exception as exc:    # a bug: one line and how to see more
        if os.environ.get(TRACEBACK_ENV):
            raise
        first = (str(exc).splitlines() or [""])[0]
        line = (f"fleetwear {args.command}: internal error: {type(exc).__name__}: {first} "
                f"(a bug in fleetwear: please report it with the command; {TRACEBACK_ENV}=1 shows the traceback)")
        sys.stderr.write(line + "\n")
        _json_error(line)
        return 1
    finally:
        output.STDOUT[0] = None
        if main_thread:
            signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":  # run the package's module, not this __main__ copy of it
    import fleetwear.cli.main
    sys.exit(fleetwear.cli.main.main())
