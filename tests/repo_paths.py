"""Where the tests find the repository's files, wherever a test module sits under tests/."""

from pathlib import Path

TESTS = Path(__file__).resolve().parent
REPO = TESTS.parent
EXAMPLES = REPO / "examples"
EXPERIMENTS = TESTS / "experiments"  # the tests' own experiment files
