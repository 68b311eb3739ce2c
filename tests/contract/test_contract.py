"""The method-plugin contract, checked for EVERY discovered plugin.

The suite is parametrised over ``benchmark.plugins.discover()`` at collection time, so a new
file in ``methods/`` is tested with no other change. For each plugin:

* it is available (an unavailable plugin makes a failing test that shows its import error);
* its class attributes are valid: name, description, known protocols, ``Params`` a dataclass
  whose every field is documented, valid smoke overrides;
* a smoke run (``benchmark.run.worker.execute`` on a planned RunSpec, into ``tmp_path``) finishes,
  on two tasks: ``toy/trajectory-v0`` of the pure-numpy toy simulation (``tests/toy_tasks.yaml``,
  :mod:`benchmark.env.toy`: no SUMO, seconds; what ``nox -s quick`` checks) and SUMO's
  ``tiny/trajectory-v0`` (marked ``sumo``);
* its policy's actions on real observations lie in ``[0, v_max]`` (a SpeedPolicy), or it is
  a SumoModel;
* the same RunSpec executed twice gives identical metrics.

Then "adding a method is one new file" (a plugin written into a temporary methods folder is
discovered and run) and broken plugins (listed as unavailable with their error, never
breaking discovery or ``python -m benchmark list``).
"""

from __future__ import annotations

import ast
import dataclasses
import hashlib
import inspect
import json
import math
import shutil
import subprocess
import sys
import textwrap
import typing
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest
from helpers import REPO, TEST_PLUGINS, TOY_TASKS

from benchmark.api import FitContext, Method, SpeedPolicy, SumoModel
from benchmark.plugins import (
    PluginInfo,
    _file_hash,
    discover,
    plugin_dependencies,
    validate_class,
)
from benchmark.protocols import protocol_names
from benchmark.run.plan import plan
from benchmark.run.spec import RunSpec
from benchmark.run.sweep import sweep
from benchmark.run.worker import execute
from benchmark.tasks import load_tasks

TASK = "tiny/trajectory-v0"
#: The toy simulation's tasks (a test double of the SUMO environment; not in tasks.yaml).
#: Where the smoke-run checks run: ``toy`` (no SUMO) and ``tiny`` (SUMO): (task id, tasks file).
#: A plugin that declines the first task (``Method.unsupported``, e.g. one that needs a
#: heterogeneous expert) is checked on the next one it supports; one that supports none fails.
CONTRACT_TASKS: dict[str, tuple[tuple[str, Path | None], ...]] = {
    "toy": (("toy/trajectory-v0", TOY_TASKS), ("toy/idm-hetero-v0", TOY_TASKS)),
    "tiny": ((TASK, None), ("tiny/idm-hetero-v0", TOY_TASKS)),
}
#: ``where`` parameter of the smoke-run checks; only the SUMO task needs SUMO.
ON_TASK = [pytest.param("toy", id="toy"),
           pytest.param("tiny", id="tiny", marks=pytest.mark.sumo)]
PROFILE = "smoke"
KNOWN_PROTOCOLS = set(protocol_names())
#: Evaluation bookkeeping, not a result: it differs between otherwise identical runs.
NONDETERMINISTIC_METRICS = {"wall_time"}

# Collected once: every plugin of methods/ (available or not) becomes a test case.
PLUGINS: dict[str, PluginInfo] = discover()
PLUGIN_NAMES = sorted(PLUGINS)


def _available(name: str) -> PluginInfo:
    info = PLUGINS[name]
    if not info.available:
        pytest.skip(f"{name} is unavailable (see test_plugin_is_available[{name}])")
    return info


