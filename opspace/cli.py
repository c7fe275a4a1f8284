"""``opspace`` console script: one subcommand per module of :mod:`opspace.commands`.

Each command module defines ``NAME``, ``HELP``, ``add_arguments(parser)`` and ``run(args) -> int``.
"""

from __future__ import annotations

import argparse
import importlib
import json
import sys
import warnings

INTERRUPTED = 130
"""Exit status after Ctrl-C (128 + SIGINT, the shell's convention)."""

COMMANDS = ("validate", "track", "learn", "bench", "policy_search", "skill", "sweep")


def _modules():
    for name in COMMANDS:
        try:
            yield importlib.import_module(f"opspace.commands.{name}")
        except ModuleNotFoundError as exc:
            if exc.name != f"opspace.commands.{name}":
                raise


class _Parser(argparse.ArgumentParser):
    """argparse with user errors on one line (``opspace learn: error: ...``) and exit status 2."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="opspace", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND", parser_class=_Parser)
    for mod in _modules():
        p = sub.add_parser(mod.NAME, help=mod.HELP, description=mod.HELP)
        mod.add_arguments(p)
        p.set_defaults(_run=mod.run)
    return parser


def _one_line_warning(message, category, filename, lineno, file=None, line=None) -> str:
    """A warning as one line, ``opspace: warning: <message> (<category>)``, without the source line."""
    text = " ".join(str(message).split())
    return f"opspace: warning: {text} ({category.__name__})\n"


def main(argv=None) -> int:
    """Run one subcommand: its exit status; a user error is one line and 2, Ctrl-C one line and
    :data:`INTERRUPTED` (at any moment, imports and argument parsing included)."""
    command = "opspace"
    try:
        from robots.errors import OpspaceError  # the robots package takes seconds to import: inside

        args = build_parser().parse_args(argv)
        command = f"opspace {args.command}"
        formatter, warnings.formatwarning = warnings.formatwarning, _one_line_warning  # one line per message
        try:
            return int(args._run(args))
        except OpspaceError as exc:
            print(f"{command}: error: {' '.join(str(exc).split())}", file=sys.stderr)
            return 2
        except MemoryError as exc:  # a safety net: inputs are bounded before work, this should not happen
            print(f"{command}: error: out of memory ({exc or 'an allocation failed'})", file=sys.stderr)
            return 1
        finally:
            warnings.formatwarning = formatter  # main() called from Python leaves the process as it was
    except KeyboardInterrupt:  # files are written atomically: nothing half-done is left
        return _interrupted(command)
    except Exception as exc:
        # Ctrl-C inside an import can surface as another error chained onto the KeyboardInterrupt
        # (MuJoCo's initialisation: ImportError; a class body: RuntimeError from __set_name__)
        cause, depth = exc, 0
        while cause is not None and depth < 16:
            if isinstance(cause, KeyboardInterrupt):
                return _interrupted(command)
            cause, depth = cause.__cause__ or cause.__context__, depth + 1
        raise


def _interrupted(command: str) -> int:
    """The one line of an interrupted command, and its exit status."""
    print(f"{command}: interrupted", file=sys.stderr)
    # A KeyboardInterrupt that passed through Python code an extension module ran from C (PyRun_*,
    # during the robot package's imports) leaves CPython's "unhandled KeyboardInterrupt" flag set,
    # and the interpreter would then end itself by SIGINT (exit -2) instead of exiting with this
    # status; evaluating any code string resets the flag (CPython's run_eval_code_obj).
    import ctypes

    ctypes.pythonapi.PyRun_SimpleString(b"")
    return INTERRUPTED


def json_text(obj) -> str:
    """One JSON object as the commands print it (keys sorted; numpy scalars and arrays converted)."""
    return json.dumps(obj, indent=2, sort_keys=True, default=_to_builtin)


def print_json(obj) -> None:
    """Print one JSON object (:func:`json_text`)."""
    print(json_text(obj))


def _to_builtin(o):
    import numpy as np

    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, np.generic):
        return o.item()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


if __name__ == "__main__":
    sys.exit(main())
