"""The ``frb-cosim`` command line.

Each package contributes its own subcommands through a ``register(subparsers)`` function in
its ``cli`` module; this module only assembles them and maps errors to exit codes.
"""
from __future__ import annotations

import argparse
import importlib
import sys

#: Modules that contribute subcommands, in the order they appear in ``--help``.
COMMAND_MODULES = (
    "orchestrator.cli.bearing",
    "orchestrator.cli.rotor",
    "orchestrator.cli.commands",
    "orchestrator.cli.run",
    "orchestrator.cli.analysis",
    "orchestrator.cli.study",
    "orchestrator.cli.ssp",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="frb-cosim",
        description="Rotors on full-floating ring bearings: film tables, design charts, FMUs, co-simulation.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name == name:  # that package has no commands yet
                continue
            raise
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except (ValueError, FileNotFoundError, KeyError) as exc:
        print(f"frb-cosim {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"frb-cosim {args.command}: interrupted", file=sys.stderr)
        return 130
    except OSError as exc:  # a file that cannot be read or written: one line, never a traceback
        where = f"{exc.filename}: " if getattr(exc, "filename", None) and str(exc.filename) not in str(exc) else ""
        print(f"frb-cosim {args.command}: error: {where}{' '.join(str(exc).split())}", file=sys.stderr)
        return 2


def console_main() -> None:
    """Entry point of the ``frb-cosim`` script.

    When FMUs were loaded into this process, the interpreter's own finalization is skipped
    after everything is written and flushed. Our FMUs exit cleanly (their PythonFMU binary is
    mended, fmu_export/pythonfmu_exit_fix.py) and the master releases the interpreter guard of
    any PythonFMU FMU it frees (fmu_runner.release_pythonfmu_guard), but a system may name
    FMUs from other tools, whose finalizers can still abort a finished run at exit.  Results
    files are closed before this point."""
    code = main()
    if "fmpy.fmi2" in sys.modules:
        import os

        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    sys.exit(code)


if __name__ == "__main__":  # pragma: no cover
    console_main()
