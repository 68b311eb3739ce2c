"""Code hashes: which harness files invalidate which stored runs (import closures)."""

from __future__ import annotations

import textwrap
from pathlib import Path

from benchmark.run.plan import config_hash, run_code_hash
from benchmark.tasks import load_tasks
from benchmark.versioning import ROOT, direct_imports, hash_files, module_closure


def _closure_names(task_id: str) -> set[str]:
    from benchmark.experts import expert_for
    from benchmark.protocols import get_protocol

    task = load_tasks().get(task_id)
    files = module_closure(get_protocol(task.protocol).module_file(),
                           expert_for(task).module_file())
    return {p.relative_to(ROOT / "benchmark").as_posix() for p in files
            if p.is_relative_to(ROOT / "benchmark")}


def test_trajectory_runs_do_not_depend_on_the_reward_code() -> None:
    # Fixing the hand-crafted reward or the learners must not invalidate stored CFM
    # calibrations...
    traj = _closure_names("tiny/trajectory-v0")
    assert "reward.py" not in traj and not any(n.startswith("learners/") for n in traj)
    assert not any(n.startswith("protocols/reward") for n in traj)
    # ...but it must invalidate every reward-protocol run and the reward-optimal expert.
    for task_id in ("tiny/reward-recovery-v0", "tiny/dynamics-transfer-v0"):
        rew = _closure_names(task_id)
        assert {"reward.py", "learners/ps_trpo.py", "learners/nets.py",
                "experts/reward_optimal.py"} <= rew
        assert traj - {"protocols/trajectory.py", "experts/sumo_model.py"} <= rew
    # The environment, the evaluation and the metrics key every protocol.
    assert {"env/core.py", "metrics.py", "evaluate.py", "demos.py"} <= traj


def test_run_code_hash_differs_by_what_the_task_runs() -> None:
    tasks = load_tasks()
    traj, rew = tasks.get("tiny/trajectory-v0"), tasks.get("tiny/reward-recovery-v0")
    assert run_code_hash(traj) != run_code_hash(rew)
    args = ("ci", "X", "h", {}, 0, {"eval": 1})
    assert config_hash(traj, *args) != config_hash(rew, *args)
    # Deterministic: the same code, the same hash.
    assert run_code_hash(traj) == run_code_hash(tasks.get("tiny/trajectory-v0"))


def test_closure_follows_local_and_relative_imports_not_type_checking(tmp_path: Path) -> None:
    src = tmp_path / "probe.py"
    src.write_text(textwrap.dedent("""
        from typing import TYPE_CHECKING
        import benchmark.control
        if TYPE_CHECKING:
            from benchmark import figures
        def f():
            from benchmark.learners import npmlp
            return npmlp
    """))
    got = {p.relative_to(ROOT).as_posix() for p in direct_imports(src)}
    assert "benchmark/control.py" in got and "benchmark/learners/npmlp.py" in got
    assert "benchmark/__init__.py" in got and "benchmark/learners/__init__.py" in got
    assert not any(n.startswith("benchmark/figures") for n in got)
    # Relative imports resolve against the importing module's package.
    rel = {p.relative_to(ROOT).as_posix()
           for p in direct_imports(ROOT / "benchmark" / "learners" / "learned.py")}
    assert "benchmark/learners/nets.py" in rel


def test_hash_changes_with_content_and_name(tmp_path: Path) -> None:
    a, b = tmp_path / "a.py", tmp_path / "b.py"
    a.write_text("x = 1\n")
    b.write_text("x = 1\n")
    h = hash_files([a])
    assert h != hash_files([b])  # names are part of it
    a.write_text("x = 2\n")
    assert h != hash_files([a])


def test_plugin_hash_covers_the_shared_learner_code() -> None:
    """Editing benchmark/learners/ps_trpo.py must invalidate every adversarial plugin's runs."""
    from benchmark.plugins import plugin_dependencies

    deps = {p.relative_to(ROOT).as_posix()
            for p in plugin_dependencies(ROOT / "methods" / "ps_airl.py")}
    assert {"benchmark/learners/adversarial.py", "benchmark/learners/ps_trpo.py",
            "benchmark/api.py"} <= deps
