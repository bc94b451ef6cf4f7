"""The ``efw`` command line: one entry point, one module per sub-command in ``efw_ros.commands``.

Each sub-command module provides ``HELP`` (one line), ``add_arguments(parser)`` and
``run(args) -> int``. Bad input (``InputError``/``ValueError``, a missing file) prints one line
``efw <cmd>: error: ...`` to stderr and exits with status 2.
"""
from __future__ import annotations

import argparse
import importlib
import sys

# name -> module under efw_ros.commands (imported only when that sub-command runs)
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
    return importlib.import_module(f"efw_ros.commands.{COMMANDS[name]}")


def build_parser(argv) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="efw", description="Elastic flapping wing: modes, closed-form response, recording and analysis.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    wanted = next((a for a in argv if not a.startswith("-")), None)
    for name in COMMANDS:
        if wanted not in (None, name):
            sub.add_parser(name)
            continue
        try:
            mod = _load(name)
        except ModuleNotFoundError as exc:
            if exc.name != f"efw_ros.commands.{COMMANDS[name]}":
                raise
            continue  # sub-command not part of this build
        p = sub.add_parser(name, help=getattr(mod, "HELP", None), description=getattr(mod, "HELP", None))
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
    except (ValueError, FileNotFoundError, OSError) as exc:
        msg = " ".join(str(exc).split())
        print(f"efw {args.command}: error: {msg}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
