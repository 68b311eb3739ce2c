"""The plugin boundary holds (issue #25): method names that cannot collide or hide, budgets
that cannot be bought, failures that are recorded with their own words, and nothing a plugin
leaves behind (a changed working directory, a child process, a thread, a held lock) that
outlives or stalls its run.

Every run here is on the toy simulation (no SUMO), through the real planner, sweep, local
backend and worker processes; the plugins are ``tests/plugins_for_tests/misbehaving.py``
copied with one mode each.
"""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from helpers import REPO, TEST_PLUGINS, TOY_TASKS, cli

from benchmark.api import PluginError
from benchmark.evaluate import ActionError, check_actions
from benchmark.plugins import NAME_MAX, check_name, discover
from benchmark.run.backends import LocalBackend
from benchmark.run.plan import canonical, plan
from benchmark.run.spec import slug
from benchmark.run.store import read_manifest, take_lock
from benchmark.run.sweep import sweep
from benchmark.tasks import load_tasks

TASK = "toy/trajectory-v1"
PROFILE = "smoke"


def _plugin(folder: Path, mode: str = "fine", name: str | None = None) -> Path:
    """A copy of the misbehaving plugin with ``mode`` as its default (and another name)."""
    src = (TEST_PLUGINS / "misbehaving.py").read_text()
    src = src.replace('mode: str = "fine"', f'mode: str = "{mode}"')
    if name is not None:
        src = src.replace('name = "Test-Misbehaving"', f"name = {name!r}")
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"misbehaving_{abs(hash((mode, name))) % 10**8}.py"
    path.write_text(src)
    return path


def _run_one(tmp_path: Path, mode: str, **sweep_kw):
    path = _plugin(tmp_path / "plugins", mode)
    plugins = discover(extra=[str(path)])
    runs, _ = plan(load_tasks(TOY_TASKS), plugins, profile=PROFILE, tasks=[TASK],
                   methods=["Test-Misbehaving"], results=tmp_path / "results")
    res = sweep(runs, jobs=1, **sweep_kw)
    return runs[0], res, read_manifest(Path(runs[0].spec.run_dir))


# ---------------------------------------------------------------------------------------------
# 1. Method names
# ---------------------------------------------------------------------------------------------


def unslug(text: str) -> str:
    """The inverse of ``slug`` (which proves it injective: decoding is unambiguous)."""
    out, i = [], 0
    while i < len(text):
        c = text[i]
        if c != "_":
            out.append(c)
            i += 1
        elif text[i + 1] == "_":
            out.append("/")
            i += 2
        else:
            j = text.index("_", i + 1)
            out.append(chr(int(text[i + 1:j], 16)))
            i = j + 1
    return "".join(out)


ADVERSARIAL = ["..", ".", ".Hidden", "My Method", "My_Method", "My-Method", "a/b", "a__b",
               "a_2f_b", "_", "__", "___", "-", "CON", "é", "a\x00b", "x" * 80, "BC", "bc",
               "hz3/trajectory-v1", "hz3__trajectory-v1", "$\\nosuchcmd{x}$", "a b", "a\tb"]


def test_slug_is_injective_and_never_hidden() -> None:
    rng = random.Random(25)
    alphabet = "aZ09-_./ $\\é\x00"
    names = ADVERSARIAL + ["".join(rng.choice(alphabet) for _ in range(rng.randint(1, 8)))
                           for _ in range(3000)]
    slugs: dict[str, str] = {}
    for n in names:
        s = slug(n)
        assert unslug(s) == n, (n, s)
        assert not s.startswith(".") and s not in (".", "..") and "/" not in s, (n, s)
        assert slugs.setdefault(s, n) == n, f"{n!r} and {slugs[s]!r} share the folder {s!r}"
    # Every shipped name keeps a readable folder.
    assert slug("hz3/trajectory-v1") == "hz3__trajectory-v1" and slug("PS-AIRL") == "PS-AIRL"


