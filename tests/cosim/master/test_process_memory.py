"""A run's process as cosim/master/process_memory.py sets it up, read back from outside the module:
the kernel's own account of the process (``THP_enabled`` in /proc/PID/status, for this process and
a child it starts) and Python's collector (``gc.isenabled``, ``gc.get_freeze_count``), each in a
fresh interpreter so that the test's own process is left as it was."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from repo_paths import REPO

PROBE = """
import atexit, ctypes, gc, json, subprocess, sys
from cosim.master.process_memory import run_process, run_is_set_up

# the kernel's default to start from: the setting is inherited, and the test's own process
# may have had it from a `cogmech run` called in it
ctypes.CDLL(None).prctl(41, 0, 0, 0, 0)  # PR_SET_THP_DISABLE, 0

def thp(status_text):
    return next(int(line.split()[1]) for line in status_text.splitlines() if line.startswith("THP_enabled:"))

seen = {"before": {"thp": thp(open("/proc/self/status").read()), "collector": gc.isenabled(),
                   "frozen": gc.get_freeze_count()}}
if "--owner-disabled" in sys.argv:
    gc.disable()
try:
    with run_process():
        child = subprocess.run(["cat", "/proc/self/status"], capture_output=True, text=True, check=True).stdout
        seen["setting_up"] = {"thp": thp(open("/proc/self/status").read()), "child_thp": thp(child),
                              "collector": gc.isenabled(), "frozen": gc.get_freeze_count()}
        objects = [[i] for i in range(1000)]  # alive when the run is set up
        if "--fail-before-set-up" in sys.argv:
            raise ValueError("a wrong experiment file")
        run_is_set_up()
        seen["running"] = {"collector": gc.isenabled(), "frozen": gc.get_freeze_count()}
except ValueError:
    pass
seen["after"] = {"collector": gc.isenabled(), "frozen": gc.get_freeze_count()}
atexit._run_exitfuncs()  # what the interpreter runs before its last collections
seen["at_exit"] = {"frozen": gc.get_freeze_count(), "tracked": len(gc.get_objects())}
print(json.dumps(seen))
"""

needs_thp_status = pytest.mark.skipif(
    not Path("/proc/self/status").exists() or "THP_enabled" not in Path("/proc/self/status").read_text(),
    reason="the kernel reports a process's huge-page setting in /proc/PID/status (Linux 5.0 and later)",
)


def _probe(*flags: str, huge_pages: str | None = None) -> dict:
    env = {k: v for k, v in os.environ.items() if k != "COGMECH_HUGE_PAGES"}
    if huge_pages is not None:
        env["COGMECH_HUGE_PAGES"] = huge_pages
    env["PYTHONPATH"] = str(REPO)
    out = subprocess.run([sys.executable, "-c", PROBE, *flags], env=env, capture_output=True, text=True, check=True)
    return json.loads(out.stdout)


@needs_thp_status
def test_a_run_process_and_its_children_use_small_pages_unless_asked_to_keep_huge_ones():
    seen = _probe()
    assert seen["before"]["thp"] == 1
    assert seen["setting_up"]["thp"] == 0 and seen["setting_up"]["child_thp"] == 0
    kept = _probe(huge_pages="1")
    assert kept["setting_up"]["thp"] == 1 and kept["setting_up"]["child_thp"] == 1


def test_the_collector_is_paused_while_the_run_sets_up_then_runs_over_a_frozen_heap():
    seen = _probe()
    assert seen["before"]["collector"] is True
    frozen_before = seen["before"]["frozen"]
    assert seen["setting_up"]["collector"] is False and seen["setting_up"]["frozen"] == frozen_before
    # everything alive at set-up (the 1000 lists at least) is out of the collector's passes
    assert seen["running"]["collector"] is True and seen["running"]["frozen"] > frozen_before + 1000
    # and when the run is over, the collector may free what was frozen
    assert seen["after"] == {"collector": True, "frozen": 0}
    # until the process exits: then its last full passes have nothing to go over
    assert seen["at_exit"]["frozen"] > 1000 and seen["at_exit"]["tracked"] < 100


def test_the_collector_runs_again_when_the_run_fails_before_it_is_set_up():
    seen = _probe("--fail-before-set-up")
    assert seen["setting_up"]["collector"] is False
    assert "running" not in seen and seen["after"]["collector"] is True
    assert seen["after"]["frozen"] == seen["before"]["frozen"]  # nothing frozen, nothing given back


def test_a_collector_its_owner_disabled_stays_disabled_and_nothing_is_frozen():
    seen = _probe("--owner-disabled")
    assert seen["setting_up"]["collector"] is False
    assert seen["running"] == {"collector": False, "frozen": seen["before"]["frozen"]}
    assert seen["after"]["collector"] is False and seen["after"]["frozen"] == seen["before"]["frozen"]