def _spec(name: str, results: Path, where: str = "tiny") -> RunSpec:
    """The smoke RunSpec of ``name`` on the ``where`` task (:data:`CONTRACT_TASKS`), planned as
    the runner plans it."""
    info = _available(name)
    if "trajectory" not in info.cls.protocols:
        pytest.skip(f"{name} does not take part in the trajectory protocol")
    declined = []
    for task_id, tasks_path in CONTRACT_TASKS[where]:
        runs, skipped = plan(load_tasks(tasks_path), PLUGINS, profile=PROFILE,
                             tasks=[task_id], methods=[name], results=results)
        if runs:
            assert len(runs) == 1, (runs, skipped)
            return runs[0].spec
        declined += skipped
    raise AssertionError(f"{name} declines every contract task of {where!r}: {declined}")


def _metric_frame(run_dir: Path) -> pd.DataFrame:
    df = pd.read_parquet(Path(run_dir) / "metrics.parquet")
    df = df[~df["metric"].isin(NONDETERMINISTIC_METRICS)]
    return df.sort_values("metric").reset_index(drop=True)


@pytest.fixture(scope="module", autouse=True)
def _restore_process_state(restore_process_state: None) -> None:
    """execute() runs in this process here: undo its process-wide settings afterwards
    (tests/conftest.py)."""


@pytest.fixture(scope="module")
def smoke_runs(tmp_path_factory: pytest.TempPathFactory) -> Any:
    """``get(name, k, where)``: manifest and folder of the k-th execution (0 or 1) of the
    plugin's smoke RunSpec on the ``where`` task; each is executed once per session, into its
    own results root."""
    root = tmp_path_factory.mktemp("contract")
    done: dict[tuple[str, int, str], tuple[dict[str, Any], Path]] = {}

    def get(name: str, k: int = 0, where: str = "tiny") -> tuple[dict[str, Any], Path]:
        if (name, k, where) not in done:
            spec = _spec(name, root / f"exec{k}", where)
            done[(name, k, where)] = (execute(spec), Path(spec.run_dir))
        return done[(name, k, where)]

    return get


# ---------------------------------------------------------------------------------------------
# Static contract
# ---------------------------------------------------------------------------------------------


def test_discovery_finds_the_repository_methods() -> None:
    assert {"Expert", "CFM-default", "Template-Headway"} <= set(PLUGINS)
    sources = {Path(p.source).name for p in PLUGINS.values()}
    assert not any(s.startswith("_") for s in sources), "private modules must not be plugins"


@pytest.mark.parametrize("name", PLUGIN_NAMES)
def test_plugin_is_available(name: str) -> None:
    info = PLUGINS[name]
    if not info.available:
        pytest.fail(f"plugin {info.source} is unavailable:\n{info.error}", pytrace=False)
    assert info.cls is not None and issubclass(info.cls, Method)
    deps = plugin_dependencies(Path(info.source))
    assert deps[0] == Path(info.source).resolve()
    if len(deps) == 1:  # no shared private module: the plain sha256 of the file
        assert info.file_hash == hashlib.sha256(Path(info.source).read_bytes()).hexdigest()
    else:
        assert info.file_hash != hashlib.sha256(Path(info.source).read_bytes()).hexdigest()


def test_plugin_hash_covers_the_project_modules_it_imports(tmp_path: Path) -> None:
    """Editing shared learner code (benchmark/learners/ps_trpo.py...) invalidates its users'
    runs: a plugin's hash covers every project module it imports, transitively, and none
    it does not."""
    plugin = tmp_path / "uses_learned.py"
    plugin.write_text("from benchmark.learners.learned import fit_bc  # noqa\n")
    names = {q.relative_to(REPO).as_posix() for q in plugin_dependencies(plugin)[1:]}
    assert {"benchmark/learners/learned.py", "benchmark/learners/nets.py",
            "benchmark/learners/action.py"} <= names  # nets and action: transitive
    assert not any(n.startswith(("benchmark/report", "benchmark/figures", "methods/"))
                   for n in names)
    h0 = _file_hash(plugin)
    assert _file_hash(plugin) == h0
    plugin.write_text("from benchmark.learners.learned import fit_bc  # noqa\nX = 1\n")
    assert _file_hash(plugin) != h0
    alone = tmp_path / "alone.py"
    alone.write_text("import numpy\n")
    assert _file_hash(alone) == hashlib.sha256(alone.read_bytes()).hexdigest()