@pytest.mark.parametrize("name, rule", [
    ("..", "must start with a letter or digit"),
    (".Hidden", "must start with a letter or digit"),
    ("a/b", "must start with a letter or digit and hold only"),
    ("$\\nosuchcmd{x}$", "must start with a letter or digit"),
    ("x" * (NAME_MAX + 1), f"the limit is {NAME_MAX}"),
    ("trailing ", "no leading or trailing space"),
    ("", "non-empty string"),
])
def test_unsafe_names_are_refused_naming_the_file(tmp_path: Path, name: str, rule: str) -> None:
    with pytest.raises(PluginError, match="name") as err:
        check_name(name, "where.py")
    assert rule in str(err.value) and "where.py" in str(err.value)
    path = _plugin(tmp_path, name=name)
    info = discover(methods_dir=tmp_path / "none", extra=[str(path)])
    (bad,) = [i for i in info.values() if i.source == str(path.resolve())]
    assert not bad.available and rule in bad.error and str(path) in bad.error


def test_names_that_share_a_folder_or_a_builtin_are_errors(tmp_path: Path) -> None:
    expert = _plugin(tmp_path / "a", name="Expert")
    with pytest.raises(PluginError, match=r"method name 'Expert' clashes with .*expert\.py"):
        discover(extra=[str(expert)])
    lower = _plugin(tmp_path / "b", name="bc")
    with pytest.raises(PluginError, match=r"'bc'.*shares its results folder.*'BC' vs 'bc'"):
        discover(extra=[str(lower)])
    # Names that differ only in punctuation are distinct, with distinct folders.
    spaced, under = _plugin(tmp_path / "c", name="My Method"), _plugin(tmp_path / "d", name="My_Method")
    found = discover(extra=[str(spaced), str(under)])
    assert found["My Method"].available and found["My_Method"].available
    assert slug("My Method") != slug("My_Method")
    # Among the methods folder's own files the second of a clash is listed unavailable.
    folder = tmp_path / "methods"
    folder.mkdir()
    for stem, name in (("a_first", "Same"), ("b_second", "same")):
        (folder / f"{stem}.py").write_text(_plugin(tmp_path / stem, name=name).read_text())
    listed = discover(methods_dir=folder)
    assert listed["Same"].available
    (dup,) = [i for k, i in listed.items() if k != "Same"]
    assert not dup.available and "b_second.py" in dup.error and "a_first.py" in dup.error


def test_a_missing_or_folder_plugin_path_is_an_error(tmp_path: Path) -> None:
    with pytest.raises(PluginError, match="no such file"):
        discover(extra=[str(tmp_path / "typo.py")])
    with pytest.raises(PluginError, match="is a folder, not a plugin file"):
        discover(extra=[str(tmp_path)])
    r = cli("list", "--plugin", str(tmp_path / "typo.py"))
    assert r.returncode == 2 and "no such file" in r.stderr and "Traceback" not in r.stderr


# ---------------------------------------------------------------------------------------------
# 4. Budgets
# ---------------------------------------------------------------------------------------------


def test_a_run_over_its_budget_fails_even_if_the_plugin_swallows_the_error(tmp_path: Path) -> None:
    _, res, man = _run_one(tmp_path, "overspend")
    budget = load_tasks(TOY_TASKS).get(TASK).profile(PROFILE).sim_steps
    assert man["status"] == "failed" and man["failed_in"] == "fit", man.get("error")
    assert man["error"].startswith("BudgetExceeded: the method spent ")
    assert f"over its budget of {budget} (the profile's sim_steps)" in man["error"]
    assert len(res.failed) == 1


