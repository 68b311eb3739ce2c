"""The method plugin contract, and discovery of plugins by file path.

A method is one file in ``methods/`` with one subclass of :class:`Method`::

    class MyMethod(Method):
        name = "My-Method"                  # row label in every table
        description = "One sentence."
        cite = "@article{...}"              # BibTeX, or "" (reference rows)
        protocols = ("trajectory",)         # which protocols it takes part in

        @dataclass
        class Params:
            lr: float = 1e-3
            '''Learning rate of the policy.'''

        smoke = {"epochs": 1}               # Params overrides for the smoke profile

        def fit(self, ctx: FitContext) -> None: ...
        def policy(self) -> Policy: ...

Methods only learn; the harness evaluates (``benchmark.evaluate``): ``policy()`` returns
either a :class:`SpeedPolicy` (the harness lets it drive every vehicle of the evaluation run)
or a :class:`SumoModel` (SUMO's own car-following model with the returned parameters
drives). Discovery imports ``methods/[!_]*.py`` files and ``package.module:Class`` strings; a
plugin that fails to import is listed as unavailable with its error and never breaks listing.
"""

from __future__ import annotations

import dataclasses
import difflib
import hashlib
import importlib
import importlib.util
import inspect
import sys
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar, Protocol, runtime_checkable

import numpy as np

#: The repository's own methods folder.
METHODS_DIR = Path(__file__).resolve().parent.parent / "methods"


class PluginError(RuntimeError):
    """A plugin is unknown, invalid or broken; the message says which and why."""


# ---------------------------------------------------------------------------------------------
# What a method returns
# ---------------------------------------------------------------------------------------------


@runtime_checkable
class SpeedPolicy(Protocol):
    """A learned policy: next-step speeds for a batch of vehicles."""

    def act(self, obs: np.ndarray, ids: list[str]) -> np.ndarray:
        """Return ``[N]`` speeds (m/s) for ``obs`` ``[N, D]``; one batched call per step."""
        ...


@dataclass(frozen=True)
class SumoModel:
    """SUMO's own car-following model drives, with these vType attributes.

    Attributes:
        model: SUMO ``carFollowModel`` (e.g. "Krauss").
        params: vType attributes for every vehicle.
        per_vehicle: Optional per-vehicle overrides (vehicle id -> attributes).
        route_file: Use this route file as is (e.g. the expert's); overrides the above.
    """

    model: str
    params: dict[str, float] = field(default_factory=dict)
    per_vehicle: dict[str, dict[str, float]] | None = None
    route_file: Path | None = None


Policy = SpeedPolicy | SumoModel


# ---------------------------------------------------------------------------------------------
# What a method gets
# ---------------------------------------------------------------------------------------------


