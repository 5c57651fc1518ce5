"""`cogmech run EXPERIMENT.toml [--seeds 0,1,2 | --seeds 0-7] [--policy random] [--out DIR]`."""

from __future__ import annotations

import argparse
import sys

from cosim.policy.registry import POLICY_NAMES


def parse_seeds(text: str) -> list[int]:
    """``"0,1,2"``, ``"0-7"`` or a mix (``"0-3,8"``) -> distinct seeds in the given order."""
    seeds: list[int] = []
    for part in text.split(","):
        part = part.strip()
        try:
            if "-" in part:
                first, last = (int(v) for v in part.split("-", 1))
                if last < first:
                    raise ValueError
                seeds.extend(range(first, last + 1))
            elif part:
                seeds.append(int(part))
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"--seeds {text!r}: {part!r} is not a seed or a range; write e.g. 0,1,2 or 0-7"
            ) from None
    from cosim.master.seeding import check_seeds

    try:
        return check_seeds(seeds)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--seeds {text!r}: give distinct integers >= 0, e.g. 0,1,2 or 0-7") from None


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("experiment", nargs="?", help="experiment file (TOML), see docs/experiment.md")
    parser.add_argument(
        "--resume",
        metavar="RUN_DIR",
        default=None,
        help="continue a run that was interrupted, killed or died, to the end of its schedule",
    )
    parser.add_argument("--seeds", type=parse_seeds, default=[0], help="seeds of the batch: 0,1,2 or 0-7 (default 0)")
    parser.add_argument(
        "--policy",
        default=None,
        choices=POLICY_NAMES,
        help="the decision maker (default: the experiment's `policy`, else random)",
    )
    parser.add_argument("--out", default=None, help="run directory (default: runs/<experiment>-<time> beside it)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument(
        "--processes",
        choices=("auto", "always"),
        default="auto",
        help="one worker process per seed: for FMUs that cogmech did not make or that require one (auto), "
        "or for every FMU (always)",
    )


def run(args: argparse.Namespace) -> int:
    from cosim.master.process_memory import run_process

    with run_process():  # small pages; the collector paused while the run sets up (docs/performance.md)
        return _run(args)


def _run(args: argparse.Namespace) -> int:
    from cosim.experiment.schema import ExperimentError
    from cosim.fmi.model_description import FMUDescriptionError
    from cosim.master.recorder import ReplayDiverged
    from cosim.master.resume import NothingToResume, resume_run
    from cosim.master.run import run_experiment
    from cosim.master.run_directory import NotARunDirectory
    from cosim.master.run_lock import RunDirectoryBusy
    from cosim.master.stop_signals import RunInterrupted
    from cosim.study.results import read_summary

    if (args.experiment is None) == (args.resume is None):
        print("cogmech run: give an experiment file, or --resume RUN_DIR (not both)", file=sys.stderr)
        return 2
    separate = {"auto": None, "always": True}[args.processes]
    try:
        if args.resume:
            run_dir = resume_run(args.resume, progress=not args.no_progress, separate_processes=separate)
        else:
            run_dir = run_experiment(
                args.experiment,
                args.seeds,
                args.policy,
                args.out,
                progress=not args.no_progress,
                separate_processes=separate,
            )
    except ReplayDiverged as error:
        print(f"cogmech run: cannot resume {args.resume}: {error}; the log is left as it was", file=sys.stderr)
        return 2
    except (
        ExperimentError,
        FMUDescriptionError,
        FileExistsError,
        RunDirectoryBusy,
        NothingToResume,
        NotARunDirectory,
    ) as error:
        print(f"cogmech run: {error}", file=sys.stderr)
        return 2
    except RunInterrupted as interrupted:
        stopped = interrupted.run_dir
        assert stopped is not None  # the run sets it before the exception leaves it
        summary = read_summary(stopped)
        print(
            f"cogmech run: {interrupted}; {summary['steps']} whole interactions are in {stopped / 'steps'}",
            file=sys.stderr,
        )
        return interrupted.exit_status
    summary = read_summary(run_dir)
    print(
        f"{run_dir}: {summary['steps']} interactions x {len(summary['seeds'])} seeds, "
        f"{summary['wall_seconds']:.2f} s wall ({summary['fmu_seconds']:.2f} s inside FMUs, "
        f"{summary['policy_seconds']:.2f} s policy, {summary['master_seconds']:.2f} s master)"
    )
    for failure in summary["failures"]:
        print(f"  seed {failure['seed']} failed at step {failure['step']}: {failure['error']}", file=sys.stderr)
    return 1 if summary["failures"] else 0