def test_sim_steps_zero_means_no_simulation(tmp_path: Path) -> None:
    text = TOY_TASKS.read_text().replace("smoke: {horizon: 40,  seeds: 1, sim_steps: 160,",
                                         "smoke: {horizon: 40,  seeds: 1, sim_steps: 0,", 1)
    assert "sim_steps: 0," in text
    tasks = tmp_path / "tasks.yaml"
    tasks.write_text(text)
    plugins = discover(extra=[str(_plugin(tmp_path / "plugins", "peek"))])
    runs, _ = plan(load_tasks(tasks), plugins, profile=PROFILE, tasks=[TASK],
                   methods=["Test-Misbehaving"], results=tmp_path / "results")
    sweep(runs, jobs=1)
    man = read_manifest(Path(runs[0].spec.run_dir))
    assert man["status"] == "failed" and man["failed_in"] == "fit"
    assert man["error"] == ("BudgetExceeded: the method spent 4 training simulator steps and "
                            "the profile's sim_steps is 0: no training simulation")


def test_a_horizon_far_past_the_flow_is_skipped_with_the_reason(tmp_path: Path) -> None:
    from benchmark.tasks import DEFAULT_TASKS_PATH

    text = DEFAULT_TASKS_PATH.read_text()
    old = "      paper: {horizon: 240, sim_steps: 60000, wall_time: 3600}\n"
    assert old in text, "tasks.yaml layout drifted; update this test"
    tasks = tmp_path / "tasks.yaml"
    tasks.write_text(text.replace(old, "      paper: {horizon: 20000, sim_steps: 60000, "
                                       "wall_time: 3600}\n", 1))
    runs, skipped = plan(load_tasks(tasks), discover(), profile="paper",
                         tasks=["tiny/trajectory-v0"], methods=["Expert"],
                         results=tmp_path / "results")
    assert runs == [] and len(skipped) == 1
    assert skipped[0].reason == ("the paper horizon 20000 s is more than 7200 s past the last "
                                 "departure of tiny's flow (237 s): the network would be empty; "
                                 "shorten it in tasks.yaml")


def test_a_budget_that_buys_no_calibration_trial_is_refused() -> None:
    from types import SimpleNamespace

    from benchmark.learners.cfm import n_trials

    with pytest.raises(PluginError, match="does not pay for one calibration trial of 40 steps"):
        n_trials(SimpleNamespace(budget=0, horizon_steps=40), None)
    assert n_trials(SimpleNamespace(budget=40, horizon_steps=40), None) == 2
    assert n_trials(SimpleNamespace(budget=400, horizon_steps=40), None) == 10


def test_horizon_is_bounded(tmp_path: Path) -> None:
    from benchmark.tasks import TaskConfigError

    text = TOY_TASKS.read_text().replace("smoke: {horizon: 40,", "smoke: {horizon: 1000000000,", 1)
    bad = tmp_path / "tasks.yaml"
    bad.write_text(text)
    with pytest.raises(TaskConfigError, match=r"horizon 1e\+09 s is longer than 86400 s"):
        load_tasks(bad)


# ---------------------------------------------------------------------------------------------
# 5. Every failure recorded, in its own words
# ---------------------------------------------------------------------------------------------


def test_memory_error_is_recorded_as_such(tmp_path: Path) -> None:
    _, _, man = _run_one(tmp_path, "memory")
    assert man["status"] == "failed" and man["failed_in"] == "fit"
    assert man["error"].startswith("MemoryError: out of memory in fit (test plugin holding 190 MiB)")
    assert "MemoryError" in man["traceback"] and "misbehaving" in man["traceback"]


@pytest.mark.parametrize("actions, message", [
    (None, "policy returned None instead of 2 speeds"),
    (["fast", "slow"], "policy returned a list that is not an array of numbers"),
    (object(), "policy returned a object that is not an array of numbers"),
    ([np.nan, 1.0], "policy returned a non-finite action nan for vehicle 'a'"),
])
def test_bad_actions_have_their_own_messages(actions, message: str) -> None:
    with pytest.raises(ActionError) as err:
        check_actions(actions, ["a", "b"], 10.0)
    assert str(err.value).startswith(message), str(err.value)


