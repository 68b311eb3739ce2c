"""Developer and user entry points: ``nox -s <session>``.

    nox -s benchmark              every method on the trajectory tasks at the ci profile, under
                                  ceiling control (-v1, the paper's) and direct control (-v0),
                                  then reports/ci (about 20 minutes on 2 cores)
    nox -s benchmark -- --profile paper --jobs 2     the full benchmark, every task (hours)
    nox -s tables                 re-render reports/ from stored results (no training)
    nox -s tests                  the test suite (what CI runs), on every core
    nox -s quick                  the contract suite on the toy simulation, in a venv without
                                  SUMO (seconds once the venv exists)
    nox -s regression             run the ci profile and compare with committed references
    nox -s perf                   speed benchmarks (env step vs SUMO's; PS-AIRL vs the env)
    nox -s lint                   ruff + mypy (benchmark/, configured in pyproject.toml)

The sessions that need the project with SUMO (tests, regression, lint, benchmark, tables,
perf) share one virtualenv, ``.nox/dev``, installed once and reinstalled only when
pyproject.toml changes: CI runs lint, tests and regression without installing the 1 GB of
dependencies three times. ``quick`` keeps its own venv, without SUMO. torch is pinned to
2.13.0, the CPU build that lies on this project's machines.
"""

from __future__ import annotations

import hashlib
import os
import re
import shutil
import sys
import tomllib
from pathlib import Path

import nox

nox.options.reuse_existing_virtualenvs = True
nox.options.sessions = ["tests"]
nox.options.default_venv_backend = "venv"
# uv finds the wheels pip is pointed at on this project's machines (the CPU torch on disk).
if os.environ.get("PIP_FIND_LINKS") and not os.environ.get("UV_FIND_LINKS"):
    os.environ["UV_FIND_LINKS"] = os.environ["PIP_FIND_LINKS"]


#: The virtualenv the SUMO sessions share (see the module docstring).
DEV_VENV = Path(".nox") / "dev"
#: What goes into it besides the project: the linters, so lint needs no venv of its own.
DEV_EXTRAS = ("ruff>=0.5", "mypy>=2.4", "types-PyYAML")


def _dev(session: nox.Session) -> tuple[str, dict[str, str]]:
    """The shared venv's python (created and installed if missing or out of date) and the
    environment that activates it (its bin first on PATH, as nox's own venvs are)."""
    py = DEV_VENV / "bin" / "python"
    stamp = DEV_VENV / ".installed"
    uv = shutil.which("uv")
    want = hashlib.sha256(Path("pyproject.toml").read_bytes()
                          + repr(DEV_EXTRAS).encode()).hexdigest()
    if not py.exists():
        if uv:
            session.run(uv, "venv", "-q", "--python", sys.executable, str(DEV_VENV),
                        external=True)
        else:
            session.run(sys.executable, "-m", "venv", str(DEV_VENV), external=True)
    if not stamp.is_file() or stamp.read_text().strip() != want:
        # uv when it is there (`.ci/run` installs it): it resolves and installs the 1 GB of
        # dependencies in well under a minute where pip takes about three.
        install = ([uv, "pip", "install", "-q", "--python", str(py)] if uv
                   else [str(py), "-m", "pip", "install", "-q"])
        # torch first, pinned: a bare `torch` requirement could pull a multi-GB CUDA build.
        session.run(*install, "torch==2.13.0", external=True)
        session.run(*install, "-e", ".[dev]", *DEV_EXTRAS, external=True)
        stamp.write_text(want + "\n")
    env = {"VIRTUAL_ENV": str(DEV_VENV.absolute()),
           "PATH": f"{(DEV_VENV / 'bin').absolute()}{os.pathsep}{os.environ.get('PATH', '')}"}
    return str(py), env


@nox.session(venv_backend="none")
def tests(session: nox.Session) -> None:
    """The full test suite (unit, contract, SUMO integration), spread over the machine's
    cores by pytest-xdist; ``LEARNSIM_TEST_WORKERS=0 nox -s tests`` runs it in one process
    (a debugger, or a traceback in order), ``=N`` on N workers."""
    py, env = _dev(session)
    workers = os.environ.get("LEARNSIM_TEST_WORKERS", "auto")
    # --dist loadfile: a file's tests share one worker, so a module's fixtures (a Ray
    # cluster, a sweep that several tests read) are built once, not once per worker.
    # --benchmark-disable: pytest-benchmark warns, and so fails under filterwarnings=error,
    # when xdist is on; the speed benchmarks are scripts (`nox -s perf`), not these tests.
    parallel = ([] if workers == "0"
                else ["-n", workers, "--dist", "loadfile", "--benchmark-disable"])
    # --durations: every CI log lists its slowest tests, so the suite's cost stays visible.
    # pytest exits 5 when it collected no test: nox treats every non-zero exit as a failure.
    session.run(py, "-m", "pytest", "-q", "-p", "no:cacheprovider", "--durations=25",
                *parallel, *session.posargs, env=env, external=True)


