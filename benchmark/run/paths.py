"""Where the repository and its results store live on disk."""

from __future__ import annotations

from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parent.parent.parent


DEFAULT_RESULTS = REPO_ROOT / "results"
