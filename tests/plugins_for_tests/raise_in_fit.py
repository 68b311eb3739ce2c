"""Test plugin: raises in fit (the runner must record it as failed and go on)."""

from __future__ import annotations

from dataclasses import dataclass

from benchmark.api import FitContext, Method, SumoModel


class RaiseInFit(Method):
    name = "Test-RaiseInFit"
    description = "Test plugin: raises in fit."
    listed = False

    @dataclass
    class Params:
        """No parameters."""

    def fit(self, ctx: FitContext) -> None:
        raise RuntimeError("deliberate failure in fit (test plugin)")

    def policy(self) -> SumoModel:  # pragma: no cover - never reached
        return SumoModel(model="Krauss")
