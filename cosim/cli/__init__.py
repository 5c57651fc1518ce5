"""The `cogmech` command line: one subcommand per module, imported only when used.

Each subcommand module has ``add_arguments(parser)`` and ``run(args) -> int``. The
``build`` subcommand lives in ``fmu_build`` (the exporter); importing it here, at the
application's edge, keeps ``cosim``'s library code free of ``fmu_build``.

A command reports what a user got wrong in one line (exit status 2). Output into a pipe
whose reader has gone (``| head``) ends the command quietly (exit status 141, as for
SIGPIPE). Anything else that escapes it is a bug: one line names it and where its
traceback was written (exit 70).
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
import tempfile
import traceback
from pathlib import Path

from cosim.master.run_directory import DEMO_MARKER, MARKER
from cosim.master.storage_errors import storage_problem

OUTPUT_MARKERS = (MARKER, DEMO_MARKER)  # the directories that are cogmech's own output

SUBCOMMANDS = {
    "build": ("fmu_build.command", "build a structure's FMU (DOLFINx -> modal ROM -> FMI 2.0 CS)"),
    "inspect": ("cosim.cli.inspect", "list the variables and capabilities of an FMU (FMI 2.0 or 3.0) or an SSP system"),
    "run": ("cosim.cli.run", "run an experiment file"),
    "sweep": ("cosim.cli.sweep", "run an experiment over seeds and agent variants on Dask"),
    "report": ("cosim.cli.report", "figures and tables from a results directory"),
    "export-controller": (
        "cosim.cli.export_controller",
        "export a pre-learned seed's encoder and agent as a native FMI 2.0 Co-Simulation FMU",
    ),
    "demo": ("cosim.cli.demo", "the main job: build the FMUs and run the Pinball-beam case"),
}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="cogmech", description="cognitive mechanical systems on FMI")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    modules = {}
    for name, (module_name, summary) in SUBCOMMANDS.items():
        sub = commands.add_parser(name, help=summary, description=summary)
        try:
            module = importlib.import_module(module_name)
        except ModuleNotFoundError as error:
            if error.name != module_name:
                raise
            sub.set_defaults(unavailable=module_name)
            continue
        module.add_arguments(sub)
        modules[name] = module
    args = parser.parse_args(argv)
    if args.command not in modules:
        parser.error(f"'{args.command}' is not available in this version ({getattr(args, 'unavailable', '?')} missing)")
    try:
        status = int(modules[args.command].run(args) or 0)
        sys.stdout.flush()  # a closed pipe shows here, not in the interpreter's last flush
        return status
    except KeyboardInterrupt:
        print(f"cogmech {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # the reader of the output left (a pipe into head): stop quietly, as Unix tools do
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())  # Python's final flush of stdout would fail again
        return 141  # 128 + SIGPIPE, what a tool killed by the signal reports
    except Exception as error:
        problem = storage_problem(error)  # a full or read-only disk, a permission: the user's environment
        if problem is not None:
            print(f"cogmech {args.command}: {problem}", file=sys.stderr)
            return 2
        where = _write_traceback(getattr(args, "out", None))
        print(
            f"cogmech {args.command}: internal error ({type(error).__name__}: {error}); "
            f"the traceback is in {where}; please report it",
            file=sys.stderr,
        )
        return 70  # EX_SOFTWARE


def _write_traceback(out: str | None) -> Path:
    """The current exception's traceback, in the command's output directory if it is a run's or a demo's
    (never into a directory of the user's), else in a temporary file."""
    text = traceback.format_exc()
    if out and any((Path(out) / marker).is_file() for marker in OUTPUT_MARKERS):
        path = Path(out) / "traceback.txt"
        try:
            path.write_text(text)
            return path
        except OSError:
            pass  # a full or read-only output directory: the temporary file below
    handle, name = tempfile.mkstemp(prefix="cogmech-", suffix="-traceback.txt")
    with open(handle, "w") as file:
        file.write(text)
    return Path(name)
