"""The regression run notes runs close to their wall-time cap (benchmark.regression.tight_caps),
read from real stored manifests of a toy ``ci`` sweep (no SUMO)."""

from __future__ import annotations

from pathlib import Path

from helpers import TOY_TASKS

from benchmark.plugins import discover
from benchmark.regression import tight_caps
from benchmark.run.plan import plan
from benchmark.run.store import read_manifest
from benchmark.run.sweep import sweep
from benchmark.tasks import load_tasks


def test_runs_over_a_share_of_their_cap_are_noted(tmp_path: Path) -> None:
    results = tmp_path / "results"
    runs, _ = plan(load_tasks(TOY_TASKS), discover(), profile="ci", tasks=["toy/trajectory-v1"],
                   methods=["Expert"], results=results, only_rep=0)
    res = sweep(runs, jobs=1)
    assert res.finished == [runs[0].spec.run_id], res.failed
    man = read_manifest(Path(runs[0].spec.run_dir))
    wall, cap = man["wall_time"], man["wall_time_cap"]
    assert 0 < wall < cap
    # The share is relative: the same run is noted or not by where its wall time falls.
    assert tight_caps(results, share=wall / cap * 1.01) == []
    (line,) = tight_caps(results, share=wall / cap * 0.99)
    assert line == (f"slow: {man['run_id']} took {wall:.0f} s of its {cap:g} s cap "
                    f"({100 * wall / cap:.0f} %)")
    assert tight_caps(results, share=0.0, profile="smoke") == []  # another profile
