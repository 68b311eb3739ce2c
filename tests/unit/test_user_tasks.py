"""A user's task file (issue #22): ``extends: builtin`` adds tasks to the shipped registry,
``datasets:`` declares datasets of one's own (CityFlow folders, native SUMO scenarios), and
their checksums are recorded on first build and verified after. No SUMO: only the loader,
the declarations and the lock file.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest
from helpers import REPO

from benchmark.datasets import USER_DATASETS, DatasetError, get_dataset
from benchmark.tasks import TaskConfigError, load_tasks
from benchmark.userdata import lock_path, spec_from_path

TASK = """\
  mine/trajectory-v1:
    dataset: mine
    protocol: trajectory
    expert: idm
    description: "Mine."
"""
HEAD = "schema_version: 1\nextends: builtin\n"
CITYFLOW = "datasets:\n  mine:\n    cityflow: data/\n"


@pytest.fixture(autouse=True)
def _no_leak() -> Iterator[None]:
    """Loading a file registers its datasets in the process: restore the registry after."""
    saved = dict(USER_DATASETS)
    yield
    USER_DATASETS.clear()
    USER_DATASETS.update(saved)


@pytest.fixture
def folder(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """tmp_path as the working directory, with a CityFlow folder ``data/`` (tiny's files)."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "data").mkdir()
    for name in ("roadnet.json", "flow.json"):
        (tmp_path / "data" / name).write_bytes((REPO / "datasets" / "tiny" / name).read_bytes())
    return tmp_path


def write(folder: Path, text: str, name: str = "my.yaml") -> Path:
    (folder / name).write_text(text)
    return folder / name


def error_of(path: Path) -> str:
    with pytest.raises(TaskConfigError) as info:
        load_tasks(path)
    return str(info.value)


def test_extends_builtin_adds_tasks_and_keeps_the_shipped_ones(folder: Path) -> None:
    shipped = load_tasks()
    reg = load_tasks(write(folder, HEAD + CITYFLOW + "defaults:\n  profiles:\n    smoke: "
                           "{horizon: 30}\ntasks:\n" + TASK))
    assert reg.ids() == [*shipped.ids(), "mine/trajectory-v1"]
    assert reg.base_seed == shipped.base_seed
    assert reg.shipped() == list(shipped)
    # The shipped tasks are unchanged (same configuration, so the same runs and results).
    for task in shipped:
        assert reg.get(task.id).config_hash() == task.config_hash()
    mine = reg.get("mine/trajectory-v1")
    # The user's defaults merge over the shipped ones, key by key.
    assert mine.profile("smoke").horizon == 30
    assert mine.profile("smoke").sim_steps == shipped.get("hz1/trajectory-v1").profile(
        "smoke").sim_steps
    assert mine.control == "ceiling" and mine.step_length == 1.0
    assert mine.source == "my.yaml:10"
    spec = get_dataset("mine")
    assert spec.user and spec.format == "cityflow" and spec.path == folder.resolve()
    assert (spec.roadnet, spec.flow) == ("data/roadnet.json", "data/flow.json")
    assert spec.declared_in == f"{folder.resolve() / 'my.yaml'}:4"
    assert spec.lock_file == str(folder.resolve() / "my.lock.json")


def test_a_standalone_file_may_declare_datasets_too(folder: Path) -> None:
    text = ("schema_version: 1\nbase_seed: 3\n" + CITYFLOW + "defaults:\n"
            "  step_length: 1.0\n  dynamics: {accel: 2.0, decel: 4.0}\n"
            "  metrics: {primary: [rmse_position]}\n  profiles:\n"
            "    smoke: {horizon: 30, seeds: 1, sim_steps: 0, wall_time: 60}\n"
            "    ci: {horizon: 30, seeds: 1, sim_steps: 0, wall_time: 60}\n"
            "    paper: {horizon: 30, seeds: 1, sim_steps: 0, wall_time: 60}\n"
            "tasks:\n" + TASK)
    reg = load_tasks(write(folder, text))
    assert reg.ids() == ["mine/trajectory-v1"] and reg.shipped() == []
    assert reg.base_seed == 3 and reg.base is None


def test_cityflow_files_named_explicitly(folder: Path) -> None:
    (folder / "data" / "flow.json").rename(folder / "data" / "my_flow.json")
    (folder / "data" / "extra.json").write_text("[]")
    assert error_of(write(folder, HEAD + CITYFLOW + "tasks:\n" + TASK)) == (
        "my.yaml:5: datasets.mine.cityflow: cannot tell the roadnet and flow apart in "
        f"{folder.resolve() / 'data'} (found: extra.json, my_flow.json, roadnet.json); a "
        "CityFlow folder holds one *roadnet*.json and one flow .json, or a config.json naming "
        "them. Else name them: cityflow: {roadnet: FILE, flow: FILE}")
    reg = load_tasks(write(folder, HEAD + "datasets:\n  mine:\n    cityflow: {roadnet: "
                           "data/roadnet.json, flow: data/my_flow.json}\ntasks:\n" + TASK))
    assert reg.datasets["mine"].flow == "data/my_flow.json"


def test_cityflow_config_json_names_the_files(folder: Path) -> None:
    (folder / "data" / "flow.json").rename(folder / "data" / "anon_flow.json")
    (folder / "data" / "other.json").write_text("[]")
    (folder / "data" / "config.json").write_text(
        '{"dir": "data/", "roadnetFile": "roadnet.json", "flowFile": "anon_flow.json"}')
    reg = load_tasks(write(folder, HEAD + CITYFLOW + "tasks:\n" + TASK))
    assert reg.datasets["mine"].flow == "data/anon_flow.json"


def test_sumo_declaration(folder: Path) -> None:
    sumo = folder / "grid"
    sumo.mkdir()
    for name in ("g.net.xml", "a.rou.xml", "b.rou.xml", "det.add.xml", "tls.xml"):
        (sumo / name).write_text("<x/>")
    reg = load_tasks(write(folder, HEAD + "datasets:\n  mine:\n    sumo: {net: grid/g.net.xml, "
                           "routes: [grid/a.rou.xml, grid/b.rou.xml], additional: "
                           "[grid/det.add.xml], signals: grid/tls.xml}\ntasks:\n" + TASK))
    spec = reg.datasets["mine"]
    assert spec.format == "sumo"
    assert spec.file_names() == ["grid/g.net.xml", "grid/a.rou.xml", "grid/b.rou.xml",
                                 "grid/det.add.xml", "grid/tls.xml"]
    # The folder form finds the same files (signal programs are named explicitly).
    reg = load_tasks(write(folder, HEAD + "datasets:\n  mine:\n    sumo: grid/\ntasks:\n" + TASK))
    assert reg.datasets["mine"].file_names() == ["grid/g.net.xml", "grid/a.rou.xml",
                                                 "grid/b.rou.xml", "grid/det.add.xml"]


@pytest.mark.parametrize(("text", "message"), [
    (HEAD + CITYFLOW + "tasks:\n" + TASK.replace("dataset: mine", "dataset: minee"),
     "my.yaml:8: tasks.mine/trajectory-v1.dataset: unknown dataset 'minee'; did you mean "
     "'mine'? Valid datasets: "),
    (HEAD + "datasets:\n  mine:\n    cityflow: nowhere/\ntasks:\n" + TASK,
     "my.yaml:5: datasets.mine.cityflow: CityFlow folder {folder}/nowhere does not exist"),
    (HEAD + "datasets:\n  mine:\n    cityflow: data/\n    sumo: data/\ntasks:\n" + TASK,
     "my.yaml:4: datasets.mine: give exactly one of 'cityflow' (a CityFlow folder, or "
     "{roadnet, flow}) and 'sumo' (a SUMO folder, or {net, routes, additional, signals})"),
    (HEAD + "datasets:\n  mine:\n    cityflow: data/\n    descripton: x\ntasks:\n" + TASK,
     "my.yaml:6: datasets.mine.descripton: unknown key 'descripton'; did you mean "
     "'description'?"),
    (HEAD + "datasets:\n  mine:\n    cityflow: {roadnet: data/roadnet.json}\ntasks:\n" + TASK,
     "my.yaml:5: datasets.mine.cityflow.flow: missing required key 'flow'"),
    (HEAD + "datasets:\n  mine:\n    sumo: {net: data/x.net.xml, routes: r.rou.xml}\n"
     "tasks:\n" + TASK,
     "my.yaml:5: datasets.mine.sumo.net: net {folder}/data/x.net.xml does not exist"),
    (HEAD + "datasets:\n  hz1:\n    cityflow: data/\ntasks:\n" + TASK,
     "my.yaml:4: datasets.hz1: dataset id 'hz1' is a shipped dataset; give yours another id"),
    (HEAD + "datasets:\n  My_Net:\n    cityflow: data/\ntasks:\n" + TASK,
     "my.yaml:4: datasets.My_Net: invalid dataset id 'My_Net': use lowercase letters, digits "
     "and '-' (pattern ^[a-z0-9][a-z0-9-]*$); it is the prefix of the dataset's task ids"),
    (HEAD + CITYFLOW + "tasks:\n  tiny/trajectory-v1:\n    dataset: tiny\n    protocol: "
     "trajectory\n    expert: idm\n    description: x\n",
     "my.yaml:7: tasks.tiny/trajectory-v1: task id 'tiny/trajectory-v1' is already defined "
     "at {repo}/tasks.yaml:"),
    (HEAD + "base_seed: 5\n" + CITYFLOW + "tasks:\n" + TASK,
     "my.yaml:3: base_seed: a file that extends another takes its base_seed (20210819), so "
     "that its tasks keep their seeds; remove this base_seed"),
    ("schema_version: 1\nextends: elsewhere.yaml\ntasks:\n" + TASK,
     "my.yaml:2: extends: extends 'elsewhere.yaml': {folder}/elsewhere.yaml is not a file; "
     "write 'builtin' for the benchmark's own tasks.yaml, or a task file's path relative to "
     "this file"),
    ("schema_version: 1\nextends: my.yaml\ntasks:\n" + TASK,
     "my.yaml:2: extends: extends 'my.yaml': {folder}/my.yaml extends this file again (a "
     "cycle)"),
    ("schema_version: 1\n" + CITYFLOW + "tasks:\n" + TASK,
     "my.yaml:1: base_seed: missing required key 'base_seed' (or extend a registry with "
     "'extends: builtin', whose base_seed the file then takes)"),
])
def test_bad_declarations_name_file_line_and_field(folder: Path, text: str,
                                                   message: str) -> None:
    got = error_of(write(folder, text))
    expected = message.replace("{folder}", str(folder.resolve())).replace("{repo}", str(REPO))
    assert got.startswith(expected), got


def test_an_error_in_an_inherited_default_names_the_shipped_file(folder: Path) -> None:
    # A step length of 0.7 s makes the shipped smoke horizon (60 s) a fractional step count.
    got = error_of(write(folder, HEAD + CITYFLOW + "defaults:\n  step_length: 0.7\ntasks:\n"
                         + TASK))
    assert got.startswith(f"{REPO / 'tasks.yaml'}:"), got
    assert "defaults.profiles.smoke.horizon: horizon 60 s is not a whole number of steps of " \
           "step_length 0.7 s" in got


def test_a_task_may_only_use_datasets_its_own_file_declares(folder: Path) -> None:
    load_tasks(write(folder, HEAD + CITYFLOW + "tasks:\n" + TASK, "a.yaml"))
    assert get_dataset("mine").declared_in == f"{folder.resolve() / 'a.yaml'}:4"
    # Registered in the process by a.yaml, but b.yaml does not declare it.
    got = error_of(write(folder, HEAD + "tasks:\n" + TASK, "b.yaml"))
    assert got.startswith("b.yaml:5: tasks.mine/trajectory-v1.dataset: unknown dataset "
                          "'mine'"), got


def test_checksums_are_recorded_on_first_build_and_verified_after(folder: Path) -> None:
    tasks = write(folder, HEAD + CITYFLOW + "tasks:\n" + TASK)
    spec = load_tasks(tasks).datasets["mine"]
    lock = lock_path(tasks)
    assert lock == folder / "my.lock.json" and not lock.exists()  # loading writes nothing
    first = spec.verify()
    assert set(first) == {"data/roadnet.json", "data/flow.json"}
    text = lock.read_text()
    assert '"data/flow.json": "bc56ff3c' in text
    assert spec.verify() == first and lock.read_text() == text  # verified, not rewritten
    flow = folder / "data" / "flow.json"
    flow.write_text(flow.read_text().replace("[", "[ ", 1))
    with pytest.raises(DatasetError) as info:
        spec.verify()
    msg = str(info.value)
    assert msg.startswith(f"dataset 'mine': checksum mismatch for {folder.resolve()}/data/"
                          "flow.json: its first build recorded sha256 bc56ff3c")
    assert "delete the 'mine' entry of my.lock.json" in msg


def test_pinned_checksums_in_the_declaration(folder: Path) -> None:
    bad = "0" * 64
    tasks = write(folder, HEAD + CITYFLOW + f"    sha256: {{data/flow.json: '{bad}'}}\n"
                  "tasks:\n" + TASK)
    spec = load_tasks(tasks).datasets["mine"]
    with pytest.raises(DatasetError, match=f"pins sha256 {bad}, the file has bc56ff3c"):
        spec.verify()
    assert not lock_path(tasks).exists()


def test_spec_from_path(folder: Path) -> None:
    spec = spec_from_path(folder / "data")
    assert (spec.id, spec.format, spec.lock_file) == ("data", "cityflow", "")
    assert spec_from_path(folder / "data" / "roadnet.json").flow == "flow.json"
    with pytest.raises(DatasetError, match="does not exist"):
        spec_from_path(folder / "nothing")


def test_a_user_dataset_s_content_keys_its_runs(folder: Path) -> None:
    """A user may reset a lock file: a run of changed files must not count as cached."""
    from benchmark.run.plan import config_hash

    task = load_tasks(write(folder, HEAD + CITYFLOW + "tasks:\n" + TASK)).get(
        "mine/trajectory-v1")
    before = config_hash(task, "smoke", "Expert", "0" * 64, {}, 0, {"eval": 1})
    assert config_hash(task, "smoke", "Expert", "0" * 64, {}, 0, {"eval": 1}) == before
    flow = folder / "data" / "flow.json"
    flow.write_text(flow.read_text().replace("[", "[ ", 1))
    assert config_hash(task, "smoke", "Expert", "0" * 64, {}, 0, {"eval": 1}) != before


def test_the_shipped_example_task_file_is_valid() -> None:
    """examples/my_tasks.yaml (README, "Adding a scenario") loads: one dataset of each kind."""
    reg = load_tasks(REPO / "examples" / "my_tasks.yaml")
    assert {k: v.format for k, v in reg.datasets.items()} == {"tiny-copy": "cityflow",
                                                              "grid2x2": "sumo"}
    assert reg.ids()[-2:] == ["tiny-copy/trajectory-v1", "grid2x2/trajectory-v1"]
    assert reg.shipped() == list(load_tasks())