def test_plugins_import_no_other_plugin_and_the_harness_no_plugin() -> None:
    """The plugin boundary (issue #21): a plugin imports only ``benchmark`` code, never
    another plugin; no harness module imports ``methods/`` at all."""
    from benchmark.versioning import direct_imports

    methods = (REPO / "methods").resolve()
    for source in sorted(methods.glob("*.py")):
        others = [q.name for q in direct_imports(source.resolve())
                  if q.is_relative_to(methods) and q.name != "__init__.py"]
        assert not others, f"{source.name} imports other plugin files {others}"
    for module in sorted((REPO / "benchmark").rglob("*.py")):
        bad = [q for q in direct_imports(module.resolve()) if q.is_relative_to(methods)]
        assert not bad, f"{module.relative_to(REPO)} imports {bad}"


@pytest.mark.parametrize("name", PLUGIN_NAMES)
def test_class_attributes(name: str) -> None:
    cls = _available(name).cls
    validate_class(cls)
    assert isinstance(cls.name, str) and cls.name.strip() == cls.name and cls.name == name
    assert isinstance(cls.description, str) and cls.description.strip(), \
        f"{name}: 'description' must be a non-empty sentence"
    assert isinstance(cls.cite, str) and isinstance(cls.notes, str)
    if cls.cite.strip():
        assert cls.cite.strip().startswith("@"), f"{name}: 'cite' must be BibTeX or empty"
    assert isinstance(cls.protocols, tuple | list) and cls.protocols, \
        f"{name}: 'protocols' must list at least one protocol"
    unknown = set(cls.protocols) - KNOWN_PROTOCOLS
    assert not unknown, f"{name}: unknown protocols {sorted(unknown)}; known {sorted(KNOWN_PROTOCOLS)}"
    assert isinstance(cls.reference, bool) and isinstance(cls.listed, bool)
    for attr in ("fit", "policy"):
        assert getattr(cls, attr) is not getattr(Method, attr), f"{name}: must implement {attr}()"


def test_profile_params_and_hooks_are_declared_on_the_api() -> None:
    """Parameter overrides per profile, and the optional hooks, are part of benchmark.api."""
    from benchmark.api import PluginError

    class Probe(Method):
        name = "Probe"
        description = "A test plugin."

        @dataclasses.dataclass
        class Params:
            a: int = 1
            """A."""
            b: int = 2
            """B."""

        smoke = {"a": 0}
        profile_params = {"smoke": {"b": 3}, "ci": {"b": 5}}

        def fit(self, ctx: FitContext) -> None: ...

    validate_class(Probe)
    assert dataclasses.asdict(Probe.make_params(profile="smoke")) == {"a": 0, "b": 3}
    assert dataclasses.asdict(Probe.make_params(profile="ci")) == {"a": 1, "b": 5}
    assert dataclasses.asdict(Probe.make_params(profile="paper")) == {"a": 1, "b": 2}
    assert not Probe.learns_reward() and Probe().warm_start() is None
    assert Probe.role == "method" and Probe.order == 100 and Probe.color == ""
    Probe.profile_params = {"cj": {"b": 1}}
    with pytest.raises(PluginError, match="unknown profiles \\['cj'\\]"):
        validate_class(Probe)
    Probe.profile_params = {"ci": {"bb": 1}}
    with pytest.raises(PluginError, match="unknown parameter 'bb'; did you mean 'b'"):
        validate_class(Probe)
    Probe.profile_params = {}
    Probe.role = "oracle"
    with pytest.raises(PluginError, match="'role' must be one of method, expert, reference"):
        validate_class(Probe)
    # The repository's reward learners declare the hook; the reference rows do not.
    assert PLUGINS["PS-AIRL"].cls.learns_reward() and PLUGINS["DeepIRL"].cls.learns_reward()
    assert not PLUGINS["Const-Vmax"].cls.learns_reward()
    assert PLUGINS["Expert"].cls.role == "expert"


