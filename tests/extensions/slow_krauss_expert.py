"""An expert that lives outside the repository's expert folder, for the registry tests:
adding an expert is this one file plus the tasks that name it (``tests/contract/test_registries.py``).
"""

from __future__ import annotations

from benchmark.experts.base import Expert
from benchmark.experts.sumo_model import SumoModelExpert

EXPERTS: list[Expert] = [
    SumoModelExpert(
        "krauss-slow", model="Krauss",
        params={"accel": 1.0, "decel": 3.0, "emergencyDecel": 4.0, "sigma": 0.0, "tau": 1.5,
                "minGap": 2.5, "speedFactor": 0.8, "speedDev": 0.0},
        description="A slow, deterministic Krauss driver (registry test).",
    ),
]
