"""pymdp's pyplot import is deferred by the agent and still draws when something uses it.

Each check runs in a fresh interpreter: whether pyplot was imported is process state.
"""

import subprocess
import sys

from repo_paths import REPO

ROOT = REPO

# after the agent's modules (and so pymdp.utils) are imported, has pyplot's code run?
DEFERRED = """
import sys
import agent.policy, pymdp.utils
module = sys.modules["matplotlib.pyplot"]
ran = "figure" in object.__getattribute__(module, "__dict__")
print("ran" if ran else "deferred")
"""

# cosim's figure helper, then a figure saved through the deferred module
DRAWS = """
import sys
import agent.policy
from cosim.study.figures import _pyplot
plt = _pyplot()
fig, ax = plt.subplots()
ax.plot([0, 1], [0, 1])
fig.savefig(sys.argv[1])
import matplotlib
print(matplotlib.get_backend().lower(), matplotlib.pyplot is plt)
"""

# pyplot imported before the agent: an ordinary module, not replaced
BEFORE = """
import sys, types
import matplotlib.pyplot as plt
import agent.policy
print(type(sys.modules["matplotlib.pyplot"]) is types.ModuleType and sys.modules["matplotlib.pyplot"] is plt)
"""


def _python(program: str, *arguments: str) -> str:
    done = subprocess.run(
        [sys.executable, "-c", program, *arguments],
        cwd=ROOT,
        env={"PATH": "/usr/bin:/bin", "PYTHONPATH": str(ROOT), "MPLBACKEND": "Agg"},
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0, done.stderr
    return done.stdout.strip()


def test_importing_the_agent_does_not_run_pyplot():
    assert _python(DEFERRED) == "deferred"


def test_the_deferred_pyplot_draws_a_figure(tmp_path):
    png = tmp_path / "line.png"
    assert _python(DRAWS, str(png)) == "agg True"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert png.stat().st_size > 1000


def test_a_pyplot_imported_first_is_left_alone():
    assert _python(BEFORE) == "True"