def test_a_none_action_fails_the_run_with_its_message(tmp_path: Path) -> None:
    _, _, man = _run_one(tmp_path, "none_action")
    assert man["status"] == "failed" and man["failed_in"] == "evaluate"
    assert "ActionError: policy returned None instead of" in man["error"]


HASH_SCRIPT = textwrap.dedent("""
    import sys
    from benchmark.plugins import discover
    from benchmark.run.plan import plan
    from benchmark.tasks import load_tasks
    plugins = discover(extra=[sys.argv[1]])
    runs, _ = plan(load_tasks(sys.argv[2]), plugins, profile="smoke", tasks=["toy/trajectory-v1"],
                   methods=["Test-Misbehaving"], results=sys.argv[3])
    print(runs[0].spec.config_hash)
""")


def test_unordered_parameters_hash_the_same_in_every_process(tmp_path: Path) -> None:
    path = _plugin(tmp_path)
    hashes = set()
    for seed in ("0", "1", "2", "12345"):
        env = {**os.environ, "PYTHONHASHSEED": seed}
        out = subprocess.run([sys.executable, "-c", HASH_SCRIPT, str(path), str(TOY_TASKS),
                              str(tmp_path / "r")], cwd=REPO, env=env, capture_output=True,
                             text=True, check=True).stdout.strip()
        hashes.add(out)
    assert len(hashes) == 1, hashes
    assert canonical({"s": frozenset({3, 1, 2}), "t": (1, 2)}) == {"s": [1, 2, 3], "t": [1, 2]}
    with pytest.raises(PluginError, match=r"params.p is a object, which has no canonical form"):
        canonical({"p": object()})


# ---------------------------------------------------------------------------------------------
# 6. What a plugin leaves behind
# ---------------------------------------------------------------------------------------------