@dataclass
class FitContext:
    """Everything a method may use while it learns.

    Attributes:
        task: The task (``benchmark.tasks.Task``).
        profile_name: "smoke", "ci" or "paper".
        profile: The resolved budget (horizon, seeds, sim_steps, wall_time).
        scenario: The built scenario.
        demos: The expert demonstrations to learn from.
        expert_route_file: Route file of the expert's run (its vehicle types; learned policies
            are trained and evaluated on it so insertions match the demonstrations).
        seed: The training seed of this run (derived from base seed, task and repetition).
        workdir: Folder for the run's artifacts (saved reward networks, curves ...).
        n_workers: Processes the method may use for independent simulations.
        log: Record a diagnostics row (dict of numbers/strings) for this run.
        progress: Report progress as a fraction in [0, 1] (drives the progress bar).
        expert_policy: For tasks whose expert is a learned policy (reward-optimal): that
            policy (a ``methods._nets.BetaPolicy``), so the Expert row can drive with it.
    """

    task: Any
    profile_name: str
    profile: Any
    scenario: Any
    demos: Any
    expert_route_file: Path | None
    seed: int
    workdir: Path
    n_workers: int = 1
    log: Callable[[dict[str, Any]], None] = lambda row: None
    progress: Callable[[float], None] = lambda frac: None
    sim_steps_used: int = 0
    expert_policy: Any = None

    @property
    def rng(self) -> np.random.Generator:
        """A fresh generator seeded with the run's training seed."""
        return np.random.default_rng(self.seed)

    @property
    def budget(self) -> int:
        """Simulator steps this run may spend on training (the profile's ``sim_steps``)."""
        return int(self.profile.sim_steps)

    @property
    def base_route_file(self) -> Path:
        """The vehicles of this task (the scenario's flow, or an NGSIM task's recorded ones):
        what SUMO-model methods must write their vehicle types into."""
        from benchmark.evaluate import base_route_file

        return base_route_file(self.task, self.scenario)

    @property
    def horizon_steps(self) -> int:
        """Steps of one episode at the task's step length."""
        return int(round(self.profile.horizon / self.task.step_length))

    def charge(self, steps: int) -> None:
        """Count simulator steps spent (e.g. by trials run in worker processes)."""
        self.sim_steps_used += int(steps)

    def make_env(self, *, seed: int | None = None, horizon: float | None = None,
                 accel: float | None = None, decel: float | None = None,
                 reward_fn: Any = None, record: bool = False) -> Any:
        """A controlled :class:`~benchmark.env.core.TrafficSim` for training, on the task's
        scenario and dynamics, whose steps are charged to this run (the scenario's own
        simulation class: SUMO, or the toy test double)."""
        from benchmark.env.make import sim_class

        ctx = self
        base: Any = sim_class(self.scenario)

        class _Charged(base):  # type: ignore[misc, valid-type]
            def _advance(self) -> list[str]:  # type: ignore[override]
                ctx.sim_steps_used += 1
                return super()._advance()

        dyn = self.task.dynamics
        return _Charged(
            self.scenario, seed=self.seed if seed is None else seed,
            horizon=self.profile.horizon if horizon is None else horizon,
            step_length=self.task.step_length,
            accel=dyn.accel if accel is None else accel,
            decel=dyn.decel if decel is None else decel,
            controlled=True, route_file=self.expert_route_file, record=record,
            reward_fn=reward_fn, control=self.task.control,
        )

    def trajectory_rmse(self, traj: dict[str, np.ndarray]) -> dict[str, float]:
        """The harness's RMSE of a trajectory against the demonstrations."""
        from benchmark.metrics import trajectory_rmse

        return trajectory_rmse(self.demos.trajectory(), traj, horizon=self.profile.horizon,
                               step_length=self.task.step_length,
                               n_vehicles=len(self.demos.meta["vehicle_ids"]))


# ---------------------------------------------------------------------------------------------
# The base class
# ---------------------------------------------------------------------------------------------


class Method:
    """Base class of every method plugin (see the module docstring for the contract)."""

    name: ClassVar[str] = ""
    description: ClassVar[str] = ""
    cite: ClassVar[str] = ""
    notes: ClassVar[str] = ""
    protocols: ClassVar[tuple[str, ...]] = ("trajectory",)
    #: Reference rows (Expert, uncalibrated model) are shown apart and never "best".
    reference: ClassVar[bool] = False
    #: Params overrides applied for the smoke profile (tests must run in seconds).
    smoke: ClassVar[dict[str, Any]] = {}
    #: False keeps a plugin (e.g. the template) out of default sweeps; it is still tested.
    listed: ClassVar[bool] = True

    @dataclass
    class Params:
        """No parameters."""

    def __init__(self, params: Any = None) -> None:
        self.params = params if params is not None else self.Params()

    def fit(self, ctx: FitContext) -> None:
        """Learn from ``ctx.demos`` (and simulations from ``ctx.make_env``)."""
        raise NotImplementedError

    def policy(self) -> Policy:
        """Return the learned policy (called after :meth:`fit`)."""
        raise NotImplementedError

    def save(self, folder: Path) -> None:
        """Save what was learned (optional; called after fit, into the run's artifacts)."""

    @classmethod
    def make_params(cls, overrides: dict[str, Any] | None = None, *, profile: str = "") -> Any:
        """Build ``Params`` from defaults, smoke overrides (for ``profile == "smoke"``), then
        ``overrides``; unknown names are errors with a suggestion."""
        merged: dict[str, Any] = {}
        if profile == "smoke":
            merged.update(cls.smoke)
        merged.update(overrides or {})
        names = [f.name for f in dataclasses.fields(cls.Params)]
        for k in merged:
            if k not in names:
                close = difflib.get_close_matches(k, names, n=1)
                hint = f"; did you mean {close[0]!r}?" if close else ""
                raise PluginError(f"method {cls.name!r}: unknown parameter {k!r}{hint} "
                                  f"Parameters: {', '.join(names) or '(none)'}.")
        return cls.Params(**merged)


