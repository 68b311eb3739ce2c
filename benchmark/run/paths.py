"""Where the repository and its results store live on disk."""

from __future__ import annotations

from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parent.parent.parent


DEFAULT_RESULTS = REPO_ROOT / "results"

#: The regression reference (one value per ci run and metric) and the cost of those runs
#: (wall and CPU seconds, a basis of `run --dry-run`'s estimate), committed together.
REFERENCE = REPO_ROOT / "tests" / "reference" / "ci.csv"
REFERENCE_COSTS = REPO_ROOT / "tests" / "reference" / "ci_costs.csv"