def _field_docs(params: type) -> tuple[str, set[str]]:
    """(class docstring, names of fields followed by an attribute docstring) from the source;
    a field documented in a dataclass base (a variant plugin's Params subclass) counts."""
    documented: set[str] = set()
    doc = ""
    for klass in params.__mro__:
        if not dataclasses.is_dataclass(klass):
            continue
        tree = ast.parse(textwrap.dedent(inspect.getsource(klass)))
        node = next(n for n in tree.body if isinstance(n, ast.ClassDef))
        for prev, nxt in zip(node.body, node.body[1:], strict=False):
            if (isinstance(prev, ast.AnnAssign) and isinstance(prev.target, ast.Name)
                    and isinstance(nxt, ast.Expr) and isinstance(nxt.value, ast.Constant)
                    and isinstance(nxt.value.value, str) and nxt.value.value.strip()):
                documented.add(prev.target.id)
        if klass is params:
            doc = ast.get_docstring(node) or ""
    return doc, documented


@pytest.mark.parametrize("name", PLUGIN_NAMES)
def test_params_is_a_documented_dataclass(name: str) -> None:
    cls = _available(name).cls
    assert dataclasses.is_dataclass(cls.Params) and isinstance(cls.Params, type)
    fields = [f.name for f in dataclasses.fields(cls.Params)]
    doc, documented = _field_docs(cls.Params)
    if not fields:
        assert doc.strip(), f"{name}: Params without fields needs a docstring (\"No parameters.\")"
        return
    undocumented = [f for f in fields if f not in documented and f not in doc]
    assert not undocumented, (
        f"{name}: Params fields {undocumented} have no documentation: add a docstring line "
        f"under each field, or describe them in the Params docstring")
    cls.Params()  # every field has a default
    for f in dataclasses.fields(cls.Params):
        assert f.default is not dataclasses.MISSING or f.default_factory is not dataclasses.MISSING


@pytest.mark.parametrize("name", PLUGIN_NAMES)
def test_smoke_overrides_are_valid(name: str) -> None:
    cls = _available(name).cls
    assert isinstance(cls.smoke, dict)
    fields = {f.name: f for f in dataclasses.fields(cls.Params)}
    unknown = set(cls.smoke) - set(fields)
    assert not unknown, f"{name}: smoke overrides name unknown parameters {sorted(unknown)}"
    smoke = cls.make_params(profile=PROFILE)
    default = cls.make_params(profile="ci")
    assert dataclasses.asdict(default) == dataclasses.asdict(
        cls.Params(**cls.profile_params.get("ci", {})))
    try:
        hints = typing.get_type_hints(cls.Params)
    except Exception:  # unresolvable annotations: fall back to the defaults' types
        hints = {}
    for key, value in cls.smoke.items():
        assert getattr(smoke, key) == value
        base = getattr(default, key)
        expected = hints.get(key, type(base) if base is not None else None)
        if value is None or expected not in (bool, int, float, str):
            continue
        ok = {bool: isinstance(value, bool),
              int: isinstance(value, int) and not isinstance(value, bool),
              float: isinstance(value, int | float) and not isinstance(value, bool),
              str: isinstance(value, str)}[expected]
        assert ok, (f"{name}: smoke override {key}={value!r} ({type(value).__name__}) does not "
                    f"match the parameter's type {expected.__name__}")
    # Parameters must survive the runner's round trip through the manifest (JSON).
    json.dumps(dataclasses.asdict(smoke))