# ---------------------------------------------------------------------------------------------
# Discovery
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class PluginInfo:
    """A discovered plugin (available or not).

    Attributes:
        name: The method's ``name`` (or the file stem if it failed to import).
        source: File path or ``module:Class`` string.
        cls: The class, or None if unavailable.
        error: Why it is unavailable ("" if available).
        file_hash: sha256 of the plugin file and the ``methods`` modules it imports
            (part of every run's cache key; see :func:`_file_hash`).
    """

    name: str
    source: str
    cls: type[Method] | None
    error: str = ""
    file_hash: str = ""

    @property
    def available(self) -> bool:
        """True if the plugin imported and passed validation."""
        return self.cls is not None

    def meta(self) -> dict[str, Any]:
        """Description, citation, parameters and flags for reports."""
        if self.cls is None:
            return {"description": f"unavailable: {self.error}", "cite": "", "notes": "",
                    "params": {}, "reference": False, "protocols": []}
        return {"description": self.cls.description, "cite": self.cls.cite,
                "notes": self.cls.notes, "reference": self.cls.reference,
                "listed": self.cls.listed,
                "protocols": list(self.cls.protocols),
                "params": dataclasses.asdict(self.cls.Params())}


def _sibling_imports(path: Path) -> list[Path]:
    """Modules of the plugin's own folder that ``path`` imports as ``methods.<name>``.

    Found by reading the source (``ast``), not by importing it, so a broken plugin still
    gets a hash. Only the ``methods`` package is followed: the harness has its own code hash
    (:mod:`benchmark.versioning`) and third-party packages are recorded by version.
    """
    import ast

    try:
        tree = ast.parse(path.read_bytes())
    except (SyntaxError, ValueError):
        return []
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module:
            parts = node.module.split(".")
            if node.level == 0 and parts[0] == "methods":
                if len(parts) > 1:
                    names.add(parts[1])
                else:  # from methods import _ps_trpo
                    names.update(a.name for a in node.names)
            elif node.level == 1:  # from ._nets import mlp
                names.add(parts[0])
        elif isinstance(node, ast.Import):
            for a in node.names:
                parts = a.name.split(".")
                if parts[0] == "methods" and len(parts) > 1:
                    names.add(parts[1])
    out = [path.parent / f"{n}.py" for n in sorted(names)]
    return [q for q in out if q.is_file() and q.resolve() != path.resolve()]


def plugin_dependencies(path: Path) -> list[Path]:
    """The plugin file and every ``methods`` module it imports, transitively, in a fixed order."""
    path = Path(path).resolve()
    seen: dict[Path, None] = {path: None}
    todo = [path]
    while todo:
        for dep in _sibling_imports(todo.pop()):
            dep = dep.resolve()
            if dep not in seen:
                seen[dep] = None
                todo.append(dep)
    return [path] + sorted(p for p in seen if p != path)


def _file_hash(path: Path) -> str:
    """sha256 of a plugin's code: its file, plus the private modules it shares (``_ps_trpo``...).

    Editing ``methods/_ps_trpo.py`` must invalidate the stored runs of every learner that
    uses it, though their plugin files did not change. A plugin without such imports hashes
    to the plain sha256 of its file.
    """
    deps = plugin_dependencies(path)
    if len(deps) == 1:
        return hashlib.sha256(deps[0].read_bytes()).hexdigest()
    h = hashlib.sha256()
    for dep in deps:
        h.update(dep.name.encode() + b"\0" + hashlib.sha256(dep.read_bytes()).digest())
    return h.hexdigest()


def validate_class(cls: type) -> None:
    """Check a plugin class's attributes.

    Raises:
        PluginError: naming the class and the attribute at fault.
    """
    where = f"{cls.__module__}.{cls.__qualname__}"
    if not (inspect.isclass(cls) and issubclass(cls, Method)):
        raise PluginError(f"{where} is not a subclass of benchmark.plugins.Method")
    if not isinstance(cls.name, str) or not cls.name.strip():
        raise PluginError(f"{where}: class attribute 'name' must be a non-empty string")
    if not dataclasses.is_dataclass(cls.Params):
        raise PluginError(f"{where}: 'Params' must be a @dataclass")
    known = {"trajectory", "reward-recovery", "dynamics-transfer"}
    bad = [p for p in cls.protocols if p not in known]
    if bad:
        raise PluginError(f"{where}: unknown protocols {bad}; known: {sorted(known)}")
    if not isinstance(cls.smoke, dict):
        raise PluginError(f"{where}: 'smoke' must be a dict of Params overrides")
    cls.make_params(profile="smoke")  # smoke overrides must name real parameters


