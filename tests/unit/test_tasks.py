"""Tests of benchmark.tasks: the real tasks.yaml, and one test per kind of bad input.

Bad inputs are small files written to ``tmp_path``; each test checks the exact message, so
file name, line, field path and suggestion are all pinned. The tests chdir into
``tmp_path`` so that the file is shown as ``tasks.yaml``, as it is in the repository.
"""

from __future__ import annotations

import pickle
import subprocess
import sys
from pathlib import Path

import pytest
from helpers import REPO

from benchmark.datasets import USER_DATASETS
from benchmark.tasks import (
    DEFAULT_TASKS_PATH,
    Task,
    TaskConfigError,
    TaskLookupError,
    TaskRegistry,
    known_datasets,
    load_tasks,
)

# Line numbers matter below: keep this text's layout, or update the expected lines.
MINIMAL = """\
schema_version: 1
base_seed: 7
defaults:
  step_length: 1.0
  dynamics: {accel: 2.0, decel: 4.0}
  metrics:
    primary: [rmse_position, rmse_speed]
    secondary: [collisions]
  profiles:
    smoke: {horizon: 60, seeds: 1, sim_steps: 300, wall_time: 60}
    ci: {horizon: 300, seeds: 2, sim_steps: 3000, wall_time: 45}
    paper: {horizon: 3600, seeds: 3, sim_steps: 500000, wall_time: 36000}
tasks:
  hz1/trajectory-v0:
    dataset: hz1
    protocol: trajectory
    expert: idm
    description: "HZ-1 trajectory."
    profiles:
      ci:
        horizon: 200
  hz1/reward-recovery-v0:
    dataset: hz1
    protocol: reward-recovery
    expert: reward-optimal
    description: "HZ-1 reward."
    metrics: {primary: [mean_reward]}
"""


