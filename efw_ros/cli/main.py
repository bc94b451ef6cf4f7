"""The ``efw`` command line: one entry point, one module per sub-command in ``efw_ros.cli``.

Each sub-command module provides ``HELP`` (one line), ``add_arguments(parser)`` and
``run(args) -> int``; only the module of the sub-command that runs is imported. Bad input
(``InputError``: a missing or malformed file, NaN, an out-of-range value) prints one line
``efw <cmd>: error: ...`` to stderr and exits with status 2. Any other exception is a bug: its
traceback is printed and the status is 1. Ctrl-C exits with 130.
"""
from __future__ import annotations

import argparse
import importlib
import sys
import traceback

from ..core.errors import InputError

#: sub-command name -> module under efw_ros.cli
COMMANDS = {
    "modes": "modes",
    "response": "response",
    "sizing": "sizing",
    "record": "record",
    "analyze": "analyze",
    "figures": "figures",
    "demo": "demo",
}


def _load(name: str):
    return importlib.import_module(f"{__package__}.{COMMANDS[name]}")


def build_parser(argv) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="efw", description="Elastic flapping wing: modes, closed-form response, "
                                                             "recording and analysis.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    wanted = next((a for a in argv if not a.startswith("-")), None)
    for name in COMMANDS:
        if wanted not in (None, name):
            sub.add_parser(name)
            continue
        mod = _load(name)
        p = sub.add_parser(name, help=mod.HELP, description=mod.HELP)
        mod.add_arguments(p)
        p.set_defaults(_module=mod)
    return parser


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser(argv)
    args = parser.parse_args(argv)
    mod = getattr(args, "_module", None)
    if mod is None:
        parser.print_help()
        return 2
    try:
        return int(mod.run(args) or 0)
    except InputError as exc:
        msg = " ".join(str(exc).split())
        print(f"efw {args.command}: error: {msg}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    except Exception:
        traceback.print_exc()
        print(f"efw {args.command}: internal error (a bug, not bad input): please report the traceback above",
              file=sys.stderr)
        return 1