def test_chdir_in_fit_with_relative_results_keeps_the_record_in_place(tmp_path: Path) -> None:
    plugin = _plugin(tmp_path / "plugins", "chdir")
    r = cli("--tasks-file", str(TOY_TASKS), "run", "--profile", PROFILE, "--tasks", TASK,
            "--methods", "Test-Misbehaving", "--plugin", str(plugin), "--results", "rel",
            cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    man = read_manifest(tmp_path / "rel" / PROFILE / slug(TASK) / "Test-Misbehaving" / "rep0")
    assert man is not None and man["status"] == "failed"
    assert man["error"] == "RuntimeError: failed after chdir (test plugin)"
    assert not Path("/rel").exists()


def _state(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[-1].split()[0]
    except OSError:
        return "gone"


def test_no_child_process_outlives_its_run(tmp_path: Path) -> None:
    run, _, man = _run_one(tmp_path, "child")
    assert man["status"] == "finished", man.get("error")
    pid = int((Path(run.spec.run_dir) / "artifacts" / "child.pid").read_text())
    deadline = time.monotonic() + 60  # the kill is sent at the run's end; reaping may lag
    while _state(pid) not in ("gone", "Z") and time.monotonic() < deadline:
        time.sleep(0.2)
    assert _state(pid) in ("gone", "Z"), f"child {pid} still {_state(pid)}"


def test_a_leftover_thread_does_not_hold_the_worker(tmp_path: Path) -> None:
    path = _plugin(tmp_path / "plugins", "thread")
    runs, _ = plan(load_tasks(TOY_TASKS), discover(extra=[str(path)]), profile=PROFILE,
                   tasks=[TASK], methods=["Test-Misbehaving"], results=tmp_path / "results")
    with LocalBackend(1) as backend:
        backend.submit(runs[0].spec)
        (outcome,) = backend.wait()
    assert outcome.manifest is not None and outcome.manifest["status"] == "finished"
    # Exited by itself with 0: a worker held by the thread would have been killed (-9)
    # after the backend's 30 s join.
    assert outcome.exitcode == 0


HOLDER = textwrap.dedent("""
    import sys, time
    from pathlib import Path
    from benchmark.run.store import take_lock
    lock = take_lock(Path(sys.argv[1]))
    print("held", flush=True)
    time.sleep(600)
""")


def _stopped_holder(run_dir: Path) -> subprocess.Popen[str]:
    proc = subprocess.Popen([sys.executable, "-c", HOLDER, str(run_dir)], cwd=REPO,
                            stdout=subprocess.PIPE, text=True)
    assert proc.stdout is not None and proc.stdout.readline().strip() == "held"
    os.kill(proc.pid, signal.SIGSTOP)
    return proc


def _end(proc: subprocess.Popen[str]) -> None:
    proc.kill()
    proc.wait()
    if proc.stdout is not None:
        proc.stdout.close()


def test_a_stopped_lock_holder_does_not_block_for_ever(tmp_path: Path) -> None:
    path = _plugin(tmp_path / "plugins")
    plugins = discover(extra=[str(path)])
    runs, _ = plan(load_tasks(TOY_TASKS), plugins, profile=PROFILE, tasks=[TASK],
                   methods=["Test-Misbehaving"], results=tmp_path / "results")
    rdir = Path(runs[0].spec.run_dir)
    holder = _stopped_holder(rdir)
    try:
        res = sweep(runs, jobs=1, poll=0.1, stopped_timeout=1.0)
        ((rid, why),) = res.failed
        assert rid == runs[0].spec.run_id and res.not_started == [rid]
        assert f"locked by pid {holder.pid}" in why and "stopped for" in why
        assert f"kill -CONT {holder.pid}" in why
    finally:
        _end(holder)
    # A run its stopped holder had already finished is taken as it is, without waiting.
    done = sweep(runs, jobs=1)
    assert done.finished == [runs[0].spec.run_id]
    holder = _stopped_holder(rdir)
    try:
        # ``runs`` was planned before the run finished ("todo"): its lock is held by a
        # stopped runner, but the intact finished result is there, so it is taken at once.
        assert runs[0].state == "todo"
        res = sweep(runs, jobs=1, poll=0.1, stopped_timeout=3600)
        assert res.by_other == [runs[0].spec.run_id] and not res.failed
    finally:
        _end(holder)


def test_results_that_cannot_hold_runs_are_an_error(tmp_path: Path) -> None:
    plugin = _plugin(tmp_path / "plugins")
    common = ["--tasks-file", str(TOY_TASKS), "run", "--profile", PROFILE, "--tasks", TASK,
              "--methods", "Test-Misbehaving", "--plugin", str(plugin)]
    afile = tmp_path / "afile"
    afile.write_text("x")
    r = cli(*common, "--results", str(afile))
    assert r.returncode == 2 and "is a file, not a folder" in r.stderr
    # Every run failing to start (here: its lock file cannot be created) exits non-zero.
    results = tmp_path / "results"
    lock = results / PROFILE / slug(TASK) / "Test-Misbehaving" / ".rep0.lock"
    lock.mkdir(parents=True)
    r = cli(*common, "--results", str(results))
    assert r.returncode == 1, r.stdout + r.stderr
    assert "cannot create the run's lock file" in r.stdout
    assert "none of the 1 run(s) could start" in r.stderr


def test_figure_labels_are_text_not_mathtext(tmp_path: Path) -> None:
    from benchmark.figures.plots import new_figure, save_svg, style

    with style():
        fig = new_figure(3, 2)
        ax = fig.add_subplot()
        ax.plot([0, 1], [0, 1], label="$\\nosuchcmd{x}$")
        ax.legend()
        ax.set_title("$\\nosuchcmd{x}$")
    out = save_svg(fig, tmp_path / "f.svg")
    assert out.stat().st_size > 0


def test_take_lock_note_names_the_holder(tmp_path: Path) -> None:
    lock = take_lock(tmp_path / "rep0")
    try:
        note = (tmp_path / ".rep0.lock").read_text()
        assert note.startswith(f"pid {os.getpid()} on ")
    finally:
        lock.close()
    assert json.dumps(canonical({"a": [1, 2]})) == json.dumps({"a": [1, 2]})