# ---------------------------------------------------------------------------------------------
# Smoke run, actions, determinism (on the toy simulation, and on real SUMO)
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("where", ON_TASK)
@pytest.mark.parametrize("name", PLUGIN_NAMES)
def test_smoke_run_finishes(name: str, where: str, smoke_runs: Any) -> None:
    man, run_dir = smoke_runs(name, 0, where)
    assert man["status"] == "finished", f"{name}: {man.get('error')}\n{man.get('traceback', '')}"
    stored = (run_dir / "manifest.json").read_text()
    assert '"status": "finished"' in stored
    for key in ("rmse_position", "rmse_speed"):
        value = man["metrics"][key]
        assert math.isfinite(value) and value >= 0.0, (key, value)
    assert man["sim_steps_eval"] > 0
    assert (run_dir / "trajectory.npz").is_file()


@pytest.mark.parametrize("where", ON_TASK)
@pytest.mark.parametrize("name", PLUGIN_NAMES)
def test_smoke_run_respects_sim_steps_budget(name: str, where: str, smoke_runs: Any) -> None:
    man, _ = smoke_runs(name, 0, where)
    assert man["status"] == "finished", man.get("error")
    budget = man["resolved_profile"]["sim_steps"]
    assert 0 <= man["sim_steps_train"] <= budget, \
        f"{name} spent {man['sim_steps_train']} training steps, budget {budget}"


def _fit(name: str, workdir: Path, where: str = "tiny") -> tuple[Any, Any, Any]:
    """Fit the plugin on the ``where`` task at the smoke profile with a FitContext built as
    execute() does; return (policy, task, scenario)."""
    from benchmark.env.make import build
    from benchmark.experts import demonstrations_for, task_route_file

    info = _available(name)
    spec = _spec(name, workdir / "results", where)
    task_id = spec.task_id
    tasks_path = next(path for tid, path in CONTRACT_TASKS[where] if tid == task_id)
    task = load_tasks(tasks_path).get(task_id)
    prof = task.profile(PROFILE)
    scenario = build(task.dataset)
    demos = demonstrations_for(task, prof.horizon, spec.seeds["demo"], scenario=scenario)
    art = workdir / "artifacts"
    art.mkdir(parents=True)
    ctx = FitContext(task=task, profile_name=PROFILE, profile=prof, scenario=scenario,
                     demos=demos, expert_route_file=task_route_file(task, scenario),
                     seed=spec.seeds["train"], workdir=art, n_workers=1)
    method = info.cls(info.cls.Params(**spec.params))
    method.fit(ctx)
    method.save(art)
    return method.policy(), task, (scenario, demos)


def _check_speeds(name: str, a: Any, ids: list[str], v_max: float, where: str) -> np.ndarray:
    arr = np.asarray(a, dtype=np.float64)
    assert arr.shape == (len(ids),), f"{name} {where}: {arr.shape} actions for {len(ids)} vehicles"
    assert np.isfinite(arr).all(), f"{name} {where}: non-finite actions {arr[~np.isfinite(arr)]}"
    lo, hi = float(arr.min(initial=0.0)), float(arr.max(initial=0.0))
    assert lo >= -1e-6 and hi <= v_max + 1e-6, \
        f"{name} {where}: actions in [{lo:.4g}, {hi:.4g}], outside [0, {v_max:.4g}]"
    return np.clip(arr, 0.0, v_max)