def _classes_in(module: Any) -> list[type[Method]]:
    return [obj for obj in vars(module).values()
            if inspect.isclass(obj) and issubclass(obj, Method) and obj is not Method
            and obj.__module__ == module.__name__]


def load_file(path: Path) -> PluginInfo:
    """Import one plugin file; never raises (errors make an unavailable PluginInfo)."""
    path = Path(path).resolve()
    src = str(path)
    try:
        fh = _file_hash(path)
        # Files of the repo's methods/ import as the package ``methods`` so they can share
        # private modules (``from methods._ps_trpo import ...``); others get a unique name.
        if path.parent == METHODS_DIR:
            modname = f"methods.{path.stem}"
        else:
            modname = f"learnsim_plugin_{hashlib.sha256(src.encode()).hexdigest()[:10]}_{path.stem}"
        spec = importlib.util.spec_from_file_location(modname, path)
        if spec is None or spec.loader is None:
            raise PluginError(f"cannot import {path}")
        module = importlib.util.module_from_spec(spec)
        sys.modules[modname] = module
        spec.loader.exec_module(module)
        classes = _classes_in(module)
        if len(classes) != 1:
            raise PluginError(f"{path}: expected exactly one Method subclass, found "
                              f"{len(classes)} ({', '.join(c.__name__ for c in classes) or 'none'})")
        validate_class(classes[0])
        return PluginInfo(classes[0].name, src, classes[0], "", fh)
    except Exception as exc:  # any failure: listed as unavailable, with its error
        msg = f"{type(exc).__name__}: {exc}"
        tb = traceback.format_exc(limit=3)
        return PluginInfo(path.stem, src, None, f"{msg}\n{tb}" if "Error" in msg else msg,
                          _file_hash(path) if path.is_file() else "")


def load_spec(spec: str) -> PluginInfo:
    """Import an external plugin given as ``package.module:Class``; never raises."""
    try:
        modname, _, clsname = spec.partition(":")
        if not clsname:
            raise PluginError(f"plugin {spec!r}: expected 'package.module:Class'")
        module = importlib.import_module(modname)
        cls = getattr(module, clsname)
        validate_class(cls)
        file = Path(inspect.getfile(cls))
        return PluginInfo(cls.name, spec, cls, "", _file_hash(file))
    except Exception as exc:
        return PluginInfo(spec, spec, None, f"{type(exc).__name__}: {exc}")


def discover(extra: list[str] | None = None, methods_dir: Path | None = None) -> dict[str, PluginInfo]:
    """All plugins: ``methods_dir/[!_]*.py`` (sorted) plus ``extra`` files or specs.

    Returns:
        name -> PluginInfo. Two plugins with one name: the second is marked unavailable.
    """
    folder = methods_dir or METHODS_DIR
    infos = [load_file(p) for p in sorted(folder.glob("[!_]*.py"))]
    for item in extra or []:
        infos.append(load_file(Path(item)) if item.endswith(".py") else load_spec(item))
    out: dict[str, PluginInfo] = {}
    for info in infos:
        if info.name in out:
            out[f"{info.name} ({info.source})"] = PluginInfo(
                info.name, info.source, None,
                f"duplicate method name {info.name!r} (also in {out[info.name].source})",
                info.file_hash)
            continue
        out[info.name] = info
    return out


def get_plugin(name: str, plugins: dict[str, PluginInfo]) -> PluginInfo:
    """Look up an available plugin by name, with "did you mean" and unavailability reasons."""
    info = plugins.get(name)
    if info is None:
        lower = {k.lower(): k for k in plugins}
        if name.lower() in lower:
            info = plugins[lower[name.lower()]]
    if info is None:
        close = difflib.get_close_matches(name, list(plugins), n=3)
        hint = f" Did you mean {', '.join(repr(c) for c in close)}?" if close else ""
        raise PluginError(f"unknown method {name!r}.{hint} Known: {', '.join(plugins)}.")
    if not info.available:
        raise PluginError(f"method {name!r} is unavailable: {info.error}")
    return info
