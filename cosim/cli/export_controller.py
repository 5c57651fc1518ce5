"""`cogmech export-controller RUN_DIR [--seed S] --out controller.fmu`: a seed's pre-learned agent as an FMU.

The run directory holds the resolved experiment (``experiment.toml``) and, after
pre-learning, each seed's fitted controller (``controller/seed_<S>.npz``: the policy's
``ControllerDescription``, agent/controller_description.py, read back with its ``load``).
The experiment, bound to the run's FMUs, gives the names (one input per sensor, named
after the structure output it reads; one output per action factor, named after the
structure input it drives, and of that input's type, Real or Integer) and the level
values. The description and the names go to ``fmu_build.controller_fmu`` (which reads the
description through its structural type, fmu_build/fitted_controller.py), which generates
the C data and builds the FMI 2.0 Co-Simulation FMU with gcc (docs/controller_fmu.md).

``fmu_build`` is wired in here, at the application's edge, as the ``build`` command is
(cosim/cli/__init__.py): cosim's library code never imports it, so the module is loaded
by name.
"""

from __future__ import annotations

import argparse
import importlib
import sys
import time
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("run_dir", help="a run (or sweep batch) directory whose pre-learning is done")
    parser.add_argument("--seed", type=int, default=None, help="the seed to export (default: the run's only seed)")
    parser.add_argument("--out", required=True, help="the FMU to write, e.g. controller.fmu")
    parser.add_argument(
        "--window-capacity",
        type=int,
        default=None,
        help="the longest window (samples) the FMU buffers, its window_length's maximum (default: 4 x the run's N_l)",
    )


def controller_file(run_dir: Path, seed: int | None) -> Path:
    """``controller/seed_<seed>.npz`` of the run; a user error (ValueError) says what is there instead."""
    folder = run_dir / "controller"
    found = sorted(folder.glob("seed_*.npz")) if folder.is_dir() else []
    if not found:
        raise ValueError(
            f"{run_dir}: no controller/seed_<S>.npz; the agent's state is stored after pre-learning by "
            "`cogmech run` with an agent policy (aif, utility_learning, ...), so run (or resume) it past pre-learning"
        )
    seeds = [int(path.stem.removeprefix("seed_")) for path in found]
    if seed is None:
        if len(seeds) > 1:
            raise ValueError(f"{run_dir} holds the seeds {seeds}; choose one with --seed")
        return found[0]
    if seed not in seeds:
        raise ValueError(f"{run_dir} holds no seed {seed}; its seeds are {seeds}")
    return folder / f"seed_{seed}.npz"


def controller_spec(run_dir: Path, seed: int | None, identifier: str, capacity: int | None):
    """The ``ControllerSpec`` and the communication step (s) of the run's seed."""
    from agent.controller_description import load
    from cosim.experiment.bindings import bind
    from cosim.experiment.loader import load_experiment
    from cosim.master.run_directory import resolved_experiment

    path = resolved_experiment(run_dir)
    controller = load(controller_file(run_dir, seed))
    n_l = controller.sizes.samples_per_window
    if capacity is not None and capacity < n_l:
        raise ValueError(f"--window-capacity {capacity}: below the run's window of {n_l} samples; give at least {n_l}")
    experiment, _ = load_experiment(path)
    bindings = bind(experiment, path)  # the run's FMUs, where the run found them: names and types
    builder = importlib.import_module("fmu_build.controller_codegen")
    kinds = {"float": "Real", "integer": "Integer"}
    for action in bindings.actions:
        if action.input.kind not in kinds:
            raise ValueError(
                f"action {action.name!r} drives {action.input.qualified}, a {action.input.type}; "
                "the controller FMU drives Real and Integer inputs only"
            )
    spec = builder.ControllerSpec(
        model_identifier=identifier,
        controller=controller,
        sensor_inputs=tuple(sensor.output.name for sensor in bindings.sensors),
        action_outputs=tuple(action.input.name for action in bindings.actions),
        level_values=tuple(tuple(float(v) for v in action.levels) for action in bindings.actions),
        action_types=tuple(kinds[action.input.kind] for action in bindings.actions),
        window_capacity=capacity or 4 * n_l,
        description=f"cogmech cognitive controller: seed {controller.sizes.seed} of {run_dir.name}, "
        f"agent {controller.settings.variant}, {n_l} samples per window",
    )
    # the DefaultExperiment's step: the run's sample period (1 s when the run took the FMU's own)
    return spec, float(experiment.window.step or 1.0)


def run(args: argparse.Namespace) -> int:
    from cosim.experiment.schema import ExperimentError

    run_dir, out = Path(args.run_dir), Path(args.out)
    identifier = out.stem if out.stem.isidentifier() else "cognitive_controller"
    started = time.perf_counter()
    if out.is_dir():  # the FMU is a file: a directory of the user's is not replaced
        example = out / "controller.fmu"
        message = f"cogmech export-controller: --out {out} is a directory; name the FMU file, e.g. {example}"
        print(message, file=sys.stderr)
        return 2
    try:
        spec, step = controller_spec(run_dir, args.seed, identifier, args.window_capacity)
        package = importlib.import_module("fmu_build.controller_fmu")
        path = package.build_controller_fmu(spec, out, step)
    except (ValueError, ExperimentError, FileNotFoundError) as error:
        print(f"cogmech export-controller: {error}", file=sys.stderr)
        return 2
    print(
        f"{path}: seed {spec.controller.sizes.seed}, {len(spec.sensor_inputs)} sensor inputs, "
        f"outputs {', '.join(spec.action_outputs)}; built in {time.perf_counter() - started:.1f} s"
    )
    return 0