@pytest.mark.parametrize("where", ON_TASK)
@pytest.mark.parametrize("name", PLUGIN_NAMES)
def test_policy_actions_in_action_space(name: str, where: str, tmp_path: Path) -> None:
    from benchmark.env.make import make_sim
    from benchmark.experts import task_route_file

    pol, task, (scenario, demos) = _fit(name, tmp_path, where)
    if isinstance(pol, SumoModel):
        assert isinstance(pol.model, str) and pol.model
        assert all(isinstance(k, str) and isinstance(v, int | float | str)
                   for k, v in pol.params.items())
        assert pol.route_file is None or Path(pol.route_file).is_file()
        return
    assert isinstance(pol, SpeedPolicy), \
        f"{name}: policy() returned {type(pol)!r}, neither a SpeedPolicy nor a SumoModel"
    v_max = float(demos.meta["v_max"])
    # The demonstrations' observations, one batch per recorded step ...
    vids = demos.meta["vehicle_ids"]
    for t in np.unique(demos.t):
        rows = np.flatnonzero(demos.t == t)
        ids = [vids[i] for i in demos.vehicle[rows]]
        _check_speeds(name, pol.act(np.array(demos.obs[rows]), ids), ids, v_max, f"demos t={t:g}")
    # ... and the policy's own closed-loop rollout on the evaluation scenario.
    sim = make_sim(scenario, seed=1234, horizon=task.profile(PROFILE).horizon,
                   step_length=task.step_length, accel=task.dynamics.accel,
                   decel=task.dynamics.decel, controlled=True,
                   route_file=task_route_file(task, scenario), record=False,
                   control=task.control)
    steps = acted = 0
    try:
        ids, obs = sim.reset()
        assert sim.action_high == pytest.approx(v_max)
        while not sim.done:
            a = _check_speeds(name, pol.act(obs, ids), ids, sim.action_high, f"step {steps}")
            acted += len(ids)
            b = sim.step(a)
            ids, obs = b.ids, b.obs
            steps += 1
    finally:
        sim.close()
    assert steps > 0 and acted > 0


@pytest.mark.parametrize("where", ON_TASK)
@pytest.mark.parametrize("name", PLUGIN_NAMES)
def test_same_seed_gives_identical_metrics(name: str, where: str, smoke_runs: Any) -> None:
    (m0, d0), (m1, d1) = smoke_runs(name, 0, where), smoke_runs(name, 1, where)
    assert m0["status"] == m1["status"] == "finished", (m0.get("error"), m1.get("error"))
    assert d0 != d1 and m0["config_hash"] == m1["config_hash"] and m0["seeds"] == m1["seeds"]
    f0, f1 = _metric_frame(d0), _metric_frame(d1)
    assert len(f0) > 0
    pd.testing.assert_frame_equal(f0, f1, check_exact=True)
    for key in ("sim_steps_train", "sim_steps_eval", "vehicle_steps_eval"):
        assert m0[key] == m1[key], key
    with np.load(d0 / "trajectory.npz") as z0, np.load(d1 / "trajectory.npz") as z1:
        assert sorted(z0.files) == sorted(z1.files)
        for k in z0.files:
            np.testing.assert_array_equal(z0[k], z1[k], err_msg=k)


# ---------------------------------------------------------------------------------------------
# Adding a method is one new file; broken plugins never break discovery
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("where", ON_TASK)
def test_adding_a_method_is_one_new_file(tmp_path: Path, where: str) -> None:
    methods_dir = tmp_path / "methods"
    methods_dir.mkdir()
    src = (TEST_PLUGINS / "headway_driver.py").read_text()
    assert "listed = False" in src
    new = methods_dir / "my_new_method.py"
    new.write_text(src.replace("listed = False", "listed = True"))
    # Private helper modules are never imported as plugins.
    (methods_dir / "_helper.py").write_text("raise RuntimeError('private modules are not plugins')\n")

    plugins = discover(methods_dir=methods_dir)
    assert list(plugins) == ["Test-Headway"]
    info = plugins["Test-Headway"]
    assert info.available, info.error
    assert info.source == str(new.resolve())
    # Its hash covers the file and the harness modules it imports (benchmark.api ...).
    assert info.file_hash == _file_hash(new)
    assert Path(new).resolve() in plugin_dependencies(new)
    assert "Test-Headway" not in PLUGINS  # nothing outside the folder knows about it

    # The default sweep (no --methods) includes it, and the runner runs and evaluates it.
    task_id, tasks_path = CONTRACT_TASKS[where][0]
    runs, skipped = plan(load_tasks(tasks_path), plugins, profile=PROFILE, tasks=[task_id],
                         methods=None, results=tmp_path / "results")
    assert [r.spec.method for r in runs] == ["Test-Headway"] and not skipped
    assert runs[0].state == "todo"
    res = sweep(runs, jobs=1)
    assert res.finished == [runs[0].spec.run_id], res.failed
    from benchmark.run.store import read_manifest

    man = read_manifest(Path(runs[0].spec.run_dir))
    assert man["status"] == "finished"
    assert man["plugin"] == {"source": info.source, "sha256": info.file_hash}
    assert man["params"] == {"headway": 2.5}  # the smoke override
    assert math.isfinite(man["metrics"]["rmse_position"])


