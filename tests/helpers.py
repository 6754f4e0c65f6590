"""Test helpers shared by the test modules (paths that do not depend on the working
directory)."""

from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
EXAMPLES = REPO / "examples"