#: The simulator's distributions (pyproject pins them): `quick` installs everything else.
SUMO_PACKAGES = frozenset({"eclipse-sumo", "libsumo", "sumolib"})
#: What `quick` tests by default: the SUMO-free tiers (unit tests, and every plugin's contract
#: and the registries on the toy simulation); `-m "not sumo"` drops their SUMO twins.
QUICK_TESTS = ("tests/unit", "tests/contract")


def _requirement_name(req: str) -> str:
    """The normalised distribution name of a PEP 508 requirement (``"Ray[default]>=2"`` -> ``ray``)."""
    return re.split(r"[\s\[<>=!~;@]", req.strip(), maxsplit=1)[0].lower().replace("_", "-")


def _requirements_without_sumo() -> list[str]:
    """The project's dependencies less SUMO's, plus pytest and pytest-xdist, read from
    pyproject.toml (so they cannot drift from what `pip install -e .` installs)."""
    project = tomllib.loads(Path("pyproject.toml").read_text())["project"]
    dev = [r for r in project["optional-dependencies"]["dev"]
           if _requirement_name(r) in ("pytest", "pytest-xdist")]
    return [r for r in [*project["dependencies"], *dev]
            if _requirement_name(r) not in SUMO_PACKAGES]


@nox.session(venv_backend="uv|venv")
def quick(session: nox.Session) -> None:
    """The contract suite on the toy simulation (benchmark/env/toy.py), in a venv without SUMO:
    proves the harness and every plugin run where libsumo is not installed."""
    session.install("torch==2.13.0")
    session.install(*_requirements_without_sumo())
    # --no-deps: the project's own metadata would pull eclipse-sumo, libsumo and sumolib in.
    session.install("--no-deps", "-e", ".")
    session.run("python", "-c", (
        "import importlib\n"
        "for name in ('libsumo', 'sumolib', 'traci', 'sumo'):\n"
        "    try:\n"
        "        importlib.import_module(name)\n"
        "    except ImportError:\n"
        "        continue\n"
        "    raise SystemExit(f'{name} is importable in the quick venv: it must run without SUMO')\n"
        "print('SUMO is not installed here, as intended')\n"))
    # `-m "not sumo"`: the SUMO twins of the toy checks are deselected, not listed as skipped.
    # pytest exits 5 when no test was collected or all were deselected; nox fails a session on
    # any non-zero exit, so a quick run that tested nothing fails.
    workers = os.environ.get("LEARNSIM_TEST_WORKERS", "auto")
    parallel = [] if workers == "0" else ["-n", workers, "--dist", "loadfile"]
    session.run("python", "-m", "pytest", "-q", "-p", "no:cacheprovider", "-m", "not sumo",
                *parallel, *(session.posargs or QUICK_TESTS))


@nox.session(venv_backend="none")
def benchmark(session: nox.Session) -> None:
    """Run a profile and render reports/ (default: the ci profile on the trajectory tasks of
    both control tracks; the report shows the ceiling-control group, the paper's, first)."""
    py, env = _dev(session)
    jobs = str(min(2, os.cpu_count() or 1))
    args = session.posargs or ["--profile", "ci", "--tasks", "*/trajectory-v1", "*/trajectory-v0",
                               "--jobs", jobs]
    session.run(py, "-m", "benchmark", "run", *args, "--report", env=env, external=True)


@nox.session(venv_backend="none")
def tables(session: nox.Session) -> None:
    """Re-render every report from stored results (no training, no simulation)."""
    py, env = _dev(session)
    for profile in session.posargs or ["smoke", "ci", "paper"]:
        if os.path.isdir(os.path.join("results", profile)):
            session.run(py, "-m", "benchmark", "report", "--profile", profile,
                        "--out", f"reports/{profile}", env=env, external=True)


@nox.session(venv_backend="none")
def regression(session: nox.Session) -> None:
    """Run the ci profile and compare with the reference results committed in the repo."""
    py, env = _dev(session)
    session.run(py, "-m", "benchmark.regression", *session.posargs, env=env, external=True)


@nox.session(venv_backend="none")
def perf(session: nox.Session) -> None:
    """Speed benchmarks, each a ratio against a baseline measured in the same run: the
    controlled env step vs SUMO's own step on gd, then PS-AIRL training vs the env floor."""
    py, env = _dev(session)
    session.run(py, "scripts/bench_env_step.py", *session.posargs, env=env, external=True)
    session.run(py, "scripts/bench_learner.py", env=env, external=True)


@nox.session(venv_backend="none")
def lint(session: nox.Session) -> None:
    """Static checks: ruff, then mypy over benchmark/ ([tool.mypy] in pyproject.toml)."""
    # The project and its dependencies, so that mypy reads the typed ones (numpy, torch,
    # pydantic, matplotlib, ...); pandas stays untyped on purpose (no pandas-stubs).
    py, env = _dev(session)
    session.run(py, "-m", "ruff", "check", "benchmark", "methods", "tests", "scripts",
                "noxfile.py", env=env, external=True)
    session.run(py, "-m", "mypy", "benchmark", env=env, external=True)