BROKEN_SOURCES = {
    "missing_dependency": None,  # tests/plugins_for_tests/broken_import.py
    "raises_at_import": "raise RuntimeError('deliberately broken at import')\n",
    "syntax_error": "def oops(:\n",
    "two_classes": textwrap.dedent("""\
        from dataclasses import dataclass
        from benchmark.api import Method
        class A(Method):
            name = "Test-A"
        class B(Method):
            name = "Test-B"
        """),
}
BROKEN_MESSAGES = {
    "missing_dependency": "learnsim_no_such_dependency",
    "raises_at_import": "deliberately broken at import",
    "syntax_error": "SyntaxError",
    "two_classes": "expected exactly one Method subclass",
}


def _write_broken(folder: Path) -> list[Path]:
    paths = []
    for stem, text in BROKEN_SOURCES.items():
        p = folder / f"{stem}.py"
        if text is None:
            shutil.copy(TEST_PLUGINS / "broken_import.py", p)
        else:
            p.write_text(text)
        paths.append(p)
    return paths


def test_broken_plugins_are_listed_unavailable(tmp_path: Path) -> None:
    methods_dir = tmp_path / "methods"
    methods_dir.mkdir()
    _write_broken(methods_dir)
    shutil.copy(TEST_PLUGINS / "headway_driver.py", methods_dir / "zz_good.py")
    plugins = discover(methods_dir=methods_dir)
    assert plugins["Test-Headway"].available  # sorted after the broken ones: still loaded
    for stem, needle in BROKEN_MESSAGES.items():
        info = plugins[stem]
        assert not info.available and info.cls is None
        assert needle in info.error, (stem, info.error)
        assert info.source.endswith(f"{stem}.py")
        assert info.meta()["description"].startswith("unavailable:")
    # Extra plugin files beside the repository's methods: the repository's stay available.
    extra = discover(extra=[str(p) for p in sorted(methods_dir.glob("[!_]*.py"))])
    for name, info in PLUGINS.items():
        assert extra[name].available == info.available
    from benchmark.api import PluginError
    from benchmark.plugins import get_plugin

    with pytest.raises(PluginError, match="unavailable"):
        get_plugin("raises_at_import", plugins)


def test_cli_list_shows_broken_plugins_as_unavailable(tmp_path: Path) -> None:
    paths = _write_broken(tmp_path)
    cmd = [sys.executable, "-m", "benchmark", "list"]
    for p in paths:
        cmd += ["--plugin", str(p)]
    proc = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    out = proc.stdout
    assert "Traceback" not in proc.stderr
    lines = {stem: [ln for ln in out.splitlines() if ln.strip().startswith(stem)]
             for stem in BROKEN_SOURCES}
    for stem, found in lines.items():
        assert len(found) == 1 and "UNAVAILABLE" in found[0], (stem, out)
    assert "learnsim_no_such_dependency" in lines["missing_dependency"][0]
    for name, info in PLUGINS.items():  # the good plugins are still listed
        if info.available:
            assert any(ln.strip().startswith(name) and "UNAVAILABLE" not in ln
                       for ln in out.splitlines()), (name, out)