@pytest.fixture
def in_tmp(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """Work inside tmp_path, so errors show the file as plain ``tasks.yaml``."""
    monkeypatch.chdir(tmp_path)
    return tmp_path


def edit(old: str, new: str, text: str = MINIMAL) -> str:
    """Replace the single occurrence of ``old`` (fails loudly if the fixture drifted)."""
    assert text.count(old) == 1, f"{old!r} occurs {text.count(old)} times"
    return text.replace(old, new)


def load_text(text: str) -> TaskRegistry:
    Path("tasks.yaml").write_text(text, encoding="utf-8")
    return load_tasks("tasks.yaml")


def error_of(text: str) -> TaskConfigError:
    with pytest.raises(TaskConfigError) as info:
        load_text(text)
    return info.value


# ---------------------------------------------------------------------------------------
# The real registry
# ---------------------------------------------------------------------------------------

PAPER_TASKS = {
    # id: (protocol, table, column)
    "hz1/trajectory-v0": ("trajectory", 1, "HZ-1"),
    "hz2/trajectory-v0": ("trajectory", 1, "HZ-2"),
    "hz3/trajectory-v0": ("trajectory", 1, "HZ-3"),
    "gd/trajectory-v0": ("trajectory", 1, "GD"),
    "la/trajectory-v0": ("trajectory", 1, "LA"),
    "hz1/reward-recovery-v0": ("reward-recovery", 2, "HZ-1"),
    "hz2/reward-recovery-v0": ("reward-recovery", 2, "HZ-2"),
    "hz3/reward-recovery-v0": ("reward-recovery", 2, "HZ-3"),
    "gd/reward-recovery-v0": ("reward-recovery", 2, "GD"),
    "hz1/dynamics-transfer-v0": ("dynamics-transfer", 3, "HZ-1"),
    "hz2/dynamics-transfer-v0": ("dynamics-transfer", 3, "HZ-2"),
    "hz3/dynamics-transfer-v0": ("dynamics-transfer", 3, "HZ-3"),
    "gd/dynamics-transfer-v0": ("dynamics-transfer", 3, "GD"),
}
SANITY_TASKS = {
    "tiny/trajectory-v0": ("idm", "trajectory"),
    "tiny/krauss-sanity-v0": ("krauss-sanity", "trajectory"),
    "hz3/krauss-sanity-v0": ("krauss-sanity", "trajectory"),
    "hz1/idm-hetero-v0": ("idm-hetero", "trajectory"),
    "tiny/reward-recovery-v0": ("reward-optimal", "reward-recovery"),
    "tiny/dynamics-transfer-v0": ("reward-optimal", "dynamics-transfer"),
    "la-ngsim/trajectory-v0": ("ngsim", "trajectory"),
}


# The same paper tasks under ceiling control (the paper's semantics), as new -v1 ids; the -v0
# ids keep direct control, so a published id never changes what it measures.
PAPER_TASKS_V1 = {k.replace("-v0", "-v1"): v for k, v in PAPER_TASKS.items()}
SANITY_TASKS_V1 = {
    "tiny/trajectory-v1": ("idm", "trajectory"),
    "tiny/reward-recovery-v1": ("reward-optimal", "reward-recovery"),
    "tiny/dynamics-transfer-v1": ("reward-optimal", "dynamics-transfer"),
}


# Generalization (issue #26, beyond the paper): fit on HZ-1, evaluate on the test dataset.
GENERALIZATION_TASKS = {
    "hz1/generalization-bctyc08-v1": "hz-bctyc08",
    "hz1/generalization-qcyn07-v1": "hz-qcyn07",
    "hz1/generalization-hz3-v1": "hz3",
    "hz1/generalization-gd-v1": "gd",
}


@pytest.fixture(scope="module")
def registry() -> TaskRegistry:
    return load_tasks()


# A user's task file on top of the shipped registry: a dataset of its own and a task whose
# ci budget alone exceeds the 15-minute bound. The checks of the shipped registry read
# ``shipped()``, so a user's tasks never turn them red (issue #22, item 5).
USER_TASKS = """\
schema_version: 1
extends: builtin
datasets:
  mine:
    cityflow: mine/
tasks:
  mine/trajectory-v1:
    dataset: mine
    protocol: trajectory
    expert: idm
    description: "A user's task with a large ci budget."
    profiles:
      ci: {horizon: 300, seeds: 5, sim_steps: 3000, wall_time: 3600}
  mine/trajectory-v0:
    control: direct
    dataset: mine
    protocol: trajectory
    expert: idm
    description: "The same under direct control."
    profiles:
      ci: {horizon: 300, seeds: 5, sim_steps: 3000, wall_time: 3600}
"""


@pytest.fixture(scope="module", params=["shipped", "user-extended"])
def any_registry(request: pytest.FixtureRequest,
                 tmp_path_factory: pytest.TempPathFactory) -> TaskRegistry:
    """The shipped registry, and a user's registry that extends it."""
    if request.param == "shipped":
        return load_tasks()
    folder = tmp_path_factory.mktemp("user_tasks")
    (folder / "mine").mkdir()
    for name in ("roadnet.json", "flow.json"):
        (folder / "mine" / name).write_bytes((REPO / "datasets" / "tiny" / name).read_bytes())
    (folder / "my_tasks.yaml").write_text(USER_TASKS)
    # Loading registers the file's datasets in the process; keep them out of the other
    # tests' "valid datasets" listings.
    saved = dict(USER_DATASETS)
    reg = load_tasks(folder / "my_tasks.yaml")
    USER_DATASETS.clear()
    USER_DATASETS.update(saved)
    assert {"mine/trajectory-v1", "mine/trajectory-v0"} <= set(reg.ids())
    return reg


def test_real_file_has_the_13_paper_tasks_under_both_controls(registry: TaskRegistry) -> None:
    assert registry.path == DEFAULT_TASKS_PATH
    assert registry.schema_version == 1
    assert registry.base_seed == 20210819
    paper = {t.id for t in registry.shipped() if t.paper is not None}
    assert paper == set(PAPER_TASKS) | set(PAPER_TASKS_V1)
    for task_id in PAPER_TASKS:
        assert registry.get(task_id).control == "direct"
    for task_id in PAPER_TASKS_V1:
        assert registry.get(task_id).control == "ceiling"
        # Apart from the id, the description and the control, a -v1 task is its -v0 twin.
        v0 = registry.get(task_id.replace("-v1", "-v0")).model_dump()
        v1 = registry.get(task_id).model_dump()
        for key in ("id", "description", "control"):
            v0.pop(key), v1.pop(key)
        assert v0 == v1
    for task_id, (protocol, table, column) in {**PAPER_TASKS, **PAPER_TASKS_V1}.items():
        task = registry.get(task_id)
        assert task.protocol == protocol
        assert task.paper is not None
        assert (task.paper.table, task.paper.column) == (table, column)
        assert task.dynamics.accel == 2.0 and task.dynamics.decel == 4.0
        assert task.step_length == 1.0
        if protocol == "trajectory":
            assert task.expert == "idm"
            assert task.metrics.primary == ["rmse_position", "rmse_speed"]
            assert task.transfer_dynamics is None
        else:
            assert task.expert == "reward-optimal"
            assert task.metrics.primary == ["mean_reward"]
        if protocol == "dynamics-transfer":
            assert task.transfer_dynamics is not None
            assert (task.transfer_dynamics.accel, task.transfer_dynamics.decel) == (5.0, 5.0)


def test_real_file_sanity_tasks(any_registry: TaskRegistry) -> None:
    registry = any_registry
    for task_id, (expert, protocol) in {**SANITY_TASKS, **SANITY_TASKS_V1}.items():
        task = registry.get(task_id)
        assert task.expert == expert
        assert task.protocol == protocol
        assert task.paper is None
        assert task.control == ("ceiling" if task_id.endswith("-v1") else "direct")
    for task_id, test_dataset in GENERALIZATION_TASKS.items():
        task = registry.get(task_id)
        assert (task.protocol, task.dataset, task.test_dataset) == (
            "generalization", "hz1", test_dataset)
        assert (task.expert, task.control, task.paper) == ("idm", "ceiling", None)
    # Exactly these tasks are shipped; a user's own tasks are not (and do not count here).
    assert {t.id for t in registry.shipped()} == (
        set(PAPER_TASKS) | set(SANITY_TASKS) | set(PAPER_TASKS_V1) | set(SANITY_TASKS_V1)
        | set(GENERALIZATION_TASKS))
    assert registry.shipped() == list(load_tasks())


def test_real_file_profiles(registry: TaskRegistry) -> None:
    for task in registry:
        smoke, ci, paper = task.profile("smoke"), task.profile("ci"), task.profile("paper")
        # NGSIM tasks step 0.1 s: 10 s are already 100 steps.
        assert (10 if task.expert == "ngsim" else 30) <= smoke.horizon <= 60
        assert smoke.seeds == 1
        assert ci.seeds == 2 and ci.horizon <= 300
        # The fewest seeds with which a paper table's ~20 claims can hold after Holm
        # (benchmark/report/paired.py; test_paired checks seeds_needed says so).
        assert paper.seeds == 9
        if task.dataset in ("hz1", "hz2", "hz3", "gd"):
            assert paper.horizon == 3600
        assert smoke.sim_steps <= ci.sim_steps <= paper.sim_steps
    assert registry.get("la/trajectory-v0").profile("paper").horizon == 1920


@pytest.mark.parametrize("control", ["ceiling", "direct"])
def test_ci_profile_fits_15_minutes_on_2_cores(any_registry: TaskRegistry, control: str) -> None:
    # Worst case of one method over every task of one control track: every run hits its
    # wall_time cap. Each track (the paper's ceiling tasks, the direct-control tasks) is a
    # complete benchmark of its own and keeps the 15-minute bound. The bound is the shipped
    # registry's: a user's tasks (any_registry's second case) bring their own budget.
    tasks = [t for t in any_registry.shipped() if t.control == control]
    assert tasks
    worst = sum(t.profile("ci").seeds * t.profile("ci").wall_time for t in tasks)
    assert worst <= 15 * 60 * 2


def test_horizon_steps_and_config_hash(registry: TaskRegistry) -> None:
    task = registry.get("gd/trajectory-v0")
    assert task.horizon_steps("ci") == 200
    assert task.horizon_steps("paper") == 3600
    digest = task.config_hash()
    assert len(digest) == 64 and int(digest, 16) >= 0
    assert len({t.config_hash() for t in registry}) == len(registry)


def test_config_hash_depends_on_values_only(in_tmp: Path) -> None:
    a = load_text(MINIMAL).get("hz1/trajectory-v0")
    # Same values written differently: int for float, reordered keys, comment.
    b = load_text(
        edit("dynamics: {accel: 2.0, decel: 4.0}", "dynamics: {decel: 4, accel: 2}  # same")
    ).get("hz1/trajectory-v0")
    assert a.config_hash() == b.config_hash()
    assert a == b and hash(a) == hash(b)
    c = load_text(edit("horizon: 200", "horizon: 250")).get("hz1/trajectory-v0")
    assert c.config_hash() != a.config_hash()
    assert c != a


def test_defaults_are_merged_key_by_key(in_tmp: Path) -> None:
    reg = load_text(MINIMAL)
    traj = reg.get("hz1/trajectory-v0")
    assert traj.profile("ci").horizon == 200  # from the task
    assert traj.profile("ci").seeds == 2  # from defaults, same mapping
    assert traj.profile("paper").horizon == 3600
    reward = reg.get("hz1/reward-recovery-v0")
    assert reward.metrics.primary == ["mean_reward"]  # lists are replaced whole
    assert reward.metrics.secondary == ["collisions"]
    assert traj.source == "tasks.yaml:14"


def test_models_are_frozen(registry: TaskRegistry) -> None:
    task = registry.get("hz1/trajectory-v0")
    with pytest.raises(Exception, match="frozen"):
        task.dataset = "hz2"  # type: ignore[misc]


def test_import_does_not_load_simulator_or_heavy_libraries() -> None:
    code = (
        "import sys, benchmark.tasks, benchmark.seeding\n"
        "bad = [m for m in ('sumo', 'traci', 'libsumo', 'sumolib', 'torch', 'pandas')"
        " if m in sys.modules]\n"
        "assert not bad, bad\n"
    )
    root = REPO
    subprocess.run([sys.executable, "-c", code], cwd=root, check=True)


# ---------------------------------------------------------------------------------------
# Bad inputs, one test each
# ---------------------------------------------------------------------------------------


def test_minimal_fixture_is_valid(in_tmp: Path) -> None:
    assert load_text(MINIMAL).ids() == ["hz1/trajectory-v0", "hz1/reward-recovery-v0"]


def test_malformed_yaml_unclosed_flow_sequence(in_tmp: Path) -> None:
    err = error_of(edit("expert: idm", "expert: [idm"))
    assert str(err) == (
        "tasks.yaml:18:16: malformed YAML: expected ',' or ']', but got ':' "
        "(while parsing a flow sequence that started at line 17, column 13)"
    )
    assert (err.file, err.line, err.column, err.field) == ("tasks.yaml", 18, 16, None)


def test_malformed_yaml_missing_colon(in_tmp: Path) -> None:
    err = error_of(edit("  hz1/trajectory-v0:\n", "  hz1/trajectory-v0\n"))
    assert str(err) == "tasks.yaml:15:12: malformed YAML: mapping values are not allowed here"


def test_unknown_key_with_suggestion(in_tmp: Path) -> None:
    err = error_of(edit("horizon: 200", "horizn: 200"))
    assert str(err) == (
        "tasks.yaml:21: tasks.hz1/trajectory-v0.profiles.ci.horizn: "
        "unknown key 'horizn'; did you mean 'horizon'?"
    )
    assert err.line == 21
    assert err.field == "tasks.hz1/trajectory-v0.profiles.ci.horizn"


def test_unknown_task_key_wins_over_the_missing_one_it_causes(in_tmp: Path) -> None:
    err = error_of(edit("    expert: idm\n", "    expertt: idm\n"))
    assert str(err) == (
        "tasks.yaml:17: tasks.hz1/trajectory-v0.expertt: unknown key 'expertt'; "
        "did you mean 'expert'?"
    )


def test_unknown_key_without_suggestion_lists_valid_keys(in_tmp: Path) -> None:
    err = error_of(edit("horizon: 200", "zzz: 200"))
    assert str(err) == (
        "tasks.yaml:21: tasks.hz1/trajectory-v0.profiles.ci.zzz: unknown key 'zzz'; "
        "valid keys: horizon, seeds, sim_steps, wall_time"
    )


def test_unknown_key_in_defaults(in_tmp: Path) -> None:
    err = error_of(edit("  step_length: 1.0", "  step_lenght: 1.0"))
    assert str(err) == (
        "tasks.yaml:4: defaults.step_lenght: unknown key 'step_lenght'; "
        "did you mean 'step_length'?"
    )


def test_wrong_type_string_for_number(in_tmp: Path) -> None:
    err = error_of(edit("horizon: 200", 'horizon: "200"'))
    assert str(err) == (
        "tasks.yaml:21: tasks.hz1/trajectory-v0.profiles.ci.horizon: "
        "expected a number, got string '200'"
    )


def test_wrong_type_in_inherited_default_points_at_defaults(in_tmp: Path) -> None:
    err = error_of(edit("ci: {horizon: 300, seeds: 2,", "ci: {horizon: 300, seeds: 2.0,"))
    assert str(err) == (
        "tasks.yaml:11: defaults.profiles.ci.seeds: expected an integer, got number 2.0"
    )


def test_out_of_range_value(in_tmp: Path) -> None:
    err = error_of(edit("decel: 4.0}", "decel: -4.0}"))
    assert str(err) == (
        "tasks.yaml:5: defaults.dynamics.decel: must be greater than 0.0, got number -4.0"
    )


def test_unknown_dataset(in_tmp: Path) -> None:
    err = error_of(edit("  hz1/trajectory-v0:\n    dataset: hz1",
                        "  hz1/trajectory-v0:\n    dataset: hz4"))
    assert str(err) == (
        "tasks.yaml:15: tasks.hz1/trajectory-v0.dataset: unknown dataset 'hz4'; "
        "did you mean 'hz3', 'hz2' or 'hz1'? "
        f"Valid datasets: {', '.join(known_datasets())}"
    )


def test_unknown_protocol(in_tmp: Path) -> None:
    err = error_of(edit("protocol: trajectory", "protocol: trajectroy"))
    assert str(err) == (
        "tasks.yaml:16: tasks.hz1/trajectory-v0.protocol: unknown protocol 'trajectroy'; "
        "did you mean 'trajectory'? "
        "Valid protocols: trajectory, reward-recovery, dynamics-transfer, generalization"
    )


def test_unknown_expert(in_tmp: Path) -> None:
    err = error_of(edit("expert: idm", "expert: imd"))
    assert str(err) == (
        "tasks.yaml:17: tasks.hz1/trajectory-v0.expert: unknown expert 'imd'; "
        "did you mean 'idm'? Valid experts: idm, idm-hetero, krauss-sanity, ngsim, "
        "reward-optimal"
    )


def test_unknown_metric(in_tmp: Path) -> None:
    err = error_of(edit("[mean_reward]", "[mean_rewrd]"))
    assert str(err).startswith(
        "tasks.yaml:27: tasks.hz1/reward-recovery-v0.metrics.primary[0]: "
        "unknown metric 'mean_rewrd'; did you mean 'mean_reward'? Valid metrics: "
    )
    assert "rmse_position, rmse_speed, mean_reward" in str(err)


def test_unknown_profile(in_tmp: Path) -> None:
    err = error_of(edit("      ci:\n", "      cii:\n"))
    assert str(err) == (
        "tasks.yaml:20: tasks.hz1/trajectory-v0.profiles.cii: unknown profile 'cii'; "
        "did you mean 'ci'? Valid profiles: smoke, ci, paper"
    )


def test_missing_profile(in_tmp: Path) -> None:
    err = error_of(
        edit("    paper: {horizon: 3600, seeds: 3, sim_steps: 500000, wall_time: 36000}\n", "")
    )
    assert str(err) == (
        "tasks.yaml:18: tasks.hz1/trajectory-v0.profiles: missing profile 'paper'; every "
        "task needs smoke, ci, paper (in the task or under defaults.profiles)"
    )


def test_missing_profile_field(in_tmp: Path) -> None:
    err = error_of(edit("ci: {horizon: 300, seeds: 2, sim_steps: 3000, wall_time: 45}",
                        "ci: {horizon: 300, seeds: 2, sim_steps: 3000}"))
    # The merged ci mapping comes from the task (it sets horizon), so the error is there.
    assert str(err) == (
        "tasks.yaml:20: tasks.hz1/trajectory-v0.profiles.ci.wall_time: missing required key "
        "'wall_time' (in the task or under defaults)"
    )


def test_missing_task_field(in_tmp: Path) -> None:
    err = error_of(edit('    description: "HZ-1 trajectory."\n', ""))
    assert str(err) == (
        "tasks.yaml:14: tasks.hz1/trajectory-v0.description: missing required key "
        "'description' (in the task or under defaults)"
    )


def test_bad_id_format(in_tmp: Path) -> None:
    err = error_of(edit("  hz1/trajectory-v0:", "  hz1/Trajectory:"))
    assert str(err) == (
        "tasks.yaml:14: tasks.hz1/Trajectory: invalid task id 'hz1/Trajectory': ids look "
        "like '<dataset>/<name>-v<N>' (e.g. 'hz1/trajectory-v0'), using only lowercase "
        "letters, digits and '-' (pattern ^[a-z0-9-]+/[a-z0-9-]+-v[0-9]+$)"
    )


def test_id_prefix_must_be_the_dataset(in_tmp: Path) -> None:
    err = error_of(edit("  hz1/trajectory-v0:", "  hz2/trajectory-v0:"))
    assert str(err) == (
        "tasks.yaml:15: tasks.hz2/trajectory-v0.dataset: dataset 'hz1' does not match the "
        "task id prefix 'hz2'; a task's id must start with its dataset"
    )


def test_duplicate_key(in_tmp: Path) -> None:
    err = error_of(edit("    expert: idm\n", "    expert: idm\n    expert: idm-hetero\n"))
    assert str(err) == (
        "tasks.yaml:18: tasks.hz1/trajectory-v0.expert: duplicate key 'expert' "
        "(first defined at line 17)"
    )


def test_duplicate_task_id(in_tmp: Path) -> None:
    err = error_of(edit("  hz1/reward-recovery-v0:", "  hz1/trajectory-v0:"))
    assert str(err) == (
        "tasks.yaml:22: tasks.hz1/trajectory-v0: duplicate task id 'hz1/trajectory-v0' "
        "(first defined at line 14)"
    )


def test_transfer_dynamics_forbidden_outside_dynamics_transfer(in_tmp: Path) -> None:
    err = error_of(edit('    description: "HZ-1 trajectory."\n',
                        '    description: "HZ-1 trajectory."\n'
                        "    transfer_dynamics: {accel: 5.0, decel: 5.0}\n"))
    assert str(err) == (
        "tasks.yaml:19: tasks.hz1/trajectory-v0.transfer_dynamics: only allowed for "
        "protocol 'dynamics-transfer', this task's protocol is 'trajectory'; remove it "
        "(or set it to null)"
    )
    # null is the explicit "not a transfer task" and is fine.
    load_text(edit('    description: "HZ-1 trajectory."\n',
                   '    description: "HZ-1 trajectory."\n    transfer_dynamics: null\n'))


def test_transfer_dynamics_required_for_dynamics_transfer(in_tmp: Path) -> None:
    text = edit("  hz1/reward-recovery-v0:\n", "  hz1/dynamics-transfer-v0:\n")
    err = error_of(edit("protocol: reward-recovery", "protocol: dynamics-transfer", text))
    assert str(err) == (
        "tasks.yaml:22: tasks.hz1/dynamics-transfer-v0.transfer_dynamics: required for "
        "protocol 'dynamics-transfer': the dynamics evaluated under, e.g. "
        "{accel: 5.0, decel: 5.0}"
    )


def _generalization(test_dataset: str) -> str:
    """MINIMAL with its trajectory task turned into a generalization task (line 19:
    ``test_dataset``)."""
    text = edit("    protocol: trajectory\n", "    protocol: generalization\n")
    return edit('    description: "HZ-1 trajectory."\n',
                f'    description: "HZ-1 trajectory."\n    test_dataset: {test_dataset}\n',
                text)


def test_generalization_test_dataset(in_tmp: Path) -> None:
    task = load_text(_generalization("hz3")).get("hz1/trajectory-v0")
    assert (task.dataset, task.test_dataset) == ("hz1", "hz3")


def test_generalization_unknown_test_dataset(in_tmp: Path) -> None:
    err = error_of(_generalization("hz4"))
    assert str(err) == (
        "tasks.yaml:19: tasks.hz1/trajectory-v0.test_dataset: unknown dataset 'hz4'; "
        "did you mean 'hz3', 'hz2' or 'hz1'? "
        f"Valid datasets: {', '.join(known_datasets())}"
    )


def test_generalization_test_dataset_must_differ(in_tmp: Path) -> None:
    err = error_of(_generalization("hz1"))
    assert str(err) == (
        "tasks.yaml:19: tasks.hz1/trajectory-v0.test_dataset: test dataset 'hz1' is the "
        "training dataset; a generalization task is evaluated on another one (the trajectory "
        "protocol evaluates on the training dataset)"
    )


def test_generalization_needs_test_dataset(in_tmp: Path) -> None:
    err = error_of(edit("    protocol: trajectory\n", "    protocol: generalization\n"))
    assert str(err) == (
        "tasks.yaml:14: tasks.hz1/trajectory-v0.test_dataset: required for protocol "
        "'generalization': the dataset the fitted method is evaluated on, e.g. hz3"
    )


def test_test_dataset_forbidden_outside_generalization(in_tmp: Path) -> None:
    err = error_of(edit('    description: "HZ-1 trajectory."\n',
                        '    description: "HZ-1 trajectory."\n    test_dataset: hz3\n'))
    assert str(err) == (
        "tasks.yaml:19: tasks.hz1/trajectory-v0.test_dataset: only allowed for "
        "protocol 'generalization', this task's protocol is 'trajectory'; remove it "
        "(or set it to null)"
    )


def test_reward_protocol_needs_reward_optimal_expert(in_tmp: Path) -> None:
    err = error_of(edit("expert: reward-optimal", "expert: idm"))
    assert str(err) == (
        "tasks.yaml:25: tasks.hz1/reward-recovery-v0.expert: protocol 'reward-recovery' "
        "needs expert 'reward-optimal' (it scores the true reward that expert optimises), "
        "not 'idm'"
    )


def test_reward_optimal_expert_only_for_reward_protocols(in_tmp: Path) -> None:
    err = error_of(edit("    expert: idm\n", "    expert: reward-optimal\n"))
    assert str(err) == (
        "tasks.yaml:17: tasks.hz1/trajectory-v0.expert: expert 'reward-optimal' is only "
        "used with protocols 'reward-recovery' or 'dynamics-transfer', not 'trajectory'"
    )


def test_unsupported_schema_version(in_tmp: Path) -> None:
    err = error_of(edit("schema_version: 1", "schema_version: 2"))
    assert str(err) == (
        "tasks.yaml:1: schema_version: unsupported schema_version 2; this version of "
        "LearnSim Bench reads schema_version 1 only (upgrade LearnSim Bench or convert "
        "the file)"
    )


def test_yaml_merge_keys_are_refused(in_tmp: Path) -> None:
    err = error_of(edit("    dataset: hz1\n    protocol: trajectory\n",
                        "    <<: {dataset: hz1}\n    protocol: trajectory\n"))
    assert str(err) == (
        "tasks.yaml:15: tasks.hz1/trajectory-v0: YAML merge keys ('<<') are not supported; "
        "put shared settings under 'defaults'"
    )


def test_file_outside_cwd_is_shown_with_its_path(tmp_path: Path) -> None:
    path = tmp_path / "other.yaml"
    path.write_text(edit("schema_version: 1", "schema_version: 2"), encoding="utf-8")
    with pytest.raises(TaskConfigError) as info:
        load_tasks(path)
    assert str(info.value).startswith(f"{path}:1: schema_version: ")


def test_error_is_picklable(in_tmp: Path) -> None:
    err = error_of(edit("horizon: 200", "horizn: 200"))
    copy = pickle.loads(pickle.dumps(err))
    assert type(copy) is TaskConfigError
    assert str(copy) == str(err) and copy.line == err.line and copy.field == err.field


# ---------------------------------------------------------------------------------------
# Lookups
# ---------------------------------------------------------------------------------------


def test_get_unknown_task_suggests(registry: TaskRegistry, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(DEFAULT_TASKS_PATH.parent)
    with pytest.raises(TaskLookupError) as info:
        registry.get("hz1/trajectory-v2")
    message = str(info.value)
    assert message.startswith(
        "tasks.yaml: unknown task 'hz1/trajectory-v2'; did you mean 'hz1/trajectory-v1', "
        "'hz1/trajectory-v0'"
    )
    assert message.endswith(f"Valid tasks: {', '.join(registry.ids())}")
    assert isinstance(info.value, KeyError) and isinstance(info.value, ValueError)


def test_profile_unknown_suggests(in_tmp: Path) -> None:
    task = load_text(MINIMAL).get("hz1/trajectory-v0")
    with pytest.raises(TaskLookupError) as info:
        task.profile("smok")
    assert str(info.value) == (
        "tasks.yaml:14: tasks.hz1/trajectory-v0.profiles: unknown profile 'smok'; "
        "did you mean 'smoke'? Valid profiles: smoke, ci, paper"
    )


def test_select_globs(registry: TaskRegistry) -> None:
    ids = lambda tasks: [t.id for t in tasks]  # noqa: E731
    assert ids(registry.select(None)) == registry.ids()
    assert ids(registry.select([])) == registry.ids()
    assert ids(registry.select(["*/trajectory-v0"])) == [
        "hz1/trajectory-v0", "hz2/trajectory-v0", "hz3/trajectory-v0",
        "gd/trajectory-v0", "la/trajectory-v0", "tiny/trajectory-v0", "la-ngsim/trajectory-v0",
    ]
    hz = ids(registry.select(["hz*"]))
    assert hz and all(t.startswith("hz") for t in hz)
    assert len(hz) == len([t for t in registry.ids() if t.startswith("hz")])
    # A bare dataset selects its tasks; overlapping patterns do not duplicate; file order.
    assert ids(registry.select(["gd/dynamics-transfer-v0", "gd", "gd/*"])) == [
        "gd/trajectory-v0", "gd/reward-recovery-v0", "gd/dynamics-transfer-v0",
        "gd/trajectory-v1", "gd/reward-recovery-v1", "gd/dynamics-transfer-v1",
    ]
    assert ids(registry.select(["*/trajectory-v1"])) == [
        "hz1/trajectory-v1", "hz2/trajectory-v1", "hz3/trajectory-v1",
        "gd/trajectory-v1", "la/trajectory-v1", "tiny/trajectory-v1",
    ]
    assert ids(registry.select(["hz1/trajectory-v0"])) == ["hz1/trajectory-v0"]
    assert ids(registry.select("la")) == ["la/trajectory-v0", "la/trajectory-v1"]  # one string


def test_select_pattern_without_match_is_an_error(
    registry: TaskRegistry, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(DEFAULT_TASKS_PATH.parent)
    with pytest.raises(TaskLookupError) as info:
        registry.select(["hz1/*", "hz4/*"])
    assert str(info.value).startswith(
        "tasks.yaml: no task matches 'hz4/*'; did you mean 'hz3/*', 'hz2/*' or 'hz1/*'? "
        "Valid tasks: hz1/trajectory-v0, "
    )


def test_task_built_in_python_is_validated() -> None:
    with pytest.raises(ValueError, match="needs expert 'reward-optimal'"):
        Task.model_validate({
            "id": "hz1/reward-recovery-v0", "dataset": "hz1", "protocol": "reward-recovery",
            "expert": "idm", "description": "x", "step_length": 1.0,
            "dynamics": {"accel": 2.0, "decel": 4.0},
            "metrics": {"primary": ["mean_reward"]},
            "profiles": {p: {"horizon": 10, "seeds": 1, "sim_steps": 0, "wall_time": 1}
                         for p in ("smoke", "ci", "paper")},
        })
