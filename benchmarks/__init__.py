"""Timings and studies run by hand, outside the test suite; docs/performance.md says what they measure.

Each module is run from the repository root as ``.venv/bin/python -m benchmarks.NAME [...]``
(``bash benchmarks/run_examples.sh OUT_DIR`` is the one shell script). They use the public
names of ``cosim``, ``agent`` and ``fmu_build`` only, and import each other as ``benchmarks.NAME``.

Speed: ``agent_step`` (the agent's act() against the dense floor), ``master_window`` (the
master's FMU path per seed-window), ``run_budget`` (one run's CPU part by part),
``paper_style_baseline`` (whole runs against a paper-style pipeline), ``controller_fmu``,
``fmu_packaging``, ``fmu_stepping``, ``isolation_cost``, ``random_policy_runs``.
Sameness: ``same_step_logs`` (with ``run_examples.sh``), ``fmu_equivalence``.
Studies: ``ablation``, ``beam_sensitivity``, ``bmr_effect``, ``gym_baselines``,
``mesh_convergence``, ``results_document`` (fills docs/results.md).
"""
