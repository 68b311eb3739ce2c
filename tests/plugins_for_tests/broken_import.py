"""Test plugin: fails at import (a missing dependency); discovery must list it as unavailable."""

from __future__ import annotations

import learnsim_no_such_dependency  # noqa: F401

from benchmark.api import Method


class Broken(Method):
    name = "Test-Broken"
    description = "Never imports."
