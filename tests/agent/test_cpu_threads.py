"""JAX's CPU pool as agent/cpu_threads.py sizes it: its compute threads counted by name in a
fresh process (XLA names them tf_XLAEigen), and every thread's CPUs read back from the kernel."""

import json
import os
import subprocess
import sys

import pytest
from repo_paths import REPO

from agent.cpu_threads import requested_threads

PROBE = """
import json, os
import jax, jax.numpy as jnp
from agent.cpu_threads import start_cpu_backend
allowed = sorted(os.sched_getaffinity(0))
start_cpu_backend()
(jnp.ones((64, 64)) @ jnp.ones((64, 64))).block_until_ready()
threads = {}
for tid in os.listdir("/proc/self/task"):
    name = open(f"/proc/self/task/{tid}/comm").read().strip()
    threads[tid] = [name, sorted(os.sched_getaffinity(int(tid)))]
print(json.dumps({"allowed": allowed, "threads": list(threads.values())}))
"""

needs_two_cpus = pytest.mark.skipif(
    not hasattr(os, "sched_getaffinity") or len(os.sched_getaffinity(0)) < 2,
    reason="the pool's size shows only where the process may run on 2 CPUs or more",
)


def _probe(value: str | None) -> dict:
    env = {k: v for k, v in os.environ.items() if k != "COGMECH_JAX_THREADS"}
    if value is not None:
        env["COGMECH_JAX_THREADS"] = value
    env["PYTHONPATH"] = str(REPO)
    out = subprocess.run([sys.executable, "-c", PROBE], env=env, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def _pool(result: dict) -> int:
    return sum(name == "tf_XLAEigen" for name, _ in result["threads"])


@needs_two_cpus
def test_the_pool_has_one_thread_by_default_and_no_thread_stays_pinned():
    result = _probe(None)
    assert _pool(result) == 1
    assert all(cpus == result["allowed"] for _, cpus in result["threads"]), result


@needs_two_cpus
def test_zero_leaves_jax_one_thread_per_cpu():
    result = _probe("0")
    assert _pool(result) == len(result["allowed"])


@needs_two_cpus
def test_two_threads_when_asked():
    result = _probe("2")
    assert _pool(result) == 2
    assert all(cpus == result["allowed"] for _, cpus in result["threads"]), result


def test_the_variable_is_read_as_a_thread_count(monkeypatch):
    for value, expected in (("", 1), ("1", 1), (" 3 ", 3), ("0", None), ("off", None)):
        monkeypatch.setenv("COGMECH_JAX_THREADS", value)
        assert requested_threads() == expected, value
    for value in ("-1", "two", "1.5"):
        monkeypatch.setenv("COGMECH_JAX_THREADS", value)
        with pytest.raises(ValueError, match="COGMECH_JAX_THREADS"):
            requested_threads()
